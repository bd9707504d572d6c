"""The one linear model of the rate loop (python-control), per axis.

Everything that predicts or designs uses this module: the PI design from a closed-loop
spec, the margins and bandwidth report, the rate-noise prediction, and the oracle tests
that hold the MuJoCo loop against it.

Sampling semantics (the same as ``sim.core.kernel``; written once, here):

* time is ``t_k = k T`` with ``T = 1/control_hz``;
* at tick ``k`` the gyro sample is the true payload-frame rate at ``t_k - tau`` (``tau``,
  the gyro latency, applied by MuJoCo's sensor delay), filtered by the gyro bandwidth
  filter discretised at ``T``, plus the additive gyro error (noise enters after the
  filter: it is generated, filtered and sampled by ``models.gyro``);
* the denoiser, then the PI ``C(z) = kp + ki T z/(z-1)`` (backward-rectangle integrator),
  then the amplifier gain ``k_pwm``; the output is held over ``[t_k, t_{k+1})`` (ZOH), so
  the plant discretisation is the exact ZOH equivalent of the continuous plant.

Plant, continuous (``J`` total inertia, ``b`` viscous friction, ``k_c`` cable stiffness,
``K = sqrt(Kt Ke)`` the dcmotor constant, ``R``, ``L``)::

    voltage amplifier:  J w' = K i - b w - k_c th,   L i' = V - R i - K w
                        (L = 0: i = (V - K w)/R)
    current amplifier:  J w' = tau - b w - k_c th   (ideal current loop, tau = K k_pwm u)

With ``L > 0`` and ``b = k_c = 0`` this is the seed's ``G_o(s) = (1/K)/((T_m s+1)(T_e s+1))``
with ``T_m = J R/K^2`` and ``T_e = L/R`` (seed eq. 1).  A structural mode makes it a
two-mass system (motor side ``J_m``, load ``J_l``, coupling ``k``, ``c``); the gyro sees
the load.  Coulomb friction is not in the linear model (it is a nonlinearity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg

# freq_resp and freq_resp_batch live in controllers.freq; still importable from here
from controllers.freq import bandwidth_peak, freq_resp, freq_resp_batch, margins  # noqa: F401
from models.gimbal import AxisPlant, MotorParams

__all__ = [
    "AxisLoop",
    "plant_ss",
    "discrete_plant",
    "LoopReport",
    "pi_tf",
    "freq_resp",
    "modal_step_shares",
    "h2_squared",
]


def plant_ss(plant: AxisPlant, motor: MotorParams, amplifier: str) -> control.StateSpace:
    """Continuous plant from the amplifier command (V, or N·m in current mode) to the
    gyro-axis rate of the payload (rad/s), ``sensor_gain`` included.

    States: the rate (with a structural mode: motor-side rate, coupling deflection, load
    rate), the angle when a cable stiffness acts on it, and the current when the voltage
    amplifier drives an inductive winding.
    """
    k = motor.k
    r, ind = motor.resistance_ohm, motor.inductance_h
    b, kc = plant.viscous_nms_per_rad, plant.stiffness_nm_per_rad
    # The absolute angle is a state only when the cable stiffness acts on it; otherwise it
    # is an unobservable integrator of the rate and is left out (no spurious pole at z=1).
    if plant.has_mode:
        # x = [w1, d = th1 - th2, w2, (th1)]; friction and cable on the motor side
        j1, j2, ks, cs = plant.motor_side_kgm2, plant.load_kgm2, plant.mode_stiffness, plant.mode_damping
        a = np.array(
            [
                [-(b + cs) / j1, -ks / j1, cs / j1],
                [1.0, 0.0, -1.0],
                [cs / j2, ks / j2, -cs / j2],
            ]
        )
        if kc > 0:
            a = np.pad(a, ((0, 1), (0, 1)))
            a[0, 3] = -kc / j1
            a[3, 0] = 1.0
        w_idx, out_idx, j_drive = 0, 2, j1
    else:
        j = plant.inertia_kgm2
        a = np.array([[-b / j]])
        if kc > 0:
            a = np.array([[-b / j, -kc / j], [1.0, 0.0]])
        w_idx, out_idx, j_drive = 0, 0, j
    n = a.shape[0]
    if amplifier == "voltage" and ind > 0:
        a2 = np.zeros((n + 1, n + 1))
        a2[:n, :n] = a
        a2[w_idx, n] = k / j_drive
        a2[n, w_idx] = -k / ind
        a2[n, n] = -r / ind
        bm = np.zeros((n + 1, 1))
        bm[n, 0] = 1.0 / ind
        a = a2
    elif amplifier == "voltage":
        a = a.copy()
        a[w_idx, w_idx] -= k * k / (r * j_drive)
        bm = np.zeros((n, 1))
        bm[w_idx, 0] = k / (r * j_drive)
    else:
        bm = np.zeros((n, 1))
        bm[w_idx, 0] = 1.0 / j_drive
    c = np.zeros((1, a.shape[0]))
    c[0, out_idx] = plant.sensor_gain
    return control.ss(a, bm, c, np.zeros((1, 1)))


def _zoh(a: np.ndarray, b: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation ``(Phi(t), Gamma(t))`` by the augmented matrix exponential."""
    n, m = b.shape
    mexp = np.zeros((n + m, n + m))
    mexp[:n, :n] = a * t
    mexp[:n, n:] = b * t
    e = scipy.linalg.expm(mexp)
    return e[:n, :n], e[:n, n:]


def discrete_plant(sys_c: control.StateSpace, t: float, latency_s: float) -> control.StateSpace:
    """ZOH-discretised plant with two outputs: ``[true rate at t_k, rate at t_k - latency]``.

    The state is ``w_k = [x_{k-1}; u_{k-1}]`` so that the output at the fractional
    instant ``t_k - delta`` is ``C [Phi(T-delta), Gamma(T-delta)] w_k``; whole periods of
    latency are unit delays appended to the second output.
    """
    a, b, c = (np.asarray(x, dtype=float) for x in (sys_c.A, sys_c.B, sys_c.C))
    n = a.shape[0]
    m_whole = int(math.floor(latency_s / t + 1e-9))
    delta = latency_s - m_whole * t
    phi, gam = _zoh(a, b, t)
    phi_d, gam_d = _zoh(a, b, t - delta) if delta > 1e-15 else (phi, gam)
    aw = np.zeros((n + 1 + m_whole, n + 1 + m_whole))
    aw[:n, :n], aw[:n, n : n + 1] = phi, gam
    bw = np.zeros((aw.shape[0], 1))
    bw[n, 0] = 1.0
    cw = np.zeros((2, aw.shape[0]))
    cw[0, :n], cw[0, n] = (c @ phi)[0], (c @ gam)[0, 0]
    y_delayed = np.concatenate([(c @ phi_d)[0], (c @ gam_d)[0]])
    _delay_output(aw, cw, n + 1, y_delayed, m_whole)
    return control.ss(aw, bw, cw, np.zeros((2, 1)), t)


def _delay_output(aw: np.ndarray, cw: np.ndarray, k0: int, y_delayed: np.ndarray, m_whole: int) -> None:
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


def pi_tf(kp: float, ki: float, t: float) -> control.TransferFunction:
    """Discrete PI of the kernel: ``C(z) = kp + ki T z / (z - 1)``."""
    return control.tf([kp + ki * t, -kp], [1.0, -1.0], t)


@dataclass
class LoopReport:
    """Closed-loop figures of one axis (continuous-equivalent where stated)."""

    poles_z: list[complex]
    poles_s: list[complex]
    bandwidth_hz: float
    resonance_peak_db: float
    phase_margin_deg: float
    gain_margin_db: float
    crossover_hz: float
    kp: float
    ki: float
    notes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        """JSON-friendly form (poles as [re, im])."""
        return {
            "kp": self.kp,
            "ki": self.ki,
            "closed_loop_poles_s": [[p.real, p.imag] for p in self.poles_s],
            "bandwidth_hz": self.bandwidth_hz,
            "resonance_peak_db": self.resonance_peak_db,
            "phase_margin_deg": self.phase_margin_deg,
            "gain_margin_db": self.gain_margin_db,
            "crossover_hz": self.crossover_hz,
        }


@dataclass
class AxisLoop:
    """The sampled rate loop of one axis.

    Parameters
    ----------
    plant, motor, amplifier
        Plant data (``models.gimbal.axis_plants``), motor and amplifier mode.
    control_hz
        Control rate.
    k_vs, k_pwm
        Command gain and amplifier gain of the seed's Fig. 1 (``k_pwm`` in V per unit,
        or A per unit in current mode).
    gyro_lp
        Gyro bandwidth filter at the control rate, ``(b0, b1, b2, a1, a2)``, or None.
    latency_s
        Gyro signal latency.
    denoiser
        Discrete transfer function of an LTI denoiser at the control rate, or None.
    """

    plant: AxisPlant
    motor: MotorParams
    amplifier: str
    control_hz: float
    k_vs: float = 1.0
    k_pwm: float = 1.0
    gyro_lp: tuple[float, float, float, float, float] | None = None
    latency_s: float = 0.0
    denoiser: control.TransferFunction | None = None
    denoiser_path: control.StateSpace | None = None
    kp: float = 0.0
    ki: float = 0.0

    @property
    def t(self) -> float:
        """Control period, s."""
        return 1.0 / self.control_hz

    @property
    def comp(self) -> float:
        """Controller's compensation of the sensor gain (sec(elevation) on azimuth)."""
        return 1.0 / self.plant.sensor_gain

    def amp_gain(self) -> float:
        """From controller units to plant input (V, or N·m through K in current mode)."""
        g = self.k_pwm
        if self.amplifier == "current":
            g *= self.motor.k
        return g

    def plant_d(self) -> control.StateSpace:
        """Discrete plant, outputs ``[true rate, delayed rate]``."""
        return discrete_plant(plant_ss(self.plant, self.motor, self.amplifier), self.t, self.latency_s)

    def _parts(self) -> tuple[control.StateSpace, control.StateSpace]:
        """``(P_true, G_fb)``: plant to the true rate, and the feedback-path plant
        ``comp k_vs amp P_delayed F D`` (everything in the loop but the PI).

        State space throughout: polynomial products lose near-cancelled modes (a cable
        spring's zero at DC against the PI integrator) to rounding.
        """
        pd = self.plant_d()
        p_true = pd[0, 0]
        if self.denoiser_path is not None:
            # a denoiser that also takes the drive: its whole path from the amplifier output
            # (filters.kalman_colored.feedback_path); the gyro noise still goes through `denoiser`
            return p_true, self.denoiser_path * (self.comp * self.k_vs * self.amp_gain())
        g = pd[1, 0] * (self.comp * self.k_vs * self.amp_gain())
        if self.gyro_lp is not None:
            b0, b1, b2, a1, a2 = self.gyro_lp
            g = control.tf2ss(control.tf([b0, b1, b2], [1.0, a1, a2], self.t)) * g
        if self.denoiser is not None:
            g = control.tf2ss(self.denoiser) * g
        return p_true, g

    def pi_ss(self) -> control.StateSpace:
        """The PI as a state-space system."""
        return control.tf2ss(pi_tf(self.kp, self.ki, self.t))

    def open_loop(self) -> control.StateSpace:
        """Loop transfer ``L(z) = G_fb(z) C(z)`` (broken at the controller output)."""
        return self._parts()[1] * self.pi_ss()

    def closed_loop(self) -> dict[str, control.StateSpace]:
        """Closed-loop systems to the true payload rate at the ticks.

        ``command``: rate command to true rate; ``noise``: additive gyro error (entering
        after the gyro filter, before the denoiser) to true rate (the seed's eq. 3,
        ``-G_c`` for an ideal loop); ``sensitivity``: ``1/(1 + L)``.  With ``u`` the
        controller output, ``u = C (r - G_fb u / k - D n) k``, i.e.
        ``u = feedback(C, G_fb) k (r - D n)`` with ``k = comp k_vs amp`` folded in ``G_fb``.
        """
        p_true, g = self._parts()
        c = self.pi_ss()
        k = self.comp * self.k_vs * self.amp_gain()
        one = control.ss([], [], [], [[1.0]], self.t)
        den = one if self.denoiser is None else control.tf2ss(self.denoiser)
        u_r = control.feedback(c, g)  # controller output per unit error-path input
        return {
            "command": p_true * u_r * k,
            "noise": p_true * u_r * den * (-k),
            "sensitivity": control.feedback(one, g * c),
        }

    def noise_gain_white(self) -> float:
        """Variance ratio ``var(true rate) / var(gyro error)`` for white error at the ticks:
        the squared H2 norm ``sum_k h[k]^2`` of the noise transfer (discrete Lyapunov)."""
        return h2_squared(self.closed_loop()["noise"])

    def noise_gain_held(self, hold_ticks: int) -> float:
        """Variance ratio for error held over ``hold_ticks`` ticks (Simulink's band-limited
        white noise at sample time ``hold_ticks T``), averaged over the hold phase.

        The held sequence has the triangular autocorrelation ``r[m] = s^2 (1 - |m|/n)``, the
        same as white noise through ``F(z) = (1/sqrt(n)) sum_{i<n} z^-i``, so the ratio is
        ``||G_noise F||_2^2``.
        """
        n = int(hold_ticks)
        if n <= 1:
            return self.noise_gain_white()
        fir = control.tf2ss(control.tf(np.ones(n) / math.sqrt(n), np.r_[1.0, np.zeros(n - 1)], self.t))
        return h2_squared(self.closed_loop()["noise"] * fir)

    def report(self) -> LoopReport:
        """Closed-loop poles, bandwidth, resonance peak, margins and crossover."""
        t = self.t
        cls = self.closed_loop()
        cl = cls["command"]
        # the loop's own modes: the sensitivity 1/(1+L) has exactly the plant, filter and PI
        # states (the command system carries a second plant copy whose modes cancel)
        poles_z = list(np.linalg.eigvals(np.asarray(cls["sensitivity"].A, float)).astype(complex))
        poles_s = [complex(np.log(p) / t) if abs(p) > 1e-12 else complex(-np.inf) for p in poles_z]
        # figures re unit gain (controllers.freq.bandwidth_peak) on a grid up to Nyquist
        w = np.logspace(-1, math.log10(math.pi / t * 0.999), 4000)
        bp = bandwidth_peak(w / (2 * math.pi), freq_resp(cl, w))
        mg = margins(self.open_loop())
        return LoopReport(
            poles_z=poles_z,
            poles_s=poles_s,
            bandwidth_hz=bp["bandwidth_hz"],
            resonance_peak_db=bp["resonance_peak_db"],
            phase_margin_deg=mg["phase_margin_deg"],
            gain_margin_db=mg["gain_margin_db"],
            crossover_hz=mg["crossover_hz"],
            kp=self.kp,
            ki=self.ki,
        )

    def feedback_polys(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator of ``G_fb`` (for the design)."""
        g = control.ss2tf(self._parts()[1])
        return np.asarray(g.num[0][0], float), np.asarray(g.den[0][0], float)


def modal_step_shares(sys: control.StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of a discrete SISO system and each mode's share of its step response.

    With ``A = V diag(p) V^-1`` the impulse response is ``sum_i r_i p_i^(k-1)``,
    ``r_i = (C v_i)(w_i B)``; the mode's part of the step response settles to
    ``r_i / (1 - p_i)``.  A mode cancelled by a zero (uncontrollable or unobservable) has
    ``r_i = 0``.
    """
    a, b, c = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C))
    p, v = np.linalg.eig(a)
    r = (c @ v)[0] * np.linalg.solve(v, b)[:, 0]
    share = np.empty(len(p))
    for i in range(len(p)):
        den = abs(1 - p[i])
        share[i] = 0.0 if abs(r[i]) < 1e-12 else (abs(r[i]) / den if den > 1e-12 else np.inf)
    return p, share


def h2_squared(sys: control.StateSpace) -> float:
    """Squared H2 norm of a stable discrete system: ``sum_k h[k]^2`` (discrete Lyapunov)."""
    ss = sys if isinstance(sys, control.StateSpace) else control.tf2ss(sys)
    a, b, c, d = (np.asarray(x, float) for x in (ss.A, ss.B, ss.C, ss.D))
    if a.size == 0:
        return float((d**2).sum())
    if np.max(np.abs(np.linalg.eigvals(a))) >= 1.0:
        return float("inf")
    p = scipy.linalg.solve_discrete_lyapunov(a, b @ b.T)
    return float((c @ p @ c.T + d @ d.T)[0, 0])


# ----------------------------------------------------------------------------------------
# The extended loop: base-motion and disturbance inputs, the LOS angle, MIMO at the ticks.
# (Added for prediction and isolation; the functions above are unchanged.)

#: Inputs of :func:`plant_ss_ext` and of :meth:`AxisLoop.loop_system` after the command and
#: the noise: base angular rate about vehicle x, y, z (rad/s), base linear velocity along x,
#: y, z (m/s), a torque on the drive (motor) side (N·m), e.g. a friction residual.
EXT_INPUTS = ("b_roll", "b_pitch", "b_yaw", "v_x", "v_y", "v_z", "tau")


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


@dataclass
class PlantExt:
    """Continuous plant with all inputs, and its kick matrix (see :func:`plant_ss_ext`)."""

    a: np.ndarray
    b: np.ndarray  # (n, 8): [u, b_roll, b_pitch, b_yaw, v_x, v_y, v_z, tau]
    c: np.ndarray  # (2, n): [LOS rate (sensor axis), relative joint rate]
    d: np.ndarray  # (2, 8)
    e: np.ndarray  # (n, 8): state jump per unit step of each held input at a tick
    names: tuple[str, ...] = ()  # state names: w1, d, w2, q, i, tilt<k>, vel<k>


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
        a[w1, w1] -= cs / j1
        a[w1, d_] -= ks / j1
        a[w1, w2] += cs / j1
        a[d_, w1], a[d_, w2] = 1.0, -1.0
        a[w2, w1] += cs / j2
        a[w2, d_] += ks / j2
        a[w2, w2] -= cs / j2
    # bearing viscous friction on the relative rate w1 - n.b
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
    return PlantExt(a, b, c, d, e, tuple(names))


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
    _delay_output(aw, cw, n + nv, y_del, m_whole)
    cw[2, :n] = phi_a[n, :n]
    cw[2, n : n + nv] = gam_a[n]
    cw[3, :n] = c[1] @ phi
    cw[3, n : n + nv] = c[1] @ gam + d[1]
    return control.ss(aw, bw, cw, np.zeros((4, nv)), t)


def mujoco_step(p: PlantExt, h: float) -> tuple[np.ndarray, np.ndarray]:
    """One physics step of the plant as MuJoCo integrates it: ``x+ = M x + N v``.

    ``implicitfast`` with a ``dcmotor``: the current (the actuator's activation) by explicit
    Euler, and the force computed from the *updated* current; then the velocities
    semi-implicitly with every velocity-dependent force implicit (bearing and mode
    damping, the base servos), then the positions with the new velocities.  Measured on
    the seed loop, this matches a loop identified in the simulator within 0.2 dB and
    0.6 deg up to 450 Hz where the exact ZOH of the continuous plant is off by 44 deg:
    the updated current leads the exact one by about half a physics step.
    """
    names = list(p.names)
    n = len(names)
    iv = [i for i, nm in enumerate(names) if nm in ("w1", "w2") or nm.startswith("vel")]
    ia = [i for i, nm in enumerate(names) if nm == "i"]
    ip = [i for i in range(n) if i not in iv and i not in ia]
    a, b = p.a, p.b
    nv_in = b.shape[1]

    def step(x: np.ndarray, v: np.ndarray) -> np.ndarray:
        xn = x.copy()
        if ia:
            xn[ia] = x[ia] + h * (a[ia] @ x + b[ia] @ v)
        # velocities: (I - h A_vv) v+ = v + h (A_v,others x_others(+) + B_v u)
        oth = [i for i in range(n) if i not in iv]
        xo = xn[oth]
        rhs = x[iv] + h * (a[np.ix_(iv, oth)] @ xo + b[iv] @ v)
        xn[iv] = np.linalg.solve(np.eye(len(iv)) - h * a[np.ix_(iv, iv)], rhs)
        if ip:
            xn[ip] = x[ip] + h * (a[np.ix_(ip, iv)] @ xn[iv] + a[np.ix_(ip, ip)] @ x[ip] + b[ip] @ v)
        return xn

    m = np.column_stack([step(col, np.zeros(nv_in)) for col in np.eye(n)]) if n else np.zeros((0, 0))
    nn = np.column_stack([step(np.zeros(n), col) for col in np.eye(nv_in)])
    return m, nn


def discrete_plant_mujoco(p: PlantExt, t: float, latency_s: float, physics_hz: float) -> control.StateSpace:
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
    m1, n1 = mujoco_step(p, h)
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
    _delay_output(aw, cw, n + nv, y_del, m_whole)
    cw[2, : n + nv] = h * sum(y_at(j) for j in range(1, n_sub + 1))
    cw[3, :n] = c[1] @ mj[-1]
    cw[3, n : n + nv] = c[1] @ sj[-1] + d[1]
    return control.ss(aw, bw, cw, np.zeros((4, nv)), t)


@dataclass
class LoopSystem:
    """The closed loop of one axis at the ticks, every input to every output.

    ``sys`` is a discrete MIMO state-space system; ``inputs`` and ``outputs`` name its
    channels.  Inputs: ``r`` (rate command, rad/s), ``n`` (additive gyro error at the
    ticks, after the gyro filter, rad/s), then :data:`EXT_INPUTS`.  Outputs: ``y`` (LOS
    rate), ``dtheta`` (LOS angle increment over the tick ending at ``t_k``, rad), ``rel``
    (relative joint rate), ``uc`` (controller output), ``yf`` (denoised feedback).
    """

    sys: control.StateSpace
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    def index(self, out: str, inp: str) -> tuple[int, int]:
        """``(output index, input index)`` of a named channel pair."""
        return self.outputs.index(out), self.inputs.index(inp)

    def channel(self, out: str, inp: str) -> control.StateSpace:
        """The SISO system from input ``inp`` to output ``out``."""
        i, j = self.index(out, inp)
        return self.sys[i, j]


def _dss(a, b, c, d, t) -> control.StateSpace:
    return control.ss(np.atleast_2d(a), np.atleast_2d(b), np.atleast_2d(c), np.atleast_2d(d), t)


def _series_mats(s: control.StateSpace):
    return tuple(np.asarray(x, float).reshape(np.shape(x)) for x in (s.A, s.B, s.C, s.D))


def loop_system(
    loop: AxisLoop,
    coupling: BaseCouplingData | None = None,
    plant: AxisPlant | None = None,
    physics_hz: float | None = None,
) -> LoopSystem:
    """Assemble the closed loop of ``loop`` with all inputs (see :class:`LoopSystem`).

    The same blocks and sampling semantics as :meth:`AxisLoop.closed_loop` (plant ZOH
    with the fractional latency, gyro bandwidth filter, denoiser, PI, amplifier), plus the
    base-motion inputs of :func:`plant_ss_ext`.  ``plant`` replaces ``loop.plant`` (e.g.
    with an equivalent viscous friction for Coulomb friction).  With ``physics_hz`` the
    plant is the one the simulator integrates (:func:`discrete_plant_mujoco`) instead of
    the exact sampled continuous plant.  The loop is closed by hand
    in state space: none of the feedback path after the plant has to be strictly proper,
    the plant is (its outputs depend on the state only).
    """
    if getattr(loop, "denoiser_path", None) is not None:
        raise ValueError("loop_system: a denoiser that also takes the drive (denoiser_path) is not modelled here")
    t = loop.t
    pl = plant if plant is not None else loop.plant
    pe = plant_ss_ext(pl, loop.motor, loop.amplifier, coupling)
    if physics_hz is None:
        pd = discrete_plant_ext(pe, t, loop.latency_s)
    else:
        pd = discrete_plant_mujoco(pe, t, loop.latency_s, physics_hz)
    ap, bp, cp, _ = _series_mats(pd)
    # feedback path after the plant: y_del -> [gyro LP] -> (+ n) -> [denoiser] -> yf
    blocks = []
    if loop.gyro_lp is not None:
        b0, b1, b2, a1, a2 = loop.gyro_lp
        blocks.append(("lp", control.tf2ss(control.tf([b0, b1, b2], [1.0, a1, a2], t))))
    den = (
        control.tf2ss(loop.denoiser)
        if loop.denoiser is not None
        else _dss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[1.0]], t)
    )
    lp = blocks[0][1] if blocks else _dss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[1.0]], t)
    al, bl, cl, dl = _series_mats(lp)
    ad, bd, cd, dd = _series_mats(den)
    ac, bc, cc, dc = _series_mats(loop.pi_ss())
    kgain = loop.comp * loop.k_vs
    amp = loop.amp_gain()
    npl, nl, nd, nc = ap.shape[0], al.shape[0], ad.shape[0], ac.shape[0]
    ntot = npl + nl + nd + nc
    nin = 2 + len(EXT_INPUTS)  # r, n, ext
    # signals as affine functions of the total state X and the external input W:
    #   y_del = Cp1 xp;  g = Cl xl + Dl y_del + n;  yf = Cd xd + Dd g;  e = k (r - yf)
    #   uc = Cc xc + Dc e;  u_plant = amp uc
    sl = slice(0, npl)
    sll = slice(npl, npl + nl)
    sd = slice(npl + nl, npl + nl + nd)
    sc = slice(npl + nl + nd, ntot)

    def zero_row(m: int = 1):
        return np.zeros((m, ntot)), np.zeros((m, nin))

    ydel_x, ydel_w = zero_row()
    ydel_x[:, sl] = cp[1:2]
    g_x, g_w = zero_row()
    g_x[:, sll] = cl
    g_x += dl[0, 0] * ydel_x
    g_w += dl[0, 0] * ydel_w
    g_w[0, 1] += 1.0
    yf_x, yf_w = zero_row()
    yf_x[:, sd] = cd
    yf_x += dd[0, 0] * g_x
    yf_w += dd[0, 0] * g_w
    e_x, e_w = -kgain * yf_x, -kgain * yf_w
    e_w[0, 0] += kgain
    uc_x, uc_w = zero_row()
    uc_x[:, sc] = cc
    uc_x += dc[0, 0] * e_x
    uc_w += dc[0, 0] * e_w
    # plant input vector v = [amp uc, ext...]
    v_x = np.zeros((8, ntot))
    v_w = np.zeros((8, nin))
    v_x[0] = amp * uc_x[0]
    v_w[0] = amp * uc_w[0]
    v_w[1:, 2:] = np.eye(7)
    A = np.zeros((ntot, ntot))
    B = np.zeros((ntot, nin))
    A[sl, sl] = ap
    A[sl] += bp @ v_x
    B[sl] += bp @ v_w
    A[sll, sl] += bl @ cp[1:2]
    A[sll, sll] += al
    A[sd, :] += bd @ g_x
    B[sd, :] += bd @ g_w
    A[sd, sd] += ad
    A[sc, :] += bc @ e_x
    B[sc, :] += bc @ e_w
    A[sc, sc] += ac
    C = np.zeros((5, ntot))
    D = np.zeros((5, nin))
    C[0, sl] = cp[0]
    C[1, sl] = cp[2]
    C[2, sl] = cp[3]
    C[3], D[3] = uc_x[0], uc_w[0]
    C[4], D[4] = yf_x[0], yf_w[0]
    sys = control.ss(A, B, C, D, t)
    return LoopSystem(sys, ("r", "n") + EXT_INPUTS, ("y", "dtheta", "rel", "uc", "yf"))
