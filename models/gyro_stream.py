"""The gyro error of :func:`models.gyro_signal.gyro_error`, chunk by chunk, bit for bit.

:class:`GyroErrorStream` hands out the error seen at the next ``c`` control ticks.  What it
holds does not grow with the run: per run and axis, the part of the output-grid record
before ``t = 0`` (latency, start-up calibration, low-pass warm-up; generated whole, as
:func:`~models.gyro_signal.gyro_error` does), then, for ``m >= 0``, the state of every
component, carried from chunk to chunk:

* white noise: the position of its forward stream (a draw per output sample);
* held white noise and the AR model's white floor: the forward stream and the last block;
* bias instability: the state of each Gauss-Markov corner (``lfilter``'s ``zi``, stepped
  by a compiled loop doing ``lfilter``'s two roundings per sample), the forward stream and
  the last flicker block;
* rate random walk: its last value (the running sum continues in the same order);
* AR(p): the filter state and the last sample;
* the bandwidth low-pass: its ``zi``.

Each is the recursion :mod:`models.noise` runs over the whole record, resumed where the
previous chunk stopped: the draws of a ``numpy.random.Generator`` split into pieces are the
draws of one call, ``scipy.signal.lfilter`` resumed from ``zf`` is the filter of the whole,
and a running sum resumed from its last value adds in the same order.  The output samples
then get the bias and the calibration offset (computed once, from the samples before
``t = 0``) and are read at the ticks (``m(k) = floor((k / control_hz - latency_s) *
output_hz)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba as nb
import numpy as np
from scipy import signal

from models import noise
from models.gyro import AXES, ARNoise, GyroConfig, IEEENoise, resolve_gyro
from models.gyro_signal import (
    _DEG,
    _DPH,
    _RRW,
    _fraction,
    _output_noise,
    flicker_hold,
    record_plan,
)
from models.rng import stream

__all__ = ["GyroErrorStream"]


class _Held:
    """Values of blocks ``b >= 0`` drawn in order from a forward stream, the last one kept."""

    def __init__(self, fwd: np.random.Generator, std: float) -> None:
        self.fwd, self.std = fwd, std
        self.drawn = 0
        self.last = np.zeros(1)

    def values(self, b: np.ndarray) -> np.ndarray:
        """``N(0, 1)`` draws of the blocks ``b`` (non-decreasing, ``b[0] >= drawn - 1``), times ``std``."""
        new = self.fwd.standard_normal(max(0, int(b[-1]) + 1 - self.drawn))
        vals = np.concatenate((self.last, new))  # blocks drawn - 1 .. b[-1]
        out = vals[b - (self.drawn - 1)] * self.std
        self.drawn += new.size
        self.last = vals[-1:]
        return out


@nb.njit(cache=True)
def _bank(w: np.ndarray, phi: np.ndarray, z: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """The corners' first-order recursions ``y = w + z; z = phi y`` (``lfilter([1], [1, -phi])``
    in its transposed direct form: the same two roundings), summed over the corners in order;
    ``z`` is updated in place."""
    nb_, nc = w.shape
    out = np.empty(nb_)
    for k in range(nb_):
        acc = 0.0
        for i in range(nc):
            y = w[k, i] + z[i]
            z[i] = phi[i] * y
            acc += y
        out[k] = acc
    return out


class _Flicker:
    """The forward part of :func:`models.noise.flicker` (blocks ``0, 1, ...``), resumable."""

    def __init__(self, b: float, dt: float, init: np.random.Generator, fwd: np.random.Generator) -> None:
        nc = noise.FLICKER_CORNERS_HZ.size
        s = np.sqrt(b**2 / np.pi * noise._LN_STEP)
        self.phi = np.exp(-2.0 * np.pi * noise.FLICKER_CORNERS_HZ * dt)
        self.gain = np.sqrt(1.0 - self.phi**2) * s
        x0 = init.standard_normal(nc) * s
        self.z = self.phi * x0  # each corner's lfilter state, zi = [phi x0]
        self.fwd, self.nc = fwd, nc

    def blocks(self, nb: int) -> np.ndarray:
        w_f = self.fwd.standard_normal((nb, self.nc)) * self.gain
        return _bank(np.ascontiguousarray(w_f), self.phi, self.z)


class _AR:
    """The forward part of :func:`models.noise.ar_process` (samples ``0, 1, ...``), resumable."""

    def __init__(self, coefficients, driving_std: float, init: np.random.Generator, fwd: np.random.Generator) -> None:
        a = np.asarray(coefficients, dtype=float)
        p = a.size
        self.den = np.concatenate(([1.0], -a))
        cov = noise.ar_stationary_cov(a, driving_std)
        chol = np.linalg.cholesky(cov) if driving_std > 0 else np.zeros((p, p))
        state = chol @ init.standard_normal(p)
        self.zi = signal.lfiltic([1.0], self.den, y=state)
        self.fwd, self.std = fwd, driving_std

    def samples(self, n: int) -> np.ndarray:
        w_f = self.fwd.standard_normal(n) * self.std
        pos, self.zi = signal.lfilter([1.0], self.den, w_f, zi=self.zi)
        return pos


class _Blocks:
    """Samples of a block process at blocks ``b >= 0`` (``gen(n)`` makes the next ``n``), the last kept."""

    def __init__(self, gen) -> None:
        self.gen = gen
        self.made = 0
        self.last = np.zeros(1)

    def at(self, b: np.ndarray) -> np.ndarray:
        need = int(b[-1]) + 1 - self.made
        new = self.gen(need) if need > 0 else np.zeros(0)  # (lfilter of nothing would reset its zi)
        vals = np.concatenate((self.last, new))
        out = vals[b - (self.made - 1)]
        self.made += new.size
        self.last = vals[-1:]
        return out


class _AxisRecord:
    """The output-grid record of one run and axis, ``m = 0, 1, ...`` in pieces, low-passed."""

    def __init__(self, cfg: GyroConfig, seed: int, axis: str, fo: float, lp) -> None:
        nz = cfg.noise
        dt = 1.0 / fo

        def s(part: str, suffix: str = "") -> np.random.Generator:
            return stream(seed, f"gyro.{part}.{axis}{suffix}")

        self.parts: list = []  # callables m (array of m >= 0, consecutive) -> values, in the order summed
        if isinstance(nz, IEEENoise):
            nd = nz.noise_density_dps_rthz * _DEG
            if nd > 0.0:
                if cfg.white_hold_s is None:
                    fwd, std = s("white"), nd * math.sqrt(fo / 2.0)
                    self.parts.append(lambda m, fwd=fwd, std=std: fwd.standard_normal(m.size) * std)
                else:
                    per = _fraction(1.0 / (cfg.white_hold_s * fo), "output period / white_hold_s")
                    h = _Held(s("white"), nd / math.sqrt(2.0 * cfg.white_hold_s))
                    self.parts.append(lambda m, h=h, per=per: h.values(_blocks_of(m, per)))
            b = nz.bias_instability_dph * _DPH
            if b > 0.0:
                hold = flicker_hold(fo)
                fl = _Blocks(_Flicker(b, dt * hold, s("bias_instability", ".init"), s("bias_instability")).blocks)
                self.parts.append(lambda m, fl=fl, hold=hold: fl.at(m // hold))
            k = nz.rate_random_walk_dph_rth * _RRW
            if k > 0.0:
                self.parts.append(_Walk(s("rate_random_walk"), k * math.sqrt(dt)))
        elif isinstance(nz, ARNoise):
            per = _fraction(nz.sample_hz / fo, "noise.sample_hz / output rate")
            if nz.driving_std_dps > 0.0:
                ar = _Blocks(_AR(nz.coefficients, nz.driving_std_dps * _DEG, s("ar", ".init"), s("ar")).samples)
                self.parts.append(lambda m, ar=ar, per=per: ar.at(_blocks_of(m, per)))
            if nz.white_floor_std_dps > 0.0:
                h = _Held(s("ar_floor"), nz.white_floor_std_dps * _DEG)
                self.parts.append(lambda m, h=h, per=per: h.values(_blocks_of(m, per)))
        self.lp = lp
        self.zf = None
        self.m = 0

    def start(self, zf) -> None:
        """The low-pass state after the samples before ``t = 0``."""
        self.zf = zf

    def next(self, n: int) -> np.ndarray:
        """Samples ``m .. m + n - 1`` of the (low-passed) record."""
        if n == 0:
            return np.zeros(0)
        m = np.arange(self.m, self.m + n, dtype=np.int64)
        out = np.zeros(n)
        for part in self.parts:
            out += part(m)
        self.m += n
        if self.lp is not None:
            out, self.zf = signal.lfilter(self.lp[0], self.lp[1], out, zi=self.zf)
        return out


def _blocks_of(m: np.ndarray, per) -> np.ndarray:
    return (m * per.numerator) // per.denominator


class _Walk:
    """Rate random walk at ``m >= 0`` (:func:`models.noise.random_walk`: 0 at ``m = 0``)."""

    def __init__(self, fwd: np.random.Generator, step_std: float) -> None:
        self.fwd, self.step = fwd, step_std
        self.last: float | None = None

    def __call__(self, m: np.ndarray) -> np.ndarray:
        n = m.size
        if self.last is None:  # m = 0 is 0; the sum starts with the first step
            out = np.zeros(n)
            if n > 1:
                out[1:] = np.cumsum(self.fwd.standard_normal(n - 1) * self.step)
        else:
            out = np.cumsum(np.concatenate(([self.last], self.fwd.standard_normal(n) * self.step)))[1:]
        self.last = float(out[-1])
        return out


class GyroErrorStream:
    """The additive gyro error of a batch, ``(c, n_runs, 2)`` rad/s per :meth:`next`, in tick order.

    Parameters are those of :func:`models.gyro_signal.gyro_error`, whose ``[k0:k0 + c]``
    rows :meth:`next` returns, bit for bit.
    """

    def __init__(
        self, cfg: GyroConfig, seeds: Sequence[int], n_ticks: int, physics_hz: float, control_hz: float
    ) -> None:
        cfg = resolve_gyro(cfg)
        pl = record_plan(cfg, max(n_ticks, 1), physics_hz, control_hz)
        self.plan = pl
        self.n_runs = len(seeds)
        self.k = 0
        self.n_ticks = n_ticks
        # per run and axis: the record's generator, the calibrated samples m_lo .. -1, the offset
        self._rec: list[list[_AxisRecord]] = []
        self._neg: list[list[np.ndarray]] = []
        self._off: list[list[float]] = []
        self._tail: list[list[np.ndarray]] = []  # the last forward sample made (a tick may see it again)
        n_neg_used = -pl.m_lo if pl.m_lo < 0 else 0
        for seed in seeds:
            recs, negs, offs, tails = [], [], [], []
            for ax, axis in enumerate(AXES):
                e = _output_noise(cfg, int(seed), axis, pl.n_neg, 0, pl.fo) if pl.n_neg else np.zeros(0)
                zf = np.zeros(2) if pl.lp is not None else None
                if pl.lp is not None:
                    e, zf = signal.lfilter(pl.lp[0], pl.lp[1], e, zi=zf)
                g = e[pl.n_neg - n_neg_used :] + pl.bias[ax]  # m = m_lo .. -1
                off = 0.0
                if pl.n_cal:
                    cal = g[n_neg_used - pl.n_cal :].mean()
                    g = g - cal
                    off = cal
                r = _AxisRecord(cfg, int(seed), axis, pl.fo, pl.lp)
                r.start(zf)
                recs.append(r)
                negs.append(g)
                offs.append(off)
                tails.append(np.zeros(0))
            self._rec.append(recs)
            self._neg.append(negs)
            self._off.append(offs)
            self._tail.append(tails)

    def next(self, c: int) -> np.ndarray:
        """The error at the next ``c`` ticks, ``(c, n_runs, 2)``."""
        out = np.zeros((c, self.n_runs, 2))
        if c == 0 or self.n_runs == 0:
            return out
        pl = self.plan
        m = pl.m_tick(self.k, self.k + c)
        self.k += c
        m_max = int(m[-1])
        neg = m < 0
        for r in range(self.n_runs):
            for ax in range(2):
                rec = self._rec[r][ax]
                if neg.any():
                    out[neg, r, ax] = self._neg[r][ax][m[neg] - pl.m_lo]
                if m_max < 0:
                    continue
                # forward samples rec.m - len(tail) .. m_max (the tail: those made before)
                tail = self._tail[r][ax]
                new = rec.next(max(0, m_max + 1 - rec.m))
                g = np.concatenate((tail, (new + pl.bias[ax]) - self._off[r][ax] if pl.n_cal else new + pl.bias[ax]))
                first = rec.m - g.size  # the m of g[0]
                pos = ~neg
                out[pos, r, ax] = g[m[pos] - first]
                self._tail[r][ax] = g[-1:]
        return out
