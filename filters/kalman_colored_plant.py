"""``kalman-colored`` in the loop: its parameters from the scenario, its feedback path.

Holds :class:`PlantContext` (what the runner knows of the loop before the design),
:func:`params_from_plant` (the parameters from the resolved gyro and the loop plant, with
:func:`gauss_markov_for_bias_instability` and :data:`DEFAULT_DISTURBANCE_NM_RTHZ`), and
:func:`minimal_ss` (a minimal realisation of a SISO system).

What the loop's linear model must do with it.  The output is ``Y = H_g(z) G + H_u(z) U``
(``G`` gyro, ``U`` the previous tick's amplifier output):
:meth:`KalmanColoredDenoiser.transfer_function` is ``H_g``,
:meth:`KalmanColoredDenoiser.input_transfer_function` is ``H_u``.  With an exact model, a noise-free
gyro gives the true rate back: ``H_g(z) F(z) P(z) + H_u(z) z^-1 = P(z)`` (``P`` the
discrete plant from the amplifier output to the true rate at the ticks, ``F`` the gyro
biquad); the feedback path the PI sees is then the plant itself, while the gyro noise
reaches the loop through ``H_g`` alone (the loop's interconnect, ``controllers.linear_loop``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import control
import numpy as np

from filters.kalman_colored_model import ColoredPlantParams, KalmanColoredParams
from models.gimbal import AxisPlant, MotorParams

if TYPE_CHECKING:
    pass

__all__ = [
    "PlantContext",
    "params_from_plant",
    "gauss_markov_for_bias_instability",
    "DEFAULT_DISTURBANCE_NM_RTHZ",
    "minimal_ss",
]

_AXES = ("azimuth", "elevation")
#: Placeholder white disturbance torque of :func:`params_from_plant`, N·m/sqrt(Hz).
DEFAULT_DISTURBANCE_NM_RTHZ: float = 1e-3


# --------------------------------------------------------------------------- from loop


@dataclass(frozen=True)
class PlantContext:
    """What :func:`params_from_plant` needs of the loop (the runner has all of it before the design).

    ``plants``/``motors`` per axis name, the amplifier mode, the physics rate, and the gyro
    signal path (``models.gyro_signal.GyroSignal``: its biquad, quantum and latency).
    """

    plants: dict[str, AxisPlant]
    motors: dict[str, MotorParams]
    amplifier: str
    physics_hz: float
    signal: Any

    @classmethod
    def from_built(cls, built: Any) -> PlantContext:
        """From a ``sim.core.resolve.Resolved`` (its loops carry plant, motor and amplifier)."""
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
      (``ND^2 fo / 2`` at the gyro output rate ``fo``, ``ND^2 / (2 h)`` held for
      ``white_hold_s = h``, at most ``ND^2 pi fn / (4 zeta)`` through the gyro's low-pass;
      ``models.gyro_signal.gyro_error``), plus ``q^2 / 12``; the bias instability as one Gauss-Markov process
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
        fo = float(getattr(gyro, "output_hz", None) or (sig.output_hz if sig is not None else None) or sample_hz)
        hold = getattr(gyro, "white_hold_s", None)
        var = nd * nd / (2.0 * hold) if hold else nd * nd * fo / 2.0  # at the gyro output
        if gyro.bandwidth_hz is not None:
            var = min(var, nd * nd * math.pi * gyro.bandwidth_hz / (4.0 * gyro.bandwidth_damping))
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
