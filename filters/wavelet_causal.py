"""``wavelet-causal``: a streaming wavelet-threshold denoiser that can sit in the loop.

The seed's wavelet denoiser (§5, :mod:`filters.wavelet`) transforms the whole record: it
reads the future and cannot run in a feedback loop, and recomputing ``pywt`` on a window at
every sample costs about 270 µs (docs/conventions.md §10).  This is its causal counterpart: an
undecimated ("a trous") filter bank updated once per sample, with the seed's soft
thresholding of the detail bands.

Structure (an undecimated difference pyramid, per run and axis)::

    a_0(n) = x(n)
    a_j(n) = sum_i h(i) a_{j-1}(n - i 2^(j-1))        j = 1 ... M   (low-pass dilated by 2^(j-1))
    d_j(n) = a_{j-1}(n) - a_j(n)                                      (detail band j)
    y(n)   = a_M(n) + sum_j soft(d_j(n), T_j)
           = x(n) - sum_j clip(d_j(n), -T_j, T_j)                     (the form computed)

``h`` is the wavelet's scaling filter, scaled to unit DC gain (a rescaled a trous bank),
in its minimum-phase ordering (the smaller delay of ``dec_lo`` / ``rec_lo``).  The details
telescope: with every threshold at zero the clipped parts are exactly zero, so the output
is the input with **zero delay**, bit for bit (``latency_s = 0`` then; no band is delayed to
align with another, so there is no alignment delay to state).  With thresholds above zero,
``latency_s`` is the small-signal delay below (1.5 ms for the defaults): the group delay
measured for a signal near the noise, the case the loop must be designed for.  What thresholding removes is
the part of each band below its threshold: for a signal far above the thresholds the
output is the input (minus ``T_j`` per band, as for any soft threshold); for noise and small
signals, where every detail is clipped, the output is ``a_M``, the causal low-pass
``prod_j H(z^(2^(j-1)))``.  So the phase lag depends on the amplitude, between 0 and that of
the small-signal path (:meth:`CausalWaveletDenoiser.small_signal_transfer_function`).

Choice for the loop: Haar, ``M = 2`` (the defaults).  Each level doubles the delay of the
small-signal path: it is ``tau_h (2^M - 1)`` samples with ``tau_h`` the low-pass's own DC delay
(Haar 0.5, db2 0.63, db4 1.0 samples).  At 1 kHz:

======== === ============= ============================= ========== ===========
wavelet   M  delay (ms)     phase lag at 1 / 5 / 20 Hz     -3 dB (Hz) noise var.
======== === ============= ============================= ========== ===========
haar      1  0.5            0.18 / 0.90 / 3.6 deg          250        1/2
haar      2  1.5            0.54 / 2.7 / 10.8 deg          114        1/4
haar      3  3.5            1.3 / 6.3 / 25.2 deg           56         1/8
db4       1  1.0            0.36 / 1.8 / 7.3 deg           250        1/2
db4       2  3.0            1.1 / 5.4 / 21.9 deg           125        1/4
db4       3  7.0            2.5 / 12.7 / 51.8 deg          62         1/8
======== === ============= ============================= ========== ===========

(small-signal path; "noise var." is the white-noise variance it passes).  A 20-25 Hz rate
loop can spend about 2 ms (14 deg at 20 Hz); Haar M = 2 stays inside it (1.5 ms, 10.8 deg)
and removes the band above about 114 Hz, well clear of the loop's band; db4 M = 2 costs
twice the phase for the same split (its longer, sharper filter buys stop-band attenuation
the loop does not need), and a third level of either costs 25-52 deg.  ``levels`` and
``wavelet`` are parameters for other loops.  Measured with the defaults (sines through
``process``, white noise 0.05 deg/s, :func:`frequency_response`), the lag at 1 / 5 / 20 Hz
is 0.5 / 2.8 / 10.5 deg at 0.5 deg/s amplitude, 0.5 / 1.9 / 2.6 deg at 5 deg/s and
0.2 / 0.3 / 0.3 deg at 50 deg/s: the small-signal figures are the bound.

Thresholds: fixed per level (``thresholds_dps``), or ``T_j = k sigma_j`` with
``sigma_j = norm_j sigma`` the std of white input noise of std ``sigma`` in band ``j``
(seed eq. 25 for this bank: ``norm_j = ||(prod_{i<j} * H_i) * (delta - H_j)||``, numbers in
:attr:`CausalWaveletDenoiser.norms`, ``2^(-j/2)`` for Haar).  ``sigma`` is given
(``noise_std_dps``) or estimated online: ``sigma = sqrt(pi/2) E|p|``, where ``p = g * x`` is the
input through a unit-norm noise probe ``g`` (the high-pass of ``noise_probe``, db4 by
default) and ``E|p|`` a bias-corrected exponential average (time constant
``sigma_time_s``) over the samples before the current one (so an outlier does not raise
its own threshold).  The probe is not the bank's own finest band on purpose: Haar's
``d_1`` has a single zero at DC, so a large in-band rate (50 deg/s at 5 Hz) leaks into it,
inflates the estimate and gets its own details clipped (10 deg of lag at 20 Hz); db4's
four vanishing moments keep the loop's band out of the estimate.  The estimate assumes
white noise at the top of the band: a gyro bandwidth filter well below Nyquist makes it
low; then give ``noise_std_dps`` or ``thresholds_dps``.  The universal ``sqrt(2 ln n)`` of
the offline method has no ``n`` in a stream; ``k = 3`` passes a Gaussian noise detail
with probability 0.27 %.

Startup: the delay lines start filled with the first sample (a steady state), so a
constant input gives zero details from the first sample on.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, ClassVar

import control
import numba as nb
import numpy as np
import pywt

from filters.base import check_finite
from filters.params import CausalWaveletParams

__all__ = [
    "CausalWaveletParams",
    "CausalWaveletDenoiser",
    "FrequencyResponse",
    "frequency_response",
    "BenchCost",
    "bench_cost",
    "min_phase_lowpass",
]


def min_phase_lowpass(wavelet: str) -> np.ndarray:
    """The wavelet's scaling filter with unit DC gain, in its smaller-delay (minimum-phase) order."""
    w = pywt.Wavelet(wavelet)
    if not w.orthogonal:
        raise ValueError(f"wavelet '{wavelet}' is not orthogonal")
    best = None
    for f in (np.asarray(w.dec_lo, dtype=float), np.asarray(w.rec_lo, dtype=float)):
        h = f / f.sum()
        c = float(np.arange(h.size) @ h)
        if best is None or c < best[0]:
            best = (c, h)
    return best[1]


def _dilate(f: np.ndarray, factor: int) -> np.ndarray:
    out = np.zeros((len(f) - 1) * factor + 1)
    out[::factor] = f
    return out


@nb.njit(cache=True, inline="always")
def _tick(x, y, hist, mabs, glob, taps, probe, coef, tconst, online, hard, alpha, beta, mask):
    """One sample for every run and axis (the module docstring's recursion)."""
    n = int(glob[0])
    bpow = glob[1]
    nl = hist.shape[2]
    nt = taps.shape[0]
    npr = probe.shape[0]
    est = online and n >= npr - 1  # the probe sees only real samples
    for r in range(x.shape[0]):
        for a in range(x.shape[1]):
            xv = x[r, a]
            scale = 0.0
            if online and bpow < 1.0:
                scale = mabs[r, a] / (1.0 - bpow)
            v = xv
            acc = 0.0
            for j in range(nl):
                buf = hist[r, a, j]
                if n == 0:
                    for i in range(buf.shape[0]):
                        buf[i] = v
                else:
                    buf[n & mask] = v
                dil = 1 << j
                s = 0.0
                for i in range(nt):
                    s += taps[i] * buf[(n - i * dil) & mask]
                d = v - s
                t = coef[j] * scale if online else tconst[j]
                if hard:
                    c = 0.0 if abs(d) >= t else d
                elif d > t:
                    c = t
                elif d < -t:
                    c = -t
                else:
                    c = d
                acc += c
                v = s
            y[r, a] = xv - acc
            if est:
                buf = hist[r, a, 0]
                p = 0.0
                for i in range(npr):
                    p += probe[i] * buf[(n - i) & mask]
                mabs[r, a] += alpha * (abs(p) - mabs[r, a])
    if est:
        glob[1] = bpow * beta
    glob[0] = n + 1


@nb.njit(cache=True)
def _step_kernel(x, y, hist, mabs, glob, taps, probe, coef, tconst, online, hard, alpha, beta, mask):
    _tick(x, y, hist, mabs, glob, taps, probe, coef, tconst, online, hard, alpha, beta, mask)


@nb.njit(cache=True)
def _process_kernel(xs, ys, hist, mabs, glob, taps, probe, coef, tconst, online, hard, alpha, beta, mask):
    for k in range(xs.shape[0]):
        _tick(xs[k], ys[k], hist, mabs, glob, taps, probe, coef, tconst, online, hard, alpha, beta, mask)


class CausalWaveletDenoiser:
    """Causal undecimated wavelet-threshold denoiser (module docstring), vectorised over the batch."""

    name: ClassVar[str] = "wavelet-causal"
    Params = CausalWaveletParams
    needs_input: ClassVar[bool] = False
    offline: ClassVar[bool] = False

    def __init__(self, params: CausalWaveletParams, sample_hz: float, n_axes: int = 2) -> None:
        try:
            h = min_phase_lowpass(params.wavelet)
        except ValueError as exc:
            raise ValueError(f"wavelet-causal: {exc}") from None
        self.params = params
        self.sample_hz = float(sample_hz)
        self.n_axes = n_axes
        self.taps = np.ascontiguousarray(h)
        try:
            g = np.asarray(pywt.Wavelet(params.noise_probe).dec_hi, dtype=float)
        except ValueError:
            raise ValueError(f"wavelet-causal: unknown noise_probe wavelet '{params.noise_probe}'") from None
        self._probe = np.ascontiguousarray(g / math.sqrt(float(g @ g)))  # unit norm: E|p| = sigma sqrt(2/pi)
        m = params.levels
        need = max((h.size - 1) * 2 ** (m - 1) + 1, g.size)
        self._size = 1 << (need - 1).bit_length()
        self._mask = self._size - 1
        # noise-propagation norms of this bank (seed eq. 25 with G -> delta - H)
        norms = np.empty(m)
        cascade = np.array([1.0])
        cascades = [cascade]
        for j in range(1, m + 1):
            hj = _dilate(h, 2 ** (j - 1))
            gj = -hj
            gj[0] += 1.0
            eq = np.convolve(cascade, gj)
            norms[j - 1] = math.sqrt(float(eq @ eq))
            cascade = np.convolve(cascade, hj)
            cascades.append(cascade)
        self.norms = norms
        self._cascade = cascade
        k = params.threshold_k
        self._online = params.thresholds_dps is None and params.noise_std_dps is None
        if params.thresholds_dps is not None:
            tconst = np.radians(np.asarray(params.thresholds_dps, dtype=float))
        elif params.noise_std_dps is not None:
            tconst = k * norms * math.radians(params.noise_std_dps)
        else:
            tconst = np.zeros(m)
        self._tconst = np.ascontiguousarray(tconst)
        # the small-signal path: x minus every band whose threshold can be above zero
        clipped = tconst > 0 if not self._online else np.full(m, k > 0)
        path = np.zeros(cascade.size)
        path[0] = 1.0
        for j in np.flatnonzero(clipped):
            band = np.zeros(cascade.size)
            band[: cascades[j].size] += cascades[j]
            band[: cascades[j + 1].size] -= cascades[j + 1]
            path -= band
        self._latency_s = float(np.arange(path.size) @ path) / self.sample_hz
        self._coef = np.ascontiguousarray(k * norms * math.sqrt(math.pi / 2.0))
        self._alpha = 1.0 - math.exp(-1.0 / (params.sigma_time_s * self.sample_hz))
        self._beta = 1.0 - self._alpha
        self.reset(1, n_axes)

    # -- facts ------------------------------------------------------------------------
    @property
    def latency_s(self) -> float:
        """Low-frequency group delay for small signals, s: that of the input minus every band whose
        threshold can be above zero (the small-signal path, :attr:`small_signal_latency_s`, for the
        usual thresholds; 0 with every threshold at zero).  A signal far above the thresholds is
        delayed less (module docstring); the loop is designed for the worst case."""
        return self._latency_s

    @property
    def small_signal_latency_s(self) -> float:
        """DC group delay of the small-signal path ``a_M`` (every detail clipped), s."""
        c = self._cascade
        return float(np.arange(c.size) @ c) / self.sample_hz

    def dc_gain(self, axis: int = 0) -> float:
        """1: a constant has no details and the low-pass has unit DC gain."""
        return 1.0

    def transfer_function(self, axis: int = 0) -> None:
        """None: thresholding is not linear (see :meth:`small_signal_transfer_function`)."""
        return None

    def small_signal_transfer_function(self) -> control.TransferFunction:
        """The FIR ``prod_j H(z^(2^(j-1)))`` that the output reduces to when every detail is clipped."""
        c = self._cascade
        den = np.zeros(c.size)
        den[0] = 1.0
        return control.tf(c, den, 1.0 / self.sample_hz)

    def thresholds(self) -> np.ndarray:
        """Current thresholds ``(runs, axes, M)``, rad/s."""
        if not self._online:
            return np.broadcast_to(self._tconst, self._mabs.shape + (self.params.levels,)).copy()
        bpow = self._glob[1]
        scale = self._mabs / (1.0 - bpow) if bpow < 1.0 else np.zeros_like(self._mabs)
        return scale[..., None] * self._coef

    def describe(self) -> dict[str, Any]:
        """Parameters, latency, and the small-signal delay and phase lags at 1, 5, 20 Hz."""
        f = np.array([1.0, 5.0, 20.0])
        tf = self.small_signal_transfer_function()
        resp = tf(np.exp(2j * np.pi * f / self.sample_hz))
        return {
            "name": self.name,
            **self.params.model_dump(),
            "latency_s": self.latency_s,
            "small_signal_latency_s": self.small_signal_latency_s,
            "small_signal_phase_lag_deg": dict(zip(f.tolist(), (-np.angle(resp, deg=True)).tolist(), strict=True)),
            "band_noise_norms": self.norms.tolist(),
            "dc_gain": 1.0,
        }

    # -- Denoiser protocol --------------------------------------------------------------
    def reset(self, n_runs: int, n_axes: int) -> None:
        """Empty delay lines (filled by the first sample) and no noise estimate."""
        if n_axes != self.n_axes:
            raise ValueError(f"{self.name}: built for {self.n_axes} axes, got {n_axes}")
        self._hist = np.zeros((n_runs, n_axes, self.params.levels, self._size))
        self._mabs = np.zeros((n_runs, n_axes))
        self._glob = np.array([0.0, 1.0])  # samples seen, beta^(updates of the estimate)

    def _args(self) -> tuple:
        return (
            self._hist,
            self._mabs,
            self._glob,
            self.taps,
            self._probe,
            self._coef,
            self._tconst,
            self._online,
            self.params.mode == "hard",
            self._alpha,
            self._beta,
            self._mask,
        )

    def step(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """One causal sample for every run and axis, ``(runs, axes)`` rad/s."""
        x = np.ascontiguousarray(x, dtype=float)
        y = np.empty_like(x)
        _step_kernel(x, y, *self._args())
        return y

    def process(self, xs: np.ndarray, us: np.ndarray | None = None) -> np.ndarray:
        """A whole record ``(n, runs, axes)`` from a fresh state; equals the :meth:`step` loop bit for bit."""
        xs = np.ascontiguousarray(xs, dtype=float)
        check_finite(xs)
        self.reset(xs.shape[1], xs.shape[2])
        ys = np.empty_like(xs)
        _process_kernel(xs, ys, *self._args())
        return ys


# -- response and cost of any denoiser ---------------------------------------------------


@dataclass(frozen=True)
class FrequencyResponse:
    """Gain and phase lag of a denoiser at some frequencies.

    Attributes
    ----------
    f_hz
        Frequencies, Hz.
    gain
        ``|Y/X|``.
    phase_lag_deg
        ``-arg(Y/X)``, degrees (positive: the output lags).
    method
        ``"transfer function"`` (LTI, exact) or ``"measured"`` (sines through ``process``).
    """

    f_hz: np.ndarray
    gain: np.ndarray
    phase_lag_deg: np.ndarray
    method: str


def frequency_response(
    den: Any,
    f_hz: Any = (1.0, 5.0, 20.0),
    sample_hz: float | None = None,
    *,
    amplitude: float = math.radians(1.0),
    noise_std: float = 0.0,
    seed: int = 0,
    duration_s: float = 4.0,
    settle_s: float = 1.0,
) -> FrequencyResponse:
    """Gain and phase lag of any denoiser at ``f_hz`` (default 1, 5, 20 Hz).

    An LTI denoiser (one whose ``transfer_function()`` is not None) is evaluated exactly
    on the unit circle.  Any other is measured: a sine of ``amplitude`` (rad/s, the loop's
    unit), plus white Gaussian noise of std ``noise_std`` from ``numpy.random.default_rng(seed)``,
    goes through ``process`` (one run, every axis alike); the phasor of axis 0 is the
    least-squares sine/cosine/offset fit over the whole periods after ``settle_s``.  For a
    nonlinear denoiser the answer depends on ``amplitude`` and ``noise_std``: say which.

    Parameters
    ----------
    den
        A denoiser (``process``; ``transfer_function`` for the exact path).
    f_hz
        Frequencies, Hz.
    sample_hz
        Its sample rate, Hz (default ``den.sample_hz``).
    """
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    fs = float(sample_hz if sample_hz is not None else den.sample_hz)
    tf = den.transfer_function() if hasattr(den, "transfer_function") else None
    if tf is not None:
        h = np.array([complex(tf(np.exp(2j * np.pi * fi / fs))) for fi in f])
        return FrequencyResponse(f, np.abs(h), -np.angle(h, deg=True), "transfer function")
    rng = np.random.default_rng(seed)
    n_axes = getattr(den, "n_axes", 2)
    h = np.empty(f.size, dtype=complex)
    for i, fi in enumerate(f):
        n_per = fs / fi
        n0 = int(round(settle_s * fs))
        n_fit = int(round(max(1, math.floor((duration_s - settle_s) * fi)) * n_per))
        n = n0 + n_fit
        t = np.arange(n) / fs
        x = amplitude * np.sin(2 * np.pi * fi * t)
        xs = np.repeat(x[:, None, None], n_axes, axis=2) + noise_std * rng.standard_normal((n, 1, n_axes))
        y = den.process(xs)[n0:, 0, 0]
        tt = t[n0:]
        basis = np.column_stack([np.sin(2 * np.pi * fi * tt), np.cos(2 * np.pi * fi * tt), np.ones_like(tt)])
        (s, c, _), *_ = np.linalg.lstsq(basis, y, rcond=None)
        h[i] = complex(s, c) / amplitude  # y = |H| A sin(wt + phi) = A(|H|cos phi sin + |H| sin phi cos)
    return FrequencyResponse(f, np.abs(h), -np.angle(h, deg=True), "measured")


@dataclass(frozen=True)
class BenchCost:
    """Cost of ``wavelet-causal``, µs per sample per axis."""

    step_batch_us: float
    step_single_us: float
    process_batch_us: float
    n_runs: int
    n_samples: int


def bench_cost(
    n_runs: int = 64, n_samples: int = 5000, params: CausalWaveletParams | None = None, sample_hz: float = 1000.0
) -> BenchCost:
    """Time :meth:`CausalWaveletDenoiser.step` (as the loop calls it) for a batch and for one run.

    Returns µs per sample per axis, amortised over the batch (``step_batch_us``), for a
    single run (``step_single_us``), and for the compiled whole-record ``process``.  The
    first call (compilation or cache load) is excluded.
    """
    p = params or CausalWaveletParams()
    rng = np.random.default_rng(0)
    out = []
    for runs in (n_runs, 1):
        den = CausalWaveletDenoiser(p, sample_hz, 2)
        xs = rng.standard_normal((n_samples, runs, 2)) * 0.01
        den.reset(runs, 2)
        den.step(xs[0])
        t0 = time.perf_counter()
        for k in range(n_samples):
            den.step(xs[k])
        out.append((time.perf_counter() - t0) / (n_samples * runs * 2) * 1e6)
    den = CausalWaveletDenoiser(p, sample_hz, 2)
    xs = rng.standard_normal((n_samples, n_runs, 2)) * 0.01
    den.process(xs[:10])
    t0 = time.perf_counter()
    den.process(xs)
    tp = (time.perf_counter() - t0) / (n_samples * n_runs * 2) * 1e6
    return BenchCost(out[0], out[1], tp, n_runs, n_samples)
