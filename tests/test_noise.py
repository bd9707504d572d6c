"""Tests of the noise primitives (models/noise.py) against analytic and library oracles.

Oracles: allantools (overlapping Allan deviation, checked against Stable32 by its
authors), scipy.signal.welch, closed-form IEEE Std 952 figures, and Parseval.  Seeds are
fixed, so each statistical test is deterministic; tolerances are set at several standard
errors of the estimate so that a wrong factor (sqrt(2), 2 pi, ...) fails.
"""

from __future__ import annotations

import allantools
import numpy as np
import pytest
from scipy import signal

from models import noise
from models.rng import stream


def gens(seed: int, name: str) -> tuple[np.random.Generator, ...]:
    return stream(seed, name + ".init"), stream(seed, name), stream(seed, name + ".before")


def avar_mean(records: np.ndarray, rate: float, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Allan variance averaged over records (rows), with allantools as the estimator."""
    av = []
    for x in records:
        t, ad, _, _ = allantools.oadev(x, rate=rate, data_type="freq", taus=taus)
        av.append(ad**2)
    return t, np.mean(av, axis=0)


# --------------------------------------------------------------------------- oracles


def test_closed_form_figures() -> None:
    assert noise.allan_white(0.05, 1.0) == pytest.approx(0.05 / np.sqrt(2.0))
    assert noise.allan_white(0.05, 4.0) == pytest.approx(0.05 / np.sqrt(8.0))
    # docs/conventions.md §2 / ADIS16405: 0.05 deg/s/sqrt(Hz) <-> about 2 deg/sqrt(h)
    assert noise.derived_arw_deg_rth(0.05) == pytest.approx(2.1213, abs=1e-4)
    assert noise.allan_flicker(1.0) == pytest.approx(0.664, abs=5e-4)
    assert noise.allan_rrw(2.0, 3.0) == pytest.approx(2.0)


def test_ar_psd_ar1_closed_form_and_parseval() -> None:
    fs, phi, sw = 100.0, 0.9, 0.3
    f = np.linspace(0.0, fs / 2, 5)
    expect = 2 * sw**2 / fs / (1 - 2 * phi * np.cos(2 * np.pi * f / fs) + phi**2)
    np.testing.assert_allclose(noise.ar_psd([phi], sw, fs, f), expect, rtol=1e-12)
    # Parseval: the one-sided PSD integrates to the stationary variance (Lyapunov)
    a = [1.901954, -0.904357]
    f = np.linspace(0.0, 125.0, 400_001)
    var = np.trapezoid(noise.ar_psd(a, 0.0017575, 250.0, f), f)
    assert var == pytest.approx(noise.ar_stationary_cov(a, 0.0017575)[0, 0], rel=1e-4)


def test_ar_roots_detect_nonstationary() -> None:
    assert np.max(np.abs(noise.ar_roots([1.2, -0.5]))) < 1
    assert np.max(np.abs(noise.ar_roots([1.0, 0.1]))) > 1


def test_flicker_bank_psd_is_one_over_f() -> None:
    """Between its corners the Gauss-Markov bank has the IEEE flicker PSD B^2/(pi f)."""
    b = 2.0
    f = np.logspace(-4, -1, 31)  # a decade inside the outermost corners
    ratio = noise.flicker_psd(b, f) * np.pi * f / b**2
    np.testing.assert_allclose(ratio, 1.0, atol=0.015)


# ------------------------------------------------------------------ two-sided records


def test_records_do_not_depend_on_extent() -> None:
    """The value at an instant is the same whatever history/length is asked for."""

    def records(n_neg: int, n_pos: int) -> list[np.ndarray]:
        return [
            noise.white(*gens(1, "w")[1:], n_neg, n_pos, 1.0),
            noise.held(*gens(1, "h")[1:], n_neg, n_pos, 1.0, 3),
            noise.random_walk(*gens(1, "r")[1:], n_neg, n_pos, 1.0),
            noise.ar_process([1.5, -0.6], 1.0, *gens(1, "a"), n_neg, n_pos),
            noise.flicker(1.0, 0.1, *gens(1, "f"), n_neg, n_pos),
        ]

    short, long = records(4, 10), records(20, 50)
    for s, lg in zip(short, long, strict=True):
        np.testing.assert_array_equal(s, lg[16:30])


def test_held_blocks_are_aligned_to_zero() -> None:
    x = noise.held(*gens(2, "h")[1:], 7, 11, 1.0, 4)  # samples -7 .. 10
    j = np.arange(-7, 11)
    for b in range(-2, 3):
        block = x[(j >= 4 * b) & (j < 4 * b + 4)]
        assert np.all(block == block[0])
    assert x[j == -1][0] != x[j == 0][0]


def test_random_walk_is_zero_at_t0() -> None:
    x = noise.random_walk(*gens(3, "r")[1:], 5, 5, 1.0)
    assert x[5] == 0.0
    assert np.all(np.diff(x) != 0.0)


def test_ar_process_starts_stationary() -> None:
    """No start-up transient, before or after t = 0: the record has the stationary covariance."""
    a, sw = [1.2, -0.5], 1.0
    cov = noise.ar_stationary_cov(a, sw)
    gamma = [cov[0, 0], cov[0, 1]]
    for _ in range(10):
        gamma.append(a[0] * gamma[-1] + a[1] * gamma[-2])
    lags = np.abs(np.subtract.outer(np.arange(12), np.arange(12)))
    expect = np.asarray(gamma)[lags]
    x = np.array([noise.ar_process(a, sw, *gens(s, "a"), 6, 6) for s in range(4000)])
    np.testing.assert_allclose(np.cov(x.T) / gamma[0], expect / gamma[0], atol=0.08)


# ------------------------------------------------------------- statistics vs oracles


def test_white_per_sample_std() -> None:
    nd, fs = 0.01, 1000.0
    x = noise.white(*gens(4, "w")[1:], 0, 400_000, nd * np.sqrt(fs / 2))
    assert np.var(x) == pytest.approx(nd**2 * fs / 2, rel=0.01)


def test_white_allan_at_one_second() -> None:
    nd, fs = 0.02, 200.0
    recs = np.array([noise.white(*gens(s, "w")[1:], 0, 400_000, nd * np.sqrt(fs / 2)) for s in range(2)])
    _, av = avar_mean(recs, fs, np.array([1.0]))
    assert np.sqrt(av[0]) == pytest.approx(nd / np.sqrt(2), rel=0.05)


def test_flicker_allan_floor() -> None:
    """Bias instability alone: the Allan floor is 0.664 B (IEEE Std 952)."""
    b, fs = 1e-4, 5.0
    recs = np.array([noise.flicker(b, 1 / fs, *gens(s, "f"), 0, 100_000) for s in range(8)])
    taus = np.logspace(0, 3, 13)
    t, av = avar_mean(recs, fs, taus)
    adev = np.sqrt(av)
    assert adev.min() == pytest.approx(0.664 * b, rel=0.20)
    # and it is a floor: flat within 15 % over three decades
    np.testing.assert_allclose(adev[2:] / (0.664 * b), 1.0, atol=0.15)


def test_rate_random_walk_allan_slope_and_coefficient() -> None:
    k, fs = 1e-3, 10.0
    recs = np.array([noise.random_walk(*gens(s, "r")[1:], 0, 100_000, k / np.sqrt(fs)) for s in range(16)])
    taus = np.array([10.0, 30.0, 100.0, 300.0])
    t, av = avar_mean(recs, fs, taus)
    adev = np.sqrt(av)
    slope = np.polyfit(np.log(t), np.log(adev), 1)[0]
    assert slope == pytest.approx(0.5, abs=0.05)
    np.testing.assert_allclose(adev / noise.allan_rrw(k, t), 1.0, atol=0.12)


def test_ar_welch_within_1db() -> None:
    """Welch PSD of the AR part against ar_psd (seed eq. 14), bins averaged to ~0.1 dB."""
    a, sw, fs = [1.901954, -0.904357], 0.0017575, 250.0
    x = noise.ar_process(a, sw, *gens(5, "a"), 0, 250 * 2000)
    f, pxx = signal.welch(x, fs=fs, nperseg=2048)
    keep = slice(1, 1 + 8 * ((f.size - 2) // 8))
    f_avg = f[keep].reshape(-1, 8)
    p_avg = pxx[keep].reshape(-1, 8).mean(axis=1)
    o_avg = noise.ar_psd(a, sw, fs, f_avg).mean(axis=1)
    db = 10 * np.log10(p_avg / o_avg)
    assert np.max(np.abs(db)) < 1.0
    assert abs(np.mean(db)) < 0.2


# --------------------------------------------------------------------------- filters


@pytest.mark.parametrize("method", ["zoh", "foh"])
def test_lowpass2_dc_gain_and_response(method: str) -> None:
    fn, zeta, fs = 50.0, 0.7071, 2000.0
    b, a = noise.lowpass2(fn, zeta, fs, method)
    assert b.sum() / a.sum() == pytest.approx(1.0, rel=1e-12)
    f = np.array([5.0, 20.0, 50.0, 100.0])
    _, hd = signal.freqz(b, a, worN=f, fs=fs)
    wn = 2 * np.pi * fn
    s = 2j * np.pi * f
    hc = wn**2 / (s**2 + 2 * zeta * wn * s + wn**2)
    np.testing.assert_allclose(np.abs(hd), np.abs(hc), rtol=0.01)
    if method == "zoh":
        assert b[0] == 0.0


def test_filtered_white_variance_is_nd2_times_noise_bandwidth() -> None:
    """Band-limited white noise: variance ND^2 * pi fn / (4 zeta) (one-sided ENBW)."""
    nd, fn, zeta, fs = 0.01, 50.0, 0.7071, 10_000.0
    x = noise.white(*gens(6, "w")[1:], 0, 2_000_000, nd * np.sqrt(fs / 2))
    b, a = noise.lowpass2(fn, zeta, fs, "zoh")
    y = signal.lfilter(b, a, x)[10_000:]
    assert np.var(y) == pytest.approx(nd**2 * np.pi * fn / (4 * zeta), rel=0.03)
