"""``kalman-colored``, the checks: detectability of a model, simulation of it, consistency of a filter.

Holds :class:`Detectability` and :func:`detectability` (the PBH test the constructor of
:class:`filters.kalman_colored.KalmanColoredDenoiser` applies), :func:`simulate_model` (the
model itself, noise exactly as modelled), :class:`Consistency` and
:func:`consistency_check` (the measured rate-error variance against the Riccati claim).

Detectability.  A mode on or outside the unit circle that does not show in ``H`` would be
estimated from nothing: the Riccati equation has no stabilising solution and the filter
drifts.  :func:`detectability` applies the PBH test (``rank [lambda I - A; H] = n`` for every
``|lambda| >= 1``) and the constructor refuses a model that fails, naming the states of
the hidden mode: e.g. a pure-inertia rate (current amplifier, no friction: a pole at
``z = 1``) beside a bias state (also at ``z = 1``): both give the gyro a constant, so their
difference is invisible.  Viscous friction, back-EMF or a cable make the rate a stable
mode; or drop the bias.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba as nb
import numpy as np

from filters.kalman_colored_model import ColoredModel, KalmanColoredParams, build_model
from filters.lti_run import run_lti

if TYPE_CHECKING:
    from filters.kalman_colored import KalmanColoredDenoiser

__all__ = [
    "Detectability",
    "Consistency",
    "detectability",
    "simulate_model",
    "consistency_check",
]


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
