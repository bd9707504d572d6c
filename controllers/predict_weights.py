"""Metric weightings of the prediction (``controllers.predict``).

Every metric of ``sim.core.metrics`` is a linear functional of the LOS angle whose
expected square is ``integral S(f) W(f) df``.  The weightings, on the LOS increment
``d_k = theta_k - theta_{k-1}`` (so the random walk of the angle never appears as a
divergent ``1/w^2``):

* jitter (each window of ``m`` samples minus its least-squares line, pooled):
  ``W_J = ||(I - P) e||^2 / (m |1 - z^-1|^2)``, ``e_j = z^j``, ``P`` the projector on
  ``span{1, j}``; in closed form ``1 - D^2/m^2 - D'^2/(m ||t||^2)`` with ``D`` the
  Dirichlet kernel, by a Taylor series for ``m w T < 1/2``.  It falls as ``w^2`` at DC,
  so the integral is finite although ``theta`` is a random walk;
* exposure jitter (error minus its trailing mean over ``n_e`` samples):
  ``|(1/n_e) sum_{l=0}^{n_e-2} (n_e-1-l) z^-l|^2``;
* LOS random walk ``var[theta(t+tau) - theta(t)] / tau``: ``|sum_{l<m} z^-l|^2 / tau``;
* rate error: 1 on the LOS rate; drift (the LS slope over the run): the Fourier
  transform of the parabolic weight ``6 t (T_r - t) / T_r^3``.

The start-up calibration of the gyro (the mean of ``n_c`` samples before ``t = 0``
subtracted) adds a constant ``-B_c(w)`` per spectral line (:func:`calib_phasor`): kept for
the rate error and the drift, whose weightings see DC; the others remove it (line, mean,
increments).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.predict_spectra import dirichlet2
from models.base.ticks import run_ticks, window_ticks

__all__ = [
    "MetricSetup",
    "calib_phasor",
    "drift_weight",
    "exposure_weight",
    "jitter_weight",
    "mean_phasor",
    "random_walk_weight",
]


@dataclass(frozen=True)
class MetricSetup:
    """What the metrics of ``sim.core.metrics`` need: rates, windows and the run length."""

    control_hz: float
    physics_hz: float
    warmup_s: float
    window_s: float
    exposure_s: float
    duration_s: float

    @property
    def m(self) -> int:
        return max(2, window_ticks(self.window_s, self.control_hz))

    @property
    def n_e(self) -> int:
        return max(1, window_ticks(self.exposure_s, self.control_hz))

    @property
    def t0(self) -> float:
        return window_ticks(self.warmup_s, self.control_hz) / self.control_hz

    @property
    def t1(self) -> float:
        # the ticks the run has (the scenario's rule), not the nearest
        return run_ticks(self.duration_s, self.control_hz) / self.control_hz


# -------------------------------------------------------------------- metric weights


#: Window lengths (ticks) up to which :func:`_series_wtheta` builds its Gram matrix from the
#: whole window at once; longer ones accumulate it in chunks of this many samples.
_GRAM_WHOLE = 2**16


def _gram(m: int, order: int) -> np.ndarray:
    """Gram matrix of ``t^p / p!`` (``p = 2..order``, ``t`` the centred window scaled by
    ``1/m``) after removing their projection on ``span{1, t}``."""
    if m <= _GRAM_WHOLE:
        t = np.arange(m, dtype=float) - (m - 1) / 2.0
        t = t / m  # scaled: powers stay O(1); x is scaled back below
        basis = np.stack([np.ones(m), t / np.linalg.norm(t)])
        basis[0] /= math.sqrt(m)
        vs = []
        for p in range(2, order + 1):
            v = t**p / math.factorial(p)
            v = v - basis.T @ (basis @ v)
            vs.append(v)
        vs = np.array(vs)
        return vs @ vs.T
    # a long window: the same quantities from power sums, accumulated in chunks (memory
    # bounded; v_p = u_p - a_p - b_p t with a_p the mean of u_p and b_p its LS slope on t)
    ps = list(range(2, order + 1))
    k = len(ps)
    s_u = np.zeros(k)
    s_tu = np.zeros(k)
    s_uu = np.zeros((k, k))
    s_tt = 0.0
    for j0 in range(0, m, _GRAM_WHOLE):
        t = (np.arange(j0, min(m, j0 + _GRAM_WHOLE), dtype=float) - (m - 1) / 2.0) / m
        u = np.array([t**p / math.factorial(p) for p in ps])
        s_u += u.sum(axis=1)
        s_tu += u @ t
        s_uu += u @ u.T
        s_tt += float(t @ t)
    # sum v_p v_q = sum u_p u_q - m a_p a_q - s_tt b_p b_q, a = s_u / m, b = s_tu / s_tt
    a = s_u / m
    b = s_tu / s_tt
    return s_uu - m * np.outer(a, a) - s_tt * np.outer(b, b)


def _series_wtheta(x: np.ndarray, m: int, order: int = 9) -> np.ndarray:
    """``||(I-P) e||^2 / m`` by the Taylor series of ``e_j = exp(i x t_j)`` (small ``m x``)."""
    gram = _gram(m, order)
    ps = np.arange(2, order + 1)
    xs = x * m
    tot = np.zeros_like(xs)
    for a, p in enumerate(ps):
        for b, q in enumerate(ps):
            if (p - q) % 2:
                continue  # odd i^(p-q) terms cancel pairwise (imaginary)
            tot += (-1.0) ** ((p - q) // 2) * xs ** (p + q) * gram[a, b]
    return tot / m


def jitter_weight(f: np.ndarray, control_hz: float, m: int) -> np.ndarray:
    """``W_J(f)``: expected pooled squared residual of the windowed LS-line removal per unit
    one-sided PSD of the LOS increment ``d`` (module docstring)."""
    x = 2 * math.pi * np.asarray(f, float) / control_hz
    out = np.empty_like(x)
    small = m * x < 0.5
    if small.any():
        out[small] = _series_wtheta(x[small], m)
    big = ~small
    if big.any():
        xb = x[big]
        s, c = np.sin(0.5 * xb), np.cos(0.5 * xb)
        sm, cm = np.sin(0.5 * m * xb), np.cos(0.5 * m * xb)
        dd = sm / s
        ddp = (0.5 * m * cm * s - 0.5 * sm * c) / s**2
        tn2 = m * (m * m - 1) / 12.0
        out[big] = 1.0 - dd**2 / m**2 - ddp**2 / (m * tn2)
    return np.maximum(out, 0.0) / (4.0 * np.sin(0.5 * x) ** 2)


#: Up to this exposure length (ticks) :func:`exposure_weight` sums its FIR term by term (the
#: shipped scenarios' numbers, bit for bit); above it, the closed form (cost independent of
#: the length: an exposure of 100 s at 1 kHz summed term by term needed 10^9 exponentials).
EXPOSURE_FIR_TERMS = 64


def exposure_weight(f: np.ndarray, control_hz: float, n_e: int) -> np.ndarray:
    """``W_E(f)``: the exposure residual (error minus its trailing mean over ``n_e``
    samples) as an FIR on the increments, ``(1/n_e) sum_{l<n_e-1} (n_e-1-l) z^-l``.

    With ``N = n_e - 1`` and ``q = z^-1`` the sum is ``(N (1 - q) - q (1 - q^N)) / (1 - q)^2``
    (an arithmetic-geometric series), evaluated with ``expm1`` for ``1 - q`` and ``1 - q^N``;
    it agrees with the term-by-term sum to 3e-10 relative at ``n_e = 20000`` (the sum's own
    rounding), and is used above :data:`EXPOSURE_FIR_TERMS` terms.
    """
    x = 2 * math.pi * np.asarray(f, float) / control_hz
    if n_e <= 1:
        return np.zeros_like(x)
    if n_e <= EXPOSURE_FIR_TERMS:
        l_ = np.arange(n_e - 1)
        g = (n_e - 1 - l_) / n_e
        h = np.exp(-1j * np.multiply.outer(x, l_)) @ g
        return np.abs(h) ** 2
    big_n = n_e - 1
    one_q = -np.expm1(-1j * x)
    one_qn = -np.expm1(-1j * big_n * x)
    with np.errstate(invalid="ignore", divide="ignore"):
        h = (big_n * one_q - np.exp(-1j * x) * one_qn) / (one_q * one_q) / n_e
    # x = 0 exactly (not on the grids): the FIR's DC gain sum (N - l) / n_e = N (N + 1) / (2 n_e)
    h = np.where(x == 0, big_n * (big_n + 1) / (2 * n_e), h)
    return np.abs(h) ** 2


def random_walk_weight(f: np.ndarray, control_hz: float, m: int) -> np.ndarray:
    """``|sum_{l<m} z^-l|^2 / tau`` with ``tau = m / control_hz`` (per s)."""
    x = 2 * math.pi * np.asarray(f, float) / control_hz
    return dirichlet2(x, m) / (m / control_hz)


def _wsym(u: np.ndarray) -> np.ndarray:
    """Fourier transform of the parabolic slope weight on [-1/2, 1/2], ``u = w T_r``."""
    u = np.asarray(u, float)
    out = np.empty_like(u)
    sm = np.abs(u) < 1e-2
    us = u[sm]
    out[sm] = 1 - us**2 / 40 + us**4 / 4480
    ub = u[~sm]
    out[~sm] = 24 * (np.sin(ub / 2) - ub / 2 * np.cos(ub / 2)) / ub**3
    return out


def drift_weight(f: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Complex ``int w(t) exp(j w t) dt`` of the LS slope over ``[t0, t1]`` (applied to the
    LOS rate: the slope of the angle is the parabolic average of its rate)."""
    w = 2 * math.pi * np.asarray(f, float)
    return np.exp(1j * w * 0.5 * (t0 + t1)) * _wsym(w * (t1 - t0))


def mean_phasor(f: np.ndarray, t0: float, t1: float) -> np.ndarray:
    w = 2 * math.pi * np.asarray(f, float)
    return np.exp(1j * w * 0.5 * (t0 + t1)) * np.sinc(w * (t1 - t0) / (2 * math.pi))


def calib_phasor(f: np.ndarray, n_c: int, fo: float) -> np.ndarray:
    """``B_c``: the mean of ``exp(j w t)`` over the ``n_c`` gyro samples before ``t = 0``."""
    if n_c <= 0:
        return np.zeros(np.shape(f), complex)
    x = 2 * math.pi * np.asarray(f, float) / fo
    s = np.sin(0.5 * x)
    small = np.abs(s) < 1e-14
    ratio = np.where(small, 1.0, np.sin(0.5 * n_c * x) / (n_c * np.where(small, 1.0, s)))
    return np.exp(-1j * x * (n_c + 1) / 2) * ratio
