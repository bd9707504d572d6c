"""Spectra of the prediction's inputs at the control ticks (``controllers.predict``).

One-sided, per Hz, ``0 < f < control_hz / 2``; ``var = integral S df``:

* gyro error at the ticks (:func:`gyro_noise_psd`): each component of ``models.gyro`` at
  the physics rate (white of two-sided density ``ND^2/2``, the held white of
  ``white_hold_s``, the AR(p) process and its white floor held from ``sample_hz``, the
  Gauss-Markov bank of the bias instability, the rate random walk), times the gyro's
  low-pass at the physics rate, aliased by sampling at the gyro output rate
  (``S_o(f) = sum_i S(f + i f_o)``), then decimated or held to the control rate (a hold
  of ``H`` ticks multiplies by ``|sum_{i<H} z^-i|^2 / H^2``, averaged over the hold
  phase), plus the output quantisation as white noise of variance ``q^2/12``;
* base rate and linear vibration (:func:`base_psd`): the scenario's PSD tables
  (``models.disturbance``), the velocity spectrum of a vibration being
  ``g^2 S_a / (2 pi f)^2``; base sines are lines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from models import noise
from models.disturbance import STANDARD_GRAVITY, DisturbanceConfig
from models.disturbance_psd import rate_psd_at
from models.gyro import ARNoise, GyroConfig, IEEENoise, resolve_gyro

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


def gyro_noise_psd(gyro: GyroConfig, physics_hz: float, control_hz: float, f: np.ndarray) -> dict[str, np.ndarray]:
    """One-sided PSD of each component of the gyro error at the control ticks, (rad/s)²/Hz.

    Keys are those of :data:`SOURCES` that the gyro has (``gyro_white`` includes the AR
    model's white floor; ``quantization`` is ``q^2/12`` white).  The sequence is the one
    :func:`models.gyro.gyro_error` returns, less its constant bias and its start-up
    calibration (a constant); see the module docstring for the steps.
    """
    cfg = resolve_gyro(gyro)
    fp, fc = float(physics_hz), float(control_hz)
    fo = float(cfg.output_hz or fc)
    dec = _ratio(fp, fo)
    f = np.asarray(f, float)
    # evaluate physics-rate two-sided spectra at the aliases f + i fo (i < dec)
    fa = f[None, :] + fo * np.arange(dec)[:, None]
    xp = 2 * math.pi * fa / fp  # rad per physics sample
    zinv = np.exp(-1j * xp)
    lp = np.ones_like(xp)
    if cfg.bandwidth_hz is not None:
        bb, aa = noise.lowpass2(cfg.bandwidth_hz, cfg.bandwidth_damping, fp, "zoh")
        lp = np.abs(np.polyval(bb[::-1], zinv) / np.polyval(aa[::-1], zinv)) ** 2
    comps: dict[str, np.ndarray] = {}

    def add(name: str, s2: np.ndarray) -> None:
        comps[name] = comps.get(name, 0.0) + s2

    nz = cfg.noise
    dt = 1.0 / fp
    if isinstance(nz, IEEENoise):
        nd = nz.noise_density_dps_rthz * _DEG
        if nd > 0:
            if cfg.white_hold_s is None:
                add("gyro_white", np.full_like(xp, nd * nd / 2.0))
            else:
                h = _ratio(cfg.white_hold_s, dt)
                std2 = nd * nd / (2.0 * cfg.white_hold_s)
                add("gyro_white", std2 * dirichlet2(xp, h) / (h * fp))
        b = nz.bias_instability_dph * _DPH
        if b > 0:
            var = b * b / math.pi * noise._LN_STEP
            phi = np.exp(-2 * math.pi * noise.FLICKER_CORNERS_HZ * dt)
            tot = np.zeros_like(xp)
            for ph in phi:
                tot += (1 - ph * ph) * var / np.abs(1 - ph * zinv) ** 2
            add("bias_instability", tot / fp)
        k = nz.rate_random_walk_dph_rth * _RRW
        if k > 0:
            add("rate_random_walk", k * k * dt / (fp * np.abs(1 - zinv) ** 2))
    elif isinstance(nz, ARNoise):
        hold = _ratio(fp, nz.sample_hz)
        held = dirichlet2(xp, hold) / hold**2
        if nz.driving_std_dps > 0:
            a = np.asarray(nz.coefficients, float)
            za = np.exp(-1j * 2 * math.pi * fa[..., None] / nz.sample_hz * np.arange(1, a.size + 1))
            s_ar = (nz.driving_std_dps * _DEG) ** 2 / nz.sample_hz / np.abs(1 - za @ a) ** 2
            add("gyro_ar", s_ar * held)
        if nz.white_floor_std_dps > 0:
            add("gyro_white", (nz.white_floor_std_dps * _DEG) ** 2 / nz.sample_hz * held)
    out: dict[str, np.ndarray] = {}
    for name, s2 in comps.items():
        s_o = np.sum(s2 * lp, axis=0)  # two-sided at the gyro output rate
        if fo > fc:
            d2 = _ratio(fo, fc)
            # a second alias sum over f + i fc; recompute at those frequencies
            s_o = sum(_at(cfg, name, fp, fo, f + i * fc, physics=True) for i in range(d2))
        elif fo < fc:
            hh = _ratio(fc, fo)
            s_o = s_o * dirichlet2(2 * math.pi * f / fc, hh) / hh**2
        out[name] = 2.0 * s_o
    if cfg.quantization_dps > 0:
        q = cfg.quantization_dps * _DEG
        out["quantization"] = np.full(f.shape, 2.0 * q * q / 12.0 / fc)
    return out


def _at(cfg: GyroConfig, name: str, fp: float, fo: float, f: np.ndarray, physics: bool) -> np.ndarray:
    """Two-sided spectrum of component ``name`` at the gyro output rate ``fo``, at ``f``."""
    tmp = cfg.model_copy(update={"output_hz": fo, "quantization_dps": 0.0})
    return 0.5 * gyro_noise_psd(tmp, fp, fo, f)[name]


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
