"""``kalman-ar2``: the seed's Kalman filter on its AR(2) gyro model (seed §4, eq. 17-18).

State model, exactly as printed (seed §4)::

    X_k = Phi X_{k-1} + H W_k,   Phi = [[a1, a2], [1, 0]],   H = [[1, 0], [0, 0]],
    Z_k = C X_k + V_k,            C = [1, 0],                  X_k = [x(k), x(k-1)]^T

with ``W_k = [w(k), 0]^T`` the AR driving noise (``E w^2 = sigma_w^2``, eq. 16) and ``V_k``
the measurement noise (``R = sigma_v^2``).  So ``H Q H^T = diag(sigma_w^2, 0)``.  The
output is the filtered estimate ``Z_hat_k = C X_hat_k`` (eq. 18, "system output").  The
filter treats the gyro signal as an AR(2) process observed in white noise; a constant rate
is not such a process, so the DC gain is below 1 (:meth:`dc_gain` states it; 0.8 for the
``seed_gyro`` preset at its own 250 Hz).

Two forms (``steady_state``):

* ``true`` (the default in the loop): the constant gain ``K = P C^T / (C P C^T + R)`` from
  the prior covariance ``P`` that solves the discrete algebraic Riccati equation
  (:func:`scipy.linalg.solve_discrete_are`); ``tests/unit/filters/test_filters_kalman.py`` checks it
  equals filterpy's converged gain.  This is an LTI predictor-corrector, written as a
  state-space per axis with state ``s_k = X_hat_{k-1}`` (the previous posterior)::

      y_k     = C (I - K C) Phi s_k + C K z_k
      s_{k+1} = (I - K C) Phi s_k + K z_k

  so it runs compiled in the loop kernel and its transfer function enters the linear model.
* ``false``: the time-varying filter (eq. 18 with ``K_k``, ``P_k``), from ``X_hat_0 = 0`` and
  ``P_0`` = the stationary covariance of ``X`` (the AR model's own prior), covariance
  update in Joseph form as filterpy does.  ``P_k`` does not depend on the data, so one
  ``P`` per axis serves the whole batch.  :meth:`KalmanAR2TimeVarying.process` with
  ``engine="filterpy"`` runs :class:`filterpy.kalman.KalmanFilter` itself (the offline
  reference; ``predict(); update(z)`` per sample).

Units: parameters are in deg/s (docs/conventions.md §1); the loop passes rad/s, so they are converted
once in the constructor.  The AR model is tied to the rate it was identified at: it must
equal the loop's rate (``model_sample_hz`` refuses a mismatch; :func:`kalman_ar2_from_ar`
refuses an :class:`models.gyro.ARNoise` of another rate, e.g. the 250 Hz ``seed_gyro``
preset under a 1 kHz loop).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import control
import numpy as np
import scipy.linalg

from filters.base import LTIDenoiser, check_finite
from filters.params import KalmanAR2Params, kalman_ar2_params_from_ar
from models import noise
from models.gyro import ARNoise

__all__ = [
    "KalmanAR2Params",
    "KalmanAR2Denoiser",
    "KalmanAR2Steady",
    "KalmanAR2TimeVarying",
    "kalman_ar2_from_ar",
    "kalman_ar2_params_from_ar",
    "ar2_model",
    "steady_state_gain",
]


def ar2_model(a1: float, a2: float, q: float, r: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, C, H Q H^T, R)`` of seed §4 as arrays (``q = sigma_w^2``, ``r = sigma_v^2``)."""
    phi = np.array([[a1, a2], [1.0, 0.0]])
    h = np.array([[1.0, 0.0], [0.0, 0.0]])
    c = np.array([[1.0, 0.0]])
    hqh = h @ np.array([[q, 0.0], [0.0, 0.0]]) @ h.T
    return phi, c, hqh, np.array([[r]])


def steady_state_gain(phi: np.ndarray, c: np.ndarray, hqh: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state prior covariance ``P`` (DARE) and gain ``K`` of eq. 18.

    ``P = Phi (P - P C^T (C P C^T + R)^-1 C P) Phi^T + H Q H^T`` solved by
    :func:`scipy.linalg.solve_discrete_are` (the filtering DARE is the control DARE of the
    transposed system) and polished by Hewer's iteration (a few discrete Lyapunov solves),
    ``K = P C^T (C P C^T + R)^-1``.

    Returns
    -------
    (P, K)
        ``P (2, 2)``, ``K (2,)``.
    """
    p = scipy.linalg.solve_discrete_are(phi.T, c.T, hqh, r)
    # The Schur solver leaves a relative residual of ~1e-10 when Q << R (the seed's case),
    # i.e. a gain wrong in the 9th digit.  Polish with Hewer's (Newton-Kleinman) iteration,
    # which converges quadratically: P <- A_cl P A_cl^T + Kp R Kp^T + HQH^T with the
    # predictor gain Kp = Phi P C^T (C P C^T + R)^-1 and A_cl = Phi - Kp C.
    for _ in range(6):
        p = 0.5 * (p + p.T)
        kp = phi @ p @ c.T / (c @ p @ c.T + r)
        a_cl = phi - kp @ c
        p_new = scipy.linalg.solve_discrete_lyapunov(a_cl, kp @ r @ kp.T + hqh)
        done = np.max(np.abs(p_new - p)) <= 1e-15 * np.max(np.abs(p_new))
        p = p_new
        if done:
            break
    p = 0.5 * (p + p.T)
    k = (p @ c.T / (c @ p @ c.T + r))[:, 0]
    return p, k


class _KalmanCommon:
    """What both forms share: the model in rad/s, the steady-state gain, the report."""

    name: ClassVar[str] = "kalman-ar2"
    Params = KalmanAR2Params
    needs_input: ClassVar[bool] = False
    offline: ClassVar[bool] = False

    def _setup(self, params: KalmanAR2Params, sample_hz: float, n_axes: int) -> None:
        params.check_rate(sample_hz)
        self.params = params
        self.sample_hz = float(sample_hz)
        self.n_axes = n_axes
        a1, a2 = params.coefficients
        self.q = math.radians(params.process_std_dps) ** 2
        self.r = math.radians(params.measurement_std_dps) ** 2
        self.phi, self.c, self.hqh, self.rm = ar2_model(a1, a2, self.q, self.r)
        self.p_ss, self.k_ss = steady_state_gain(self.phi, self.c, self.hqh, self.rm)
        #: P_0 of the time-varying form: the stationary covariance of (x(k), x(k-1)).
        self.p0 = noise.ar_stationary_cov([a1, a2], math.sqrt(self.q))

    def steady_transfer_function(self) -> control.TransferFunction:
        """Transfer function of the steady-state filter, gyro -> ``C X_hat`` (both forms)."""
        a, b, cc, d = _steady_ss(self.phi, self.c, self.k_ss)
        sys = control.ss(a, b[:, None], cc[None, :], [[d]], 1.0 / self.sample_hz)
        return control.ss2tf(sys)

    def _describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "steady_state": self.params.steady_state,
            "coefficients": list(self.params.coefficients),
            "process_std_dps": self.params.process_std_dps,
            "measurement_std_dps": self.params.measurement_std_dps,
            "gain": self.k_ss.tolist(),
            "latency_s": self.latency_s,
            "dc_gain": self.dc_gain(),
        }


def _steady_ss(phi: np.ndarray, c: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``(A, B, C, D)`` of the constant-gain filter with state ``X_hat_{k-1}`` (module docstring)."""
    ikc = np.eye(2) - np.outer(k, c[0])
    a = ikc @ phi
    cc = c[0] @ a
    d = float(c[0] @ k)
    return a, k.copy(), cc, d


class KalmanAR2Denoiser:
    """The registered ``kalman-ar2``: builds :class:`KalmanAR2Steady` or :class:`KalmanAR2TimeVarying`.

    ``KalmanAR2Denoiser(params, sample_hz, n_axes)`` returns the steady-state form (an
    :class:`filters.base.LTIDenoiser`, compiled in the loop) when ``params.steady_state``
    is true, else the time-varying one; both are instances of this class.
    """

    name: ClassVar[str] = "kalman-ar2"
    Params = KalmanAR2Params
    needs_input: ClassVar[bool] = False
    offline: ClassVar[bool] = False

    @classmethod
    def params_from_gyro(cls, gyro: Any, sample_hz: float) -> KalmanAR2Params:
        """Parameters from a resolved gyro whose noise is an AR(2) description (§3-4)."""
        return KalmanAR2Params.params_from_gyro(gyro, sample_hz)

    def __new__(cls, *args: Any, **kwargs: Any) -> KalmanAR2Denoiser:
        # (params, sample_hz, n_axes=2); no arguments when pickle rebuilds a subclass
        if cls is KalmanAR2Denoiser:
            params = args[0] if args else kwargs["params"]
            cls = KalmanAR2Steady if params.steady_state else KalmanAR2TimeVarying
        return super().__new__(cls)

    # -- the rest of the Denoiser protocol (filters.base.Denoiser) ---------------------
    # Every instance is a KalmanAR2Steady or a KalmanAR2TimeVarying (``__new__``); each
    # implements these, and this class comes last in their bases, so these declarations
    # only make the registered class carry the whole protocol.
    params: KalmanAR2Params
    sample_hz: float
    n_axes: int

    @property
    def latency_s(self) -> float:  # pragma: no cover - declaration
        """Low-frequency group delay, s (of the converged filter for the time-varying form)."""
        raise NotImplementedError

    def reset(self, n_runs: int, n_axes: int) -> None:  # pragma: no cover - declaration
        """Clear the state of every run and axis."""
        raise NotImplementedError

    def step(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:  # pragma: no cover - declaration
        """One sample for every run and axis."""
        raise NotImplementedError

    def process(self, xs: np.ndarray, us: np.ndarray | None = None) -> np.ndarray:  # pragma: no cover
        """A whole record ``(n, runs, axes)`` from the initial state."""
        raise NotImplementedError

    def transfer_function(self, axis: int = 0) -> control.TransferFunction | None:  # pragma: no cover
        """Gyro-to-output transfer function (steady-state form), None for the time-varying one."""
        raise NotImplementedError

    def dc_gain(self, axis: int = 0) -> float:  # pragma: no cover - declaration
        """Steady-state gain from the gyro to the output."""
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:  # pragma: no cover - declaration
        """Name, form, model, gain, latency and DC gain, for reports."""
        raise NotImplementedError


class KalmanAR2Steady(_KalmanCommon, LTIDenoiser, KalmanAR2Denoiser):
    """Constant-gain (Riccati) form of seed eq. 18, as an LTI state-space per axis."""

    def __init__(self, params: KalmanAR2Params, sample_hz: float, n_axes: int = 2) -> None:
        LTIDenoiser.__init__(self, sample_hz, n_axes)
        self._setup(params, sample_hz, n_axes)
        a, b, cc, d = _steady_ss(self.phi, self.c, self.k_ss)
        self.A = np.tile(a, (n_axes, 1, 1))
        bb = np.zeros((2, 2))
        bb[:, 0] = b
        self.B = np.tile(bb, (n_axes, 1, 1))
        self.C = np.tile(cc, (n_axes, 1))
        self.D = np.tile(np.array([d, 0.0]), (n_axes, 1))
        self._x = np.zeros((1, n_axes, 2))

    def describe(self) -> dict[str, Any]:
        """Name, form, model, gain, latency and DC gain, for reports."""
        return self._describe()


class KalmanAR2TimeVarying(_KalmanCommon, KalmanAR2Denoiser):
    """Time-varying form of seed eq. 18 (gain ``K_k`` from ``P_k``), vectorised over the batch.

    Not LTI: it runs by :meth:`step` in the loop.  Its gain converges to the steady-state
    one, so its :meth:`dc_gain` and :meth:`transfer_function` are those of the converged
    filter (the transfer function is given for reference only; the loop model of a
    time-varying filter is its limit).
    """

    def __init__(self, params: KalmanAR2Params, sample_hz: float, n_axes: int = 2) -> None:
        self._setup(params, sample_hz, n_axes)
        self.reset(1, n_axes)

    @property
    def latency_s(self) -> float:
        """Low-frequency group delay of the converged filter, s."""
        tf = self.steady_transfer_function()
        w = np.array([1e-3, 2e-3]) * np.pi * self.sample_hz
        ph = np.unwrap(np.angle(tf(np.exp(1j * w / self.sample_hz))))
        return float(-(ph[1] - ph[0]) / (w[1] - w[0]))

    def dc_gain(self, axis: int = 0) -> float:
        """DC gain of the converged filter (the limit of the time-varying one)."""
        return float(np.real(self.steady_transfer_function()(1.0)))

    def transfer_function(self, axis: int = 0) -> None:
        """None: the time-varying filter is not LTI (see :meth:`steady_transfer_function`)."""
        return None

    def reset(self, n_runs: int, n_axes: int) -> None:
        """``X_hat = 0`` for every run and axis, ``P = P_0`` (module docstring)."""
        if n_axes != self.n_axes:
            raise ValueError(f"{self.name}: built for {self.n_axes} axes, got {n_axes}")
        self._x = np.zeros((n_runs, n_axes, 2))
        self._p = np.tile(self.p0, (n_axes, 1, 1))

    def step(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """One sample of eq. 18 for every run and axis: predict, gain, update; returns ``C X_hat``.

        The same operations, in the same order, as filterpy's ``predict()`` then
        ``update(z)`` (Joseph-form covariance update).
        """
        z = np.asarray(x, dtype=float)
        phi, hqh, r = self.phi, self.hqh, self.r
        xp = self._x @ phi.T  # (runs, axes, 2): Phi X_hat
        pp = phi @ self._p @ phi.T + hqh  # (axes, 2, 2)
        s = pp[:, 0, 0] + r  # C P C^T + R
        k = pp[:, :, 0] / s[:, None]  # (axes, 2)
        innov = z - xp[..., 0]
        self._x = xp + k[None, :, :] * innov[..., None]
        ikc = np.eye(2)[None] - k[:, :, None] * self.c[0][None, None, :]
        self._p = ikc @ pp @ ikc.transpose(0, 2, 1) + r * k[:, :, None] * k[:, None, :]
        self.gain = k
        return self._x[..., 0].copy()

    def process(
        self, xs: np.ndarray, us: np.ndarray | None = None, *, engine: Literal["numpy", "filterpy"] = "numpy"
    ) -> np.ndarray:
        """A whole record ``(n, runs, axes)`` from the initial state.

        ``engine="numpy"`` is the :meth:`step` loop (what the loop runs); ``"filterpy"`` runs
        one :class:`filterpy.kalman.KalmanFilter` per run and axis (``predict(); update(z)``),
        the offline reference (about 66 µs a sample).
        """
        xs = np.asarray(xs, dtype=float)
        check_finite(xs)
        n, runs, axes = xs.shape
        self.reset(runs, axes)
        if engine == "numpy":
            out = np.empty_like(xs)
            for i in range(n):
                out[i] = self.step(xs[i])
            return out
        if engine != "filterpy":
            raise ValueError(f"unknown engine '{engine}'; known: numpy, filterpy")
        from filterpy.kalman import KalmanFilter

        out = np.empty_like(xs)
        for rr in range(runs):
            for a in range(axes):
                kf = KalmanFilter(dim_x=2, dim_z=1)
                kf.F = self.phi.copy()
                kf.H = self.c.copy()
                kf.Q = self.hqh.copy()
                kf.R = self.rm.copy()
                kf.x = np.zeros((2, 1))
                kf.P = self.p0.copy()
                for i in range(n):
                    kf.predict()
                    kf.update(xs[i, rr, a])
                    out[i, rr, a] = kf.x[0, 0]
        return out

    def describe(self) -> dict[str, Any]:
        """Name, form, model, converged gain, latency and DC gain, for reports."""
        return self._describe()


def kalman_ar2_from_ar(
    ar: ARNoise, sample_hz: float, n_axes: int = 2, *, steady_state: bool = True
) -> KalmanAR2Denoiser:
    """A ``kalman-ar2`` denoiser built from a scenario's AR gyro noise (see :func:`kalman_ar2_params_from_ar`)."""
    return KalmanAR2Denoiser(kalman_ar2_params_from_ar(ar, sample_hz, steady_state=steady_state), sample_hz, n_axes)
