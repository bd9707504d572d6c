"""Predicted LOS metrics from the linear loop: the seed's eq. 4-13 done right.

The seed (§2) writes the output variance as ``integral |G(j w)|^2 phi(w) dw`` with a
continuous ``G`` and white noise.  Here every piece is the sampled one that the simulator
runs (``controllers.linear_loop.loop_system``): the input spectra are those of the
sequences the loop sees at its ticks, the transfer functions are the exact ZOH/latency
closed loop at the ticks, and every metric of ``sim.core.metrics`` is a linear functional of
the LOS angle whose expected square is ``integral S(f) W(f) df`` with the metric's own
weighting ``W``.

Spectra (one-sided, per Hz, ``0 < f < control_hz / 2``; ``var = integral S df``):

* gyro error at the ticks (:func:`gyro_noise_psd`): each component of ``models.gyro`` at
  the physics rate (white of two-sided density ``ND^2/2``, the held white of
  ``white_hold_s``, the AR(p) process and its white floor held from ``sample_hz``, the
  Gauss-Markov bank of the bias instability, the rate random walk), times the gyro's
  low-pass at the physics rate, aliased by sampling at the gyro output rate
  (``S_o(f) = sum_i S(f + i f_o)``), then decimated or held to the control rate (a hold
  of ``H`` ticks multiplies by ``|sum_{i<H} z^-i|^2 / H^2``, averaged over the hold
  phase), plus the output quantisation as white noise of variance ``q^2/12``;
* base rate and linear vibration: the scenario's PSD tables (``models.disturbance``),
  the velocity spectrum of a vibration being ``g^2 S_a / (2 pi f)^2``; base sines are
  lines.

Metric weightings, on the LOS increment ``d_k = theta_k - theta_{k-1}`` (so the random
walk of the angle never appears as a divergent ``1/w^2``):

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
subtracted) adds a constant ``-B_c(w)`` per spectral line: kept for the rate error and the
drift, whose weightings see DC; the others remove it (line, mean, increments).

Coulomb friction is linearised by the random-input describing function (Booton): the
equivalent viscous gain ``b_eq = F_c sqrt(2/pi) / sigma_v`` for a Gaussian relative rate
of RMS ``sigma_v`` (iterated with the loop), plus the residual torque, uncorrelated with
the rate, of autocovariance ``F_c^2 (2/pi) (arcsin rho - rho)``.  Stick-slip is not in it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from controllers.isolation import base_couplings
from controllers.linear_loop import BaseCouplingData, LoopSystem, freq_resp_batch, loop_system
from models import noise
from models.disturbance import STANDARD_GRAVITY, DisturbanceConfig
from models.disturbance_psd import rate_psd_at
from models.gyro import ARNoise, GyroConfig, IEEENoise, resolve_gyro

__all__ = [
    "SOURCES",
    "MetricSetup",
    "AxisPrediction",
    "Prediction",
    "freq_grid",
    "gyro_noise_psd",
    "base_psd",
    "jitter_weight",
    "exposure_weight",
    "random_walk_weight",
    "drift_weight",
    "predict",
    "predict_built",
]

_DEG = math.pi / 180.0
_DPH = _DEG / 3600.0
_RRW = _DEG / 3600.0 / 60.0

#: Sources of the jitter budget, in table order.
SOURCES = (
    "gyro_white",
    "gyro_ar",
    "bias_instability",
    "rate_random_walk",
    "quantization",
    "base_rate",
    "base_sines",
    "linear_vibration",
    "friction",
)
#: Metrics predicted, in ``sim.core.metrics`` units; ``drift_rms_urad_per_s`` is the RMS over
#: seeds of ``drift_urad_per_s`` (whose mean is zero).
METRICS = (
    "jitter_rms_urad",
    "exposure_jitter_rms_urad",
    "los_random_walk_urad_rts",
    "drift_rms_urad_per_s",
    "rate_error_rms_dps",
    "rate_error_var_dps2",
    "gyro_noise_var_dps2",
    "rate_noise_ratio",
)


# ----------------------------------------------------------------------------- grid


def freq_grid(control_hz: float, n: int = 12000, f_lo: float = 1e-10) -> np.ndarray:
    """Log-spaced one-sided frequency grid from ``f_lo`` to just below Nyquist, Hz.

    Fine enough (0.2 % steps: the metrics change by < 0.01 % from 6000 to 48000 points)
    for the narrow features of the loop and of the AR model, and low enough for the
    slowest Gauss-Markov corner of the bias instability (1e-6 Hz).
    """
    return np.geomspace(f_lo, 0.5 * control_hz * (1 - 1e-9), n)


def _trap(y: np.ndarray, f: np.ndarray) -> float:
    return float(np.trapezoid(y, f))


# ---------------------------------------------------------------------- gyro spectra


def _dirichlet2(x: np.ndarray, h: int) -> np.ndarray:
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
                add("gyro_white", std2 * _dirichlet2(xp, h) / (h * fp))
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
        held = _dirichlet2(xp, hold) / hold**2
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
            s_o = s_o * _dirichlet2(2 * math.pi * f / fc, hh) / hh**2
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


# -------------------------------------------------------------------- metric weights


def _series_wtheta(x: np.ndarray, m: int, order: int = 9) -> np.ndarray:
    """``||(I-P) e||^2 / m`` by the Taylor series of ``e_j = exp(i x t_j)`` (small ``m x``)."""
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
    gram = vs @ vs.T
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


def exposure_weight(f: np.ndarray, control_hz: float, n_e: int) -> np.ndarray:
    """``W_E(f)``: the exposure residual (error minus its trailing mean over ``n_e``
    samples) as an FIR on the increments, ``(1/n_e) sum_{l<n_e-1} (n_e-1-l) z^-l``."""
    x = 2 * math.pi * np.asarray(f, float) / control_hz
    if n_e <= 1:
        return np.zeros_like(x)
    l_ = np.arange(n_e - 1)
    g = (n_e - 1 - l_) / n_e
    h = np.exp(-1j * np.multiply.outer(x, l_)) @ g
    return np.abs(h) ** 2


def random_walk_weight(f: np.ndarray, control_hz: float, m: int) -> np.ndarray:
    """``|sum_{l<m} z^-l|^2 / tau`` with ``tau = m / control_hz`` (per s)."""
    x = 2 * math.pi * np.asarray(f, float) / control_hz
    return _dirichlet2(x, m) / (m / control_hz)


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


def _mean_phasor(f: np.ndarray, t0: float, t1: float) -> np.ndarray:
    w = 2 * math.pi * np.asarray(f, float)
    return np.exp(1j * w * 0.5 * (t0 + t1)) * np.sinc(w * (t1 - t0) / (2 * math.pi))


def _calib_phasor(f: np.ndarray, n_c: int, fo: float) -> np.ndarray:
    """``B_c``: the mean of ``exp(j w t)`` over the ``n_c`` gyro samples before ``t = 0``."""
    if n_c <= 0:
        return np.zeros(np.shape(f), complex)
    x = 2 * math.pi * np.asarray(f, float) / fo
    s = np.sin(0.5 * x)
    small = np.abs(s) < 1e-14
    ratio = np.where(small, 1.0, np.sin(0.5 * n_c * x) / (n_c * np.where(small, 1.0, s)))
    return np.exp(-1j * x * (n_c + 1) / 2) * ratio


# ------------------------------------------------------------------------ prediction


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
        return max(2, int(round(self.window_s * self.control_hz)))

    @property
    def n_e(self) -> int:
        return max(1, int(round(self.exposure_s * self.control_hz)))

    @property
    def t0(self) -> float:
        return int(round(self.warmup_s * self.control_hz)) / self.control_hz

    @property
    def t1(self) -> float:
        return int(round(self.duration_s * self.control_hz)) / self.control_hz


@dataclass
class AxisPrediction:
    """Prediction for one axis.

    ``metrics``: the totals (``sim.core.metrics`` names and units, :data:`METRICS`).
    ``budget``: per source, the *variance* contributions of the jitter, exposure jitter,
    random walk and rate error (µrad², µrad²/s, (deg/s)²); the totals are their sums.
    ``cum_f_hz``, ``cum_jitter_urad2``, ``cum_exposure_urad2``: cumulative weighted PSD of
    the LOS error (all sources), ending at the squared totals.
    """

    metrics: dict[str, float]
    budget: dict[str, dict[str, float]]
    cum_f_hz: np.ndarray
    cum_jitter_urad2: np.ndarray
    cum_exposure_urad2: np.ndarray
    coulomb_equiv_viscous: float = 0.0
    rel_rate_rms_dps: float = float("nan")
    notes: list[str] = field(default_factory=list)


@dataclass
class Prediction:
    """Predictions of both axes, or why the model does not apply (``applies`` false)."""

    applies: bool
    reasons: list[str]
    axes: dict[str, AxisPrediction]
    approximate: list[str] = field(default_factory=list)


def _inapplicable(cfg_denoiser_lti: bool, scn, loops: dict | None = None) -> list[str]:
    why = []
    if not cfg_denoiser_lti:
        why.append(f"denoiser '{scn.denoiser.name}' is not LTI")
    if scn.command.steps or scn.command.sines:
        why.append("a rate command is given (the prediction is for stabilisation, command 0)")
    if scn.disturbance.base_rate.profile_csv is not None:
        why.append("a base-rate CSV profile is not a stationary spectrum")
    if scn.gimbal.model_file:
        why.append("a user MJCF model is not described by the scenario's plant data")
    return why


def predict_built(built, *, grid: np.ndarray | None = None, with_friction: bool = True) -> Prediction:
    """Predictions for a built scenario (``sim.core.runner.Resolved``)."""
    from filters.base import LTIDenoiser

    scn = built.scenario
    lti = isinstance(built.new_denoiser(), LTIDenoiser)
    why = _inapplicable(lti, scn, built.loops)
    if why:
        return Prediction(False, why, {})
    setup = MetricSetup(
        scn.control_hz,
        scn.physics_hz,
        scn.metrics.warmup_s,
        scn.metrics.window_s,
        scn.metrics.exposure_s,
        scn.duration_s,
    )
    couplings = base_couplings(scn.gimbal, built.motors, scn.physics_hz)
    return predict(built.loops, couplings, built.gyro, scn.disturbance, setup, grid=grid, with_friction=with_friction)


def _axis_inputs(
    f: np.ndarray, gyro_s: dict[str, np.ndarray], base: BaseSpectra
) -> dict[str, list[tuple[str, np.ndarray]]]:
    """Per source: (loop input channel, one-sided PSD)."""
    src: dict[str, list[tuple[str, np.ndarray]]] = {}
    for name, s in gyro_s.items():
        src[name] = [("n", s)]
    br = [(ch, base.rate[i]) for i, ch in enumerate(("b_roll", "b_pitch", "b_yaw")) if base.rate[i].any()]
    if br:
        src["base_rate"] = br
    lv = [(ch, base.vel[i]) for i, ch in enumerate(("v_x", "v_y", "v_z")) if base.vel[i].any()]
    if lv:
        src["linear_vibration"] = lv
    return src


class _AxisEval:
    """Frequency responses of one axis's loop on the grid, and the metric integrals."""

    def __init__(self, ls: LoopSystem, f: np.ndarray, setup: MetricSetup, n_cal: int, fo: float) -> None:
        self.ls, self.f, self.setup = ls, f, setup
        self.h = freq_resp_batch(ls.sys, f)
        self.h0 = freq_resp_batch(ls.sys, np.array([1e-9]))[0]
        fc = setup.control_hz
        self.w_j = jitter_weight(f, fc, setup.m)
        self.w_e = exposure_weight(f, fc, setup.n_e)
        # np.var of the increments removes their mean over the run (a slow rate offset)
        tau = setup.m / fc
        self.w_rw = random_walk_weight(f, fc, setup.m) * (
            1 - np.abs(_mean_phasor(f, setup.t0, max(setup.t1 - tau, setup.t0 + 1 / fc))) ** 2
        )
        self.w_dr = drift_weight(f, setup.t0, setup.t1)
        self.a_mean = _mean_phasor(f, setup.t0, setup.t1)
        self.b_cal = _calib_phasor(f, n_cal, fo)

    def ch(self, out: str, inp: str) -> np.ndarray:
        i, j = self.ls.index(out, inp)
        return self.h[:, i, j]

    def ch0(self, out: str, inp: str) -> complex:
        i, j = self.ls.index(out, inp)
        return complex(self.h0[i, j])

    def variances(self, inputs: list[tuple[str, np.ndarray]], calibrated: bool) -> dict[str, float]:
        """Variance contributions (SI: rad², rad²/s, (rad/s)²) of one source."""
        f = self.f
        acc = dict.fromkeys(("jit", "exp", "rw", "rate_ms", "rate_var", "drift2"), 0.0)
        cum_j = np.zeros_like(f)
        cum_e = np.zeros_like(f)
        for inp, s in inputs:
            hd = self.ch("dtheta", inp)
            hy = self.ch("y", inp)
            sd = np.abs(hd) ** 2 * s
            sy = np.abs(hy) ** 2 * s
            cum_j += sd * self.w_j
            cum_e += sd * self.w_e
            acc["rw"] += _trap(sd * self.w_rw, f)
            acc["rate_var"] += _trap(sy * (1 - np.abs(self.a_mean) ** 2), f)
            if calibrated:
                c0 = self.ch0("y", inp) * self.b_cal
                ms = np.abs(hy) ** 2 + np.abs(c0) ** 2 - 2 * np.real(hy * np.conj(c0) * self.a_mean)
                acc["rate_ms"] += _trap(s * ms, f)
                acc["drift2"] += _trap(s * np.abs(hy * self.w_dr - c0) ** 2, f)
            else:
                acc["rate_ms"] += _trap(sy, f)
                acc["drift2"] += _trap(s * np.abs(hy * self.w_dr) ** 2, f)
        acc["jit"] = _trap(cum_j, f)
        acc["exp"] = _trap(cum_e, f)
        acc["_cum_j"] = cum_j
        acc["_cum_e"] = cum_e
        return acc

    def lines(self, lines: list[tuple[int, float, float, float]]) -> tuple[dict[str, float], float]:
        """Contributions of the base sines (random-phase averages) and their signed drift."""
        acc = dict.fromkeys(("jit", "exp", "rw", "rate_ms", "rate_var", "drift2"), 0.0)
        slope = 0.0
        if not lines:
            return acc, slope
        fl = np.array([x[1] for x in lines])
        h = freq_resp_batch(self.ls.sys, fl)
        fc = self.setup.control_hz
        wj = jitter_weight(fl, fc, self.setup.m)
        we = exposure_weight(fl, fc, self.setup.n_e)
        wr = random_walk_weight(fl, fc, self.setup.m)
        wd = drift_weight(fl, self.setup.t0, self.setup.t1)
        for k, (ax, _f, amp, ph) in enumerate(lines):
            inp = ("b_roll", "b_pitch", "b_yaw")[ax]
            i_d, j = self.ls.index("dtheta", inp)
            i_y, _ = self.ls.index("y", inp)
            p = 0.5 * amp * amp
            hd, hy = h[k, i_d, j], h[k, i_y, j]
            acc["jit"] += p * abs(hd) ** 2 * wj[k]
            acc["exp"] += p * abs(hd) ** 2 * we[k]
            acc["rw"] += p * abs(hd) ** 2 * wr[k]
            acc["rate_ms"] += p * abs(hy) ** 2
            acc["rate_var"] += p * abs(hy) ** 2
            # b = amp sin(w t + ph) = Im(amp e^{j ph} e^{j w t}): slope = Im(amp e^{j ph} H W)
            slope += float(np.imag(amp * np.exp(1j * ph) * hy * wd[k]))
        return acc, slope


def _rel_rate_rms(ev: _AxisEval, src: dict[str, list[tuple[str, np.ndarray]]], lines) -> float:
    var = 0.0
    for inputs in src.values():
        for inp, s in inputs:
            var += _trap(np.abs(ev.ch("rel", inp)) ** 2 * s, ev.f)
    if lines:
        fl = np.array([x[1] for x in lines])
        h = freq_resp_batch(ev.ls.sys, fl)
        for k, (ax, _f, amp, _ph) in enumerate(lines):
            i, j = ev.ls.index("rel", ("b_roll", "b_pitch", "b_yaw")[ax])
            var += 0.5 * amp * amp * abs(h[k, i, j]) ** 2
    return math.sqrt(var)


def _rel_rate_rms_quick(ls: LoopSystem, f: np.ndarray, src, lines) -> float:
    h = freq_resp_batch(ls.sys, f)
    var = 0.0
    for inputs in src.values():
        for inp, s in inputs:
            i, j = ls.index("rel", inp)
            var += _trap(np.abs(h[:, i, j]) ** 2 * s, f)
    if lines:
        hl = freq_resp_batch(ls.sys, np.array([x[1] for x in lines]))
        for k, (ax, _f, amp, _ph) in enumerate(lines):
            i, j = ls.index("rel", ("b_roll", "b_pitch", "b_yaw")[ax])
            var += 0.5 * amp * amp * abs(hl[k, i, j]) ** 2
    return math.sqrt(var)


def _friction_residual_psd(
    loop, coupling, plant, src, fc: float, fc_nm: float, f: np.ndarray, n_fft: int = 2**14
) -> np.ndarray:
    """One-sided PSD, on grid ``f``, of the describing-function residual torque
    ``F_c sgn(v) - b_eq v`` for a Gaussian relative rate ``v``: its autocovariance is
    ``F_c^2 (2/pi) (arcsin rho - rho)`` (arcsine law), ``rho`` the correlation of ``v``
    at the ticks, from its spectrum (the random sources; the base sines are left out)."""
    df = fc / n_fft
    fu = np.arange(1, n_fft // 2) * df
    ls = loop_system(loop, coupling, plant)
    h = freq_resp_batch(ls.sys, fu)
    s_rel = np.zeros_like(fu)
    for inputs in src.values():
        for inp, s_grid in inputs:
            i, j = ls.index("rel", inp)
            s_rel += np.abs(h[:, i, j]) ** 2 * np.interp(fu, f, s_grid)
    spec = np.zeros(n_fft // 2 + 1)
    spec[1 : n_fft // 2] = s_rel * df * n_fft / 2  # irfft -> sum_k S1 df cos(2 pi k tau / n)
    r = np.fft.irfft(spec, n=n_fft)
    if not r[0] > 0:
        return np.zeros_like(f)
    rho = np.clip(r / r[0], -1.0, 1.0)
    resid = fc_nm**2 * (2 / math.pi) * (np.arcsin(rho) - rho)
    s1 = 2.0 * np.maximum(np.fft.rfft(resid).real[1 : n_fft // 2], 0.0) / fc
    return np.interp(f, fu, s1, left=s1[0], right=0.0)


def _axis_total(
    ev: _AxisEval, src, lines, calibrated: bool
) -> tuple[dict[str, dict[str, float]], float, np.ndarray, np.ndarray]:
    per: dict[str, dict[str, float]] = {}
    cum_j = np.zeros_like(ev.f)
    cum_e = np.zeros_like(ev.f)
    for name, inputs in src.items():
        gyro_src = name in ("gyro_white", "gyro_ar", "bias_instability", "rate_random_walk", "quantization")
        acc = ev.variances(inputs, calibrated and gyro_src)
        cum_j += acc.pop("_cum_j")
        cum_e += acc.pop("_cum_e")
        per[name] = acc
    acc, slope = ev.lines(lines)
    if lines:
        per["base_sines"] = acc
    return per, slope, cum_j, cum_e


def predict(
    loops: dict,
    couplings: dict[str, BaseCouplingData],
    gyro: GyroConfig,
    dist: DisturbanceConfig,
    setup: MetricSetup,
    *,
    grid: np.ndarray | None = None,
    with_friction: bool = True,
) -> Prediction:
    """Predict every metric of ``sim.core.metrics`` (but the peak) for each axis.

    Parameters
    ----------
    loops
        ``{axis: AxisLoop}`` (``sim.core.runner.Resolved.loops``), with an LTI denoiser or none.
    couplings
        ``controllers.isolation.base_couplings``.
    gyro, dist
        The resolved gyro section and the scenario's disturbance section.
    setup
        Rates, metric windows and run length.
    grid
        Frequency grid (default :func:`freq_grid`).
    with_friction
        Linearise the Coulomb friction of the plant data (else ignore it).
    """
    cfg = resolve_gyro(gyro)
    f = freq_grid(setup.control_hz) if grid is None else np.asarray(grid, float)
    gyro_s = gyro_noise_psd(cfg, setup.physics_hz, setup.control_hz, f)
    base = base_psd(dist, setup.control_hz, f)
    fo = float(cfg.output_hz or setup.control_hz)
    n_cal = max(1, round(cfg.startup_calibration_s * fo)) if cfg.startup_calibration_s > 0 else 0
    calibrated = n_cal > 0
    src = _axis_inputs(f, gyro_s, base)
    approx = []
    if "quantization" in gyro_s:
        approx.append("quantisation taken as additive white noise of variance q^2/12")
    has_rrw = "rate_random_walk" in gyro_s
    axes_out: dict[str, AxisPrediction] = {}
    for axis, loop in loops.items():
        cp = couplings[axis]
        notes: list[str] = []
        plant0 = replace(loop.plant, coulomb_nm=0.0)
        ev = _AxisEval(loop_system(loop, cp, plant0), f, setup, n_cal, fo)
        per, slope, cum_j, cum_e = _axis_total(ev, src, base.lines, calibrated)
        b_eq = 0.0
        sig = _rel_rate_rms(ev, src, base.lines)
        fcn = loop.plant.coulomb_nm
        if with_friction and fcn > 0:
            # fixed point sigma -> b_eq -> sigma on a coarse grid (the relative rate is
            # mostly the base rate itself, so it converges in a few steps)
            fq = f[::8]
            src_q = {k: [(ch, s_[::8]) for ch, s_ in v] for k, v in src.items()}
            for _ in range(12):
                b_new = fcn * math.sqrt(2 / math.pi) / max(sig, 1e-12)
                plant_l = replace(plant0, viscous_nms_per_rad=loop.plant.viscous_nms_per_rad + b_new)
                sig = _rel_rate_rms_quick(loop_system(loop, cp, plant_l), fq, src_q, base.lines)
                conv = abs(b_new - b_eq) <= 1e-3 * b_new
                b_eq = b_new
                if conv:
                    break
            plant_l = replace(plant0, viscous_nms_per_rad=loop.plant.viscous_nms_per_rad + b_eq)
            ev_l = _AxisEval(loop_system(loop, cp, plant_l), f, setup, n_cal, fo)
            per_l, slope, cum_j, cum_e = _axis_total(ev_l, src, base.lines, calibrated)
            s_res = _friction_residual_psd(loop, cp, plant_l, src, setup.control_hz, fcn, f)
            res = ev_l.variances([("tau", s_res)], False)
            cum_j = cum_j + res.pop("_cum_j")
            cum_e = cum_e + res.pop("_cum_e")
            fr = {k: res[k] + sum(per_l[s][k] - per[s][k] for s in per) for k in res}
            per = {**per, "friction": fr}
            # the other sources keep their friction-free shares; friction carries the change
            notes.append(
                f"Coulomb friction {fcn:g} N·m linearised: equivalent viscous {b_eq:.4g} N·m·s/rad "
                f"(relative rate RMS {math.degrees(sig):.3g} deg/s) plus its residual torque"
            )
            ev = ev_l
        tot = {k: sum(v[k] for v in per.values()) for k in ("jit", "exp", "rw", "rate_ms", "rate_var", "drift2")}
        rand_drift2 = tot["drift2"] - per.get("base_sines", {}).get("drift2", 0.0)
        drift_rms = math.sqrt(max(rand_drift2, 0.0) + slope**2)
        sig2 = sum(_trap(s * (1 - np.abs(ev.a_mean) ** 2), f) for s in gyro_s.values())
        metrics = {
            "jitter_rms_urad": 1e6 * math.sqrt(tot["jit"]),
            "exposure_jitter_rms_urad": 1e6 * math.sqrt(tot["exp"]),
            "los_random_walk_urad_rts": 1e6 * math.sqrt(tot["rw"]),
            "drift_rms_urad_per_s": 1e6 * drift_rms,
            "rate_error_rms_dps": math.degrees(math.sqrt(tot["rate_ms"])),
            "rate_error_var_dps2": math.degrees(1.0) ** 2 * tot["rate_var"],
            "gyro_noise_var_dps2": math.degrees(1.0) ** 2 * sig2,
        }
        metrics["rate_noise_ratio"] = (
            metrics["rate_error_var_dps2"] / metrics["gyro_noise_var_dps2"] if sig2 > 0 else float("nan")
        )
        if has_rrw:
            for k in (
                "drift_rms_urad_per_s",
                "rate_error_rms_dps",
                "rate_error_var_dps2",
                "gyro_noise_var_dps2",
                "rate_noise_ratio",
            ):
                metrics[k] = float("nan")
            notes.append("rate random walk: the rate error and drift grow with the run (not predicted)")
        budget = {
            name: {
                "jitter_urad2": 1e12 * v["jit"],
                "exposure_jitter_urad2": 1e12 * v["exp"],
                "los_random_walk_urad2_per_s": 1e12 * v["rw"],
                "rate_error_dps2": math.degrees(1.0) ** 2 * v["rate_ms"],
            }
            for name, v in per.items()
        }
        axes_out[axis] = AxisPrediction(
            metrics=metrics,
            budget=budget,
            cum_f_hz=f,
            cum_jitter_urad2=1e12 * _cumtrap(cum_j, f),
            cum_exposure_urad2=1e12 * _cumtrap(cum_e, f),
            coulomb_equiv_viscous=b_eq,
            rel_rate_rms_dps=math.degrees(sig),
            notes=notes,
        )
    if any(lp.plant.coulomb_nm > 0 for lp in loops.values()) and with_friction:
        approx.append("Coulomb friction linearised (random-input describing function); stick-slip not modelled")
    return Prediction(True, [], axes_out, approx)


def _cumtrap(y: np.ndarray, f: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(f))
    return out
