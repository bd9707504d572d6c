"""The prediction's evaluation of one axis (``controllers.predict``): the frequency
responses of its loop on the grid, the metric integrals per source, and the Coulomb
friction's describing function.

Coulomb friction is linearised by the random-input describing function (Booton): the
equivalent viscous gain ``b_eq = F_c sqrt(2/pi) / sigma_v`` for a Gaussian relative rate
of RMS ``sigma_v`` (iterated with the loop, in ``controllers.predict.predict``), plus the
residual torque, uncorrelated with the rate, of autocovariance
``F_c^2 (2/pi) (arcsin rho - rho)`` (:func:`friction_residual_psd`).  Stick-slip is not in it.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.linear_loop import LoopSystem, freq_resp_batch, loop_system
from controllers.predict_spectra import BaseSpectra
from controllers.predict_weights import (
    MetricSetup,
    calib_phasor,
    drift_weight,
    exposure_weight,
    jitter_weight,
    mean_phasor,
    random_walk_weight,
)

__all__ = [
    "AxisEval",
    "axis_inputs",
    "axis_total",
    "friction_residual_psd",
    "rel_rate_rms",
    "rel_rate_rms_quick",
    "trap",
]


def trap(y: np.ndarray, f: np.ndarray) -> float:
    return float(np.trapezoid(y, f))


def axis_inputs(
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


class AxisEval:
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
            1 - np.abs(mean_phasor(f, setup.t0, max(setup.t1 - tau, setup.t0 + 1 / fc))) ** 2
        )
        self.w_dr = drift_weight(f, setup.t0, setup.t1)
        self.a_mean = mean_phasor(f, setup.t0, setup.t1)
        self.b_cal = calib_phasor(f, n_cal, fo)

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
            acc["rw"] += trap(sd * self.w_rw, f)
            acc["rate_var"] += trap(sy * (1 - np.abs(self.a_mean) ** 2), f)
            if calibrated:
                c0 = self.ch0("y", inp) * self.b_cal
                ms = np.abs(hy) ** 2 + np.abs(c0) ** 2 - 2 * np.real(hy * np.conj(c0) * self.a_mean)
                acc["rate_ms"] += trap(s * ms, f)
                acc["drift2"] += trap(s * np.abs(hy * self.w_dr - c0) ** 2, f)
            else:
                acc["rate_ms"] += trap(sy, f)
                acc["drift2"] += trap(s * np.abs(hy * self.w_dr) ** 2, f)
        acc["jit"] = trap(cum_j, f)
        acc["exp"] = trap(cum_e, f)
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


def rel_rate_rms(ev: AxisEval, src: dict[str, list[tuple[str, np.ndarray]]], lines) -> float:
    var = 0.0
    for inputs in src.values():
        for inp, s in inputs:
            var += trap(np.abs(ev.ch("rel", inp)) ** 2 * s, ev.f)
    if lines:
        fl = np.array([x[1] for x in lines])
        h = freq_resp_batch(ev.ls.sys, fl)
        for k, (ax, _f, amp, _ph) in enumerate(lines):
            i, j = ev.ls.index("rel", ("b_roll", "b_pitch", "b_yaw")[ax])
            var += 0.5 * amp * amp * abs(h[k, i, j]) ** 2
    return math.sqrt(var)


def rel_rate_rms_quick(ls: LoopSystem, f: np.ndarray, src, lines) -> float:
    h = freq_resp_batch(ls.sys, f)
    var = 0.0
    for inputs in src.values():
        for inp, s in inputs:
            i, j = ls.index("rel", inp)
            var += trap(np.abs(h[:, i, j]) ** 2 * s, f)
    if lines:
        hl = freq_resp_batch(ls.sys, np.array([x[1] for x in lines]))
        for k, (ax, _f, amp, _ph) in enumerate(lines):
            i, j = ls.index("rel", ("b_roll", "b_pitch", "b_yaw")[ax])
            var += 0.5 * amp * amp * abs(hl[k, i, j]) ** 2
    return math.sqrt(var)


def friction_residual_psd(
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


def axis_total(
    ev: AxisEval, src, lines, calibrated: bool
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
