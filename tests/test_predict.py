"""Unit tests of the prediction machinery (controllers/predict.py, controllers/isolation.py,
the extended loop of controllers/linear_loop.py), each against an independent oracle:

* the gyro-error PSD at the ticks against a Welch estimate of ``models.gyro_signal.gyro_error``
  (band powers), for white, held white, AR with its floor, bias instability with the gyro
  low-pass, and gyro output rates below and above the control rate;
* the extended MIMO loop against ``AxisLoop.closed_loop`` (command and noise channels);
* the metric weightings against exact finite-window sums (Toeplitz traces);
* the white-noise rate ratio against the discrete Lyapunov H2 norm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from controllers.freq import bandwidth_peak, freq_resp, freq_resp_batch, margins_from_data
from controllers.isolation import base_couplings
from controllers.linear_loop import loop_system
from controllers.predict import (
    drift_weight,
    exposure_weight,
    freq_grid,
    gyro_noise_psd,
    jitter_weight,
    predict_built,
    random_walk_weight,
)
from models.gyro import GyroConfig, resolve_gyro
from models.gyro_signal import gyro_error
from sim.core.resolve import resolve
from sim.core.scenario import load_scenario
from sim.studies.analyze import prediction_flags

GYROS = {
    "white_physics": ({"noise": {"model": "ieee", "noise_density_dps_rthz": 0.02}}, 4000, 1000),
    "held_white": ({"noise": {"model": "ieee", "noise_density_dps_rthz": 0.014}, "white_hold_s": 0.01}, 4000, 1000),
    "ar_seed_1khz": ({"preset": "seed_gyro_1khz"}, 4000, 1000),
    "ar_seed_250hz_held": ({"preset": "seed_gyro"}, 4000, 1000),
    "adxrs453_lp_bi": ({"preset": "adxrs453", "quantization_dps": 0.0}, 4000, 1000),
    "slow_output": (
        {"noise": {"model": "ieee", "noise_density_dps_rthz": 0.02}, "bandwidth_hz": 60.0, "output_hz": 500},
        4000,
        1000,
    ),
    "fast_output": (
        {"noise": {"model": "ieee", "noise_density_dps_rthz": 0.02}, "bandwidth_hz": 300.0, "output_hz": 2000},
        4000,
        1000,
    ),
}


@pytest.mark.parametrize("case", list(GYROS))
def test_gyro_psd_at_ticks_matches_welch(case: str) -> None:
    """Band powers of the predicted PSD at the ticks equal those of gyro_error's output."""
    data, fp, fc = GYROS[case]
    cfg = resolve_gyro(GyroConfig.model_validate(data))
    n = 2**17
    x = gyro_error(cfg, list(range(6)), n, fp, fc)[:, :, 0]
    x = x - x.mean(axis=0)
    fw, pw = signal.welch(x, fs=fc, nperseg=2**13, axis=0)
    pw = pw.mean(axis=1)
    f = np.linspace(1e-3, fc / 2, 200_001)
    s = sum(gyro_noise_psd(cfg, fp, fc, f).values())
    for lo, hi in ((0.5, 3.0), (3.0, 20.0), (20.0, 100.0), (100.0, 0.49 * fc)):
        m = (fw >= lo) & (fw < hi)
        sim = np.trapezoid(pw[m], fw[m])
        mm = (f >= fw[m][0]) & (f <= fw[m][-1])
        pred = np.trapezoid(s[mm], f[mm])
        assert sim == pytest.approx(pred, rel=0.06), (case, lo, hi, sim, pred)
    # and the whole variance of the sequence
    var_pred = np.trapezoid(s, f)
    assert np.var(x, axis=0).mean() == pytest.approx(var_pred, rel=0.06 if "bi" not in case else 0.15)


def test_quantization_and_components_named() -> None:
    cfg = resolve_gyro(GyroConfig.model_validate({"preset": "adxrs453"}))
    f = np.array([1.0, 10.0])
    s = gyro_noise_psd(cfg, 4000, 1000, f)
    assert set(s) == {"gyro_white", "bias_instability", "quantization"}
    q = math.radians(0.0125)
    assert s["quantization"] == pytest.approx(2 * q * q / 12 / 1000)


CASES = {
    "seed": ("scenarios/paper_rate_noise.yaml", []),
    "vehicle": ("scenarios/vehicle_vibration.yaml", []),
    "latency": (
        "scenarios/vehicle_vibration.yaml",
        [
            "gyro.latency_s=0.00075",
            "controller.closed_loop=null",
            "controller.gains={azimuth: {kp: 30, ki: 1000}, elevation: {kp: 15, ki: 600}}",
        ],
    ),
    "current": (
        "scenarios/quickstart.yaml",
        ["motor.amplifier.mode=current", "motor.amplifier.current_limit_a=20", "controller.k_pwm=1"],
    ),
    "kalman": (
        "scenarios/compare_paper.yaml",
        [
            "controller.closed_loop=null",
            "controller.gains={azimuth: {kp: 4, ki: 8}, elevation: {kp: 1.6, ki: 3.2}}",
            "denoiser={name: kalman-ar2, params: {from_gyro: true}}",
        ],
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_extended_loop_matches_closed_loop(case: str) -> None:
    """With the base inputs the loop is still the one of AxisLoop.closed_loop()."""
    path, sets = CASES[case]
    b = resolve(load_scenario(path, sets), path)
    cps = base_couplings(b.scenario.gimbal, b.motors)
    f = np.array([0.3, 1.0, 5.0, 20.0, 60.0, 200.0, 450.0])
    for axis, loop in b.loops.items():
        ls = loop_system(loop, cps[axis])
        h = freq_resp_batch(ls.sys, f)
        cl = loop.closed_loop()
        for out, inp, key in (("y", "n", "noise"), ("y", "r", "command")):
            i, j = ls.index(out, inp)
            ref = freq_resp(cl[key], 2 * np.pi * f)
            np.testing.assert_allclose(h[:, i, j], ref, rtol=1e-7, atol=1e-12)
        # the LOS increment is the rate integrated over the tick: d = T y at low frequency
        i, j = ls.index("dtheta", "n")
        iy, _ = ls.index("y", "n")
        assert h[0, i, j] == pytest.approx(h[0, iy, j] * loop.t, rel=2e-3)


def _residual_trace(m: int, acov: np.ndarray) -> float:
    """Exact E[pooled squared residual] of the windowed LS line for increments with
    autocovariance ``acov`` (lags 0..m-2): trace(M R M^T)/m, M = (I - P) S."""
    s_mat = np.tril(np.ones((m, m - 1)), -1)  # theta_j = sum_{i<j} d_i
    t = np.arange(m) - (m - 1) / 2
    basis = np.stack([np.ones(m) / math.sqrt(m), t / np.linalg.norm(t)])
    proj = np.eye(m) - basis.T @ basis
    mm = proj @ s_mat
    idx = np.arange(m - 1)
    r = acov[np.abs(idx[:, None] - idx[None, :])]
    return float(np.trace(mm @ r @ mm.T) / m)


@pytest.mark.parametrize("m", [20, 200, 1000])
def test_jitter_weight_exact_for_white_and_ar1(m: int) -> None:
    fc = 1000.0
    f = np.linspace(1e-9, fc / 2, 400_001)
    w = jitter_weight(f, fc, m)
    # white increments of unit variance: one-sided PSD 2/fc
    pred = np.trapezoid(w * 2 / fc, f)
    assert pred == pytest.approx(_residual_trace(m, np.r_[1.0, np.zeros(m)]), rel=1e-4)
    # AR(1) increments, phi = 0.95
    phi = 0.95
    s = 2 / fc / np.abs(1 - phi * np.exp(-2j * np.pi * f / fc)) ** 2
    acov = phi ** np.arange(m) / (1 - phi**2)
    assert np.trapezoid(w * s, f) == pytest.approx(_residual_trace(m, acov), rel=1e-4)


def test_jitter_weight_series_joins_closed_form() -> None:
    """The Taylor branch (m x < 1/2) and the closed form agree at the switch."""
    fc, m = 1000.0, 1000
    x_sw = 0.5 / m
    f = np.array([0.999, 1.001]) * x_sw * fc / (2 * np.pi)
    w = jitter_weight(f, fc, m)
    assert w[0] == pytest.approx(w[1], rel=1e-2)
    assert np.all(jitter_weight(np.geomspace(1e-10, 0.1, 50), fc, m) >= 0)


def test_exposure_and_random_walk_weights_exact_for_white() -> None:
    fc = 1000.0
    f = np.linspace(1e-9, fc / 2, 200_001)
    for n_e in (2, 10, 33):
        pred = np.trapezoid(exposure_weight(f, fc, n_e) * 2 / fc, f)
        exact = sum(((n_e - 1 - l_) / n_e) ** 2 for l_ in range(n_e - 1))
        assert pred == pytest.approx(exact, rel=1e-4)
    m = 250
    pred = np.trapezoid(random_walk_weight(f, fc, m) * 2 / fc, f)
    assert pred == pytest.approx(m / (m / fc), rel=1e-4)  # var of a sum of m / tau


def test_drift_weight_is_the_ls_slope() -> None:
    """The parabolic weight of the LS slope: a constant rate c has slope c; a sine's
    slope over whole periods is small, and the exact LS slope matches."""
    t0, t1 = 1.0, 21.0
    assert abs(drift_weight(np.array([1e-12]), t0, t1)[0]) == pytest.approx(1.0)
    fs = 1000.0
    t = np.arange(int(t0 * fs), int(t1 * fs)) / fs
    for f in (0.03, 0.1, 0.37):
        rate = np.cos(2 * np.pi * f * t)
        theta = np.cumsum(rate) / fs
        tc = t - t.mean()
        slope = (tc * theta).sum() / (tc**2).sum()
        w = drift_weight(np.array([f]), t0, t1)[0]
        assert slope == pytest.approx(np.real(w), abs=2e-3)


def test_white_rate_ratio_equals_h2_norm() -> None:
    """The seed loop: held white noise, the PSD integral equals noise_gain_held."""
    path = "scenarios/paper_rate_noise.yaml"
    b = resolve(load_scenario(path), path)
    p = predict_built(b)
    assert p.applies
    for axis, loop in b.loops.items():
        want = loop.noise_gain_held(10)
        assert p.axes[axis].metrics["rate_noise_ratio"] == pytest.approx(want, rel=2e-3)
        assert p.axes[axis].metrics["gyro_noise_var_dps2"] == pytest.approx(0.0099, rel=2e-3)


def test_not_applicable_reasons() -> None:
    path = "scenarios/quickstart.yaml"
    b = resolve(load_scenario(path, ["denoiser={name: wavelet-causal}"]), path)
    p = predict_built(b)
    assert not p.applies and "not LTI" in p.reasons[0]
    b = resolve(load_scenario(path, ["command.sines=[{axis: azimuth, amplitude_dps: 1, frequency_hz: 2}]"]), path)
    assert not predict_built(b).applies


def test_base_couplings_geometry() -> None:
    """Elevation sees only pitch; the cross-elevation rate sees roll through sin(el)."""
    path = "scenarios/vehicle_vibration.yaml"
    b = resolve(load_scenario(path), path)
    cps = base_couplings(b.scenario.gimbal, b.motors)
    el = math.radians(b.scenario.gimbal.elevation_deg)
    assert cps["azimuth"].direct[0] == pytest.approx(-math.sin(el))
    assert cps["elevation"].joint_axis == (0.0, 1.0, 0.0)
    ls = loop_system(b.loops["elevation"], cps["elevation"])
    h = freq_resp_batch(ls.sys, np.array([1.0, 10.0]))
    for inp in ("b_roll", "b_yaw"):
        i, j = ls.index("y", inp)
        assert np.all(np.abs(h[:, i, j]) == 0)
    # far above the loop bandwidth the roll reaches the cross-elevation rate almost directly
    ls = loop_system(b.loops["azimuth"], cps["azimuth"])
    i, j = ls.index("y", "b_roll")
    assert abs(freq_resp_batch(ls.sys, np.array([300.0]))[0, i, j]) == pytest.approx(math.sin(el), rel=0.25)


def test_margins_from_response_on_the_model() -> None:
    """The grid reading of margins and bandwidth equals the model's report()."""
    path = "scenarios/vehicle_vibration.yaml"
    b = resolve(load_scenario(path), path)
    f = np.geomspace(0.5, 450, 400)
    for loop in b.loops.values():
        rep = loop.report()
        m = margins_from_data(f, freq_resp(loop.open_loop(), 2 * np.pi * f))
        bw = bandwidth_peak(f, freq_resp(loop.closed_loop()["command"], 2 * np.pi * f))
        assert m["crossover_hz"] == pytest.approx(rep.crossover_hz, rel=2e-3)
        assert m["phase_margin_deg"] == pytest.approx(rep.phase_margin_deg, abs=0.1)
        assert m["gain_margin_db"] == pytest.approx(rep.gain_margin_db, abs=0.05)
        assert bw["bandwidth_hz"] == pytest.approx(rep.bandwidth_hz, rel=5e-3)


def test_prediction_flags() -> None:
    v = np.array([10.0, 10.2, 9.8, 10.1, 9.9])
    assert not prediction_flags(v, 10.05)["flag"]  # inside the CI
    assert not prediction_flags(v, 10.5)["flag"]  # outside the CI but within 10 %
    assert prediction_flags(v, 12.0)["flag"]
    assert not prediction_flags(np.array([5.0, 15.0]), 12.0)["flag"]  # a wide CI


def test_grid_reaches_the_slowest_flicker_corner() -> None:
    f = freq_grid(1000.0)
    assert f[0] <= 1e-7 and f[-1] < 500.0
