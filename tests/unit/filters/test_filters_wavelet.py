"""Tests of the wavelet denoisers: the offline seed method (filters/wavelet.py) against an
independent level-by-level reference, its thresholds (seed eq. 25-27), and the causal
a trous denoiser (filters/wavelet_causal.py): exact pass-through, causality, small-signal
path, noise estimate, phase."""

from __future__ import annotations

import math

import numpy as np
import pytest
import pywt
import scipy.signal
from pydantic import ValidationError

from filters.registry import DenoiserConfig, DenoiserSpecError, make_denoiser
from filters.wavelet import (
    WaveletDenoiser,
    WaveletParams,
    level_thresholds,
    mad_sigma,
    noise_propagation_norms,
    wavelet_denoise,
)
from filters.wavelet_causal import (
    CausalWaveletDenoiser,
    CausalWaveletParams,
    bench_cost,
    frequency_response,
    min_phase_lowpass,
)

FS = 1000.0
RNG = np.random.default_rng


# ------------------------------------------------------------------- offline (seed §5)


@pytest.mark.parametrize("wavelet", ["db4", "haar", "sym6"])
def test_eq25_norms_are_one_for_an_orthonormal_wavelet(wavelet: str) -> None:
    np.testing.assert_allclose(noise_propagation_norms(wavelet, 8), 1.0, atol=1e-10)  # pywt's taps: ~1e-12
    # the rescaled (unit-DC) a trous bank: 2^(-j/2)
    np.testing.assert_allclose(
        noise_propagation_norms(wavelet, 6, rescaled=True), 2.0 ** (-np.arange(1, 7) / 2), rtol=1e-10
    )


def test_decimated_details_of_white_noise_have_the_input_std() -> None:
    x = RNG(0).standard_normal(2**16)
    coeffs = pywt.wavedec(x, "db4", mode="periodization", level=6)
    stds = [float(np.std(d)) for d in coeffs[:0:-1]]
    np.testing.assert_allclose(stds, 1.0, rtol=0.05)  # norms 1 (eq. 25), sampling error < 5 %


def test_seed_thresholds_are_universal_except_the_raised_coarsest_level() -> None:
    x = RNG(1).normal(0.0, 0.1763, 4000)  # the seed's record: 16 s at 250 Hz, std 0.1763 deg/s
    details = pywt.wavedec(x, "db4", level=8)[:0:-1]
    seed = level_thresholds(details, x.size, threshold="seed", sigma=0.1763)
    np.testing.assert_allclose(seed, 0.1763 * math.sqrt(2 * math.log(4000)), rtol=1e-12)
    assert seed[0] == pytest.approx(0.7180, abs=1e-4)  # vs the seed's printed 0.012 ... 0.021 deg/s
    raised = level_thresholds(details, x.size, threshold="seed", coarse_factor=2.0)
    plain = level_thresholds(details, x.size, threshold="seed")
    np.testing.assert_allclose(raised[:-1], plain[:-1])
    assert raised[-1] == pytest.approx(2.0 * plain[-1])
    assert mad_sigma(details[0]) == pytest.approx(0.1763, rel=0.1)


def test_bayes_threshold_removes_a_pure_noise_level_and_shrinks_a_signal_level() -> None:
    rng = RNG(2)
    noise = [rng.standard_normal(1000), rng.standard_normal(500) * 0.5]
    signal = rng.standard_normal(250) * 3.0
    t = level_thresholds(noise + [signal], 4000, threshold="bayes", sigma=1.0)
    assert t[1] == pytest.approx(np.max(np.abs(noise[1])))  # var below sigma^2: all noise
    assert t[2] == pytest.approx(1.0 / math.sqrt(np.mean(signal**2) - 1.0))
    with pytest.raises(ValueError, match="unknown threshold"):
        level_thresholds(noise, 100, threshold="sure")


def _reference_denoise(x: np.ndarray, level: int, t: np.ndarray) -> np.ndarray:
    """Level by level with pywt.dwt/idwt and eq. 20 (corrected) written out in numpy."""
    a, ds = x, []
    for _ in range(level):
        a, d = pywt.dwt(a, "db4", mode="symmetric")
        ds.append(d)
    for j in range(level, 0, -1):
        d = ds[j - 1]
        d = np.where(np.abs(d) >= t[j - 1], np.sign(d) * (np.abs(d) - t[j - 1]), 0.0)
        a = pywt.idwt(a[: d.size], d, "db4", mode="symmetric")
    return a[: x.size]


@pytest.mark.parametrize("threshold", ["seed", "universal", "bayes", "level"])
def test_offline_denoise_equals_an_independent_reference(threshold: str) -> None:
    n = 2000
    t_s = np.arange(n) / 250.0
    x = np.sin(2 * np.pi * 0.5 * t_s) + RNG(3).normal(0.0, 0.2, n)
    y = wavelet_denoise(x, "db4", 6, threshold, coarse_factor=1.5)
    details = pywt.wavedec(x, "db4", level=6)[:0:-1]
    t = level_thresholds(details, n, threshold=threshold, coarse_factor=1.5)
    np.testing.assert_allclose(y, _reference_denoise(x, 6, t), atol=1e-12)
    clean = np.sin(2 * np.pi * 0.5 * t_s)
    assert np.std(y - clean) < 0.5 * np.std(x - clean)


def test_offline_denoiser_processes_runs_and_axes_and_stays_out_of_the_loop() -> None:
    den = WaveletDenoiser(WaveletParams(level=5), 250.0)
    xs = RNG(4).standard_normal((1024, 2, 2))
    ys = den.process(xs)
    np.testing.assert_allclose(ys[:, 1, 0], wavelet_denoise(xs[:, 1, 0], "db4", 5), atol=0)
    with pytest.raises(TypeError, match="offline"):
        den.step(xs[0])
    with pytest.raises(DenoiserSpecError, match="offline"):
        make_denoiser(DenoiserConfig(name="wavelet"), 250.0)
    assert den.offline and den.transfer_function() is None
    with pytest.raises(ValueError, match="out of range"):
        wavelet_denoise(xs[:64, 0, 0], "db4", 8)
    with pytest.raises(ValueError, match="not orthogonal"):
        WaveletDenoiser(WaveletParams(wavelet="bior2.2"), 250.0)


# --------------------------------------------------------------------- causal a trous


def causal(**kw) -> CausalWaveletDenoiser:
    return CausalWaveletDenoiser(CausalWaveletParams(**kw), FS)


@pytest.mark.parametrize("wavelet, levels", [("haar", 1), ("haar", 2), ("haar", 4), ("db4", 3), ("db2", 2)])
@pytest.mark.parametrize("zero", ["k", "fixed", "sigma"])
def test_zero_thresholds_give_the_input_delayed_by_the_stated_latency(wavelet: str, levels: int, zero: str) -> None:
    kw = {"k": {"threshold_k": 0.0}, "fixed": {"thresholds_dps": [0.0] * levels}, "sigma": {"threshold_k": 0.0}}
    if zero == "sigma":
        kw["sigma"]["noise_std_dps"] = 1.0
    den = causal(wavelet=wavelet, levels=levels, **kw[zero])
    xs = RNG(5).standard_normal((1500, 3, 2))
    lag = round(den.latency_s * FS)
    assert lag == den.latency_s * FS == 0
    np.testing.assert_array_equal(den.process(xs), xs)  # bit for bit


@pytest.mark.parametrize("kw", [{}, {"mode": "hard"}, {"noise_std_dps": 0.5}, {"thresholds_dps": [0.1, 0.2, 0.3]}])
def test_causal_process_equals_step_bit_for_bit(kw: dict) -> None:
    kw.setdefault("levels", 3)
    den = causal(wavelet="db4", **kw)
    xs = np.radians(RNG(6).normal(0.0, 1.0, (2000, 4, 2)))
    ys = den.process(xs)
    den.reset(4, 2)
    np.testing.assert_array_equal(ys, np.array([den.step(x) for x in xs]))


def test_with_every_detail_clipped_the_output_is_the_small_signal_low_pass() -> None:
    den = causal(wavelet="db4", levels=3, thresholds_dps=[1e9] * 3)
    x = np.radians(RNG(7).normal(0.0, 1.0, 3000))
    y = den.process(np.repeat(x[:, None, None], 2, axis=2))[:, 0, 0]
    num = np.asarray(den.small_signal_transfer_function().num[0][0], dtype=float)
    zi = scipy.signal.lfilter_zi(num, [1.0]) * x[0]  # delay lines start full of x[0]
    ref, _ = scipy.signal.lfilter(num, [1.0], x, zi=zi)
    np.testing.assert_allclose(y, ref, atol=1e-14)
    # the measured response of this (now linear) path is the FIR's
    exact = den.small_signal_transfer_function()
    meas = frequency_response(den, [1.0, 5.0, 20.0])
    h = np.array([complex(exact(np.exp(2j * np.pi * f / FS))) for f in (1.0, 5.0, 20.0)])
    np.testing.assert_allclose(meas.phase_lag_deg, -np.angle(h, deg=True), atol=1e-6)


def test_the_loop_choice_latency_and_phase_lags() -> None:
    """Haar, M = 2: small-signal delay 1.5 ms (the reported latency), lag 0.54 / 2.7 / 10.8 deg."""
    den = causal()
    assert den.params.wavelet == "haar" and den.params.levels == 2
    assert den.latency_s == pytest.approx(1.5e-3)
    assert den.small_signal_latency_s == pytest.approx(1.5e-3)
    lag = den.describe()["small_signal_phase_lag_deg"]
    np.testing.assert_allclose([lag[1.0], lag[5.0], lag[20.0]], [0.54, 2.7, 10.8], atol=1e-9)
    db4 = causal(wavelet="db4", levels=2)
    assert db4.small_signal_latency_s == pytest.approx(3.0e-3, abs=2e-5)
    # a signal far above the thresholds passes with (almost) no lag at all
    big = frequency_response(den, [5.0, 20.0], amplitude=math.radians(50.0), noise_std=math.radians(0.05))
    assert np.all(np.abs(big.phase_lag_deg) < 0.5)


def test_minimum_phase_ordering_and_band_norms() -> None:
    h = min_phase_lowpass("db4")
    assert h.sum() == pytest.approx(1.0)
    assert float(np.arange(8) @ h) == pytest.approx(1.005, abs=1e-3)  # the other order: 6.0
    np.testing.assert_allclose(causal(levels=4).norms, 2.0 ** (-np.arange(1, 5) / 2), rtol=1e-12)
    with pytest.raises(ValueError, match="not orthogonal"):
        causal(wavelet="bior2.2")


def test_online_noise_estimate_finds_sigma_and_reduces_noise() -> None:
    sigma = math.radians(0.5)
    n = 6000
    t = np.arange(n) / FS
    clean = math.radians(2.0) * np.sin(2 * np.pi * 2.0 * t)
    xs = (clean[:, None, None] + RNG(8).normal(0.0, sigma, (n, 8, 2))).astype(float)
    den = causal(wavelet="haar", levels=2)
    ys = den.process(xs)
    th = den.thresholds()
    np.testing.assert_allclose(th, np.broadcast_to(3.0 * den.norms * sigma, th.shape), rtol=0.1)
    err_in = np.std(xs[1000:] - clean[1000:, None, None])
    err_out = np.std(ys[1000:] - clean[1000:, None, None])
    assert err_out < 0.65 * err_in  # the small-signal path passes 1/4 of the variance


def test_fixed_thresholds_are_in_deg_per_s() -> None:
    den = causal(levels=2, thresholds_dps=[0.3, 0.6])
    np.testing.assert_allclose(den.thresholds()[0, 0], np.radians([0.3, 0.6]))
    den = causal(levels=2, noise_std_dps=1.0, threshold_k=2.0)
    np.testing.assert_allclose(den.thresholds()[0, 0], 2.0 * den.norms * math.radians(1.0))


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"levels": 2, "thresholds_dps": [0.1]}, "for 2 levels"),
        ({"levels": 1, "thresholds_dps": [0.1], "noise_std_dps": 1.0}, "not both"),
        ({"levels": 9}, "less than or equal"),
    ],
)
def test_causal_parameters_are_checked(kw: dict, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        CausalWaveletParams(**kw)


def test_bench_cost_runs() -> None:
    cost = bench_cost(n_runs=4, n_samples=200)
    assert cost.step_batch_us > 0 and cost.step_single_us > 0 and cost.process_batch_us > 0
