"""The plant's linear model, beside the MJCF builder it mirrors (``models.gimbal``).

One axis of the gimbal, small angles, the nominal pose: :func:`plant_ss_ext` is the
continuous plant with every input (the amplifier command, the base motion, a drive-side
torque); :func:`discrete_plant_ext` is its exact sampled-data form at the control ticks
(ZOH, fractional latency, the LOS angle increment), :func:`discrete_plant_mujoco` the same
map as MuJoCo's ``implicitfast`` integrator computes it over the physics substeps.
:meth:`PlantExt.select` keeps a subset of the inputs (the loop design uses the drive
alone).  The sampling semantics are those of ``docs/conventions.md`` (ticks, hold, the
sensor instant): the controller output is held over ``[t_k, t_{k+1})``.

Plant, continuous (``J`` total inertia, ``b`` viscous friction, ``k_c`` cable stiffness,
``K = sqrt(Kt Ke)`` the dcmotor constant, ``R``, ``L``)::

    voltage amplifier:  J w' = K i - b w - k_c th,   L i' = V - R i - K w
                        (L = 0: i = (V - K w)/R)
    current amplifier:  J w' = tau - b w - k_c th   (ideal current loop, tau = K k_pwm u)

With ``L > 0`` and ``b = k_c = 0`` this is the seed's ``G_o(s) = (1/K)/((T_m s+1)(T_e s+1))``
with ``T_m = J R/K^2`` and ``T_e = L/R`` (seed eq. 1, ``docs/references.md``).  A structural
mode makes it a two-mass system (motor side ``J_m``, load ``J_l``, coupling ``k``, ``c``);
the gyro sees the load.  Coulomb friction is not in the linear model (a nonlinearity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import control
import numpy as np
import scipy.linalg

from models.gimbal import AxisPlant, MotorParams

__all__ = [
    "EXT_INPUTS",
    "PLANT_INPUTS",
    "PLANT_OUTPUTS",
    "BaseCouplingData",
    "PlantExt",
    "plant_ss",
    "plant_ss_ext",
    "discrete_plant_ext",
    "discrete_plant_mujoco",
    "mujoco_step",
    "delay_output",
]

#: Inputs of :func:`plant_ss_ext` and of :meth:`AxisLoop.loop_system` after the command and
#: the noise: base angular rate about vehicle x, y, z (rad/s), base linear velocity along x,
#: y, z (m/s), a torque on the drive (motor) side (N·m), e.g. a friction residual.
EXT_INPUTS = ("b_roll", "b_pitch", "b_yaw", "v_x", "v_y", "v_z", "tau")
#: Inputs of the plant block, in order: the drive (amplifier output: V, or N·m in current
#: mode), then :data:`EXT_INPUTS`.
PLANT_INPUTS = ("drive",) + EXT_INPUTS
#: Outputs of :func:`discrete_plant_ext`: LOS rate at ``t_k``, the rate the gyro senses
#: (``t_k - latency``), the LOS angle increment over the tick, the relative joint rate.
PLANT_OUTPUTS = ("y", "w_gyro", "dtheta", "rel")


@dataclass(frozen=True)
class BaseCouplingData:
    """How the vehicle's motion enters one axis of the linear plant (small angles).

    All vectors are indexed by vehicle axis (x/roll, y/pitch, z/yaw); see
    ``controllers.isolation.base_couplings`` for their derivation.

    Attributes
    ----------
    joint_axis
        Direction of the joint axis in the vehicle frame: the relative joint rate is
        ``w_motor - joint_axis . b`` (bearing friction, back-EMF and the cable act on it).
    direct
        Direct term of the base rate on the payload-frame LOS rate (azimuth: the roll rate
        seen by the tilted payload z axis, ``-sin(el)``).
    kick_motor
        Angular momentum given to the motor side per unit step of base rate, N·m·s/(rad/s)
        (the rotor's armature spins with the relative rate).
    kick_load
        The same on the load side (a product of inertia of the load about the joint axis).
    tilt_load
        Torque on the load per rad of base tilt (gravity on the mass imbalance), N·m/rad.
    lin_load
        Torque on the load per m/s² of base linear acceleration (the imbalance), N·m·s²/m.
    lin_servo_tau_s
        Time constant of the base's linear velocity servo: the commanded velocity, held
        over a tick, is followed as ``v' = (v_cmd - v) / tau`` and the acceleration is
        continuous; 0 = followed at once (a step of velocity is an impulse of momentum).
    """

    joint_axis: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direct: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kick_motor: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kick_load: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tilt_load: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lin_load: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lin_servo_tau_s: float = 0.0


@dataclass(frozen=True)
class PlantExt:
    """Continuous plant with its inputs, and its kick matrix (see :func:`plant_ss_ext`).

    ``inputs`` names the columns of ``b``, ``d`` and ``e`` (a subset of
    :data:`PLANT_INPUTS`, in that order).
    """

    a: np.ndarray
    b: np.ndarray  # (n, n_inputs)
    c: np.ndarray  # (2, n): [LOS rate (sensor axis), relative joint rate]
    d: np.ndarray  # (2, n_inputs)
    e: np.ndarray  # (n, n_inputs): state jump per unit step of each held input at a tick
    names: tuple[str, ...] = ()  # state names: w1, d, w2, q, i, tilt<k>, vel<k>
    inputs: tuple[str, ...] = PLANT_INPUTS

    def select(self, inputs: tuple[str, ...]) -> PlantExt:
        """The same plant with only the named inputs (e.g. ``("drive",)`` for the design)."""
        idx = [self.inputs.index(n) for n in inputs]
        return replace(self, b=self.b[:, idx], d=self.d[:, idx], e=self.e[:, idx], inputs=tuple(inputs))


def plant_ss(plant: AxisPlant, motor: MotorParams, amplifier: str) -> control.StateSpace:
    """Continuous plant from the drive (V, or N·m in current mode) to the gyro-axis rate of the
    payload (rad/s), ``sensor_gain`` included: the drive column of :func:`plant_ss_ext`.

    States: the rate (with a structural mode: motor-side rate, coupling deflection, load
    rate), the angle when a cable stiffness acts on it, and the current when the voltage
    amplifier drives an inductive winding.
    """
    p = plant_ss_ext(plant, motor, amplifier).select(("drive",))
    return control.ss(p.a, p.b, p.c[:1], np.zeros((1, 1)))


def plant_ss_ext(
    plant: AxisPlant, motor: MotorParams, amplifier: str, coupling: BaseCouplingData | None = None
) -> PlantExt:
    """The plant of :func:`plant_ss` with the base motion and a drive torque as inputs.

    States: motor-side inertial rate ``w1`` (with a structural mode also the deflection
    and the load inertial rate ``w2``), the relative joint angle ``q`` when a cable acts,
    the current when the voltage amplifier drives an inductive winding, and one base tilt
    angle per axis along which gravity acts on the imbalance.  Every input is held over a
    tick (ZOH); a held input that steps at a tick also gives the impulsive state jump
    ``e[:, j] * (v_k - v_{k-1})`` (armature and product-of-inertia reaction to a step of
    base rate, imbalance reaction to a step of base velocity).

    With ``coupling = None`` or zero base inputs this is exactly :func:`plant_ss` (the
    extra states are then unobservable or unreachable).
    """
    cp = coupling or BaseCouplingData()
    n_ax = np.asarray(cp.joint_axis, float)
    k = motor.k
    r, ind = motor.resistance_ohm, motor.inductance_h
    bv, kc = plant.viscous_nms_per_rad, plant.stiffness_nm_per_rad
    names = ["w1"]
    if plant.has_mode:
        names += ["d", "w2"]
        j1, j2 = plant.motor_side_kgm2, plant.load_kgm2
    else:
        j1 = j2 = plant.inertia_kgm2
    if kc > 0:
        names.append("q")
    if amplifier == "voltage" and ind > 0:
        names.append("i")
    tilt = np.asarray(cp.tilt_load, float)
    tilt_axes = [i for i in range(3) if tilt[i] != 0.0]
    names += [f"tilt{i}" for i in tilt_axes]
    lin = np.asarray(cp.lin_load, float)
    tau_v = float(cp.lin_servo_tau_s)
    lin_axes = [i for i in range(3) if lin[i] != 0.0] if tau_v > 0 else []
    names += [f"vel{i}" for i in lin_axes]
    ix = {nm: i for i, nm in enumerate(names)}
    n = len(names)
    a = np.zeros((n, n))
    b = np.zeros((n, 8))
    e = np.zeros((n, 8))
    w1 = ix["w1"]
    wl = ix["w2"] if plant.has_mode else w1
    if plant.has_mode:
        ks, cs = plant.mode_stiffness, plant.mode_damping
        d_, w2 = ix["d"], ix["w2"]
        a[w1, w1] = -(bv + cs) / j1  # bearing friction and mode damping (one rounding)
        a[w1, d_] -= ks / j1
        a[w1, w2] += cs / j1
        a[d_, w1], a[d_, w2] = 1.0, -1.0
        a[w2, w1] += cs / j2
        a[w2, d_] += ks / j2
        a[w2, w2] -= cs / j2
    # bearing viscous friction on the relative rate w1 - n.b
    if not plant.has_mode:
        a[w1, w1] -= bv / j1
    b[w1, 1:4] += bv * n_ax / j1
    if kc > 0:
        q = ix["q"]
        a[w1, q] -= kc / j1
        a[q, w1] = 1.0
        b[q, 1:4] -= n_ax
    if amplifier == "voltage" and ind > 0:
        i_ = ix["i"]
        a[w1, i_] = k / j1
        a[i_, w1] = -k / ind
        a[i_, i_] = -r / ind
        b[i_, 0] = 1.0 / ind
        b[i_, 1:4] += k * n_ax / ind  # back-EMF on the relative rate
    elif amplifier == "voltage":
        a[w1, w1] -= k * k / (r * j1)
        b[w1, 0] = k / (r * j1)
        b[w1, 1:4] += k * k * n_ax / (r * j1)
    else:
        b[w1, 0] = 1.0 / j1
    b[w1, 7] = 1.0 / j1
    for i in tilt_axes:
        t_ = ix[f"tilt{i}"]
        b[t_, 1 + i] = 1.0
        a[wl, t_] += tilt[i] / j2
    e[w1, 1:4] += np.asarray(cp.kick_motor, float) / j1
    e[wl, 1:4] += np.asarray(cp.kick_load, float) / j2
    if tau_v > 0:
        for i in lin_axes:  # torque = lin * (v_cmd - v) / tau on the load
            v_ = ix[f"vel{i}"]
            a[v_, v_] = -1.0 / tau_v
            b[v_, 4 + i] = 1.0 / tau_v
            a[wl, v_] -= lin[i] / (tau_v * j2)
            b[wl, 4 + i] += lin[i] / (tau_v * j2)
    else:
        e[wl, 4:7] += lin / j2
    c = np.zeros((2, n))
    d = np.zeros((2, 8))
    c[0, wl] = plant.sensor_gain
    d[0, 1:4] = np.asarray(cp.direct, float)
    c[1, w1] = 1.0
    d[1, 1:4] = -n_ax
    return PlantExt(a, b, c, d, e, tuple(names), PLANT_INPUTS)


def discrete_plant_ext(p: PlantExt, t: float, latency_s: float) -> control.StateSpace:
    """Exact sampled-data form of :func:`plant_ss_ext` at the ticks.

    State ``w_k = [x(t_{k-1}^+), v_{k-1}, delay chain]``: the continuous state just after
    the tick ``t_{k-1}`` (after its impulsive jumps) and the inputs held since then.
    Inputs: ``v_k`` (8, held over ``[t_k, t_{k+1})``).  Outputs, all at tick ``k``:

    0. ``y``: the LOS rate at ``t_k`` (the true payload rate on the gyro axis; what
       ``sim.core.kernel`` records as ``R_TRUE``);
    1. ``y_del``: the same at ``t_k - latency`` (what the gyro senses);
    2. ``dtheta``: ``theta(t_k) - theta(t_{k-1})``, the LOS angle increment, the exact
       integral of the LOS rate over the tick (so ``theta`` sampled at the ticks, as
       ``sim.core.metrics`` reads it from the payload quaternion, is the running sum);
    3. ``rel``: the relative joint rate at ``t_k`` (for friction linearisation).
    """
    a, b, c, d, e = p.a, p.b, p.c, p.d, p.e
    n, nv = b.shape
    m_whole = int(math.floor(latency_s / t + 1e-9))
    delta = latency_s - m_whole * t
    phi, gam = _zoh(a, b, t)
    phi_d, gam_d = _zoh(a, b, t - delta) if delta > 1e-15 else (phi, gam)
    # integral of the LOS rate over a tick: augment with z' = c0 x + d0 v
    aa = np.zeros((n + 1, n + 1))
    aa[:n, :n] = a
    aa[n, :n] = c[0]
    ba = np.vstack([b, d[0:1]])
    phi_a, gam_a = _zoh(aa, ba, t)
    nw = n + nv + m_whole
    aw = np.zeros((nw, nw))
    aw[:n, :n] = phi
    aw[:n, n : n + nv] = gam - e
    bw = np.zeros((nw, nv))
    bw[:n] = e
    bw[n : n + nv] = np.eye(nv)
    cw = np.zeros((4, nw))
    cw[0, :n] = c[0] @ phi
    cw[0, n : n + nv] = c[0] @ gam + d[0]
    y_del = np.concatenate([c[0] @ phi_d, c[0] @ gam_d + d[0]])
    delay_output(aw, cw, n + nv, y_del, m_whole)
    cw[2, :n] = phi_a[n, :n]
    cw[2, n : n + nv] = gam_a[n]
    cw[3, :n] = c[1] @ phi
    cw[3, n : n + nv] = c[1] @ gam + d[1]
    return control.ss(aw, bw, cw, np.zeros((4, nv)), t, inputs=list(p.inputs), outputs=list(PLANT_OUTPUTS))


def mujoco_step(p: PlantExt, h: float, backemf_l0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """One physics step of the plant as MuJoCo integrates it: ``x+ = M x + N v``.

    ``implicitfast`` with the exact winding of :mod:`models.winding`: the force is ``K``
    times the mean current over the step for the voltage held and the rate ramped
    (eq. W1: ``ibar = q i + (1 - q) u0 - (K/R) g (w1 - w0)``, its ``w1`` part implicit),
    the velocities semi-implicitly with every velocity-dependent force implicit (bearing
    and mode damping, the base servos), the positions with the new velocities, and the end
    current by eq. W2.  What remains between this and the exact ZOH of the continuous
    plant (:func:`discrete_plant_ext`) is the mechanics' semi-implicit integration and the
    rate ramp's approximation within a step: below 0.002 dB and 0.01 deg up to 40 Hz at
    4 kHz (docs/integration.md).  A current amplifier has no winding state; a voltage
    amplifier without inductance has the back-EMF damping ``backemf_l0 = K^2 / (R J1)`` in
    ``p.a``, half of it implicit (the mean current at the mean rate, eq. W1 with ``g = 1/2``).
    """
    from models.winding import ramp_coefficients

    names = list(p.names)
    n = len(names)
    iv = [i for i, nm in enumerate(names) if nm in ("w1", "w2") or nm.startswith("vel")]
    ia = [i for i, nm in enumerate(names) if nm == "i"]
    ip = [i for i in range(n) if i not in iv and i not in ia]
    a, b = p.a, p.b
    nv_in = b.shape[1]
    w1 = names.index("w1") if "w1" in names else None
    if ia:
        ii = ia[0]
        te = -1.0 / a[ii, ii]  # L / R
        kr = te * a[ii, w1]  # -K / R
        e, s, q, g, g2 = ramp_coefficients(1.0, te, h)  # x = h / te

    def step(x: np.ndarray, v: np.ndarray) -> np.ndarray:
        xn = x.copy()
        damp = a[np.ix_(iv, iv)].copy()  # implicit velocity terms
        xf = x.copy()  # the state the force is evaluated at
        if ia:
            u0 = te * (a[ii] @ x - a[ii, ii] * x[ii] + b[ii] @ v)  # (V - K w0) / R
            # W1 at w1 = w0, its w1 term -(K/R) g w1 implicit (the affine bias)
            xf[ii] = q * x[ii] + (1 - q) * u0
            damp[iv.index(w1), iv.index(w1)] += a[w1, ii] * g * kr
        elif backemf_l0:  # no inductance: the mean current at the mean rate (W1, g = 1/2)
            damp[iv.index(w1), iv.index(w1)] += 0.5 * backemf_l0
        f = a[iv] @ xf + b[iv] @ v
        xn[iv] = x[iv] + np.linalg.solve(np.eye(len(iv)) - h * damp, h * f)
        if ip:
            xn[ip] = x[ip] + h * (a[np.ix_(ip, iv)] @ xn[iv] + a[np.ix_(ip, ip)] @ x[ip] + b[ip] @ v)
        if ia:
            xn[ii] = e * x[ii] + s * u0 + kr * g2 * (xn[w1] - x[w1])  # W2
        return xn

    m = np.column_stack([step(col, np.zeros(nv_in)) for col in np.eye(n)]) if n else np.zeros((0, 0))
    nn = np.column_stack([step(np.zeros(n), col) for col in np.eye(nv_in)])
    return m, nn


def discrete_plant_mujoco(
    p: PlantExt, t: float, latency_s: float, physics_hz: float, backemf_l0: float = 0.0
) -> control.StateSpace:
    """The plant of :func:`discrete_plant_ext` as the simulator integrates it.

    The same state, inputs and outputs, but the tick map is ``n_sub`` physics steps of
    :func:`mujoco_step`; the LOS angle increment is ``h sum_j y_j`` over the substeps (MuJoCo
    integrates the position with the new velocity); the latency output is MuJoCo's linear
    interpolation between the physics samples of its sensor history.
    """
    h = 1.0 / physics_hz
    n_sub = int(round(t / h))
    c, d, e = p.c, p.d, p.e
    n, nv = p.b.shape
    m1, n1 = mujoco_step(p, h, backemf_l0)
    # substep maps from [w_x, w_v]: x_j = Mj w_x + Sj w_v, j = 0..n_sub
    mj = [np.eye(n)]
    sj = [np.zeros((n, nv))]
    for _ in range(n_sub):
        mj.append(m1 @ mj[-1])
        sj.append(m1 @ sj[-1] + n1)
    m_whole = int(math.floor(latency_s / t + 1e-9))
    frac = latency_s - m_whole * t
    nw = n + nv + m_whole
    aw = np.zeros((nw, nw))
    aw[:n, :n] = mj[-1]
    aw[:n, n : n + nv] = sj[-1] - e
    bw = np.zeros((nw, nv))
    bw[:n] = e
    bw[n : n + nv] = np.eye(nv)

    def y_at(j: int) -> np.ndarray:
        return np.concatenate([c[0] @ mj[j], c[0] @ sj[j] + d[0]])

    cw = np.zeros((4, nw))
    cw[0, : n + nv] = y_at(n_sub)
    pos = n_sub - frac / h  # substep index of t_k - frac
    j0 = int(math.floor(pos + 1e-9))
    wgt = pos - j0
    y_del = y_at(j0) if wgt < 1e-9 else (1 - wgt) * y_at(j0) + wgt * y_at(j0 + 1)
    delay_output(aw, cw, n + nv, y_del, m_whole)
    cw[2, : n + nv] = h * sum(y_at(j) for j in range(1, n_sub + 1))
    cw[3, :n] = c[1] @ mj[-1]
    cw[3, n : n + nv] = c[1] @ sj[-1] + d[1]
    return control.ss(aw, bw, cw, np.zeros((4, nv)), t, inputs=list(p.inputs), outputs=list(PLANT_OUTPUTS))


def _zoh(a: np.ndarray, b: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation ``(Phi(t), Gamma(t))`` by the augmented matrix exponential."""
    n, m = b.shape
    mexp = np.zeros((n + m, n + m))
    mexp[:n, :n] = a * t
    mexp[:n, n:] = b * t
    e = scipy.linalg.expm(mexp)
    return e[:n, :n], e[:n, n:]


def delay_output(aw: np.ndarray, cw: np.ndarray, k0: int, y_delayed: np.ndarray, m_whole: int) -> None:
    """Output 1 of a sampled plant is ``y_delayed`` (a row over states ``:k0``), delayed by
    ``m_whole`` more ticks: a chain of delay states at ``k0 ... k0+m-1`` (``d_1 <- y``,
    ``d_{i+1} <- d_i``, output ``d_m``).  Writes into ``aw`` and ``cw`` in place."""
    if m_whole == 0:
        cw[1, :k0] = y_delayed
        return
    aw[k0, :k0] = y_delayed
    for i in range(1, m_whole):
        aw[k0 + i, k0 + i - 1] = 1.0
    cw[1, k0 + m_whole - 1] = 1.0
