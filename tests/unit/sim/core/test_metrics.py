"""Unit tests of sim/core/metrics.py on synthetic signals with closed-form answers.

The oracles are written here, independently of the module: quaternions are built from
axis and angle and multiplied by hand (Hamilton, w first, as MuJoCo), the LOS angles of a
known rotation are worked out on paper, the per-window least-squares line comes from
``numpy.linalg.lstsq``, the trailing mean from ``sliding_window_view``, and the LOS random
walk is checked on a synthetic random walk of known diffusion with a tolerance derived
from the sample count.  Definitions: the module docstring of :mod:`sim.core.metrics`; the
LOS frame: docs/conventions.md §4.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view

from sim.core.metrics import axis_metrics, los_error_rad, windowed_detrend

FC = 1000.0  # control rate of the synthetic records, Hz
T = 1.0 / FC
KEYS = {
    "jitter_rms_urad",
    "drift_urad_per_s",
    "los_random_walk_urad_rts",
    "peak_urad",
    "exposure_jitter_rms_urad",
    "rate_error_rms_dps",
    "rate_error_var_dps2",
    "gyro_noise_var_dps2",
    "rate_noise_ratio",
}


# --------------------------------------------------------------------------- oracles


def q_axis(axis: str, angle: np.ndarray | float) -> np.ndarray:
    """Unit quaternion(s) (w, x, y, z) of a rotation by ``angle`` about a body axis."""
    a = np.asarray(angle, dtype=float)
    q = np.zeros(a.shape + (4,))
    q[..., 0] = np.cos(a / 2)
    q[..., "xyz".index(axis) + 1] = np.sin(a / 2)
    return q


def q_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p q`` (broadcast over leading axes): R(p q) = R(p) R(q)."""
    pw, px, py, pz = np.moveaxis(np.asarray(p, float), -1, 0)
    qw, qx, qy, qz = np.moveaxis(np.asarray(q, float), -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def detrend_oracle(x: np.ndarray, m: int) -> np.ndarray:
    """Residuals ``(w, m, cols)`` of each whole window of ``x (n, cols)`` after its LS line."""
    a = np.column_stack([np.ones(m), np.arange(m, dtype=float)])
    out = []
    for w in range(x.shape[0] // m):
        seg = x[w * m : (w + 1) * m]
        coef, *_ = np.linalg.lstsq(a, seg, rcond=None)
        out.append(seg - a @ coef)
    return np.array(out)


def metrics(los, rate_true=None, cmd=None, gyro_err=None, *, warmup_s=0.0, window_s=0.1, exposure_s=0.01):
    """``axis_metrics`` at ``FC`` with zero rate/gyro inputs unless given."""
    los = np.asarray(los, float)
    n, runs, _ = los.shape
    rate_true = np.zeros((n, runs, 2)) if rate_true is None else rate_true
    cmd = np.zeros((n, 2)) if cmd is None else cmd
    gyro_err = np.ones((n, runs, 2)) * np.arange(n)[:, None, None] * 1e-3 if gyro_err is None else gyro_err
    return axis_metrics(los, rate_true, cmd, gyro_err, FC, warmup_s, window_s, exposure_s)


def t_axis(n: int) -> np.ndarray:
    return np.arange(n) * T


# --------------------------------------------------------------------------- los_error_rad


@pytest.mark.parametrize("angle", [1e-6, 0.01, 0.4, -1.2, 1.5])
def test_pure_azimuth_and_pure_elevation_rotation_from_level(angle: float) -> None:
    """From a level payload, a rotation a about +z is cross-elevation a, one about +y elevation a."""
    n = 3
    q = np.stack([q_axis("z", np.zeros(1))[0], q_axis("z", angle), q_axis("y", angle)])[:, None, :]
    err = los_error_rad(q, np.zeros((n, 2)), FC)
    assert err.shape == (n, 1, 2)
    np.testing.assert_allclose(err[0, 0], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(err[1, 0], [angle, 0.0], rtol=1e-12, atol=1e-15)
    # a positive rotation about +y turns +x toward -z: positive elevation
    np.testing.assert_allclose(err[2, 0], [0.0, angle], rtol=1e-12, atol=1e-15)


def test_large_azimuth_and_elevation_beyond_the_zenith() -> None:
    """atan2 keeps a cross-elevation up to pi; an elevation past pi/2 reads as pi - b, the LOS
    then pointing backward (cross-elevation pi)."""
    q = np.stack([q_axis("z", 0.0), q_axis("z", 2.5), q_axis("y", 2.5)])[:, None, :]
    err = los_error_rad(q, np.zeros((3, 2)), FC)[:, 0]
    np.testing.assert_allclose(err[1], [2.5, 0.0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(err[2], [math.pi, math.pi - 2.5], rtol=1e-12, atol=1e-15)


def test_azimuth_then_elevation_of_the_payload_frame_is_exact() -> None:
    """R = R0 Rz(a) Ry(b): v = (cos b cos a, cos b sin a, -sin b), so (xel, el) = (a, b) exactly,
    whatever R0 (each run is referred to its own orientation at t = 0)."""
    a = np.array([0.0, 3e-5, -0.02, 0.3])
    b = np.array([0.0, -2e-5, 0.05, -0.4])
    rel = q_mul(q_axis("z", a), q_axis("y", b))  # (n, 4)
    r0 = np.stack(
        [
            q_axis("z", 0.0),
            q_mul(q_mul(q_axis("z", 1.0), q_axis("y", 0.3)), q_axis("x", 0.2)),
            q_mul(q_axis("x", -2.0), q_axis("z", 2.9)),
        ]
    )  # (runs, 4)
    q = q_mul(r0[None, :, :], rel[:, None, :])  # (n, runs, 4)
    err = los_error_rad(q, np.zeros((a.size, 2)), FC)
    for r in range(r0.shape[0]):
        np.testing.assert_allclose(err[:, r, 0], a, rtol=1e-9, atol=1e-14)
        np.testing.assert_allclose(err[:, r, 1], b, rtol=1e-9, atol=1e-14)


@pytest.mark.parametrize("elev", [0.0, 0.5, 1.0, -0.7, 1.4])
def test_cross_elevation_is_azimuth_error_times_cos_elevation(elev: float) -> None:
    """Payload at elevation E (R0 = Ry(E)), the azimuth gimbal turns by d about the base z:
    R = Rz(d) Ry(E).  By hand, v = R0^T R e_x = (cE^2 cos d + sE^2, cE sin d, sE cE (cos d - 1)),
    so xel = atan2(cE sin d, cE^2 cos d + sE^2) ~ d cos E, el = O(d^2)."""
    c, s = math.cos(elev), math.sin(elev)
    d = np.array([0.0, 1e-5, -1e-4, 0.05, -0.3])
    q = q_mul(q_axis("z", d), q_axis("y", elev)[None, :])[:, None, :]
    err = los_error_rad(q, np.zeros((d.size, 2)), FC)[:, 0]
    exact_xel = np.arctan2(c * np.sin(d), c * c * np.cos(d) + s * s)
    exact_el = np.arctan2(-s * c * (np.cos(d) - 1.0), np.hypot(c * c * np.cos(d) + s * s, c * np.sin(d)))
    np.testing.assert_allclose(err[:, 0], exact_xel, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(err[:, 1], exact_el, rtol=1e-6, atol=1e-15)
    small = np.abs(d) <= 1e-4
    np.testing.assert_allclose(err[small, 0], d[small] * c, rtol=0, atol=1e-11)
    assert np.all(np.abs(err[small, 1]) <= d[small] ** 2)


@pytest.mark.parametrize("elev", [0.0, 0.6])
def test_small_elevation_error_is_elevation(elev: float) -> None:
    """R = Ry(E + e) from R0 = Ry(E): elevation e exactly, no cross-elevation."""
    e = np.array([0.0, 2e-6, -7e-5, 0.01])
    q = q_axis("y", elev + e)[:, None, :]
    err = los_error_rad(q, np.zeros((e.size, 2)), FC)[:, 0]
    np.testing.assert_allclose(err[:, 1], e, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(err[:, 0], 0.0, atol=1e-15)


def test_command_integral_is_zero_order_hold_of_the_past_commands() -> None:
    """theta_cmd[k] = T sum_{j<k} w_cmd[j]: a still payload under a command lags it."""
    n = 6
    w = np.array([[1.0, -2.0], [3.0, 0.5], [0.0, 0.0], [-4.0, 1.0], [2.0, 2.0], [9.0, 9.0]])
    q = np.tile(q_axis("z", 0.0), (n, 2, 1))
    err = los_error_rad(q, w, FC)
    expect = -np.array([[0, 0], [1.0, -2.0], [4.0, -1.5], [4.0, -1.5], [0.0, -0.5], [2.0, 1.5]]) * T
    for r in range(2):
        np.testing.assert_allclose(err[:, r], expect, rtol=1e-12, atol=1e-18)


def test_a_payload_that_follows_the_command_has_no_error() -> None:
    n = 200
    rng = np.random.default_rng(11)
    w = np.zeros((n, 2))
    w[:, 0] = rng.normal(0.0, 0.02, n)
    theta = np.concatenate([[0.0], np.cumsum(w[:-1, 0]) * T])
    q = q_axis("z", theta)[:, None, :]
    err = los_error_rad(q, w, FC)
    np.testing.assert_allclose(err, 0.0, atol=1e-15)
    w2 = np.zeros((n, 2))
    w2[:, 1] = w[:, 0]
    err2 = los_error_rad(q_axis("y", theta)[:, None, :], w2, FC)
    np.testing.assert_allclose(err2, 0.0, atol=1e-15)


# --------------------------------------------------------------------------- windowed_detrend


def test_windowed_detrend_matches_lstsq_and_drops_the_partial_window() -> None:
    rng = np.random.default_rng(3)
    m = 37
    x = rng.normal(size=(10 * m + 5, 3)) + np.arange(10 * m + 5)[:, None] * 0.1
    res = windowed_detrend(x, m)
    assert res.shape == (10, m, 3)
    np.testing.assert_allclose(res, detrend_oracle(x, m), rtol=0, atol=1e-12)
    x3 = x.reshape(-1, 3, 1) * np.array([1.0, -2.0])  # trailing axes are kept
    res3 = windowed_detrend(x3, m)
    assert res3.shape == (10, m, 3, 2)
    np.testing.assert_allclose(res3[..., 1], -2.0 * res, rtol=0, atol=1e-11)


def test_windowed_detrend_of_lines_is_zero() -> None:
    n, m = 400, 50
    x = 3.0 - 0.25 * np.arange(n)
    res = windowed_detrend(x, m)
    assert res.shape == (8, m)
    np.testing.assert_allclose(res, 0.0, atol=1e-11)


# --------------------------------------------------------------------------- axis_metrics


def test_outputs_have_every_key_and_shape_runs_by_axes() -> None:
    n, runs = 1000, 3
    los = np.zeros((n, runs, 2)) + np.arange(n)[:, None, None] * 1e-9
    out = metrics(los)
    assert set(out) == KEYS
    for k, v in out.items():
        assert v.shape == (runs, 2), k


def test_line_has_no_jitter_peak_or_random_walk_and_its_slope_is_the_drift() -> None:
    n = 2000
    t = t_axis(n)
    off = np.array([[1e-3, -2e-4], [0.0, 5e-5]])  # rad, (runs, 2)
    slope = np.array([[2e-5, -7e-6], [0.0, 1.3e-4]])  # rad/s
    los = off + slope * t[:, None, None]
    out = metrics(los, window_s=0.1, exposure_s=0.01)
    np.testing.assert_allclose(out["jitter_rms_urad"], 0.0, atol=1e-8)
    np.testing.assert_allclose(out["peak_urad"], 0.0, atol=1e-8)
    np.testing.assert_allclose(out["drift_urad_per_s"], slope * 1e6, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(out["los_random_walk_urad_rts"], 0.0, atol=1e-6)
    # a ramp minus its trailing mean over me samples: s T (me - 1) / 2, constant
    me = 10
    np.testing.assert_allclose(out["exposure_jitter_rms_urad"], np.abs(slope) * 1e6 * T * (me - 1) / 2, rtol=1e-8)


@pytest.mark.parametrize("f_hz", [3.7, 20.0, 97.0])
def test_jitter_and_peak_of_a_sine_match_the_per_window_least_squares_oracle(f_hz: float) -> None:
    amp_urad, m, nw = 50.0, 100, 20
    n = m * nw
    t = t_axis(n)
    phase = np.array([[0.0, 0.7], [1.9, -2.4]])
    los = amp_urad * 1e-6 * np.sin(2 * np.pi * f_hz * t[:, None, None] + phase)
    out = metrics(los, window_s=m * T)
    for r in range(2):
        res = detrend_oracle(los[:, r, :] * 1e6, m)
        np.testing.assert_allclose(out["jitter_rms_urad"][r], np.sqrt(np.mean(res**2, axis=(0, 1))), rtol=1e-9)
        np.testing.assert_allclose(out["peak_urad"][r], np.max(np.abs(res), axis=(0, 1)), rtol=1e-9)
    if f_hz > 50:  # ~10 periods per window: the line removes little, RMS ~ A / sqrt(2)
        np.testing.assert_allclose(out["jitter_rms_urad"], amp_urad / math.sqrt(2), rtol=0.02)
    assert np.all(out["peak_urad"] <= amp_urad * 1.5)


def test_jitter_and_peak_of_one_spike_in_a_window() -> None:
    """A spike h at the centre of one window of m (odd) samples, on a line: after the window's
    line the residual is h (1 - 1/m) at the spike and -h/m elsewhere, so the sum of squares of
    that window is h^2 (m - 1)/m; pooled over nw windows, jitter = h sqrt((m-1)/m / (nw m))."""
    m, nw, h = 101, 6, 40.0
    n = m * nw
    los = np.zeros((n, 1, 2)) + (3e-6 + 1e-5 * t_axis(n))[:, None, None]
    los[2 * m + m // 2, 0, 0] += h * 1e-6
    out = metrics(los, window_s=m * T)
    assert out["peak_urad"][0, 0] == pytest.approx(h * (1 - 1 / m), rel=1e-9)
    assert out["jitter_rms_urad"][0, 0] == pytest.approx(h * math.sqrt((m - 1) / m / (nw * m)), rel=1e-9)
    assert out["peak_urad"][0, 1] == pytest.approx(0.0, abs=1e-8)


def test_drift_of_a_ramp_with_an_offset_and_a_partial_window() -> None:
    n = 1234  # not a whole number of windows: the drift uses every sample
    t = t_axis(n)
    los = (5e-4 + 3.25e-5 * t)[:, None, None] * np.array([1.0, -1.0])
    out = metrics(los, window_s=0.1)
    np.testing.assert_allclose(out["drift_urad_per_s"], [[32.5, -32.5]], rtol=1e-10)


def test_los_random_walk_of_a_synthetic_random_walk() -> None:
    """theta = cumulative sum of N(0, q^2 T): var[theta(t+tau) - theta(t)] = q^2 tau.

    Over N = n - m overlapping differences of lag m, var(mean d^2) = (2 s^4 / N)
    sum_{|l|<m} (1 - |l|/m)^2 ~ (4 m / 3N) s^4, so the estimate of q has relative standard
    deviation sqrt(m / (3 N)); each of the 6 estimates must sit within 5 of those, and
    their mean within 5 / sqrt(6).  A drift added to the walk must change nothing.
    """
    n, m, runs = 300_000, 50, 3
    q_urad = np.array([[3.0, 0.4], [12.0, 1.0], [7.5, 2.0]])  # µrad/sqrt(s)
    rng = np.random.default_rng(20260101)
    steps = rng.standard_normal((n, runs, 2)) * q_urad * 1e-6 * math.sqrt(T)
    los = np.cumsum(steps, axis=0) + 4e-5 * t_axis(n)[:, None, None]
    out = metrics(los, window_s=m * T, exposure_s=0.01)
    ratio = out["los_random_walk_urad_rts"] / q_urad
    rel_sd = math.sqrt(m / (3 * (n - m)))
    assert np.all(np.abs(ratio - 1) < 5 * rel_sd), (ratio, rel_sd)
    assert abs(ratio.mean() - 1) < 5 * rel_sd / math.sqrt(ratio.size)
    # a wrong lag (tau taken as window_s while m ticks are used) or sqrt(2) would fail
    assert 5 * rel_sd < 0.05


@pytest.mark.parametrize(("window_s", "m"), [(0.0504, 50), (0.0506, 51), (0.05, 50)])
def test_los_random_walk_of_a_sine_uses_the_lag_of_whole_ticks(window_s: float, m: int) -> None:
    """theta = A sin(w t): theta(t + tau) - theta(t) = 2 A sin(w tau / 2) cos(w t + w tau / 2);
    over whole periods its variance is 2 A^2 sin^2(w tau / 2), with tau = m T the lag of
    m = round(window_s fc) ticks actually used (not window_s itself)."""
    amp, f = 20.0, 3.3
    n = 10_000 + m  # the n - m differences span 33 whole periods
    los = amp * 1e-6 * np.sin(2 * np.pi * f * t_axis(n))[:, None, None] * np.ones((1, 1, 2))
    out = metrics(los, window_s=window_s)
    tau = m * T
    expect = math.sqrt(2 * amp**2 * math.sin(math.pi * f * tau) ** 2 / tau)
    np.testing.assert_allclose(out["los_random_walk_urad_rts"], expect, rtol=1e-9)


def test_exposure_jitter_is_the_error_minus_its_trailing_mean() -> None:
    n, me = 5000, 25
    rng = np.random.default_rng(5)
    los = rng.normal(0.0, 8e-6, (n, 2, 2)) + 1e-5 * np.sin(2 * np.pi * 3.0 * t_axis(n))[:, None, None]
    out = metrics(los, exposure_s=me * T)
    th = los * 1e6
    win = sliding_window_view(th, me, axis=0)  # (n - me + 1, runs, 2, me): samples k-me+1..k
    dev = th[me - 1 :] - win.mean(axis=-1)
    np.testing.assert_allclose(out["exposure_jitter_rms_urad"], np.sqrt(np.mean(dev**2, axis=0)), rtol=1e-9)


def test_exposure_jitter_of_a_sine_is_its_amplitude_times_one_minus_the_moving_mean_gain() -> None:
    """x - trailing mean of me samples has gain |1 - (1/me) sum_j exp(-i w j T)| at w."""
    n, me, f, amp = 20_000, 20, 11.0, 30.0
    los = amp * 1e-6 * np.sin(2 * np.pi * f * t_axis(n))[:, None, None] * np.ones((1, 1, 2))
    out = metrics(los, exposure_s=me * T)
    w = 2 * np.pi * f
    gain = abs(1 - np.mean(np.exp(-1j * w * np.arange(me) * T)))
    np.testing.assert_allclose(out["exposure_jitter_rms_urad"], amp * gain / math.sqrt(2), rtol=2e-3)


def test_rate_error_and_noise_variances() -> None:
    """rate_true = cmd + c + A sin over whole periods: RMS sqrt(c^2 + A^2/2), var A^2/2 (deg/s);
    gyro error G sin: var G^2/2; the ratio A^2/G^2; no gyro error: ratio NaN."""
    n, f = 2000, 10.0  # 20 whole periods
    t = t_axis(n)
    s = np.sin(2 * np.pi * f * t)
    cmd = np.column_stack([0.01 * np.cos(2 * np.pi * 1.5 * t), np.full(n, -0.02)])
    c = np.array([[0.003, 0.0], [-0.001, 0.002]])  # rad/s, (runs, 2)
    a = np.array([[0.004, 0.001], [0.0, 0.0005]])
    g = np.array([[0.002, 0.001], [0.01, 0.0]])
    rate_true = cmd[:, None, :] + c + a * s[:, None, None]
    gyro_err = g * s[:, None, None]
    out = metrics(np.zeros((n, 2, 2)), rate_true, cmd, gyro_err)
    deg = 180 / math.pi
    np.testing.assert_allclose(out["rate_error_rms_dps"], np.sqrt(c**2 + a**2 / 2) * deg, rtol=1e-9)
    np.testing.assert_allclose(out["rate_error_var_dps2"], (a * deg) ** 2 / 2, rtol=1e-9, atol=1e-20)
    np.testing.assert_allclose(out["gyro_noise_var_dps2"], (g * deg) ** 2 / 2, rtol=1e-9, atol=1e-20)
    ratio = out["rate_noise_ratio"]
    assert np.isnan(ratio[1, 1])
    mask = g > 0
    np.testing.assert_allclose(ratio[mask], a[mask] ** 2 / g[mask] ** 2, rtol=1e-9, atol=1e-20)
    # a payload that follows the command exactly
    out0 = metrics(np.zeros((n, 1, 2)), np.broadcast_to(cmd[:, None, :], (n, 1, 2)).copy(), cmd)
    np.testing.assert_allclose(out0["rate_error_rms_dps"], 0.0, atol=1e-15)
    # a gyro bias does not count in the variance
    biased = metrics(np.zeros((n, 2, 2)), rate_true, cmd, gyro_err + g * 0.5e3)
    np.testing.assert_allclose(biased["gyro_noise_var_dps2"], (g * deg) ** 2 / 2, rtol=1e-6, atol=1e-20)


@pytest.mark.xfail(
    strict=True,
    reason="metrics.py: the ratio is NaN only when sigma^2 == 0 exactly; a constant gyro error "
    "(bias, no noise) has a float variance ~1e-28 and gives a ratio ~1e20 (reported, not fixed here)",
)
def test_rate_noise_ratio_is_nan_for_a_gyro_error_without_noise() -> None:
    n = 2000
    rate_true = 1e-3 * np.sin(np.arange(n) * 0.1)[:, None, None] * np.ones((1, 1, 2))
    gyro_err = np.full((n, 1, 2), 0.5)  # a pure bias, no noise
    out = metrics(np.zeros((n, 1, 2)), rate_true, None, gyro_err)
    assert np.all(np.isnan(out["rate_noise_ratio"]))


def test_warmup_is_discarded_from_every_metric() -> None:
    """Samples before k0 = round(warmup_s * fc) change nothing; the sample at k0 counts."""
    n, k0 = 3000, 250
    rng = np.random.default_rng(9)
    t = t_axis(n)
    los = 2e-6 * np.sin(2 * np.pi * 4.0 * t)[:, None, None] + rng.normal(0, 1e-6, (n, 2, 2)) + 1e-5 * t[:, None, None]
    rate = rng.normal(0, 1e-3, (n, 2, 2))
    cmd = np.zeros((n, 2))
    gyro = rng.normal(0, 2e-3, (n, 2, 2))
    ref = metrics(los[k0:], rate[k0:], cmd[k0:], gyro[k0:], warmup_s=0.0)
    dirty = [x.copy() for x in (los, rate, gyro)]
    for x in dirty:
        x[:k0] = rng.normal(0, 1.0, x[:k0].shape) + 1e3  # a huge transient
    got = metrics(dirty[0], dirty[1], cmd, dirty[2], warmup_s=k0 * T)
    for k in KEYS:
        np.testing.assert_allclose(got[k], ref[k], rtol=1e-9, atol=1e-12, err_msg=k)
    spiked = dirty[0].copy()
    spiked[k0] += 1e-3
    hit = metrics(spiked, dirty[1], cmd, dirty[2], warmup_s=k0 * T)
    assert np.all(hit["peak_urad"] > 100 * ref["peak_urad"])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_window_longer_than_the_record_after_warmup_is_refused() -> None:
    """Not documented in the module: today numpy's own ValueError (an empty maximum).  The
    scenario refuses such a configuration first (duration_s must exceed warmup + window)."""
    los = np.zeros((500, 1, 2)) + t_axis(500)[:, None, None]
    with pytest.raises(ValueError):
        metrics(los, window_s=0.6)
    with pytest.raises(ValueError):
        metrics(los, warmup_s=0.45, window_s=0.1)
