"""One group of seeds as one MuJoCo batch, its ticks in chunks (``sim.core.runner``).

:func:`run_group` steps the batch (``sim.core.cbatch``) tick by tick (the kernel, then
``n_sub`` physics steps; without a Python block the kernel's compiled ``run`` loops over
the ticks of a check itself, calling ``mjb_step`` with no Python between ticks) through
buffers of ``chunk`` rows: before a chunk, the gyro error, the base motion
and the rate command of its ticks are generated into them; after it, :class:`Consumer`
objects take the chunk (the LOS error, the metrics, the PSD, the recording, the whole
arrays), and the buffers are reused.  Nothing here grows with the run's length.

The chunk is cut into checks of :data:`CHECK_TICKS` ticks, aligned to multiples of it from
tick 0 (so they do not depend on the batch's other runs): MuJoCo's warning counters are
read, the runs that ended are dropped from the stepping, ``progress`` is called.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from models.base.axes import AXES
from models.gimbal import BASE_JOINTS
from sim.core import kernel
from sim.core.cbatch import CBatch, SimulationError
from sim.core.resolve import SENSOR_OFFSETS, Resolved, ensure_winding
from sim.core.stream_plan import CHECK_TICKS

__all__ = ["CHECK_TICKS", "Chunk", "Consumer", "GroupInputs", "run_group", "command_rows"]


def command_rows(scn, k0: int, k1: int) -> np.ndarray:
    """Rate command ``(k1 - k0, 2)`` in rad/s at the ticks ``k0 .. k1 - 1`` (payload-frame axes)."""
    t = np.arange(k0, k1) / scn.control_hz
    cmd = np.zeros((k1 - k0, 2))
    for s in scn.command.steps:
        cmd[t >= s.start_s, AXES.index(s.axis)] += math.radians(s.amplitude_dps)
    for s in scn.command.sines:
        on = t >= s.start_s
        cmd[on, AXES.index(s.axis)] += math.radians(s.amplitude_dps) * np.sin(
            2 * math.pi * s.frequency_hz * (t[on] - s.start_s) + math.radians(s.phase_deg)
        )
    return cmd


@dataclass
class Chunk:
    """The ticks ``k0 .. k0 + n - 1`` of a group, just simulated (views of the buffers, valid
    until the next chunk): record ``rec (n, runs, n_rec)``, gyro error ``gerr (n, runs, 2)``,
    command ``cmd (n, 2)``, base commands ``base (n, runs, 6)``, LOS error ``los (n, runs, 2)``
    rad; ``status`` as it stands after the chunk."""

    k0: int
    rec: np.ndarray
    gerr: np.ndarray
    cmd: np.ndarray
    base: np.ndarray
    los: np.ndarray
    status: np.ndarray

    @property
    def n(self) -> int:
        return self.rec.shape[0]


class Consumer:
    """What takes the chunks of a group (subclasses override both)."""

    def add(self, c: Chunk) -> None:  # pragma: no cover - interface
        raise NotImplementedError


@dataclass
class GroupInputs:
    """What a group's loop reads chunk by chunk: ``gyro.next(c)`` (``(c, runs, 2)``),
    ``base.chunk(k0, k1)`` (``models.base_motion.BaseMotionStream``), ``los(rec, cmd)`` (the
    LOS error of a chunk's record), and who takes the chunks."""

    gyro: object
    base: object
    los: Callable[[np.ndarray, np.ndarray], np.ndarray]
    consumers: list[Consumer] = field(default_factory=list)


def run_group(
    built: Resolved,
    n: int,
    inputs: GroupInputs,
    *,
    chunk: int,
    n_rec: int,
    denoiser,
    nthread: int | None,
    progress: Callable[[int], None] | None,
    batches: dict[int, CBatch] | None = None,
) -> tuple[np.ndarray, dict[int, str], int]:
    """Simulate one group of ``n`` runs; return ``(status, reasons, ticks done)`` (status -1
    for a run that finished, else the tick it diverged at).  ``batches`` keeps the
    batch of each group size for the next group (reset: every simulation back to
    the model's initial state, warnings cleared), which a new batch per group would
    fragment the heap with."""
    scn = built.scenario
    lay = built.layout
    n_ticks = scn.n_ticks
    ensure_winding(built.file, built.xml)  # mjcb_act_dyn is per process (a worker may not have resolved)
    m = built.model
    b = batches.get(n) if batches is not None else None
    if b is None:
        b = CBatch(m, n, nthread=nthread or min(2, n))
        if batches is not None:
            batches[n] = b
    b.reset(stage=int(mujoco.mjtStage.mjSTAGE_NONE))
    gerr = np.zeros((chunk, n, 2))
    cmd = np.zeros((chunk, 2))
    base = np.zeros((chunk, n, 6))
    rec = np.zeros((chunk, n, n_rec))

    def fill(k0: int, k1: int) -> None:
        c = k1 - k0
        gerr[:c] = inputs.gyro.next(c)
        bm = inputs.base.chunk(k0, k1)
        base[:c, :, :3] = bm.velocity_m_s
        base[:c, :, 3:] = bm.rate_rad_s
        cmd[:c] = command_rows(scn, k0, k1)
        rec.fill(0.0)

    fill(0, min(chunk, n_ticks))
    qvel = b.bind("qvel")
    for j, jn in enumerate(BASE_JOINTS):
        qvel[:, m.joint(jn).dofadr[0]] = base[0, :, j]
    b.forward(stage=int(mujoco.mjtStage.mjSTAGE_VEL))
    sens = b.bind("sensordata")
    ctrl = b.bind("ctrl")
    p = lay.params(math.radians(scn.metrics.divergence_rate_dps))
    arrays = lay.arrays()
    s = np.zeros((n, 2, lay.n_state))
    iv = np.zeros(kernel.IV_MOTOR + 2 + len(BASE_JOINTS), dtype=np.int64)
    iv[kernel.IV_GYRO] = SENSOR_OFFSETS["gyro"]
    iv[kernel.IV_QUAT] = SENSOR_OFFSETS["payload_quat"]
    iv[kernel.IV_TRUE] = SENSOR_OFFSETS["rate_true"]
    iv[kernel.IV_NBASE] = len(BASE_JOINTS)
    for a, axis in enumerate(AXES):
        iv[kernel.IV_MOTOR + a] = m.actuator(f"motor_{axis}").id
    for j, jn in enumerate(BASE_JOINTS):
        iv[kernel.IV_MOTOR + 2 + j] = m.actuator(f"servo_{jn}").id
    status = np.full(n, -1, dtype=np.int64)
    sig = np.zeros((n, 2, len(lay.signal)))
    reasons: dict[int, str] = {}
    stage = int(mujoco.mjtStage.mjSTAGE_VEL)
    n_sub = scn.n_sub
    mod = kernel.kernels(lay)
    args = (sens, ctrl, p, s, gerr, cmd, base, iv, sig, rec, status, *arrays)
    py = lay.python_block
    if py is None:  # the ticks of a check, the batch's mjb_step included, compiled
        step_addr = b.step_addr
        run = kernel.compiled(mod.run, 0, 0, 0, step_addr, b.ptr, 0, n, n_sub, stage, *args)
    else:
        den = denoiser if denoiser is not None else built.new_denoiser()
        den.reset(n, 2)
        sense = kernel.compiled(mod.sense, 0, 0, *args)
        actuate = kernel.compiled(mod.actuate, 0, 0, *args)
        g_col, yf_col = lay.signal["g"], lay.signal["yf"]
        u_view = s[:, :, lay.prev["drive_prev"]] if den.needs_input and "drive_prev" in lay.prev else None
        if den.needs_input and u_view is None:
            u_view = np.zeros((n, 2))
    watch = _InstabilityWatch(b, scn.control_hz, rec, lay.record["drive"], base)
    live: np.ndarray | None = None  # ids still running (None: all)
    n_dead = 0
    k = 0
    k_done = n_ticks
    c0 = 0  # first tick of the chunk in the buffers
    while k < n_ticks:
        if k == c0 + chunk:  # the chunk is full: hand it on, refill the buffers
            _consume(inputs, c0, chunk, rec, gerr, cmd, base, status)
            c0 = k
            fill(c0, min(c0 + chunk, n_ticks))
        k0, k1 = k, min(n_ticks, (k // CHECK_TICKS + 1) * CHECK_TICKS)
        while k < k1:
            try:
                if py is None:
                    ids, nid = (0, n) if live is None else (live.ctypes.data, len(live))
                    k, failed = run(k, k1, c0, step_addr, b.ptr, ids, nid, n_sub, stage, *args)
                    if failed:  # tick k's step: its failures are in status/error()
                        b._check(live, 1)
                else:
                    while k < k1:
                        kc = k - c0
                        sense(k, kc, *args)
                        sig[:, :, yf_col] = den.step(np.ascontiguousarray(sig[:, :, g_col]), u_view)
                        actuate(k, kc, *args)
                        if b.step(live, n_sub, stage):
                            b._check(live, 1)
                        k += 1
            except SimulationError as exc:
                # the failed runs kept their state; every other run completed tick k's step,
                # so the loop goes on at k + 1 for them, without the failed ones
                for i in (int(x) for x in exc.ids):
                    if status[i] < 0:
                        status[i] = k
                        reasons[i] = f"MuJoCo: {b.error(i)}"
                k += 1
                n_dead = int((status >= 0).sum())
                live = np.nonzero(status < 0)[0].astype(np.int32)
                if n_dead == n:
                    break
        watch.check(k0, k, c0, status, reasons)
        if n_dead == 0 and status.max() < 0:  # the common case, one reduction per check
            if progress is not None:
                progress(k)
            continue
        dead = status >= 0
        for i in np.nonzero(dead)[0]:
            if int(i) not in reasons:
                reasons[int(i)] = (
                    f"payload rate beyond metrics.divergence_rate_dps "
                    f"({scn.metrics.divergence_rate_dps:g} deg/s) or non-finite "
                    f"at t = {status[i] / scn.control_hz:.4f} s"
                )
        if dead.all():
            k_done = k
            break
        if int(dead.sum()) != n_dead:  # stop stepping the runs that ended
            n_dead = int(dead.sum())
            live = np.nonzero(~dead)[0].astype(np.int32)
        if progress is not None:
            progress(k)
    _consume(inputs, c0, k_done - c0, rec, gerr, cmd, base, status)
    return status, reasons, k_done


def _consume(inputs: GroupInputs, k0: int, c: int, rec, gerr, cmd, base, status) -> None:
    if c <= 0:
        return
    with np.errstate(all="ignore"):  # an overflow is reported as such (non-finite metrics), not warned
        los = inputs.los(rec[:c], cmd[:c])
        ch = Chunk(k0, rec[:c], gerr[:c], cmd[:c], base[:c], los, status)
        for con in inputs.consumers:
            con.add(ch)


#: MuJoCo's warnings that mean the simulation blew up (``mjtWarning``: bad qpos, qvel, qacc
#: and ctrl, the contiguous range mjWARN_BADQPOS..mjWARN_BADCTRL); MuJoCo then resets that
#: simulation to the model's initial state and goes on, so a run that raised one is over
#: (diverged), not "ok" from zeros.
_BAD_WARNINGS = slice(int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADCTRL) + 1)


class _InstabilityWatch:
    """Ends a run whose MuJoCo simulation raised an instability warning.

    MuJoCo does not raise on a blow-up: it warns, and for a bad position, velocity or
    acceleration resets the simulation to the model's initial state (for a bad control it
    zeroes the controls) and goes on.  The batch's per-simulation warning counters
    (``CBatch.warning``, ``(nsim, mjNWARNING, 2)``: last info, count) are read once per
    check of :data:`CHECK_TICKS` ticks, not per tick (the per-tick budget), so the run ends at
    the check's first tick, with the interval in its reason; the interval is narrowed, after
    a reset, by the simulation's clock, which restarted at zero at the last reset (a reset
    also clears the counters, so repeated resets count once), and for a bad control it is
    exact: the first tick of the check whose motor drive or base-servo command is NaN, Inf
    or beyond MuJoCo's ``mjMAXVAL`` (1e10).
    """

    _MAXVAL = 1e10

    def __init__(self, b: CBatch, control_hz: float, rec: np.ndarray, drive_col: int, base: np.ndarray) -> None:
        self._warn = b.warning
        self._time = b.bind("time")
        self._hz = float(control_hz)
        self._rec, self._drive, self._base = rec, drive_col, base
        self._seen = self._warn[:, _BAD_WARNINGS, 1].copy()
        self._seen_bytes = self._seen.tobytes()

    def _tick(self, i: int, k0: int, k: int, c0: int, ctrl: bool) -> tuple[int, int]:
        """The ticks ``(first, last)`` between which run ``i`` became unstable in ``k0 .. k-1``
        (the buffers' row 0 is tick ``c0``)."""
        if ctrl:
            r0, r1 = k0 - c0, k - c0
            u = np.concatenate([self._rec[r0:r1, i, self._drive : self._drive + 2], self._base[r0:r1, i]], axis=1)
            bad = np.nonzero(~(np.abs(u) <= self._MAXVAL).all(axis=1))[0]
            if bad.size:
                return k0 + int(bad[0]), k0 + int(bad[0])
        t = float(self._time[i])
        if t < (k - 0.5) / self._hz:  # the clock restarted at zero at the last reset
            return k0, max(k0, min(k - 1, k - math.ceil(t * self._hz - 1e-9)))
        return k0, k - 1

    def check(self, k0: int, k: int, c0: int, status: np.ndarray, reasons: dict[int, str]) -> None:
        """Mark every live run whose bad-state warnings rose in ticks ``k0 .. k-1`` diverged."""
        counts = self._warn[:, _BAD_WARNINGS, 1]
        if counts.tobytes() == self._seen_bytes:  # nothing new: the check stays ~1 us
            return
        rose = np.nonzero((counts > self._seen).any(axis=1) & (status < 0))[0]
        if rose.size == 0:  # only runs that had ended: remember the counts (the fast path above)
            self._seen, self._seen_bytes = counts.copy(), counts.tobytes()
            return
        for i in (int(x) for x in rose):
            w = int(np.argmax(counts[i] > self._seen[i]))
            name = mujoco.mjtWarning(_BAD_WARNINGS.start + w).name
            what = name.removeprefix("mjWARN_BAD").lower()
            index = int(self._warn[i, _BAD_WARNINGS.start + w, 0])
            first, last = self._tick(i, k0, k, c0, what == "ctrl")
            status[i] = first
            done = "reset it" if what != "ctrl" else "zeroed the controls"
            t0, t1 = first / self._hz, last / self._hz
            when = f"at t = {t0:.4f} s" if first == last else f"between t = {t0:.4f} and {t1:.4f} s"
            reasons[i] = (
                f"MuJoCo: NaN, Inf or huge value in {what} (index {index}, {name}): the simulation "
                f"became unstable {when} and MuJoCo {done}"
            )
        self._seen, self._seen_bytes = counts.copy(), counts.tobytes()
