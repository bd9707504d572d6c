"""The streamed metrics (``sim.core.metrics_stream``) against the whole-array ones
(``sim.core.metrics``), for chunks of every size: the sums over ticks bit for bit, the
variances to 1e-12 (bit for bit in one chunk), the LOS error bit for bit, the PSD to 1e-12
of its peak."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from sim.core.metrics import axis_metrics, los_error_rad
from sim.core.metrics_stream import LosStream, MetricsAccumulator, WelchAccumulator, pairwise_sum_t2

FS = 1000.0
#: The metrics made of sums over the ticks in time order (bit for bit in any chunks) ...
EXACT = ("jitter_rms_urad", "peak_urad", "drift_urad_per_s", "exposure_jitter_rms_urad", "rate_error_rms_dps")
#: ... and those made of variances (np.var's two passes cannot stream: merged chunk by chunk).
VARIANCES = ("los_random_walk_urad_rts", "gyro_noise_var_dps2", "rate_error_var_dps2", "rate_noise_ratio")


def _inputs(n: int, runs: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    q = rng.standard_normal((n, runs, 4)) * 0.01 + np.array([1.0, 0.0, 0.0, 0.0])
    q = np.cumsum(q, axis=0)  # a wandering attitude: drift and jitter both present
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    cmd = np.zeros((n, 2))
    cmd[n // 3 :, 0] = 0.02
    cmd[:, 1] = 0.01 * np.sin(np.arange(n) / 50.0)
    rate = rng.standard_normal((n, runs, 2)) * 0.02 + 0.001
    gerr = rng.standard_normal((n, runs, 2)) * 0.003 + 0.01
    return q, cmd, rate, gerr


def _streamed(q, cmd, rate, gerr, sizes, warmup_s=0.37, window_s=0.2, exposure_s=0.011):
    n, runs = q.shape[:2]
    los = LosStream(FS)
    acc = MetricsAccumulator(runs, n, FS, warmup_s, window_s, exposure_s)
    welch = WelchAccumulator(runs, n, FS, warmup_s)
    parts, k = [], 0
    for c in sizes:
        th = los(q[k : k + c], cmd[k : k + c])
        parts.append(th)
        acc.add(k, th, rate[k : k + c], cmd[k : k + c], gerr[k : k + c])
        welch.add(k, th)
        k += c
    assert k == n
    return np.concatenate(parts), acc.finish(), welch


def _sizes(n: int, c: int) -> list[int]:
    return [c] * (n // c) + ([n % c] if n % c else [])


@pytest.mark.parametrize(("chunk", "n"), [(1, 1_500), (7, 3_000), (199, 3_000), (3_000, 3_000)])
def test_chunked_metrics_are_the_whole_array_metrics(chunk: int, n: int) -> None:
    runs = 3
    q, cmd, rate, gerr = _inputs(n, runs)
    ref_los = los_error_rad(q, cmd, FS)
    ref = axis_metrics(ref_los, rate, cmd, gerr, FS, 0.37, 0.2, 0.011)
    los, got, _ = _streamed(q, cmd, rate, gerr, _sizes(n, chunk))
    assert np.array_equal(los, ref_los)
    assert set(got) == set(ref)
    for k in EXACT:
        assert np.array_equal(got[k], ref[k]), k
    for k in VARIANCES:
        if chunk == n:  # one chunk: the two passes of np.var exactly
            assert np.array_equal(got[k], ref[k]), k
        np.testing.assert_allclose(got[k], ref[k], rtol=1e-12, atol=0, err_msg=k)


def test_irregular_chunks_and_a_warmup_inside_one() -> None:
    """Chunks of mixed sizes, the warm-up ending inside one, windows and the exposure
    straddling chunk edges."""
    n, runs = 7_777, 2
    q, cmd, rate, gerr = _inputs(n, runs, seed=11)
    ref = axis_metrics(los_error_rad(q, cmd, FS), rate, cmd, gerr, FS, 1.003, 0.313, 0.027)
    sizes = [1, 2, 3, 500, 1001, 33, 4096]
    sizes.append(n - sum(sizes))
    _, got, _ = _streamed(q, cmd, rate, gerr, sizes, 1.003, 0.313, 0.027)
    for k in EXACT:
        assert np.array_equal(got[k], ref[k]), k
    for k in VARIANCES:
        np.testing.assert_allclose(got[k], ref[k], rtol=1e-12, atol=0, err_msg=k)


def test_the_psd_is_welch_of_the_whole() -> None:
    """Several Welch segments (50 % overlap) straddling chunks: scipy's PSD of the whole
    series after the warm-up, to 1e-12 of its peak."""
    n, runs = 12_000, 2
    q, cmd, rate, gerr = _inputs(n, runs, seed=5)
    th = los_error_rad(q, cmd, FS) * 1e6
    k0 = 370
    f, want = scipy.signal.welch(th[k0:], fs=FS, nperseg=4096, axis=0, detrend="linear")
    for chunk in (397, n):
        _, _, welch = _streamed(q, cmd, rate, gerr, _sizes(n, chunk))
        assert welch.segments == (n - k0 - 4096) // 2048 + 1
        np.testing.assert_array_equal(welch.f, f)
        got = welch.finish()
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * want.max())


@pytest.mark.parametrize("n", [1, 9, 129, 1000, 600_001])
def test_the_drift_denominator_is_numpys_pairwise_sum(n: int) -> None:
    t = (np.arange(n, dtype=float) - (n - 1) / 2.0) / 4000.0
    assert pairwise_sum_t2(n, 4000.0) == (t**2).sum()


def test_overflow_stays_non_finite() -> None:
    """A run whose squares overflow float64 gets non-finite metrics, as the whole-array
    computation does (the runner then ends it as diverged)."""
    n, runs = 3000, 2
    q, cmd, rate, gerr = _inputs(n, runs)
    rate[1500:, 1, 0] = 1e300
    with np.errstate(all="ignore"):
        ref = axis_metrics(los_error_rad(q, cmd, FS), rate, cmd, gerr, FS, 0.37, 0.2, 0.011)
        _, got, _ = _streamed(q, cmd, rate, gerr, _sizes(n, 64))
    for k in ref:
        assert np.array_equal(np.isfinite(got[k]), np.isfinite(ref[k])), k
    assert not np.isfinite(got["rate_error_rms_dps"][1, 0])
