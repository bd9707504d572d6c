"""``kalman-colored``, the model: its parameters and the discrete model of one axis.

Holds :class:`ColoredPlantParams` (the linear plant of one axis), :class:`KalmanColoredParams`
(the filter's parameters), :class:`ColoredModel` and :func:`build_model` (the plant, the
disturbance, the gyro biquad and the intrinsic noise stacked, discretised exactly with the
Van Loan method).  The filter built on it is :class:`filters.kalman_colored.KalmanColoredDenoiser`.

Model, per axis, at the loop rate ``T`` (discrete, one tick = one sample)::

    x_k = Phi x_{k-1} + Gamma u_{k-1} + w_{k-1}     (plant, ZOH-exact, + disturbance)
    z_k = H x_k + v_k                                  (the gyro sample of tick k)

``u_{k-1}`` is the amplifier output of the previous tick (``sim.core.kernel`` ``S_U``: volts
with the voltage amplifier, N·m with the current amplifier), held over ``[t_{k-1}, t_k)``;
it is the ``u`` that :meth:`filters.kalman_colored.KalmanColoredDenoiser.step` receives.
The state ``x`` stacks, in this order:

* the plant of :func:`models.plant_linear.plant_ss` (rate; angle when a cable acts;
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from filters.params import ColoredPlantParams, KalmanColoredParams
from models.plant_linear import plant_ss

__all__ = [
    "ColoredPlantParams",
    "KalmanColoredParams",
    "ColoredModel",
    "build_model",
]

_DEG = math.pi / 180.0
_RRW = _DEG / 3600.0 / 60.0  # deg/h/sqrt(h) -> rad/s/sqrt(s)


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
    params.check_rate(sample_hz)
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
