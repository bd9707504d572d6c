"""Spectra of the prediction's inputs at the control ticks (``controllers.predict``).

One-sided, per Hz, ``0 < f < control_hz / 2``; ``var = integral S df``:

* gyro error at the ticks (:func:`gyro_noise_psd`): each component of
  ``models.gyro_signal.gyro_error`` on the gyro output grid ``f_o`` (white of two-sided
  density ``ND^2/2`` up to ``f_o / 2``, i.e. output variance ``ND^2 f_o / 2``; the held
  white of ``white_hold_s``, the AR(p) process and its white floor held from
  ``sample_hz`` and the Gauss-Markov bank of the bias instability, each a held process
  read at the output instants: held on the coarsest grid common to both, then aliased
  ``S_o(f) = sum_i S(f + i f_o)``; the rate random walk), times the gyro's low-pass
  discretised at ``f_o``, then decimated or held to the control rate (a hold of ``H``
  ticks multiplies by ``|sum_{i<H} z^-i|^2 / H^2``, averaged over the hold phase), plus
  the output quantisation as white noise of variance ``q^2/12``.  None of it depends on
  the physics rate;
* base rate and linear vibration (:func:`base_psd`): the scenario's PSD tables
  (``models.disturbance``), the velocity spectrum of a vibration being
  ``g^2 S_a / (2 pi f)^2``; base sines are lines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from models import noise
from models.disturbance import STANDARD_GRAVITY, DisturbanceConfig
from models.disturbance_psd import rate_psd_at
from models.gyro import ARNoise, GyroConfig, IEEENoise, resolve_gyro
from models.gyro_signal import flicker_hold

__all__ = ["BaseSpectra", "base_psd", "dirichlet2", "freq_grid", "gyro_noise_psd"]

_DEG = math.pi / 180.0
_DPH = _DEG / 3600.0
_RRW = _DEG / 3600.0 / 60.0


# ----------------------------------------------------------------------------- grid


def freq_grid(control_hz: float, n: int = 12000, f_lo: float = 1e-10) -> np.ndarray:
    """Log-spaced one-sided frequency grid from ``f_lo`` to just below Nyquist, Hz.

    Fine enough (0.2 % steps: the metrics change by < 0.01 % from 6000 to 48000 points)
    for the narrow features of the loop and of the AR model, and low enough for the
    slowest Gauss-Markov corner of the bias instability (1e-6 Hz).
    """
    return np.geomspace(f_lo, 0.5 * control_hz * (1 - 1e-9), n)


# ---------------------------------------------------------------------- gyro spectra


def dirichlet2(x: np.ndarray, h: int) -> np.ndarray:
    """``|sum_{i<h} exp(-j i x)|^2`` (``x`` in rad per sample)."""
    if h <= 1:
        return np.ones_like(x)
    s = np.sin(0.5 * x)
    num = np.sin(0.5 * h * x)
    small = np.abs(s) < 1e-12
    out = np.where(small, float(h * h), (num / np.where(small, 1.0, s)) ** 2)
    return out


def _ratio(a: float, b: float) -> int:
    r = a / b
    n = round(r)
    if n < 1 or abs(r - n) > 1e-9 * max(1.0, r):
        raise ValueError(f"{a:g} / {b:g} is not a whole number")
    return int(n)


def _fine(fo: float, block_hz: float) -> tuple[int, int]:
    """The coarsest grid holding both the output instants and the blocks of a process held
    at ``block_hz``: ``(k, h)`` with grid rate ``k fo`` = ``h block_hz``, ``k`` the least."""
    fr = Fraction(block_hz / fo).limit_denominator(1_000_000)
    return fr.numerator, fr.denominator  # k fo = h block_hz  <=>  block_hz / fo = k / h


def _output_psd(cfg: GyroConfig, fo: float, f: np.ndarray) -> dict[str, np.ndarray]:
    """Two-sided PSD of each random component of the record at the output rate ``fo``
    (``models.gyro_signal.gyro_error``, Notes, steps 1-2), per Hz, at ``f`` (any ``f``: the
    spectrum of a sequence at ``fo`` is periodic in ``fo``)."""
    comps: dict[str, np.ndarray] = {}

    def add(name: str, s2: np.ndarray) -> None:
        comps[name] = comps.get(name, 0.0) + s2

    def held_at_output(s_block, block_hz: float) -> np.ndarray:
        # a process at block_hz, held, read at the output instants: held on the fine
        # grid k fo (h fine samples per block), then decimated by k (alias sum)
        k, h = _fine(fo, block_hz)
        fg = k * fo
        fa = f[None, :] + fo * np.arange(k)[:, None]
        return np.sum(s_block(fa) * dirichlet2(2 * math.pi * fa / fg, h) / h**2, axis=0)

    x = 2 * math.pi * f / fo  # rad per output sample
    zinv = np.exp(-1j * x)
    nz = cfg.noise
    if isinstance(nz, IEEENoise):
        nd = nz.noise_density_dps_rthz * _DEG
        if nd > 0:
            if cfg.white_hold_s is None:
                add("gyro_white", np.full_like(x, nd * nd / 2.0))
            else:
                h = cfg.white_hold_s  # blocks of variance ND^2 / (2 h) at 1 / h: PSD ND^2 / 2
                add("gyro_white", held_at_output(lambda fa: np.full_like(fa, nd * nd / 2.0), 1.0 / h))
        b = nz.bias_instability_dph * _DPH
        if b > 0:
            var = b * b / math.pi * noise._LN_STEP
            fb = fo / flicker_hold(fo)
            phi = np.exp(-2 * math.pi * noise.FLICKER_CORNERS_HZ / fb)

            def s_flicker(fa: np.ndarray) -> np.ndarray:
                z = np.exp(-2j * math.pi * fa / fb)
                return sum((1 - p * p) * var / np.abs(1 - p * z) ** 2 for p in phi) / fb

            add("bias_instability", held_at_output(s_flicker, fb))
        k = nz.rate_random_walk_dph_rth * _RRW
        if k > 0:
            add("rate_random_walk", k * k / (fo * fo * np.abs(1 - zinv) ** 2))
    elif isinstance(nz, ARNoise):
        fs = nz.sample_hz
        if nz.driving_std_dps > 0:
            a = np.asarray(nz.coefficients, float)
            sw2 = (nz.driving_std_dps * _DEG) ** 2

            def s_ar(fa: np.ndarray) -> np.ndarray:
                za = np.exp(-1j * 2 * math.pi * fa[..., None] / fs * np.arange(1, a.size + 1))
                return sw2 / fs / np.abs(1 - za @ a) ** 2

            add("gyro_ar", held_at_output(s_ar, fs))
        if nz.white_floor_std_dps > 0:
            s2 = (nz.white_floor_std_dps * _DEG) ** 2 / fs
            add("gyro_white", held_at_output(lambda fa: np.full_like(fa, s2), fs))
    if cfg.bandwidth_hz is not None:
        bb, aa = noise.lowpass2(cfg.bandwidth_hz, cfg.bandwidth_damping, fo, "zoh")
        lp = np.abs(np.polyval(bb[::-1], zinv) / np.polyval(aa[::-1], zinv)) ** 2
        comps = {name: s2 * lp for name, s2 in comps.items()}
    return comps


def gyro_noise_psd(gyro: GyroConfig, physics_hz: float, control_hz: float, f: np.ndarray) -> dict[str, np.ndarray]:
    """One-sided PSD of each component of the gyro error at the control ticks, (rad/s)²/Hz.

    Keys are those of :data:`SOURCES` that the gyro has (``gyro_white`` includes the AR
    model's white floor; ``quantization`` is ``q^2/12`` white).  The sequence is the one
    :func:`models.gyro_signal.gyro_error` returns, less its constant bias and its start-up
    calibration (a constant); see the module docstring for the steps.  ``physics_hz`` is
    only checked (the output rate divides it): the record does not depend on it.
    """
    cfg = resolve_gyro(gyro)
    fp, fc = float(physics_hz), float(control_hz)
    fo = float(cfg.output_hz or fc)
    _ratio(fp, fo)
    f = np.asarray(f, float)
    if fo > fc:  # the ticks read every d-th output sample: alias sum over f + i fc
        d = _ratio(fo, fc)
        parts = [_output_psd(cfg, fo, f + i * fc) for i in range(d)]
        s_o = {name: sum(p[name] for p in parts) for name in parts[0]}
    else:
        s_o = _output_psd(cfg, fo, f)
        if fo < fc:  # each output sample held for hh ticks
            hh = _ratio(fc, fo)
            s_o = {name: s2 * dirichlet2(2 * math.pi * f / fc, hh) / hh**2 for name, s2 in s_o.items()}
    out = {name: 2.0 * s2 for name, s2 in s_o.items()}
    if cfg.quantization_dps > 0:
        q = cfg.quantization_dps * _DEG
        out["quantization"] = np.full(f.shape, 2.0 * q * q / 12.0 / fc)
    return out


# ---------------------------------------------------------------------- base spectra


@dataclass
class BaseSpectra:
    """One-sided spectra of the base motion at the ticks, and its lines.

    ``rate`` ``(3, nf)`` in (rad/s)²/Hz about vehicle x, y, z; ``vel`` ``(3, nf)`` in
    (m/s)²/Hz; ``lines``: ``(vehicle axis, f_hz, amplitude rad/s, phase rad)``.
    """

    rate: np.ndarray
    vel: np.ndarray
    lines: list[tuple[int, float, float, float]] = field(default_factory=list)


def base_psd(dist: DisturbanceConfig, control_hz: float, f: np.ndarray) -> BaseSpectra:
    """Spectra of the scenario's base motion (``models.disturbance``) on grid ``f``."""
    f = np.asarray(f, float)
    nyq = control_hz / 2
    rate = np.zeros((3, f.size))
    vel = np.zeros((3, f.size))
    axes = ("roll", "pitch", "yaw")
    for c in dist.base_rate.random:
        rate[axes.index(c.axis)] += rate_psd_at(c, f) * _DEG**2 * (f < nyq)
    for c in dist.linear_vibration.random:
        s = rate_psd_at(c, f) * STANDARD_GRAVITY**2
        vel["xyz".index(c.axis)] += np.where(f > 0, s / (2 * math.pi * np.maximum(f, 1e-300)) ** 2, 0.0) * (f < nyq)
    lines = [
        (axes.index(s.axis), float(s.frequency_hz), float(s.amplitude_dps * _DEG), float(math.radians(s.phase_deg)))
        for s in dist.base_rate.sines
    ]
    return BaseSpectra(rate, vel, lines)
