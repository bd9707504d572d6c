"""Build a scenario into a MuJoCo batch and run the closed loop (one code path for 1..N runs).

Order within a control tick (GUIDE §1, written once; ``sim.core.kernel`` implements it):
sample gyro -> denoise -> control law -> hold voltage -> advance physics.  The physics is a
persistent ``mujoco.batch.Batch`` stepped ``n_sub`` substeps per tick with
``stage=mjSTAGE_VEL``, so the sensor data read at tick ``k`` are current at ``t_k``
(not one substep old, as after a bare ``mj_step``).  A single run is a batch of one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from controllers.linear_loop import AxisLoop, LoopReport
from controllers.pi import DesignError, check_design, design_pi
from filters.base import Denoiser, LTIDenoiser
from filters.kalman_colored_plant import PlantContext, feedback_path
from filters.registry import DenoiserSpecError, make_denoiser
from models.base.errors import ScenarioError
from models.base_motion import base_motion
from models.gimbal import BASE_JOINTS, SENSOR_LAYOUT, MotorParams, axis_plants, build_mjcf
from models.gyro import GyroConfig, resolve_gyro
from models.gyro_signal import GyroSignal, gyro_error, gyro_signal
from models.motor import resolve_motor
from sim.core import kernel
from sim.core.scenario import Scenario
from sim.core.trace import AXES, RunTrace

__all__ = ["Built", "SimResult", "build", "simulate", "command_array", "SENSOR_OFFSETS"]

SENSOR_OFFSETS: dict[str, int] = {}
_o = 0
for _name, _size in SENSOR_LAYOUT:
    SENSOR_OFFSETS[_name] = _o
    _o += _size
N_SENSOR = _o


@dataclass
class Built:
    """Everything derived from a scenario before any run."""

    scenario: Scenario
    file: Path | None
    xml: str
    model: mujoco.MjModel
    motors: dict[str, MotorParams]
    loops: dict[str, AxisLoop]
    reports: dict[str, LoopReport]
    gyro: GyroConfig
    signal: GyroSignal
    amp_limits: dict[str, float]

    def new_denoiser(self) -> Denoiser:
        """A fresh denoiser of the scenario's kind at the control rate."""
        try:
            return make_denoiser(
                self.scenario.denoiser, self.scenario.control_hz, gyro=self.gyro, plant=PlantContext.from_built(self)
            )
        except DenoiserSpecError as exc:
            raise ScenarioError(self.file, exc.key, str(exc)) from None


def _motor_params(scn: Scenario, file: Path | None) -> tuple[dict[str, MotorParams], dict[str, float]]:
    motors, peaks = {}, {}
    for axis in AXES:
        cfg = resolve_motor(getattr(scn.motor, axis), f"motor.{axis}", file)
        motors[axis] = MotorParams(
            resistance_ohm=cfg.resistance_ohm,
            inductance_h=cfg.inductance_h or 0.0,
            torque_constant_nm_per_a=cfg.torque_constant_nm_per_a,
            back_emf_v_s_per_rad=cfg.back_emf_v_s_per_rad,
            rotor_inertia_kgm2=cfg.rotor_inertia_kgm2 or 0.0,
        )
        peaks[axis] = cfg.peak_current_a or math.inf
    return motors, peaks


def build(scn: Scenario, file: str | Path | None = None) -> Built:
    """Resolve presets, build the MJCF, design (or take) the gains, check the spec.

    Raises :class:`ScenarioError` (file and key named) for anything the scenario cannot do.
    """
    file = Path(file) if file is not None else None
    gyro = resolve_gyro(scn.gyro, file)
    motors, peaks = _motor_params(scn, file)
    amp = scn.motor.amplifier
    signal = gyro_signal(gyro, scn.control_hz)
    if scn.gimbal.model_file:
        base = file.parent if file is not None else Path.cwd()
        mpath = (base / scn.gimbal.model_file).resolve()
        if not mpath.is_file():
            raise ScenarioError(file, "gimbal.model_file", f"no such MJCF file: {mpath}")
        xml = mpath.read_text()
    else:
        cur_lim = amp.current_limit_a or min(peaks.values())
        if amp.mode == "current" and not math.isfinite(cur_lim):
            raise ScenarioError(
                file,
                "motor.amplifier.current_limit_a",
                "required for a current amplifier (no motor peak current known)",
            )
        xml = build_mjcf(
            scn.gimbal,
            motors,
            physics_hz=scn.physics_hz,
            amplifier_mode=amp.mode,
            supply_v=amp.supply_v,
            current_limit_a=cur_lim if amp.mode == "current" else None,
            gyro_latency_s=gyro.latency_s,
        )
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise ScenarioError(file, "gimbal.model_file", f"MJCF does not compile: {exc}") from None
    if model.nsensordata != N_SENSOR:
        raise ScenarioError(file, "gimbal.model_file", f"the model must have the sensors {SENSOR_LAYOUT}")
    plants = axis_plants(scn.gimbal, motors)
    try:
        den = make_denoiser(
            scn.denoiser,
            scn.control_hz,
            gyro=gyro,
            plant=PlantContext(plants, motors, amp.mode, scn.physics_hz, signal),
        )
    except DenoiserSpecError as exc:
        raise ScenarioError(file, exc.key, str(exc)) from None
    ctl = scn.controller
    loops, reports, limits = {}, {}, {}
    for i, axis in enumerate(AXES):
        lp = tuple(float(c) for c in signal.lp_coeffs) if signal.lp_coeffs is not None else None
        den_tf = den.transfer_function(i) if isinstance(den, LTIDenoiser) else None
        loop = AxisLoop(
            plant=plants[axis],
            motor=motors[axis],
            amplifier=amp.mode,
            control_hz=scn.control_hz,
            k_vs=ctl.k_vs,
            k_pwm=ctl.k_pwm,
            gyro_lp=lp,
            latency_s=gyro.latency_s,
            denoiser=den_tf,
        )
        if isinstance(den, LTIDenoiser) and den.needs_input:
            loop.denoiser_path = feedback_path(den, loop, i)
        if ctl.closed_loop is not None:
            spec = ctl.closed_loop
            if spec.natural_hz > scn.control_hz / 10:
                raise ScenarioError(
                    file,
                    "controller.closed_loop.natural_hz",
                    f"{spec.natural_hz:g} Hz needs control_hz >= {10 * spec.natural_hz:g} "
                    f"(10x the loop frequency); control_hz is {scn.control_hz:g}",
                )
            loop.kp, loop.ki = design_pi(loop, spec)
            try:
                reports[axis] = check_design(loop, spec, axis)
            except DesignError as exc:
                raise ScenarioError(file, "controller.closed_loop", str(exc).split(": ", 1)[1]) from None
        else:
            g = ctl.gains[axis]
            loop.kp, loop.ki = g.kp, g.ki
            reports[axis] = loop.report()
        loops[axis] = loop
        if amp.mode == "voltage":
            limits[axis] = amp.supply_v / ctl.k_pwm
        else:  # the same limit the MJCF's ctrlrange clamps at (build_mjcf)
            limits[axis] = (amp.current_limit_a or min(peaks.values())) / ctl.k_pwm
    return Built(scn, file, xml, model, motors, loops, reports, gyro, signal, limits)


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

    built: Built
    seeds: list[int]
    rec: np.ndarray
    gyro_err: np.ndarray
    cmd: np.ndarray
    status: np.ndarray
    reasons: dict[int, str] = field(default_factory=dict)
    n_done: int = 0

    @property
    def time_s(self) -> np.ndarray:
        """Tick times, s."""
        return np.arange(self.rec.shape[0]) / self.built.scenario.control_hz

    def trace(self, i: int) -> RunTrace:
        """The :class:`RunTrace` of run ``i`` (needs a full record)."""
        rec = self.rec[: self.n_done, i]
        if rec.shape[1] <= kernel.NREC_BASE:
            raise ValueError("trace() needs simulate(..., full_record=True)")
        s = rec[:, kernel.NREC_BASE :]
        o = SENSOR_OFFSETS
        d = np.degrees
        torque = s[:, o["motor_torque"] : o["motor_torque"] + 2]
        kk = np.array([self.built.motors[a].k for a in AXES])
        out = rec[:, kernel.R_OUT : kernel.R_OUT + 2]
        if self.built.scenario.motor.amplifier.mode == "voltage":
            volt = out
        else:  # the driver's voltage v = (R/K) tau + K w (dcmotor current mode)
            rr = np.array([self.built.motors[a].resistance_ohm for a in AXES])
            volt = rr / kk * out + kk * rec[:, kernel.R_TRUE : kernel.R_TRUE + 2]
        from sim.core.metrics import los_error_rad

        los = los_error_rad(
            rec[:, None, kernel.R_QUAT : kernel.R_QUAT + 4], self.cmd[: self.n_done], self.built.scenario.control_hz
        )[:, 0]
        return RunTrace(
            time_s=self.time_s[: self.n_done],
            rate_true_dps=d(rec[:, kernel.R_TRUE : kernel.R_TRUE + 2]),
            gyro_raw_dps=d(rec[:, kernel.R_RAW : kernel.R_RAW + 2]),
            gyro_denoised_dps=d(rec[:, kernel.R_FILT : kernel.R_FILT + 2]),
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


def _params(built: Built) -> np.ndarray:
    scn = built.scenario
    sig = built.signal
    p = np.zeros((2, kernel.NP))
    for a, axis in enumerate(AXES):
        loop = built.loops[axis]
        p[a, kernel.P_EGAIN] = loop.comp * scn.controller.k_vs
        p[a, kernel.P_KP] = loop.kp
        p[a, kernel.P_KIT] = loop.ki / scn.control_hz
        p[a, kernel.P_UMAX] = built.amp_limits[axis]
        p[a, kernel.P_OUT] = loop.amp_gain()
        p[a, kernel.P_M0 : kernel.P_M2 + 1] = sig.matrix[a]
        if sig.lp_coeffs is not None:
            p[a, kernel.P_B0 : kernel.P_A2 + 1] = sig.lp_coeffs
            p[a, kernel.P_LP] = 1.0
        p[a, kernel.P_Q] = sig.quantum_rad_s
        p[a, kernel.P_RANGE] = sig.range_rad_s
        p[a, kernel.P_AW] = 1.0 if scn.controller.anti_windup == "clamp" else 0.0
        p[a, kernel.P_RATE_LIMIT] = math.radians(scn.metrics.divergence_rate_dps)
    return p


def simulate(
    built: Built,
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
        From :func:`build`.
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
    den = denoiser if denoiser is not None else built.new_denoiser()
    den.reset(n, 2)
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
    p = _params(built)
    lti = isinstance(den, LTIDenoiser)
    if lti:
        da, db, dc, dd = den.state_space()
    else:
        da, db, dc, dd = np.zeros((2, 0, 0)), np.zeros((2, 0, 2)), np.zeros((2, 0)), np.zeros((2, 2))
    nd = da.shape[1]
    s = np.zeros((n, 2, kernel.S_DEN + 2 * nd))
    iv = np.array(
        [SENSOR_OFFSETS["gyro"], SENSOR_OFFSETS["payload_quat"], len(BASE_JOINTS)]
        + [m.actuator(f"motor_{a}").id for a in AXES]
        + [m.actuator(f"servo_{j}").id for j in BASE_JOINTS]
        + [SENSOR_OFFSETS["rate_true"]],
        dtype=np.int64,
    )
    assert len(iv) == kernel.IV_TRUE + 1
    nrec = kernel.NREC_BASE + (N_SENSOR if full_record else 0)
    rec = np.zeros((n_ticks, n, nrec))
    status = np.full(n, -1, dtype=np.int64)
    ybuf = np.zeros((n, 2))
    fbuf = np.zeros((n, 2))
    reasons: dict[int, str] = {}
    stage = int(mujoco.mjtStage.mjSTAGE_VEL)
    n_sub = scn.n_sub
    # the batch's own C entry point: Batch.step() adds ~1.8 us of Python argument checks
    # per call; its failures are still reported through status/error() and raised below
    step = b._b.step
    tick = kernel.compiled(
        kernel.tick, 0, sens, ctrl, p, s, gerr, cmd, base, da, db, dc, dd, iv, ybuf, fbuf, rec, status
    )
    sense = kernel.compiled(kernel.sense, 0, sens, p, s, gerr, iv, ybuf, status)
    actuate = kernel.compiled(kernel.actuate, 0, sens, ctrl, p, s, cmd, base, ybuf, fbuf, iv, rec, status)
    live: np.ndarray | None = None  # ids still running (None: all)
    n_dead = 0
    k = 0
    k_done = n_ticks
    chunk = 256
    u_view = s[:, :, kernel.S_U] if den.needs_input else None
    while k < n_ticks:
        k1 = min(n_ticks, k + chunk)
        try:
            if lti:
                while k < k1:
                    tick(k, sens, ctrl, p, s, gerr, cmd, base, da, db, dc, dd, iv, ybuf, fbuf, rec, status)
                    if step(live, n_sub, stage):
                        b._check(live, 1)
                    k += 1
            else:
                while k < k1:
                    sense(k, sens, p, s, gerr, iv, ybuf, status)
                    yf = np.ascontiguousarray(den.step(ybuf, u_view), dtype=float)
                    actuate(k, sens, ctrl, p, s, cmd, base, ybuf, yf, iv, rec, status)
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
