"""``wavelet``: the seed's whole-record wavelet-threshold denoiser (seed §5, eq. 19-27). Offline.

Non-causal (every output sample uses the whole record), so it is marked ``offline`` and
:func:`filters.registry.make_denoiser` refuses it in the loop; use it on records
(:meth:`WaveletDenoiser.process`) and as the reference that ``wavelet-causal`` is compared
with.

The method (seed §5, three steps after eq. 19, ``Y(n) = X(n) + V(n)``):

1. ``M``-level decimated DWT of the record (``pywt.wavedec``, db4 by default as the seed);
2. soft thresholding of the detail coefficients of level ``j`` with the threshold ``T_d(j)``;
3. reconstruction (``pywt.waverec``) from the thresholded details and the untouched
   approximation.

Thresholds (``threshold=``):

* ``"seed"`` -- eq. 25-27: ``T_d(j) = ||(prod_{i=0}^{j-2} * H_i) * G_{j-1}|| sigma sqrt(2 ln n)``,
  the noise-propagation norm of level ``j`` times the universal threshold.  The norms are
  computed numerically from the wavelet's filters (:func:`noise_propagation_norms`).  For an
  orthonormal wavelet such as db4 they are all 1, decimated or not, so the seed's thresholds
  are the universal one at every level; only ``coarse_factor`` (the seed's "appropriately
  increase the threshold of the low-frequency band, the 8th wavelet space") makes them
  level-dependent.
* ``"universal"`` -- ``sigma sqrt(2 ln n)`` at every level (Donoho & Johnstone 1994).
* ``"bayes"`` -- BayesShrink (Chang, Yu & Vetterli 2000): ``T_j = sigma^2 / sigma_X,j``,
  ``sigma_X,j = sqrt(max(mean(d_j^2) - sigma^2, 0))`` (all of level ``j`` is removed when it
  is pure noise).
* ``"level"`` -- universal with ``sigma_j`` from the MAD of each level's own details
  (Johnstone & Silverman 1997, for coloured noise such as the seed's low-frequency
  intrinsic noise); given for comparison, not in the seed.

``sigma`` is the MAD estimate of the noise std from the finest details,
``median(|d_1|) / 0.6745``, unless given; ``n`` is the record length.
``coarse_factor`` multiplies the coarsest level's threshold in every mode.

What the seed gets wrong or leaves out (its own text, §5):

* eq. 20 is misprinted: it reads ``sgn(Y) (|Y - T|)``; soft thresholding is
  ``sgn(Y) (|Y| - T)`` for ``|Y| >= T``, else 0 (what ``pywt.threshold(mode="soft")`` does);
* eq. 26 carries a stray factor ``n`` (``delta(j) n sqrt(2 ln n)``); eq. 27 drops it;
* it calls db4 a "symmetric" wavelet; Daubechies wavelets are not symmetric;
* its printed thresholds, 0.012 ... 0.021 deg/s for levels 1-8, are far below
  ``sigma sqrt(2 ln n)`` = 0.1763 * sqrt(2 ln 4000) ~ 0.72 deg/s for its own 16 s, 250 Hz
  record, and they cannot come from eq. 27 with orthonormal db4 (whose norms are all 1);
  they cannot be reproduced from the text, and no data are given.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np
import pywt

from filters.base import check_finite
from filters.params import ThresholdName, WaveletParams

__all__ = [
    "WaveletParams",
    "WaveletDenoiser",
    "wavelet_denoise",
    "level_thresholds",
    "noise_propagation_norms",
    "mad_sigma",
    "THRESHOLDS",
]

THRESHOLDS = ("seed", "universal", "bayes", "level")


def _dilate(f: np.ndarray, factor: int) -> np.ndarray:
    """Insert ``factor - 1`` zeros between taps (the filter's ``2^i`` dilation ``f(z^factor)``)."""
    out = np.zeros((len(f) - 1) * factor + 1)
    out[::factor] = f
    return out


def noise_propagation_norms(wavelet: str = "db4", level: int = 8, *, rescaled: bool = False) -> np.ndarray:
    """The norms ``||(prod_{i=0}^{j-2} * H_i) * G_{j-1}||_2`` of seed eq. 25, ``j = 1 ... level``.

    ``H_i`` is the analysis low-pass dilated by ``2^i``, ``G_{j-1}`` the analysis high-pass
    dilated by ``2^(j-1)``; the cascade is the equivalent filter from the record to the
    level-``j`` details of the undecimated transform, whose decimated samples are the DWT's
    details.  White noise of std ``delta`` gives level-``j`` details of std
    ``norm_j * delta`` (eq. 24-25).

    Parameters
    ----------
    wavelet
        A pywt orthogonal wavelet name.
    level
        ``M``.
    rescaled
        Use the filters divided by sqrt(2) (the "a trous" convention with a unit-DC low-pass);
        then the norms are ``2^(-j/2)`` for an orthonormal wavelet, instead of 1.
    """
    w = pywt.Wavelet(wavelet)
    h = np.asarray(w.dec_lo, dtype=float)
    g = np.asarray(w.dec_hi, dtype=float)
    if rescaled:
        h, g = h / math.sqrt(2.0), g / math.sqrt(2.0)
    norms = np.empty(level)
    cascade = np.array([1.0])
    for j in range(1, level + 1):
        eq = np.convolve(cascade, _dilate(g, 2 ** (j - 1)))
        norms[j - 1] = float(np.sqrt(eq @ eq))
        cascade = np.convolve(cascade, _dilate(h, 2 ** (j - 1)))
    return norms


def mad_sigma(d: np.ndarray) -> float:
    """Robust noise std from detail coefficients: ``median(|d|) / 0.6745`` (Donoho & Johnstone)."""
    return float(np.median(np.abs(d)) / 0.6745)


def level_thresholds(
    details: list[np.ndarray],
    n: int,
    *,
    threshold: ThresholdName = "seed",
    wavelet: str = "db4",
    sigma: float | None = None,
    coarse_factor: float = 1.0,
) -> np.ndarray:
    """Thresholds ``T_d(j)`` for ``j = 1 ... M`` (finest first).

    Parameters
    ----------
    details
        Detail coefficients, finest first (``pywt.wavedec(...)[:0:-1]``).
    n
        Record length (the ``n`` of ``sqrt(2 ln n)``, eq. 26-27).
    threshold
        ``"seed"`` (eq. 27), ``"universal"``, ``"bayes"`` or ``"level"`` (module docstring).
    wavelet
        The wavelet (for the eq. 25 norms).
    sigma
        Noise std; default the MAD of the finest details.
    coarse_factor
        Multiplies the coarsest level's threshold (seed §5).
    """
    if threshold not in THRESHOLDS:
        raise ValueError(f"unknown threshold '{threshold}'; known: {', '.join(THRESHOLDS)}")
    m = len(details)
    s = mad_sigma(details[0]) if sigma is None else float(sigma)
    lam = math.sqrt(2.0 * math.log(n)) if n > 1 else 0.0
    if threshold == "seed":
        t = noise_propagation_norms(wavelet, m) * s * lam
    elif threshold == "universal":
        t = np.full(m, s * lam)
    elif threshold == "level":
        t = np.array([mad_sigma(d) * lam for d in details])
    else:  # bayes
        t = np.empty(m)
        for j, d in enumerate(details):
            sx2 = max(float(np.mean(d * d)) - s * s, 0.0)
            t[j] = s * s / math.sqrt(sx2) if sx2 > 0 else float(np.max(np.abs(d), initial=0.0))
    t[-1] *= coarse_factor
    return t


def wavelet_denoise(
    x: np.ndarray,
    wavelet: str = "db4",
    level: int = 8,
    threshold: ThresholdName = "seed",
    coarse_factor: float = 1.0,
    mode: Literal["soft", "hard"] = "soft",
    *,
    sigma: float | None = None,
    extension: str = "symmetric",
) -> np.ndarray:
    """Whole-record wavelet-threshold denoising of a 1-D record (seed §5, eq. 19-27).

    Parameters
    ----------
    x
        1-D record, finite.
    wavelet
        pywt wavelet name (the seed: db4).
    level
        ``M`` (the seed: 8); at most ``pywt.dwt_max_level(len(x), wavelet)``.
    threshold
        ``"seed"``, ``"universal"``, ``"bayes"`` or ``"level"`` (module docstring).
    coarse_factor
        Raise (> 1) the coarsest level's threshold, as the seed does for its 8th level.
    mode
        ``"soft"`` (the seed, eq. 20 corrected) or ``"hard"``.
    sigma
        Noise std; default ``median(|d_1|) / 0.6745``.
    extension
        pywt signal extension mode at the record's ends.

    Returns
    -------
    numpy.ndarray
        The denoised record, same length.

    Raises
    ------
    models.base.errors.DivergenceError
        On a non-finite sample, naming the first bad index.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"wavelet_denoise takes a 1-D record, got shape {x.shape}")
    check_finite(x)
    if mode not in ("soft", "hard"):
        raise ValueError(f"unknown mode '{mode}'; known: soft, hard")
    top = pywt.dwt_max_level(x.size, pywt.Wavelet(wavelet).dec_len)
    if not 1 <= level <= top:
        raise ValueError(f"level {level} is out of range for {x.size} samples of {wavelet}: 1 ... {top}")
    coeffs = pywt.wavedec(x, wavelet, mode=extension, level=level)
    details = coeffs[:0:-1]  # finest first
    t = level_thresholds(
        details, x.size, threshold=threshold, wavelet=wavelet, sigma=sigma, coarse_factor=coarse_factor
    )
    # coeffs = [cA_M, cD_M, ..., cD_1]; cD_j sits at index M - j + 1 and gets t[j - 1]
    new = [coeffs[0]] + [pywt.threshold(coeffs[i], t[level - i], mode=mode) for i in range(1, level + 1)]
    return pywt.waverec(new, wavelet, mode=extension)[: x.size]


class WaveletDenoiser:
    """Offline whole-record wavelet denoiser (seed §5); never in the loop."""

    name: ClassVar[str] = "wavelet"
    Params = WaveletParams
    needs_input: ClassVar[bool] = False
    offline: ClassVar[bool] = True

    def __init__(self, params: WaveletParams, sample_hz: float, n_axes: int = 2) -> None:
        try:
            w = pywt.Wavelet(params.wavelet)
        except ValueError:
            raise ValueError(f"unknown wavelet '{params.wavelet}'") from None
        if not w.orthogonal:
            raise ValueError(f"wavelet '{params.wavelet}' is not orthogonal")
        self.params = params
        self.sample_hz = float(sample_hz)
        self.n_axes = n_axes

    @property
    def latency_s(self) -> float:
        """0: non-causal and zero-phase in effect (it reads the future instead of lagging)."""
        return 0.0

    def dc_gain(self, axis: int = 0) -> float:
        """1: a constant has no details, and the approximation is kept."""
        return 1.0

    def transfer_function(self, axis: int = 0) -> None:
        """None: thresholding is not linear."""
        return None

    def reset(self, n_runs: int, n_axes: int) -> None:
        """Nothing to clear (no state between records)."""

    def step(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """Refused: the whole-record transform has no causal step."""
        raise TypeError("'wavelet' is an offline (whole-record) denoiser: it has no causal step; use process()")

    def process(self, xs: np.ndarray, us: np.ndarray | None = None) -> np.ndarray:
        """Denoise each run and axis of ``xs (n, runs, axes)`` as a whole record.

        A record shorter than ``2^M`` filter lengths uses the largest level it allows.
        """
        xs = np.asarray(xs, dtype=float)
        check_finite(xs)
        p = self.params
        top = pywt.dwt_max_level(xs.shape[0], pywt.Wavelet(p.wavelet).dec_len)
        level = max(1, min(p.level, top))
        out = np.empty_like(xs)
        for r in range(xs.shape[1]):
            for a in range(xs.shape[2]):
                out[:, r, a] = wavelet_denoise(xs[:, r, a], p.wavelet, level, p.threshold, p.coarse_factor, p.mode)
        return out

    def describe(self) -> dict[str, Any]:
        """Name, parameters and the offline flag, for reports."""
        return {"name": self.name, "offline": True, **self.params.model_dump(), "latency_s": 0.0, "dc_gain": 1.0}
