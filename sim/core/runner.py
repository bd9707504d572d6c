"""Run the closed loop of a resolved scenario on a MuJoCo batch (one code path for 1..N runs).

The tick order is stated once, in ``sim.core.kernel`` (and ``docs/conventions.md`` §6):
sample gyro -> denoise -> control law -> hold the drive -> advance physics.  The physics
is a persistent MuJoCo batch (``mjbatch.h``, through ``sim.core.cbatch``) stepped ``n_sub``
substeps per tick with ``stage=mjSTAGE_VEL``, so the sensor data read at tick ``k`` are
current at ``t_k`` (not one substep old, as after a bare ``mj_step``).  A single run is a
batch of one.  Without a Python block the compiled ``run`` of the kernel steps a chunk of
ticks, the batch included, with no Python between ticks; a Python denoiser is stepped from
Python between the kernel's ``sense`` and ``actuate``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from filters.base import Denoiser
from models.base.axes import AXES
from models.base_motion import base_motion
from models.gimbal import BASE_JOINTS
from models.gyro_signal import gyro_error
from sim.core import kernel
from sim.core.cbatch import CBatch, SimulationError
from sim.core.limits import check_run
from sim.core.quiet import quiet_mujoco
from sim.core.resolve import N_SENSOR, SENSOR_OFFSETS, Resolved, ensure_winding
from sim.core.scenario import Scenario
from sim.core.trace import RunTrace

__all__ = ["SimResult", "simulate", "command_array", "SENSOR_OFFSETS"]


def command_array(scn: Scenario) -> np.ndarray:
    """Rate command ``(n_ticks, 2)`` in rad/s at the ticks (payload-frame axes)."""
    n = scn.n_ticks
    t = np.arange(n) / scn.control_hz
    cmd = np.zeros((n, 2))
    for s in scn.command.steps:
        cmd[t >= s.start_s, AXES.index(s.axis)] += math.radians(s.amplitude_dps)
    for s in scn.command.sines:
        on = t >= s.start_s
        cmd[on, AXES.index(s.axis)] += math.radians(s.amplitude_dps) * np.sin(
            2 * math.pi * s.frequency_hz * (t[on] - s.start_s) + math.radians(s.phase_deg)
        )
    return cmd


@dataclass
class SimResult:
    """Raw arrays of a batch run (SI), before metrics.

    ``rec`` is ``(n_ticks, runs, n_rec)`` with the ``sim.core.kernel`` column layout; ``status``
    is -1 for a run that finished, else the tick at which it diverged, with ``reasons``.
    ``settled`` and ``axis_metrics`` belong to :func:`sim.core.results.settle`, which ends
    diverged a finished run whose metrics overflow, once, and keeps the metric arrays.
    """

    built: Resolved
    seeds: list[int]
    rec: np.ndarray
    gyro_err: np.ndarray
    cmd: np.ndarray
    status: np.ndarray
    reasons: dict[int, str] = field(default_factory=dict)
    n_done: int = 0
    settled: bool = False
    axis_metrics: dict[str, np.ndarray] | None = field(default=None, repr=False)

    def signal(self, name: str) -> np.ndarray:
        """A recorded signal ``(n_ticks, runs, 2)`` (SI), by name (``w_true``, ``g``, ``yf``, ``drive``)."""
        c = self.built.layout.record[name]
        return self.rec[:, :, c : c + 2]

    @property
    def quat(self) -> np.ndarray:
        """Payload quaternion ``(n_ticks, runs, 4)`` (w, x, y, z)."""
        c = self.built.layout.quat_col
        return self.rec[:, :, c : c + 4]

    @property
    def sensors(self) -> np.ndarray:
        """The whole sensor row ``(n_ticks, runs, N_SENSOR)`` of a full record."""
        return self.rec[:, :, self.built.layout.n_rec_base :]

    @property
    def time_s(self) -> np.ndarray:
        """Tick times, s."""
        return np.arange(self.rec.shape[0]) / self.built.scenario.control_hz

    def trace(self, i: int) -> RunTrace:
        """The :class:`RunTrace` of run ``i`` (needs a full record)."""
        nd = self.n_done
        if self.rec.shape[2] <= self.built.layout.n_rec_base:
            raise ValueError("trace() needs simulate(..., full_record=True)")
        s = self.sensors[:nd, i]
        w_true = self.signal("w_true")[:nd, i]
        o = SENSOR_OFFSETS
        d = np.degrees
        torque = s[:, o["motor_torque"] : o["motor_torque"] + 2]
        kk = np.array([self.built.motors[a].k for a in AXES])
        out = self.signal("drive")[:nd, i]
        if self.built.scenario.motor.amplifier.mode == "voltage":
            volt = out
        else:  # the driver's voltage v = (R/K) tau + K w (dcmotor current mode)
            rr = np.array([self.built.motors[a].resistance_ohm for a in AXES])
            volt = rr / kk * out + kk * w_true
        from sim.core.metrics import los_error_rad

        los = los_error_rad(self.quat[:nd, i : i + 1], self.cmd[:nd], self.built.scenario.control_hz)[:, 0]
        return RunTrace(
            time_s=self.time_s[: self.n_done],
            rate_true_dps=d(w_true),
            gyro_raw_dps=d(self.signal("g")[:nd, i]),
            gyro_denoised_dps=d(self.signal("yf")[:nd, i]),
            command_dps=d(self.cmd[: self.n_done]),
            los_error_urad=los * 1e6,
            motor_voltage_v=volt,
            motor_current_a=torque / kk,
            base_rate_dps=d(s[:, o["base_gyro"] : o["base_gyro"] + 3]),
            base_pos_m=s[:, o["base_pos"] : o["base_pos"] + 3],
            base_quat_wxyz=s[:, o["base_quat"] : o["base_quat"] + 4],
            yoke_quat_wxyz=s[:, o["yoke_quat"] : o["yoke_quat"] + 4],
            payload_pos_m=s[:, o["payload_pos"] : o["payload_pos"] + 3],
            payload_quat_wxyz=s[:, o["payload_quat"] : o["payload_quat"] + 4],
            name=f"{self.built.scenario.name}/{self.built.scenario.denoiser.name}/seed{self.seeds[i]}",
        )


def simulate(
    built: Resolved,
    seeds: Sequence[int],
    *,
    full_record: bool = False,
    denoiser: Denoiser | None = None,
    nthread: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SimResult:
    """Run the closed loop for one run per seed, as one batch.

    Parameters
    ----------
    built
        From :func:`sim.core.resolve.resolve`.
    seeds
        One seed per run (run ``i`` draws only from streams of ``seeds[i]``).
    full_record
        Also record the whole sensor row (poses, base rate, motor torque) for traces and
        recordings.
    denoiser
        A denoiser instance (default: the scenario's).
    """
    # MuJoCo's own warning handler prints to stdout and appends to MUJOCO_LOG.TXT in the
    # working folder (outside the output folder); its warnings end the run through the
    # batch's counters instead (_InstabilityWatch), so the text is dropped here
    with quiet_mujoco():
        return _simulate(built, seeds, full_record, denoiser, nthread, progress)


def _simulate(
    built: Resolved,
    seeds: Sequence[int],
    full_record: bool,
    denoiser: Denoiser | None,
    nthread: int | None,
    progress: Callable[[int, int], None] | None,
) -> SimResult:
    scn = built.scenario
    seeds = [int(s) for s in seeds]
    n = len(seeds)
    n_ticks = scn.n_ticks
    if denoiser is not None:
        built = built.with_denoiser(denoiser)
    lay = built.layout
    check_run(built, n, full_record)  # refused up front (the memory with its estimate); a batch may be
    # part of a larger one (compare's tasks), so output.record_seed_index is sim.api.simulate's to check
    gerr = np.ascontiguousarray(gyro_error(built.gyro, seeds, n_ticks, scn.physics_hz, scn.control_hz))
    scen_dir = built.file.parent if built.file is not None else Path.cwd()
    bm = base_motion(scn.disturbance, seeds, n_ticks, scn.control_hz, scen_dir, built.file)
    base = np.ascontiguousarray(np.concatenate([bm.velocity_m_s, bm.rate_rad_s], axis=2))
    cmd = command_array(scn)
    ensure_winding(built.file, built.xml)  # mjcb_act_dyn is per process (a worker may not have resolved)
    m = built.model
    b = CBatch(m, n, nthread=nthread or min(2, n))
    b.reset(stage=int(mujoco.mjtStage.mjSTAGE_NONE))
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
    nrec = lay.n_rec_base + (N_SENSOR if full_record else 0)
    rec = np.zeros((n_ticks, n, nrec))
    status = np.full(n, -1, dtype=np.int64)
    sig = np.zeros((n, 2, len(lay.signal)))
    reasons: dict[int, str] = {}
    stage = int(mujoco.mjtStage.mjSTAGE_VEL)
    n_sub = scn.n_sub
    mod = kernel.kernels(lay)
    args = (sens, ctrl, p, s, gerr, cmd, base, iv, sig, rec, status, *arrays)
    py = lay.python_block
    if py is None:  # the chunk loop, the batch's mjb_step included, compiled
        step_addr = b.step_addr
        run = kernel.compiled(mod.run, 0, 0, step_addr, b.ptr, 0, n, n_sub, stage, *args)
    else:
        den = denoiser if denoiser is not None else built.new_denoiser()
        den.reset(n, 2)
        sense = kernel.compiled(mod.sense, 0, *args)
        actuate = kernel.compiled(mod.actuate, 0, *args)
        g_col, yf_col = lay.signal["g"], lay.signal["yf"]
        u_view = s[:, :, lay.prev["drive_prev"]] if den.needs_input and "drive_prev" in lay.prev else None
        if den.needs_input and u_view is None:
            u_view = np.zeros((n, 2))
    watch = _InstabilityWatch(b, scn.control_hz, rec, lay.record["drive"], base)
    live: np.ndarray | None = None  # ids still running (None: all)
    n_dead = 0
    k = 0
    k_done = n_ticks
    chunk = 32  # ticks between the checks of MuJoCo's warnings (their tick is known to within it)
    while k < n_ticks:
        k0, k1 = k, min(n_ticks, k + chunk)
        try:
            if py is None:
                ids, nid = (0, n) if live is None else (live.ctypes.data, len(live))
                k, failed = run(k, k1, step_addr, b.ptr, ids, nid, n_sub, stage, *args)
                if failed:  # tick k's step: its failures are in status/error()
                    b._check(live, 1)
            else:
                while k < k1:
                    sense(k, *args)
                    sig[:, :, yf_col] = den.step(np.ascontiguousarray(sig[:, :, g_col]), u_view)
                    actuate(k, *args)
                    if b.step(live, n_sub, stage):
                        b._check(live, 1)
                    k += 1
        except SimulationError as exc:
            # the failed runs kept their state; every other run completed tick k's step,
            # so the loop goes on at k + 1 for them
            for i in (int(x) for x in exc.ids):
                if status[i] < 0:
                    status[i] = k
                    reasons[i] = f"MuJoCo: {b.error(i)}"
            k += 1
        watch.check(k0, k, status, reasons)
        if n_dead == 0 and status.max() < 0:  # the common case, one reduction per chunk
            if progress is not None:
                progress(k, n_ticks)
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
            progress(k, n_ticks)
    return SimResult(built, seeds, rec, gerr, cmd, status, reasons, n_done=k_done)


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
    (``Batch.warning``, ``(nsim, mjNWARNING, 2)``: last info, count) are read once per
    chunk of ticks, not per tick (the per-tick budget), so the run ends at the chunk's first
    tick, with the interval in its reason; the interval is narrowed, after a reset, by the
    simulation's clock, which restarted at zero at the last reset (a reset also clears the
    counters, so repeated resets count once), and for a bad control it is exact: the first
    tick of the chunk whose motor drive or base-servo command is NaN, Inf or beyond
    MuJoCo's ``mjMAXVAL`` (1e10).
    """

    _MAXVAL = 1e10

    def __init__(self, b: CBatch, control_hz: float, rec: np.ndarray, drive_col: int, base: np.ndarray) -> None:
        self._warn = b.warning
        self._time = b.bind("time")
        self._hz = float(control_hz)
        self._rec, self._drive, self._base = rec, drive_col, base
        self._seen = self._warn[:, _BAD_WARNINGS, 1].copy()
        self._seen_bytes = self._seen.tobytes()

    def _tick(self, i: int, k0: int, k: int, ctrl: bool) -> tuple[int, int]:
        """The ticks ``(first, last)`` between which run ``i`` became unstable in ``k0 .. k-1``."""
        if ctrl:
            u = np.concatenate([self._rec[k0:k, i, self._drive : self._drive + 2], self._base[k0:k, i]], axis=1)
            bad = np.nonzero(~(np.abs(u) <= self._MAXVAL).all(axis=1))[0]
            if bad.size:
                return k0 + int(bad[0]), k0 + int(bad[0])
        t = float(self._time[i])
        if t < (k - 0.5) / self._hz:  # the clock restarted at zero at the last reset
            return k0, max(k0, min(k - 1, k - math.ceil(t * self._hz - 1e-9)))
        return k0, k - 1

    def check(self, k0: int, k: int, status: np.ndarray, reasons: dict[int, str]) -> None:
        """Mark every live run whose bad-state warnings rose in ticks ``k0 .. k-1`` diverged."""
        counts = self._warn[:, _BAD_WARNINGS, 1]
        if counts.tobytes() == self._seen_bytes:  # nothing new: the check per chunk stays ~1 us
            return
        rose = np.nonzero((counts > self._seen).any(axis=1) & (status < 0))[0]
        if rose.size == 0:
            return
        for i in (int(x) for x in rose):
            w = int(np.argmax(counts[i] > self._seen[i]))
            name = mujoco.mjtWarning(_BAD_WARNINGS.start + w).name
            what = name.removeprefix("mjWARN_BAD").lower()
            index = int(self._warn[i, _BAD_WARNINGS.start + w, 0])
            first, last = self._tick(i, k0, k, what == "ctrl")
            status[i] = first
            done = "reset it" if what != "ctrl" else "zeroed the controls"
            t0, t1 = first / self._hz, last / self._hz
            when = f"at t = {t0:.4f} s" if first == last else f"between t = {t0:.4f} and {t1:.4f} s"
            reasons[i] = (
                f"MuJoCo: NaN, Inf or huge value in {what} (index {index}, {name}): the simulation "
                f"became unstable {when} and MuJoCo {done}"
            )
        self._seen, self._seen_bytes = counts.copy(), counts.tobytes()
