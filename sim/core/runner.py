"""Run the closed loop of a resolved scenario on a MuJoCo batch (one code path for 1..N runs).

The tick order is stated once, in ``sim.core.kernel`` (and ``docs/conventions.md`` §6):
sample gyro -> denoise -> control law -> hold the drive -> advance physics.  The physics
is a persistent ``mujoco.batch.Batch`` stepped ``n_sub`` substeps per tick with
``stage=mjSTAGE_VEL``, so the sensor data read at tick ``k`` are current at ``t_k`` (not
one substep old, as after a bare ``mj_step``).  A single run is a batch of one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from filters.base import Denoiser
from models.base.axes import AXES
from models.base_motion import base_motion
from models.gimbal import BASE_JOINTS
from models.gyro_signal import gyro_error
from sim.core import kernel
from sim.core.resolve import N_SENSOR, SENSOR_OFFSETS, Resolved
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
    """

    built: Resolved
    seeds: list[int]
    rec: np.ndarray
    gyro_err: np.ndarray
    cmd: np.ndarray
    status: np.ndarray
    reasons: dict[int, str] = field(default_factory=dict)
    n_done: int = 0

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

        los = los_error_rad(
            self.quat[:nd, i : i + 1], self.cmd[:nd], self.built.scenario.control_hz
        )[:, 0]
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
    scn = built.scenario
    seeds = [int(s) for s in seeds]
    n = len(seeds)
    n_ticks = scn.n_ticks
    if denoiser is not None:
        built = built.with_denoiser(denoiser)
    lay = built.layout
    gerr = np.ascontiguousarray(gyro_error(built.gyro, seeds, n_ticks, scn.physics_hz, scn.control_hz))
    scen_dir = built.file.parent if built.file is not None else Path.cwd()
    bm = base_motion(scn.disturbance, seeds, n_ticks, scn.control_hz, scen_dir, built.file)
    base = np.ascontiguousarray(np.concatenate([bm.velocity_m_s, bm.rate_rad_s], axis=2))
    cmd = command_array(scn)
    m = built.model
    b = mjbatch.Batch(m, n, nthread=nthread or min(2, n), persistent=True)
    b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    qvel = b.bind("qvel")
    for j, jn in enumerate(BASE_JOINTS):
        qvel[:, m.joint(jn).dofadr[0]] = base[0, :, j]
    b.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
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
    # the batch's own C entry point: Batch.step() adds ~1.8 us of Python argument checks
    # per call; its failures are still reported through status/error() and raised below
    step = b._b.step
    mod = kernel.kernels(lay)
    args = (sens, ctrl, p, s, gerr, cmd, base, iv, sig, rec, status, *arrays)
    py = lay.python_block
    if py is None:
        tick = kernel.compiled(mod.tick, 0, *args)
    else:
        den = denoiser if denoiser is not None else built.new_denoiser()
        den.reset(n, 2)
        sense = kernel.compiled(mod.sense, 0, *args)
        actuate = kernel.compiled(mod.actuate, 0, *args)
        g_col, yf_col = lay.signal["g"], lay.signal["yf"]
        u_view = s[:, :, lay.prev["drive_prev"]] if den.needs_input and "drive_prev" in lay.prev else None
        if den.needs_input and u_view is None:
            u_view = np.zeros((n, 2))
    live: np.ndarray | None = None  # ids still running (None: all)
    n_dead = 0
    k = 0
    k_done = n_ticks
    chunk = 256
    while k < n_ticks:
        k1 = min(n_ticks, k + chunk)
        try:
            if py is None:
                while k < k1:
                    tick(k, *args)
                    if step(live, n_sub, stage):
                        b._check(live, 1)
                    k += 1
            else:
                while k < k1:
                    sense(k, *args)
                    sig[:, :, yf_col] = den.step(np.ascontiguousarray(sig[:, :, g_col]), u_view)
                    actuate(k, *args)
                    if step(live, n_sub, stage):
                        b._check(live, 1)
                    k += 1
        except mjbatch.SimulationError as exc:
            # the failed runs kept their state; every other run completed tick k's step,
            # so the loop goes on at k + 1 for them
            for i in (int(x) for x in exc.ids):
                if status[i] < 0:
                    status[i] = k
                    reasons[i] = f"MuJoCo: {b.error(i)}"
            k += 1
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
