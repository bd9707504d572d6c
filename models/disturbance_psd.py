"""PSD tables of the random disturbance components: evaluation, exact integrals, FFT synthesis.

Holds :func:`rate_psd_at` (a :class:`models.disturbance.RatePSD` or
:class:`models.disturbance.AccelPSD` table at given frequencies, log-log interpolated),
:func:`psd_integral` (its exact band integral) and the FFT synthesis of one random
component for a batch of runs, which :func:`models.base_motion.base_motion` calls.

FFT synthesis of the random components
--------------------------------------
Each random component is synthesised on a circular record of ``N >= n`` samples at
``fs = control_hz`` (``N`` is at least ``8 fs / f_min`` so that the table's lowest band
edge ``f_min`` is resolved by at least 8 bins, capped at ``2**22``) and the first ``n``
samples are used.  Bin ``k`` (``f_k = k fs / N``, ``0 < f_k < fs / 2``) gets a complex
Gaussian coefficient

    X_k = (N / 2) sqrt(P_k) (a_k + j b_k),   a_k, b_k ~ N(0, 1) independent,

with ``P_k = integral of S(f) over [f_k - fs/(2N), f_k + fs/(2N)]`` (computed exactly for
the log-log table), and ``x = irfft(X)``.  Then ``E[x^2] = sum_k P_k``: the variance equals
the integral of the table (less the half bins at DC and at Nyquist, which are left empty:
the mean is zero by construction) and the expected periodogram equals ``S(f)``.  For
a vibration (``S`` in g^2/Hz, times ``g^2``) the velocity coefficients are the
acceleration's divided by ``j 2 pi f_k``, using the same ``a_k, b_k``:

    V_k = -j (N / 2) sqrt(P'_k) (a_k + j b_k),   P'_k = bin integral of S(f) / (2 pi f)^2

(``P'_k = P_k / (2 pi f_k)^2`` up to the curvature inside one bin).  There is no DC term,
so the velocity has zero mean and the base's position stays bounded.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from models.disturbance import AccelPSD, RatePSD
from models.rng import stream

__all__ = ["rate_psd_at", "psd_integral", "synthesize"]

#: Longest circular record used for the FFT synthesis of one component (samples).
_MAX_FFT = 2**22
#: At most this many complex spectrum values are held at once (runs are chunked).
_CHUNK_ELEMENTS = 2**23


# --------------------------------------------------------------------------- PSD tables


def _table(component: RatePSD | AccelPSD) -> tuple[np.ndarray, np.ndarray]:
    rows = np.asarray(component.psd, dtype=float)
    return rows[:, 0], rows[:, 1]


def rate_psd_at(component: RatePSD | AccelPSD, f: ArrayLike) -> np.ndarray:
    """Evaluate a PSD table at frequencies ``f`` (Hz), in the table's own units.

    Between rows ``i`` and ``i+1`` the table is a power law (straight on log-log axes)::

        S(f) = S_i (f / f_i) ** alpha_i,   alpha_i = ln(S_{i+1} / S_i) / ln(f_{i+1} / f_i)

    A segment with a zero end is zero inside (only its endpoints keep their values), and
    ``S(f) = 0`` outside ``[f_0, f_last]``.

    Parameters
    ----------
    component
        A :class:`RatePSD` ((deg/s)^2/Hz) or :class:`AccelPSD` (g^2/Hz).
    f
        Frequencies, Hz (any shape).

    Returns
    -------
    numpy.ndarray
        ``S(f)``, same shape as ``f``.
    """
    fi, si = _table(component)
    f = np.asarray(f, dtype=float)
    out = np.zeros(f.shape)
    for i in range(len(fi) - 1):
        inside = (f >= fi[i]) & (f <= fi[i + 1])
        if not inside.any():
            continue
        if si[i] > 0 and si[i + 1] > 0:
            alpha = math.log(si[i + 1] / si[i]) / math.log(fi[i + 1] / fi[i])
            out[inside] = si[i] * (f[inside] / fi[i]) ** alpha
        else:
            out[inside] = 0.0
    # The rows themselves keep their values (also where a zero segment meets them).
    for fr, sr in zip(fi, si, strict=True):
        out[f == fr] = sr
    return out


def _segment_power(fi: np.ndarray, si: np.ndarray, lo: np.ndarray, hi: np.ndarray, beta: float) -> np.ndarray:
    """Exact ``integral_lo^hi S(f) f**beta df`` of a log-log table, vectorised over bins."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    total = np.zeros(np.broadcast(lo, hi).shape)
    for i in range(len(fi) - 1):
        if not (si[i] > 0 and si[i + 1] > 0):
            continue
        a = np.clip(lo, fi[i], fi[i + 1])
        b = np.clip(hi, fi[i], fi[i + 1])
        m = b > a
        if not m.any():
            continue
        alpha = math.log(si[i + 1] / si[i]) / math.log(fi[i + 1] / fi[i])
        gamma = alpha + beta + 1.0
        # S_i f_i^-alpha * int f^(alpha+beta) df, written in ln(f/f_i) to stay accurate
        # for gamma -> 0 (where it becomes S_i f_i^(beta+1) ln(b/a)).
        u = np.log(b[m] / fi[i])
        v = np.log(a[m] / fi[i])
        if abs(gamma) < 1e-12:
            seg = u - v
        else:
            seg = np.exp(gamma * v) * np.expm1(gamma * (u - v)) / gamma
        total[m] += si[i] * fi[i] ** (beta + 1.0) * seg
    return total


def psd_integral(component: RatePSD | AccelPSD, f_lo: float = 0.0, f_hi: float = math.inf) -> float:
    """Integral of a PSD table over ``[f_lo, f_hi]`` (Hz), exact for the log-log table.

    Over the whole band this is the variance of the process, in the table's units times
    Hz: (deg/s)^2 for a :class:`RatePSD`, g^2 for an :class:`AccelPSD`.
    """
    fi, si = _table(component)
    return float(_segment_power(fi, si, np.array(f_lo), np.array(f_hi), 0.0))


def _fft_length(n_ticks: int, fs: float, f_min: float) -> int:
    from scipy.fft import next_fast_len  # here: the scenario checks import this module, scipy they need not

    n_res = math.ceil(8.0 * fs / f_min)
    return int(next_fast_len(max(n_ticks, min(n_res, _MAX_FFT)), real=True))


def synthesize(
    component: RatePSD | AccelPSD,
    scale2: float,
    integrate: bool,
    seeds: Sequence[int],
    name: str,
    n_ticks: int,
    fs: float,
) -> np.ndarray:
    """One random component for every run, shape ``(n_runs, n_ticks)``, see module doc.

    ``scale2`` converts the table's units squared to SI squared; ``integrate`` synthesises
    the integral (velocity) of the process the table describes (acceleration).
    """
    fi, si = _table(component)
    n_runs = len(seeds)
    n_fft = _fft_length(n_ticks, fs, float(fi[0]))
    df = fs / n_fft
    n_pos = (n_fft - 1) // 2  # bins strictly between DC and Nyquist
    k = np.arange(1, n_pos + 1)
    fk = k * df
    if integrate:
        power = _segment_power(fi, si, fk - df / 2, fk + df / 2, -2.0) / (2 * math.pi) ** 2
    else:
        power = _segment_power(fi, si, fk - df / 2, fk + df / 2, 0.0)
    nz = np.flatnonzero(power > 0)
    out = np.zeros((n_runs, n_ticks))
    if nz.size == 0 or n_runs == 0:
        return out
    k0, k1 = int(nz[0]), int(nz[-1]) + 1  # the band that gets random coefficients
    amp = 0.5 * n_fft * np.sqrt(scale2 * power[k0:k1])
    if integrate:
        amp = amp * -1j  # 1/j: velocity lags acceleration by 90 degrees
    chunk = max(1, _CHUNK_ELEMENTS // (n_fft // 2 + 1))
    for start in range(0, n_runs, chunk):
        stop = min(n_runs, start + chunk)
        spec = np.zeros((stop - start, n_fft // 2 + 1), dtype=complex)
        for row, seed in enumerate(seeds[start:stop]):
            g = stream(seed, name).standard_normal((2, k1 - k0))
            spec[row, 1 + k0 : 1 + k1] = amp * (g[0] + 1j * g[1])
        out[start:stop] = np.fft.irfft(spec, n=n_fft, axis=-1)[:, :n_ticks]
    return out
