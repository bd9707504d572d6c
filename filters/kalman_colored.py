"""``kalman-colored``: a Kalman filter that knows the plant and the motor drive (beyond the seed).

Why.  The seed's filter (§4, :mod:`filters.kalman_ar2`) models the gyro output as one AR(2)
process in white noise; the true rate and the intrinsic low-frequency noise are lumped
together, so below 5 Hz it can only pass both or remove both (seed §4: it "does not
suppress the noise below 5 Hz").  From the gyro alone the two cannot be told apart.  In
the loop they can: the controller knows what it told the motor, and the plant model says
what rate that drive produces.  What the gyro shows beyond that prediction is either a
disturbance torque (through the plant: a low-pass, so it is slow and bounded by the
torque's level) or intrinsic noise (its own spectrum): the filter weighs the two by
their modelled spectra.

Model, per axis, at the loop rate ``T`` (discrete, one tick = one sample)::

    x_k = Phi x_{k-1} + Gamma u_{k-1} + w_{k-1}     (plant, ZOH-exact, + disturbance)
    z_k = H x_k + v_k                                  (the gyro sample of tick k)

``u_{k-1}`` is the amplifier output of the previous tick (``sim.core.kernel`` ``S_U``: volts
with the voltage amplifier, N·m with the current amplifier), held over ``[t_{k-1}, t_k)``;
it is the ``u`` that :meth:`step` receives.  The state ``x`` stacks, in this order:

* the plant of :func:`controllers.linear_loop.plant_ss` (rate; angle when a cable acts;
  current with a voltage amplifier and an inductive winding; the two-mass states with a
  structural mode), discretised with the ZOH, so the model is the loop's own linear plant;
* ``torque``: a random-walk disturbance torque, when ``disturbance_torque_rw_nm_s_rthz > 0``;
* the gyro's bandwidth biquad at the loop rate (``gyro_lp``, two states), when given: the
  kernel filters the sampled true rate with it;
* the intrinsic noise: ``ar1 .. arp``, the companion form of the AR(p) model of seed eq. 14
  (``noise_model: ar``), or ``gm``, one first-order Gauss-Markov process
  (``noise_model: gauss_markov``, for an IEEE gyro's bias instability), or nothing;
* ``bias``: a random walk, when ``bias_random_walk_dph_rth > 0``.

Process noise: a white disturbance torque of one-sided density ``disturbance_torque_nm_rthz``
on the (load-side) rate, discretised exactly with the plant (Van Loan); the random-walk
torque's and the bias's increments; the AR / Gauss-Markov driving noise.  Measurement:
``z = rate (through the biquad) + intrinsic + bias + v``, ``R = white_std_dps^2``.

The estimate is the filtered true rate at ``t_k`` (before the biquad: the filter also
removes the gyro filter's lag, by the model).  With the constant gain ``K`` from the
steady-state Riccati equation (``steady_state_gain``, :mod:`filters.kalman_ar2`) the filter
is an LTI state space per axis with inputs ``[z, u]`` and state ``s_k = x_hat_{k-1|k-1}``::

    y_k     = C_w (I - K H) Phi s_k + C_w K z_k + C_w (I - K H) Gamma u_{k-1}
    s_{k+1} = (I - K H) Phi s_k + K z_k + (I - K H) Gamma u_{k-1}

Detectability.  A mode on or outside the unit circle that does not show in ``H`` would be
estimated from nothing: the Riccati equation has no stabilising solution and the filter
drifts.  :func:`detectability` applies the PBH test (``rank [lambda I - A; H] = n`` for every
``|lambda| >= 1``) and the constructor refuses a model that fails, naming the states of
the hidden mode: e.g. a pure-inertia rate (current amplifier, no friction: a pole at
``z = 1``) beside a bias state (also at ``z = 1``): both give the gyro a constant, so their
difference is invisible.  Viscous friction, back-EMF or a cable make the rate a stable
mode; or drop the bias.

What the loop's linear model must do with it.  The output is ``Y = H_g(z) G + H_u(z) U``
(``G`` gyro, ``U`` the previous tick's amplifier output): :meth:`transfer_function` is
``H_g``, :meth:`input_transfer_function` is ``H_u``.  With an exact model, a noise-free
gyro gives the true rate back: ``H_g(z) F(z) P(z) + H_u(z) z^-1 = P(z)`` (``P`` the
discrete plant from the amplifier output to the true rate at the ticks, ``F`` the gyro
biquad); the feedback path the PI sees is then the plant itself, while the gyro noise
reaches the loop through ``H_g`` alone (the loop's interconnect, ``controllers.linear_loop``).

What it cannot do.  Below the frequency where the disturbance-driven rate spectrum
crosses the intrinsic-noise spectrum it trusts the model over the gyro: a constant
disturbance torque (imbalance, Coulomb friction) is then partly taken for noise, and a
loop that uses the estimate rejects only the fraction ``H_g(1)`` of it
(:meth:`KalmanColoredDenoiser.describe`); a bias state makes ``H_g(1) = 0``, so nothing.
A random-walk torque state restores ``H_g(1) = 1`` (and passes the intrinsic noise at
DC again).  Offline, without the motor drive (``u = 0``), the true rate is only "disturbance"
to it: it is then a Wiener filter between two assumed spectra, and the assumed
disturbance level decides how much of a real low-frequency rate it removes.

Not modelled: gyro latency (refused by :func:`params_from_plant`), scale factor and
misalignment, quantisation beyond its white variance ``q^2/12``, the colour that the
gyro's low-pass gives the white noise (its per-sample variance is used), Coulomb
friction, cross-coupling between axes, base motion (it is disturbance torque).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import control
import numba as nb
import numpy as np
import scipy.linalg
from pydantic import Field, field_validator, model_validator

from filters.base import LTIDenoiser
from filters.kalman_ar2 import steady_state_gain
from models import noise as noise_mod
from models.base.schema import NonNeg, Pos, StrictModel
from models.gimbal import AxisPlant, MotorParams
from models.plant_linear import plant_ss

__all__ = [
    "ColoredPlantParams",
    "KalmanColoredParams",
    "KalmanColoredDenoiser",
    "ColoredModel",
    "PlantContext",
    "Detectability",
    "Consistency",
    "build_model",
    "detectability",
    "params_from_plant",
    "consistency_check",
    "simulate_model",
    "minimal_ss",
    "gauss_markov_for_bias_instability",
    "DEFAULT_DISTURBANCE_NM_RTHZ",
    "run_lti",
]

_DEG = math.pi / 180.0
_RRW = _DEG / 3600.0 / 60.0  # deg/h/sqrt(h) -> rad/s/sqrt(s)
_AXES = ("azimuth", "elevation")
#: Placeholder white disturbance torque of :func:`params_from_plant`, N·m/sqrt(Hz).
DEFAULT_DISTURBANCE_NM_RTHZ: float = 1e-3


# ----------------------------------------------------------------------------- params


class ColoredPlantParams(StrictModel):
    """The linear plant of one axis, as :func:`controllers.linear_loop.plant_ss` takes it (SI)."""

    inertia_kgm2: Pos = Field(description="Total inertia the motor accelerates (load + rotor), kg·m².")
    viscous_nms_per_rad: NonNeg = Field(0.0, description="Viscous bearing friction, N·m·s/rad.")
    cable_stiffness_nm_per_rad: NonNeg = Field(0.0, description="Cable-wrap stiffness, N·m/rad.")
    sensor_gain: Pos = Field(1.0, description="Joint rate -> gyro axis factor (cos(elevation) on azimuth).")
    amplifier: Literal["voltage", "current"] = Field(
        description="voltage: u is the motor voltage, V; current: u is the torque command, N·m."
    )
    resistance_ohm: Pos = Field(1.0, description="Winding resistance, ohm (voltage amplifier only).")
    inductance_h: NonNeg = Field(0.0, description="Winding inductance, H (voltage amplifier only; 0 = none).")
    torque_constant_nm_per_a: Pos = Field(1.0, description="Kt, N·m/A (voltage amplifier: K = sqrt(Kt Ke)).")
    back_emf_v_s_per_rad: Pos = Field(1.0, description="Ke, V·s/rad (voltage amplifier).")
    motor_side_kgm2: NonNeg = Field(0.0, description="Two-mass mode: motor-side inertia, kg·m² (0 = rigid).")
    load_kgm2: NonNeg = Field(0.0, description="Two-mass mode: load inertia, kg·m².")
    mode_stiffness_nm_per_rad: NonNeg = Field(0.0, description="Two-mass mode: coupling stiffness, N·m/rad.")
    mode_damping_nms_per_rad: NonNeg = Field(0.0, description="Two-mass mode: coupling damping, N·m·s/rad.")

    def axis_plant(self) -> AxisPlant:
        """As :class:`models.gimbal.AxisPlant` (Coulomb friction 0: not linear)."""
        return AxisPlant(
            inertia_kgm2=self.inertia_kgm2,
            viscous_nms_per_rad=self.viscous_nms_per_rad,
            coulomb_nm=0.0,
            stiffness_nm_per_rad=self.cable_stiffness_nm_per_rad,
            sensor_gain=self.sensor_gain,
            motor_side_kgm2=self.motor_side_kgm2,
            load_kgm2=self.load_kgm2,
            mode_stiffness=self.mode_stiffness_nm_per_rad,
            mode_damping=self.mode_damping_nms_per_rad,
        )

    def motor(self) -> MotorParams:
        """As :class:`models.gimbal.MotorParams` (rotor inertia already in ``inertia_kgm2``)."""
        return MotorParams(
            resistance_ohm=self.resistance_ohm,
            inductance_h=self.inductance_h,
            torque_constant_nm_per_a=self.torque_constant_nm_per_a,
            back_emf_v_s_per_rad=self.back_emf_v_s_per_rad,
            rotor_inertia_kgm2=0.0,
        )

    @classmethod
    def from_loop_parts(cls, plant: AxisPlant, motor: MotorParams, amplifier: str) -> ColoredPlantParams:
        """From the runner's per-axis ``AxisPlant``, ``MotorParams`` and amplifier mode."""
        return cls(
            inertia_kgm2=plant.inertia_kgm2,
            viscous_nms_per_rad=plant.viscous_nms_per_rad,
            cable_stiffness_nm_per_rad=plant.stiffness_nm_per_rad,
            sensor_gain=plant.sensor_gain,
            amplifier=amplifier,
            resistance_ohm=motor.resistance_ohm,
            inductance_h=motor.inductance_h,
            torque_constant_nm_per_a=motor.torque_constant_nm_per_a,
            back_emf_v_s_per_rad=motor.back_emf_v_s_per_rad,
            motor_side_kgm2=plant.motor_side_kgm2,
            load_kgm2=plant.load_kgm2,
            mode_stiffness_nm_per_rad=plant.mode_stiffness,
            mode_damping_nms_per_rad=plant.mode_damping,
        )


class KalmanColoredParams(StrictModel):
    """Parameters of ``kalman-colored`` (module docstring).  Gyro figures in deg/s at the loop rate."""

    plants: list[ColoredPlantParams] = Field(
        description="The plant of each axis (azimuth, elevation), or one plant for every axis.", min_length=1
    )
    disturbance_torque_nm_rthz: NonNeg = Field(
        description="One-sided density of the white disturbance torque on the (load-side) rate, N·m/sqrt(Hz)."
    )
    disturbance_torque_rw_nm_s_rthz: NonNeg = Field(
        0.0,
        description="Random-walk disturbance torque: one-sided density of its rate of change, N·m/s/sqrt(Hz); "
        "0 = no torque state.",
    )
    noise_model: Literal["ar", "gauss_markov", "none"] = Field(
        description="Intrinsic noise states: ar (AR(p) of seed eq. 14), gauss_markov (one first-order process), none."
    )
    ar_coefficients: list[float] | None = Field(None, description="a_1 ... a_p of seed eq. 14 at the loop rate (ar).")
    ar_driving_std_dps: NonNeg | None = Field(None, description="Std of the AR driving noise per sample, deg/s (ar).")
    model_sample_hz: Pos | None = Field(
        None, description="Rate the AR model is defined at, Hz; if given it must equal the loop rate."
    )
    gm_std_dps: NonNeg | None = Field(None, description="Stationary std of the Gauss-Markov noise, deg/s.")
    gm_tau_s: Pos | None = Field(None, description="Correlation time of the Gauss-Markov noise, s.")
    white_std_dps: Pos = Field(description="Per-sample std of the white measurement noise at the loop rate, deg/s (R).")
    bias_random_walk_dph_rth: NonNeg = Field(
        0.0, description="Bias random walk K, deg/h/sqrt(h) (IEEE Std 952 RRW); 0 = no bias state."
    )
    gyro_lp: list[float] | None = Field(
        None,
        description="The gyro bandwidth biquad at the loop rate (b0, b1, b2, a1, a2), as sim.core.kernel applies it.",
        min_length=5,
        max_length=5,
    )

    @field_validator("ar_coefficients")
    @classmethod
    def _stationary(cls, v: list[float] | None) -> list[float] | None:
        if v is not None:
            worst = float(np.max(np.abs(noise_mod.ar_roots(v))))
            if not worst < 1.0 - 1e-12:
                raise ValueError(f"AR coefficients {v} are not stationary (a root has |z| = {worst:.6g} >= 1)")
        return v

    @model_validator(mode="after")
    def _complete(self) -> KalmanColoredParams:
        if self.noise_model == "ar" and (self.ar_coefficients is None or self.ar_driving_std_dps is None):
            raise ValueError("noise_model ar needs ar_coefficients and ar_driving_std_dps")
        if self.noise_model == "gauss_markov" and (self.gm_std_dps is None or self.gm_tau_s is None):
            raise ValueError("noise_model gauss_markov needs gm_std_dps and gm_tau_s")
        return self


# ------------------------------------------------------------------------------ model


@dataclass(frozen=True)
class ColoredModel:
    """The discrete model of one axis (module docstring), rad/s inside.

    ``phi (n, n)``, ``gamma (n,)`` (from ``u``), ``q (n, n)`` (process noise covariance per
    tick), ``h (n,)`` (gyro), ``r`` (``R``, (rad/s)^2), ``c_rate (n,)`` (the true
    gyro-axis rate), ``names`` (one per state), ``dt`` (s).
    """

    phi: np.ndarray
    gamma: np.ndarray
    q: np.ndarray
    h: np.ndarray
    r: float
    c_rate: np.ndarray
    names: tuple[str, ...]
    dt: float

    @property
    def n(self) -> int:
        """State dimension."""
        return self.phi.shape[0]


def _plant_names(p: ColoredPlantParams) -> list[str]:
    mode = p.mode_stiffness_nm_per_rad > 0.0
    names = ["motor_rate", "deflection", "load_rate"] if mode else ["rate"]
    if p.cable_stiffness_nm_per_rad > 0:
        names.append("motor_angle" if mode else "angle")
    if p.amplifier == "voltage" and p.inductance_h > 0:
        names.append("current")
    return names


def _van_loan(a: np.ndarray, b: np.ndarray, gq: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ZOH ``Phi``, ``Gamma`` and the exact process-noise covariance ``int_0^T e^(As) GQG' e^(A's) ds``."""
    n = a.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a
    m[:n, n:] = gq
    m[n:, n:] = a.T
    e = scipy.linalg.expm(m * t)
    phi = e[n:, n:].T
    qd = phi @ e[:n, n:]
    qd = 0.5 * (qd + qd.T)
    mb = np.zeros((n + 1, n + 1))
    mb[:n, :n] = a * t
    mb[:n, n] = b * t
    gamma = scipy.linalg.expm(mb)[:n, n]
    return phi, gamma, qd


def build_model(params: KalmanColoredParams, sample_hz: float, axis: int = 0) -> ColoredModel:
    """The discrete model of axis ``axis`` at ``sample_hz`` (module docstring)."""
    if params.model_sample_hz is not None and not math.isclose(params.model_sample_hz, sample_hz, rel_tol=1e-12):
        raise ValueError(
            f"kalman-colored: the AR model is defined at {params.model_sample_hz:g} Hz but the loop runs at "
            f"{sample_hz:g} Hz; an AR model only holds at the rate it was identified at"
        )
    t = 1.0 / sample_hz
    pp = params.plants[axis] if len(params.plants) > 1 else params.plants[0]
    sys = plant_ss(pp.axis_plant(), pp.motor(), pp.amplifier)
    a = np.asarray(sys.A, dtype=float)
    b = np.asarray(sys.B, dtype=float)[:, 0]
    c = np.asarray(sys.C, dtype=float)[0]
    names = _plant_names(pp)
    if len(names) != a.shape[0]:  # pragma: no cover - guards against plant_ss changing its states
        raise RuntimeError(f"plant_ss has {a.shape[0]} states, expected {names}")
    mode = pp.mode_stiffness_nm_per_rad > 0.0
    w_idx = names.index("load_rate" if mode else "rate")
    j = pp.load_kgm2 if mode else pp.inertia_kgm2
    n = a.shape[0]
    g = np.zeros((n, 1))
    g[w_idx, 0] = 1.0 / j
    q_tau = 0.5 * params.disturbance_torque_nm_rthz**2  # continuous intensity (two-sided PSD), (N·m)^2 s
    gq = (g @ g.T) * q_tau
    if params.disturbance_torque_rw_nm_s_rthz > 0:
        a = np.pad(a, ((0, 1), (0, 1)))
        a[w_idx, n] = 1.0 / j
        b = np.append(b, 0.0)
        c = np.append(c, 0.0)
        gq = np.pad(gq, ((0, 1), (0, 1)))
        gq[n, n] = 0.5 * params.disturbance_torque_rw_nm_s_rthz**2
        names.append("torque")
        n += 1
    phi_p, gam_p, q_p = _van_loan(a, b, gq, t)
    np_ = n
    # gyro biquad (DF2T, as sim.core.kernel): y = b0 w + l1; l1' = b1 w - a1 y + l2; l2' = b2 w - a2 y
    lp_rows = None
    if params.gyro_lp is not None:
        b0, b1, b2, a1, a2 = params.gyro_lp
        lp_rows = (b0, b1, b2, a1, a2)
        names += ["lp1", "lp2"]
    intrinsic: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (phi, q, h)
    if params.noise_model == "ar":
        coef = np.asarray(params.ar_coefficients, dtype=float)
        p = coef.size
        f = np.zeros((p, p))
        f[0, :] = coef
        f[1:, :-1] = np.eye(p - 1)
        qa = np.zeros((p, p))
        qa[0, 0] = (params.ar_driving_std_dps * _DEG) ** 2
        ha = np.zeros(p)
        ha[0] = 1.0
        intrinsic.append((f, qa, ha))
        names += [f"ar{i + 1}" for i in range(p)]
    elif params.noise_model == "gauss_markov":
        ph = math.exp(-t / params.gm_tau_s)
        s2 = (params.gm_std_dps * _DEG) ** 2
        intrinsic.append((np.array([[ph]]), np.array([[s2 * (1 - ph * ph)]]), np.array([1.0])))
        names.append("gm")
    if params.bias_random_walk_dph_rth > 0:
        k = params.bias_random_walk_dph_rth * _RRW
        intrinsic.append((np.array([[1.0]]), np.array([[k * k * t]]), np.array([1.0])))
        names.append("bias")
    n_lp = 2 if lp_rows is not None else 0
    n_tot = np_ + n_lp + sum(f.shape[0] for f, _, _ in intrinsic)
    phi = np.zeros((n_tot, n_tot))
    q = np.zeros((n_tot, n_tot))
    gamma = np.zeros(n_tot)
    h = np.zeros(n_tot)
    c_rate = np.zeros(n_tot)
    phi[:np_, :np_] = phi_p
    q[:np_, :np_] = q_p
    gamma[:np_] = gam_p
    c_rate[:np_] = c
    if lp_rows is not None:
        b0, b1, b2, a1, a2 = lp_rows
        i1, i2 = np_, np_ + 1
        # l_{k+1} from x_k and l_k: y_k = b0 c x_k + l1_k
        phi[i1, :np_] = (b1 - a1 * b0) * c
        phi[i1, i1] = -a1
        phi[i1, i2] = 1.0
        phi[i2, :np_] = (b2 - a2 * b0) * c
        phi[i2, i1] = -a2
        h[:np_] = b0 * c
        h[i1] = 1.0
    else:
        h[:np_] = c
    i = np_ + n_lp
    for f, qa, ha in intrinsic:
        m = f.shape[0]
        phi[i : i + m, i : i + m] = f
        q[i : i + m, i : i + m] = qa
        h[i : i + m] = ha
        i += m
    r = (params.white_std_dps * _DEG) ** 2
    return ColoredModel(phi, gamma, q, h, r, c_rate, tuple(names), t)


# ------------------------------------------------------------------------ detectability


@dataclass(frozen=True)
class Detectability:
    """Result of the PBH test: ``ok``, and for a hidden mode its eigenvalue, states and why."""

    ok: bool
    eigenvalue: complex | None = None
    states: tuple[str, ...] = ()
    reason: str = ""


def _hint(states: set[str]) -> str:
    rate = {"rate", "load_rate", "motor_rate"} & states
    if "bias" in states and rate and "torque" not in states:
        return (
            "bias and a pure-inertia rate are indistinguishable at DC (both are constants the gyro adds up): "
            "add viscous friction, a cable or back-EMF (voltage amplifier) so the rate is a stable mode, "
            "or drop the bias state (bias_random_walk_dph_rth: 0)"
        )
    if "bias" in states and "torque" in states:
        return (
            "a constant disturbance torque and a gyro bias both give the gyro a constant offset: "
            "drop the torque random walk (disturbance_torque_rw_nm_s_rthz: 0) or the bias state"
        )
    if "torque" in states and ({"angle", "motor_angle"} & states):
        return (
            "against a cable spring a constant disturbance torque is a constant angle at zero rate, "
            "which a rate gyro cannot see: drop the torque random walk (disturbance_torque_rw_nm_s_rthz: 0)"
        )
    return "the gyro does not see this mode: remove the state or make it decay"


def detectability(model: ColoredModel, tol: float = 1e-9) -> Detectability:
    """PBH test of ``(Phi, H)``: every mode with ``|lambda| >= 1 - tol`` must show in ``H``.

    ``rank [lambda I - Phi; H] < n`` at such a ``lambda`` means a combination of states
    that neither decays nor reaches the gyro; its null vector names the states involved.
    """
    a, h = model.phi, model.h
    n = model.n
    scale = max(1.0, float(np.max(np.abs(a))), float(np.max(np.abs(h))))
    for lam in np.linalg.eigvals(a):
        if abs(lam) < 1.0 - tol:
            continue
        m = np.vstack([lam * np.eye(n) - a, h[None, :]])
        _, s, vh = np.linalg.svd(m)
        if s[-1] <= 1e-9 * scale:
            v = np.abs(vh[-1])
            states = tuple(nm for nm, vi in zip(model.names, v, strict=True) if vi > 1e-6 * v.max())
            return Detectability(False, complex(lam), states, _hint(set(states)))
    return Detectability(True)


# ------------------------------------------------------------------------------ filter


class KalmanColoredDenoiser(LTIDenoiser):
    """Steady-state Kalman filter of the plant + coloured gyro noise model, inputs ``[gyro, u]``."""

    name: ClassVar[str] = "kalman-colored"
    Params = KalmanColoredParams
    needs_input: ClassVar[bool] = True

    def __init__(self, params: KalmanColoredParams, sample_hz: float, n_axes: int = 2) -> None:
        super().__init__(sample_hz, n_axes)
        if len(params.plants) not in (1, n_axes):
            raise ValueError(f"kalman-colored: give 1 or {n_axes} plants, got {len(params.plants)}")
        self.params = params
        self.models: list[ColoredModel] = []
        self.p_prior: list[np.ndarray] = []
        self.gain: list[np.ndarray] = []
        mats = []
        for ax in range(n_axes):
            m = build_model(params, sample_hz, ax)
            det = detectability(m)
            if not det.ok:
                raise ValueError(
                    f"kalman-colored: the model of axis {ax} is not detectable: the mode at z = "
                    f"{det.eigenvalue.real:.9g} (states {', '.join(det.states)}) does not reach the gyro; {det.reason}"
                )
            try:
                with np.errstate(all="raise"):
                    p, k = steady_state_gain(m.phi, m.h[None, :], m.q, np.array([[m.r]]))
            except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
                raise ValueError(f"kalman-colored: the Riccati equation of axis {ax} has no solution ({exc})") from None
            self.models.append(m)
            self.p_prior.append(p)
            self.gain.append(k)
            ikh = np.eye(m.n) - np.outer(k, m.h)
            a = ikh @ m.phi
            bb = np.column_stack([k, ikh @ m.gamma])
            cc = m.c_rate @ a
            dd = np.array([m.c_rate @ k, m.c_rate @ ikh @ m.gamma])
            mats.append((a, bb, cc, dd))
        orders = {mm[0].shape[0] for mm in mats}
        if len(orders) != 1:
            raise ValueError("kalman-colored: every axis needs the same state dimension (same plant structure)")
        self.A = np.stack([mm[0] for mm in mats])
        self.B = np.stack([mm[1] for mm in mats])
        self.C = np.stack([mm[2] for mm in mats])
        self.D = np.stack([mm[3] for mm in mats])
        self._x = np.zeros((1, n_axes, self.order))

    # -- hook for the runner --------------------------------------------------------
    @classmethod
    def params_from_plant(cls, gyro: Any, sample_hz: float, plant: PlantContext) -> KalmanColoredParams:
        """Parameters from the scenario's resolved gyro and loop plant (see :func:`params_from_plant`)."""
        return params_from_plant(gyro, sample_hz, plant)

    # -- facts ----------------------------------------------------------------------
    def posterior_cov(self, axis: int = 0) -> np.ndarray:
        """``P(k|k) = (I - K H) P(k|k-1)``, the steady-state posterior error covariance (rad/s units)."""
        m = self.models[axis]
        return (np.eye(m.n) - np.outer(self.gain[axis], m.h)) @ self.p_prior[axis]

    def rate_error_std(self, axis: int = 0) -> float:
        """Std of the rate-estimate error the Riccati solution claims, rad/s."""
        m = self.models[axis]
        return float(math.sqrt(m.c_rate @ self.posterior_cov(axis) @ m.c_rate))

    def input_transfer_function(self, axis: int = 0) -> control.TransferFunction:
        """Discrete transfer function from ``u`` (the previous tick's amplifier output) to the output."""
        sys = control.ss(
            self.A[axis], self.B[axis][:, 1:], self.C[axis][None, :], self.D[axis][None, 1:], 1.0 / self.sample_hz
        )
        return control.ss2tf(sys)

    def describe(self) -> dict[str, Any]:
        """States, gain, claimed error std, gyro-path gain at low frequencies and at 1/5/20 Hz."""
        tf = self.transfer_function(0)
        f = np.array([0.0, 0.01, 0.1, 1.0, 5.0, 20.0])
        hz = np.array([complex(tf(np.exp(2j * np.pi * fi / self.sample_hz))) for fi in f])
        return {
            "name": self.name,
            "states": list(self.models[0].names),
            "gain": self.gain[0].tolist(),
            "rate_error_std_dps": math.degrees(self.rate_error_std(0)),
            "gyro_path_gain": dict(zip(f.tolist(), np.abs(hz).tolist(), strict=True)),
            "gyro_path_phase_lag_deg": dict(zip(f.tolist(), (-np.angle(hz, deg=True)).tolist(), strict=True)),
            "latency_s": self.latency_s,
            "dc_gain": self.dc_gain(),
        }


# --------------------------------------------------------------------------- from loop


@dataclass(frozen=True)
class PlantContext:
    """What :func:`params_from_plant` needs of the loop (the runner has all of it before the design).

    ``plants``/``motors`` per axis name, the amplifier mode, the physics rate, and the gyro
    signal path (``models.gyro.GyroSignal``: its biquad, quantum and latency).
    """

    plants: dict[str, AxisPlant]
    motors: dict[str, MotorParams]
    amplifier: str
    physics_hz: float
    signal: Any

    @classmethod
    def from_built(cls, built: Any) -> PlantContext:
        """From a ``sim.core.runner.Resolved`` (its loops carry plant, motor and amplifier)."""
        return cls(
            plants={a: built.loops[a].plant for a in built.loops},
            motors={a: built.loops[a].motor for a in built.loops},
            amplifier=next(iter(built.loops.values())).amplifier,
            physics_hz=float(built.scenario.physics_hz),
            signal=built.signal,
        )


def gauss_markov_for_bias_instability(b_dph: float, tau_s: float = 1.0) -> float:
    """Std (deg/s) of a first-order Gauss-Markov process of correlation time ``tau_s`` whose Allan
    deviation peaks at the flicker floor ``0.664 B`` (IEEE Std 952).

    The Gauss-Markov Allan variance is ``s^2 (2x - 3 + 4 e^-x - e^-2x) / x^2`` at ``x = tau/tau_c``
    (``2 s^2 x / 3`` for small ``x``, the random walk; ``2 s^2 / x`` for large ``x``, white); its
    maximum is ``(0.6174 s)^2`` at ``x = 1.89``.  A single process stands in for the flicker floor
    only near that ``tau``.
    """
    x = np.linspace(0.05, 20.0, 20001)
    peak = math.sqrt(float(np.max((2 * x - 3 + 4 * np.exp(-x) - np.exp(-2 * x)) / x**2)))
    return 0.664 * b_dph / 3600.0 / peak


def params_from_plant(
    gyro: Any,
    sample_hz: float,
    plant: PlantContext,
    *,
    disturbance_torque_nm_rthz: float | None = None,
    gm_tau_s: float = 1.0,
) -> KalmanColoredParams:
    """``kalman-colored`` parameters from a resolved gyro (``models.gyro.GyroConfig``) and the loop.

    * plant: each axis's ``AxisPlant``/``MotorParams`` and the amplifier mode;
    * gyro AR noise (``model: ar``, defined at the loop rate): AR states and ``R`` = floor^2;
    * IEEE noise: ``R`` = the per-sample variance of the white noise as the loop samples it
      (``ND^2 fp / 2`` at the physics rate ``fp``, or ``ND^2 pi fn / (4 zeta)`` through the
      gyro's low-pass), plus ``q^2 / 12``; the bias instability as one Gauss-Markov process
      (:func:`gauss_markov_for_bias_instability`, ``gm_tau_s``); the rate random walk K as
      the bias random walk;
    * the gyro's biquad at the loop rate;
    * the disturbance torque: given, else :data:`DEFAULT_DISTURBANCE_NM_RTHZ` -- a placeholder,
      not derived from anything: the filter is only as good as this number is for the
      scenario (base motion through back-EMF and friction, imbalance, cable, Coulomb
      friction); give ``disturbance_torque_nm_rthz`` beside ``from_plant``.

    Raises
    ------
    ValueError
        A gyro latency (not modelled), an AR model of another rate, no noise.
    """
    sig = plant.signal
    if getattr(gyro, "latency_s", 0.0) > 0 or (sig is not None and sig.latency_s > 0):
        raise ValueError("kalman-colored does not model the gyro latency (gyro.latency_s must be 0)")
    nz = gyro.noise
    kw: dict[str, Any] = {}
    q_lsb = float(getattr(gyro, "quantization_dps", 0.0))
    if nz is None:
        raise ValueError("kalman-colored needs a gyro noise model (gyro.noise)")
    if getattr(nz, "model", None) == "ar":
        if not math.isclose(nz.sample_hz, sample_hz, rel_tol=1e-12):
            raise ValueError(
                f"kalman-colored: the gyro's AR model is defined at {nz.sample_hz:g} Hz, the loop runs at "
                f"{sample_hz:g} Hz; an AR model only holds at the rate it was identified at"
            )
        white = math.sqrt(nz.white_floor_std_dps**2 + q_lsb**2 / 12.0)
        kw.update(
            noise_model="ar",
            ar_coefficients=list(nz.coefficients),
            ar_driving_std_dps=nz.driving_std_dps,
            model_sample_hz=nz.sample_hz,
        )
    else:
        nd = nz.noise_density_dps_rthz
        if gyro.bandwidth_hz is not None:
            var = nd * nd * math.pi * gyro.bandwidth_hz / (4.0 * gyro.bandwidth_damping)
            var = min(var, nd * nd * plant.physics_hz / 2.0)
        else:
            var = nd * nd * plant.physics_hz / 2.0
        white = math.sqrt(var + q_lsb**2 / 12.0)
        if nz.bias_instability_dph > 0:
            kw.update(
                noise_model="gauss_markov",
                gm_std_dps=gauss_markov_for_bias_instability(nz.bias_instability_dph, gm_tau_s),
                gm_tau_s=gm_tau_s,
            )
        else:
            kw.update(noise_model="none")
        kw["bias_random_walk_dph_rth"] = nz.rate_random_walk_dph_rth
    if white <= 0:
        raise ValueError("kalman-colored needs white measurement noise > 0 (R)")
    plants = [
        ColoredPlantParams.from_loop_parts(plant.plants[a], plant.motors[a], plant.amplifier)
        for a in _AXES
        if a in plant.plants
    ]
    if disturbance_torque_nm_rthz is None:
        disturbance_torque_nm_rthz = DEFAULT_DISTURBANCE_NM_RTHZ
    lp = None if sig is None or sig.lp_coeffs is None else [float(c) for c in sig.lp_coeffs]
    return KalmanColoredParams(
        plants=plants,
        disturbance_torque_nm_rthz=disturbance_torque_nm_rthz,
        white_std_dps=white,
        gyro_lp=lp,
        **kw,
    )


# ------------------------------------------------------------------------ consistency


def simulate_model(
    model: ColoredModel, n: int, rng: np.random.Generator, u: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Simulate the model itself, noise exactly as modelled: ``(z, true_rate)``, each ``(n,)``, rad/s.

    ``x_0 = 0`` (discard a warm-up); ``u[k]`` (default 0) is the input held over
    ``[t_k, t_{k+1})``, i.e. the ``u`` the filter receives at tick ``k + 1``.
    """
    lq = _psd_sqrt(model.q)
    u = np.zeros(n) if u is None else np.ascontiguousarray(u, dtype=float)
    w = np.ascontiguousarray(rng.standard_normal((n, lq.shape[1])) @ lq.T)
    v = rng.standard_normal(n) * math.sqrt(model.r)
    z = np.empty(n)
    rate = np.empty(n)
    _sim_loop(model.phi, model.gamma, model.h, model.c_rate, u, w, v, z, rate)
    return z, rate


@nb.njit(cache=True)
def _sim_loop(phi, gam, h, cr, u, w, v, z, rate):  # pragma: no cover - compiled
    nx = phi.shape[0]
    x = np.zeros(nx)
    x2 = np.zeros(nx)
    for k in range(z.shape[0]):
        acc_z = v[k]
        acc_r = 0.0
        for i in range(nx):
            acc_z += h[i] * x[i]
            acc_r += cr[i] * x[i]
        z[k] = acc_z
        rate[k] = acc_r
        for i in range(nx):
            acc = gam[i] * u[k] + w[k, i]
            for j in range(nx):
                acc += phi[i, j] * x[j]
            x2[i] = acc
        for i in range(nx):
            x[i] = x2[i]


def _psd_sqrt(q: np.ndarray) -> np.ndarray:
    vals, vecs = np.linalg.eigh(0.5 * (q + q.T))
    vals = np.clip(vals, 0.0, None)
    return vecs * np.sqrt(vals)


@dataclass(frozen=True)
class Consistency:
    """Measured rate-error variance against the Riccati claim, (rad/s)^2, and their ratio."""

    measured_var: float
    riccati_var: float
    n_samples: int

    @property
    def ratio(self) -> float:
        """``measured / claimed``."""
        return self.measured_var / self.riccati_var

    def within(self, rel: float = 0.10) -> bool:
        """``|ratio - 1| <= rel``."""
        return abs(self.ratio - 1.0) <= rel


def consistency_check(
    den: KalmanColoredDenoiser,
    truth: KalmanColoredParams | None = None,
    *,
    n_samples: int = 200_000,
    seed: int = 0,
    u: np.ndarray | None = None,
    axis: int = 0,
    warmup: int = 2000,
) -> Consistency:
    """Run ``den`` on data simulated from ``truth`` (default: its own model) and compare the
    rate-error variance with the Riccati solution's ``C_w P(k|k) C_w'``.

    With ``truth`` equal to the filter's model the two agree (the issue: within 10 %); a
    filter built on another model is inconsistent with what it claims.
    """
    model = den.models[axis] if truth is None else build_model(truth, den.sample_hz, axis)
    rng = np.random.default_rng(seed)
    z, rate = simulate_model(model, n_samples, rng, u)
    us = np.zeros(n_samples) if u is None else np.asarray(u, dtype=float)
    u_prev = np.concatenate([[0.0], us[:-1]])  # the filter at tick k gets u[k-1]
    y = run_lti(den, z, u_prev, axis)
    e = (y - rate)[warmup:]
    return Consistency(float(np.mean(e * e)), den.rate_error_std(axis) ** 2, int(e.size))


@nb.njit(cache=True)
def _ss_loop(a, b, c, d, z, u, out):  # pragma: no cover - compiled
    n = a.shape[0]
    s = np.zeros(n)
    s2 = np.zeros(n)
    for k in range(z.shape[0]):
        y = d[0] * z[k] + d[1] * u[k]
        for i in range(n):
            y += c[i] * s[i]
        out[k] = y
        for i in range(n):
            acc = b[i, 0] * z[k] + b[i, 1] * u[k]
            for j in range(n):
                acc += a[i, j] * s[j]
            s2[i] = acc
        for i in range(n):
            s[i] = s2[i]


def run_lti(den: LTIDenoiser, z: np.ndarray, u: np.ndarray | None = None, axis: int = 0) -> np.ndarray:
    """One axis of an LTI denoiser over a 1-D record from a zero state, compiled.

    The same recursion as :meth:`filters.base.LTIDenoiser.step` (so it equals ``process`` on
    that axis to rounding); for long records, where ``process`` stepping in Python is slow.
    """
    a, b, c, d = (np.ascontiguousarray(x, dtype=float) for x in (den.A[axis], den.B[axis], den.C[axis], den.D[axis]))
    z = np.ascontiguousarray(z, dtype=float)
    u = np.zeros_like(z) if u is None else np.ascontiguousarray(u, dtype=float)
    out = np.empty_like(z)
    _ss_loop(a, b, c, d, z, u, out)
    return out


def _controllable_part(a: np.ndarray, b: np.ndarray, c: np.ndarray, tol: float):
    """Project a single-input system on its controllable subspace (Arnoldi, reorthogonalised)."""
    n = a.shape[0]
    nb = float(np.linalg.norm(b))
    if n == 0 or nb == 0.0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((c.shape[0], 0))
    scale = max(1.0, float(np.linalg.norm(a, 2)))
    basis = [b[:, 0] / nb]
    for _ in range(n - 1):
        q = np.column_stack(basis)
        v = a @ basis[-1]
        for _ in range(2):
            v = v - q @ (q.T @ v)
        nv = float(np.linalg.norm(v))
        if nv <= tol * scale:
            break
        basis.append(v / nv)
    q = np.column_stack(basis)
    return q.T @ a @ q, q.T @ b, c @ q


def minimal_ss(sys: control.StateSpace, tol: float = 1e-9) -> control.StateSpace:
    """A minimal realisation of a SISO state-space system (orthogonal Krylov projections).

    Removes the uncontrollable, then the unobservable part; ``tol`` is relative to ``||A||``.
    Needed because the loop path ``H_g F P + H_u z^-1`` of an exact-model filter carries the
    estimation-error modes as exactly cancelling pole-zero pairs: converted to polynomials
    (``AxisLoop.feedback_polys``) they turn into a cluster of spurious roots near ``z = 1``.
    python-control's ``minreal`` needs slycot, which is not installed here.
    """
    a, b, c, d = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    a1, b1, c1 = _controllable_part(a, b, c, tol)
    a2t, c2t, b2t = _controllable_part(a1.T, c1.T, b1.T, tol)
    return control.ss(a2t.T, b2t.T, c2t.T, d, sys.dt)
