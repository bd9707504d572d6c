"""The prediction's weightings are bounded in the window lengths (issue 9, family 3).

An exposure of 100 s at 1 kHz (10^5 ticks) summed term by term on the 12000-point grid
needed 10^9 complex exponentials (a hang after the run); the closed form costs the same
for any length and must agree with the sum where both can be computed.  The jitter
weighting's Gram matrix of a long window is accumulated in chunks; it must agree with the
whole-window computation.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

import controllers.predict_weights as pw
from controllers.freq import SCHUR_ABOVE_STATES, freq_resp, freq_resp_batch
from controllers.predict_spectra import freq_grid


def _direct(f: np.ndarray, fc: float, n_e: int) -> np.ndarray:
    x = 2 * np.pi * f / fc
    l_ = np.arange(n_e - 1)
    g = (n_e - 1 - l_) / n_e
    return np.abs(np.exp(-1j * np.multiply.outer(x, l_)) @ g) ** 2


@pytest.mark.parametrize("n_e", [pw.EXPOSURE_FIR_TERMS + 1, 1000, 5000])
def test_exposure_closed_form_matches_the_sum(n_e: int) -> None:
    f = freq_grid(1000.0)[::20]
    want = _direct(f, 1000.0, n_e)
    got = pw.exposure_weight(f, 1000.0, n_e)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * want.max())


def test_exposure_weight_of_a_huge_window_is_cheap_and_finite() -> None:
    f = freq_grid(1000.0)
    t0 = time.perf_counter()
    w = pw.exposure_weight(f, 1000.0, 100_000)
    assert time.perf_counter() - t0 < 5.0  # generous: a hang guard, not a benchmark
    assert np.isfinite(w).all() and (w >= 0).all()
    # DC limit of the FIR: (N (N + 1) / (2 n_e))^2 with N = n_e - 1
    n = 100_000 - 1
    assert w[0] == pytest.approx((n * (n + 1) / (2 * 100_000)) ** 2, rel=1e-6)


def test_long_window_gram_matches_the_whole_window(monkeypatch) -> None:
    m = 3 * 4096 + 17
    whole = pw._gram(m, 9)
    monkeypatch.setattr(pw, "_GRAM_WHOLE", 4096)
    chunked = pw._gram(m, 9)
    np.testing.assert_allclose(chunked, whole, rtol=1e-12, atol=1e-14 * np.abs(whole).max())


def test_freq_resp_of_a_delay_chain_uses_the_schur_form() -> None:
    """Above SCHUR_ABOVE_STATES states freq_resp gives freq_resp_batch's response (a long
    latency chain made the report's 4000 solves cubic in the chain)."""
    import control

    n = SCHUR_ABOVE_STATES + 8
    a = np.diag(np.ones(n - 1), -1)
    a[0, 0] = 0.5
    b = np.zeros((n, 1))
    b[0, 0] = 1.0
    c = np.zeros((1, n))
    c[0, -1] = 1.0
    sys = control.ss(a, b, c, [[0.0]], 1e-3)
    w = 2 * np.pi * np.array([0.1, 10.0, 300.0])
    want = np.exp(-1j * w * 1e-3 * (n - 1)) / (np.exp(1j * w * 1e-3) - 0.5)
    np.testing.assert_allclose(freq_resp(sys, w), want, rtol=1e-9)
    np.testing.assert_array_equal(freq_resp(sys, w), freq_resp_batch(sys, w / (2 * np.pi))[:, 0, 0])
