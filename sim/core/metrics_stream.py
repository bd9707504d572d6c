"""The metrics of :mod:`sim.core.metrics`, accumulated chunk by chunk (streaming).

The runner hands every chunk of ticks to :class:`LosStream` (the LOS error of the chunk)
and to :class:`MetricsAccumulator` (every metric of ``sim.core.metrics.axis_metrics``),
optionally to :class:`WelchAccumulator` (the LOS-error PSD of ``losim compare``'s plot);
what each keeps is bounded by a window, never by the run's length:

* the LOS error: ``R0^T`` of the first tick and the running sum of the command
  (``theta_cmd[k] = T sum_{j<k} w_cmd[j]``), carried over;
* jitter and peak: the open window (fewer than ``m`` samples); each complete window gets
  its own least-squares line (:func:`sim.core.metrics.windowed_detrend`, the same code);
* drift: the running sums ``sum x_j t_j`` with ``t_j`` centred on the planned length
  (``sum t_j^2`` is numpy's pairwise sum of the whole, :func:`pairwise_sum_t2`);
* LOS random walk: the last ``m`` samples (the differences at lag ``m``);
* exposure jitter: the last ``me`` values of the cumulative sum (the trailing mean);
* ``sigma^2``, ``eps_V^2`` and the random walk's variance: count, mean and sum of squared
  deviations per chunk, merged (Chan, Golub and LeVeque 1979:
  ``M2 = M2_a + M2_b + d^2 n_a n_b / n``, ``d = mean_b - mean_a``);
* the PSD: the samples of the segment not yet complete (Welch, 50 % overlap).

Bit for bit: every sum of ``axis_metrics`` over ticks is numpy's sum along axis 0, which
adds the rows in time order; a running sum that adds each chunk's rows to the carried value
in the same order (:class:`_SeqSum`) gives the same bits, so jitter, peak, drift, exposure
jitter and the rate error RMS are identical to the whole-array computation for any chunk
size.  A variance (``np.var``: the mean first, then the squared deviations) cannot be
had in one pass: the three variance-based metrics (``los_random_walk_urad_rts``,
``gyro_noise_var_dps2``, ``rate_error_var_dps2``, and their ratio) agree to about 1e-15
relative (identical when the run is one chunk); the PSD to about 1e-15 too.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from models.base.ticks import window_ticks
from sim.core.metrics import _quat_to_mat, windowed_detrend

__all__ = ["LosStream", "MetricsAccumulator", "WelchAccumulator", "pairwise_sum_t2", "PSD_NPERSEG"]

#: Longest Welch segment of the LOS-error PSD (samples; shorter runs use one segment).
PSD_NPERSEG = 4096


class LosStream:
    """The LOS error of :func:`sim.core.metrics.los_error_rad`, chunk by chunk (bit for bit)."""

    def __init__(self, control_hz: float) -> None:
        self._t = 1.0 / control_hz
        self._r0t: np.ndarray | None = None
        self._cum: np.ndarray | None = None  # sum of the command over the ticks before the chunk

    def __call__(self, quat: np.ndarray, cmd: np.ndarray) -> np.ndarray:
        """LOS error ``(c, runs, 2)`` rad of the next ``c`` ticks (quaternions ``(c, runs, 4)``,
        command ``(c, 2)``)."""
        r = _quat_to_mat(quat)
        if self._r0t is None:
            self._r0t = np.ascontiguousarray(np.swapaxes(r[0], -1, -2))
        v = np.einsum("rij,nrj->nri", self._r0t, r[..., :, 0])
        xel = np.arctan2(v[..., 1], v[..., 0])
        el = np.arctan2(-v[..., 2], np.hypot(v[..., 0], v[..., 1]))
        theta = np.stack([xel, el], axis=-1)
        c = cmd.shape[0]
        cmd_int = np.zeros((c, 2))
        if self._cum is None:  # the first tick's integral is 0; the sum starts at cmd[0]
            cs = np.cumsum(cmd, axis=0)
            cmd_int[1:] = cs[:-1] * self._t
        else:
            cs = np.cumsum(np.concatenate([self._cum[None], cmd]), axis=0)
            cmd_int[:] = cs[:-1] * self._t
            cs = cs[1:]
        if c:
            self._cum = cs[-1].copy()
        return theta - cmd_int[:, None, :]


class _SeqSum:
    """A sum over axis 0 in time order: bit for bit ``x.sum(axis=0)`` of all rows added."""

    def __init__(self) -> None:
        self.value: np.ndarray | None = None
        self.count = 0

    def add(self, x: np.ndarray) -> None:
        if x.shape[0] == 0:
            return
        self.value = x.sum(axis=0) if self.value is None else np.concatenate([self.value[None], x]).sum(axis=0)
        self.count += x.shape[0]

    def mean(self, shape: tuple[int, ...]) -> np.ndarray:
        if self.value is None:
            return np.full(shape, np.nan)
        return self.value / self.count


class _Var:
    """Count, mean and sum of squared deviations over axis 0, merged chunk by chunk."""

    def __init__(self) -> None:
        self.n = 0
        self.mean: np.ndarray | None = None
        self.m2: np.ndarray | None = None

    def add(self, x: np.ndarray) -> None:
        nb = x.shape[0]
        if nb == 0:
            return
        mb = x.mean(axis=0)
        m2b = ((x - mb) ** 2).sum(axis=0)
        if self.n == 0:
            self.n, self.mean, self.m2 = nb, mb, m2b
            return
        n = self.n + nb
        d = mb - self.mean
        self.mean = self.mean + d * (nb / n)
        self.m2 = self.m2 + m2b + d * d * (self.n * nb / n)
        self.n = n

    def var(self, shape: tuple[int, ...]) -> np.ndarray:
        return np.full(shape, np.nan) if self.m2 is None else self.m2 / self.n


#: Values summed at once by :func:`pairwise_sum_t2` (np.sum of a slice is the same pairwise
#: sum as the node of the whole that covers it).
_PAIRWISE_LEAF = 1 << 18  # (tests reach past it with smaller values)


def _pairwise(lo: int, n: int, leaf) -> float:
    """numpy's pairwise sum (``pairwise_sum`` of its ``loops_utils``: halves rounded down to a
    multiple of 8) of the ``n`` values ``leaf(lo, lo + n)``, over slices of at most
    :data:`_PAIRWISE_LEAF` values."""
    if n <= _PAIRWISE_LEAF:
        return float(leaf(lo, lo + n).sum())
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise(lo, n2, leaf) + _pairwise(lo + n2, n - n2, leaf)


def pairwise_sum_t2(n: int, fs: float) -> float:
    """``(t**2).sum()`` of ``t = (arange(n) - (n - 1) / 2) / fs``, bit for bit, in bounded
    memory (the denominator of the least-squares drift over ``n`` samples)."""

    def leaf(a: int, b: int) -> np.ndarray:
        return ((np.arange(a, b, dtype=float) - (n - 1) / 2.0) / fs) ** 2

    return _pairwise(0, n, leaf)


class MetricsAccumulator:
    """Every metric of :func:`sim.core.metrics.axis_metrics`, from chunks of ticks.

    Parameters
    ----------
    n_runs, n_ticks
        Runs of the batch and the ticks of the whole run (the drift's time axis is centred
        on them).
    control_hz, warmup_s, window_s, exposure_s
        As :func:`~sim.core.metrics.axis_metrics`.
    """

    def __init__(
        self, n_runs: int, n_ticks: int, control_hz: float, warmup_s: float, window_s: float, exposure_s: float
    ) -> None:
        fs = float(control_hz)
        self.fs = fs
        self.k0 = window_ticks(warmup_s, fs)
        self.m = max(2, window_ticks(window_s, fs))
        self.me = max(1, window_ticks(exposure_s, fs))
        self.n = max(0, n_ticks - self.k0)
        self.shape = (n_runs, 2)
        self.j = 0  # samples after the warm-up seen
        self._win = np.zeros((0, n_runs, 2))  # the open jitter window
        self._sq, self._peak = _SeqSum(), None
        self._drift = _SeqSum()
        self._lag = np.zeros((0, n_runs, 2))  # the last m samples
        self._rw = _Var()
        self._c = np.zeros((1, n_runs, 2))  # c[j - me + 1 .. j] of the cumulative sum (c[0] = 0)
        self._exp = _SeqSum()
        self._rate = _SeqSum()
        self._sig, self._ev = _Var(), _Var()

    def add(self, k0: int, los: np.ndarray, rate_true: np.ndarray, cmd: np.ndarray, gyro_err: np.ndarray) -> None:
        """The ticks ``k0 .. k0 + c - 1``: LOS error ``(c, runs, 2)`` rad, true rate ``(c, runs, 2)``,
        command ``(c, 2)``, gyro error ``(c, runs, 2)`` (rad/s), in tick order."""
        s = max(0, self.k0 - k0)
        if s >= los.shape[0]:
            return
        th = los[s:] * 1e6  # µrad
        c = th.shape[0]
        self._jitter(th)
        t = ((np.arange(self.j, self.j + c, dtype=float) - (self.n - 1) / 2.0) / self.fs).reshape(c, 1, 1)
        self._drift.add(th * t)
        self._random_walk(th)
        self._exposure(th)
        rerr = rate_true[s:] - cmd[s:, None, :]
        self._rate.add(rerr**2)
        self._sig.add(np.degrees(gyro_err[s:]))
        self._ev.add(np.degrees(rerr))
        self.j += c

    def _jitter(self, th: np.ndarray) -> None:
        buf = np.concatenate([self._win, th]) if self._win.shape[0] else th
        m = self.m
        nw = buf.shape[0] // m
        if nw:
            res = windowed_detrend(buf[: nw * m], m)
            self._sq.add((res**2).reshape((nw * m,) + buf.shape[1:]))
            pk = np.max(np.abs(res), axis=(0, 1))
            self._peak = pk if self._peak is None else np.maximum(self._peak, pk)
        self._win = buf[nw * m :].copy()

    def _random_walk(self, th: np.ndarray) -> None:
        buf = np.concatenate([self._lag, th]) if self._lag.shape[0] else th
        m = self.m
        if buf.shape[0] > m:
            self._rw.add(buf[m:] - buf[:-m])
        self._lag = buf[-m:].copy()

    def _exposure(self, th: np.ndarray) -> None:
        me, j, c = self.me, self.j, th.shape[0]
        cc = np.cumsum(np.concatenate([self._c[-1:], th]), axis=0)  # c[j], c[j+1 .. j+c]
        allc = np.concatenate([self._c, cc[1:]])  # c[base .. j + c]
        base = max(0, j + 1 - me)
        first = max(j, me - 1)
        if first < j + c:
            jj = np.arange(first, j + c)
            mov = (allc[jj + 1 - base] - allc[jj + 1 - me - base]) / me
            self._exp.add((th[jj - j] - mov) ** 2)
        self._c = allc[-me:].copy()

    def finish(self) -> dict[str, np.ndarray]:
        """The metrics, arrays ``(runs, 2)`` (the keys and units of ``axis_metrics``)."""
        sh = self.shape
        with np.errstate(divide="ignore", invalid="ignore"):
            jitter = np.sqrt(self._sq.mean(sh))
            peak = self._peak if self._peak is not None else np.full(sh, np.nan)
            if self._drift.value is not None and self.j == self.n:  # centred on the run's length
                drift = self._drift.value / pairwise_sum_t2(self.n, self.fs)
            else:  # a batch whose runs all ended early (none is reported)
                drift = np.full(sh, np.nan)
            rw = np.sqrt(self._rw.var(sh) / (self.m / self.fs))
            exp_j = np.sqrt(self._exp.mean(sh))
            rate_rms = np.degrees(np.sqrt(self._rate.mean(sh)))
            sig2 = self._sig.var(sh)
            ev2 = self._ev.var(sh)
            ratio = np.where(sig2 > 0, ev2 / sig2, np.nan)
        return {
            "jitter_rms_urad": jitter,
            "drift_urad_per_s": drift,
            "los_random_walk_urad_rts": rw,
            "peak_urad": peak,
            "exposure_jitter_rms_urad": exp_j,
            "rate_error_rms_dps": rate_rms,
            "rate_error_var_dps2": ev2,
            "gyro_noise_var_dps2": sig2,
            "rate_noise_ratio": ratio,
        }


class WelchAccumulator:
    """Welch PSD of the LOS error after the warm-up (as ``scipy.signal.welch(x, fs,
    nperseg=min(PSD_NPERSEG, n), axis=0, detrend="linear")``: Hann window, 50 % overlap,
    each segment's line removed), per run and axis, from chunks; to about 1e-15 relative."""

    def __init__(self, n_runs: int, n_ticks: int, control_hz: float, warmup_s: float) -> None:
        self.fs = float(control_hz)
        self.k0 = window_ticks(warmup_s, self.fs)
        self.n = max(0, n_ticks - self.k0)
        self.nperseg = min(PSD_NPERSEG, self.n)
        self.step = self.nperseg - self.nperseg // 2
        self._buf = np.zeros((0, n_runs, 2))
        self._sum: np.ndarray | None = None
        self.f: np.ndarray | None = None
        self.segments = 0

    def add(self, k0: int, los: np.ndarray) -> None:
        """LOS error ``(c, runs, 2)`` rad of the ticks ``k0 ..``."""
        s = max(0, self.k0 - k0)
        if s >= los.shape[0] or self.nperseg < 2:
            return
        buf = np.concatenate([self._buf, los[s:] * 1e6])
        if buf.shape[0] >= self.nperseg:
            k = (buf.shape[0] - self.nperseg) // self.step + 1
            block = buf[: self.nperseg + (k - 1) * self.step]
            f, p = signal.welch(block, fs=self.fs, nperseg=self.nperseg, axis=0, detrend="linear")
            self.f = f
            self._sum = p * k if self._sum is None else self._sum + p * k
            self.segments += k
            buf = buf[k * self.step :]
        self._buf = buf.copy()

    def finish(self) -> np.ndarray | None:
        """The PSD ``(n_freq, runs, 2)``, µrad²/Hz (None: not one segment)."""
        return None if self._sum is None else self._sum / self.segments
