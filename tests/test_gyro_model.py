"""Tests of the gyro model (models/gyro.py, models/gyro_signal.py): schema, presets, sampling semantics, oracles."""

from __future__ import annotations

import math

import allantools
import numpy as np
import pytest
from pydantic import ValidationError
from scipy import linalg, signal

from models import gyro
from models.base.errors import ScenarioError
from models.gyro import (
    ARNoise,
    GyroConfig,
    IEEENoise,
    list_presets,
    resolve_gyro,
)
from models.gyro_signal import apply_output, gyro_error, gyro_signal

DEG = math.pi / 180.0


def ieee(**kw: float) -> dict:
    return {"model": "ieee", **kw}


# ---------------------------------------------------------------------------- schema


@pytest.mark.parametrize("model", [IEEENoise, ARNoise, GyroConfig])
def test_every_field_is_described(model: type) -> None:
    for name, field in model.model_fields.items():
        assert field.description, f"{model.__name__}.{name} has no description"


def test_ieee_and_ar_together_is_impossible() -> None:
    with pytest.raises(ValidationError):
        GyroConfig(
            noise={
                "model": "ieee",
                "noise_density_dps_rthz": 0.01,
                "coefficients": [0.5],
                "driving_std_dps": 0.1,
                "sample_hz": 250,
            }
        )
    with pytest.raises(ValidationError):
        GyroConfig(noise={"noise_density_dps_rthz": 0.01})  # no discriminator


def test_nonstationary_ar_is_refused() -> None:
    with pytest.raises(ValueError, match="not stationary"):
        ARNoise(model="ar", coefficients=[1.0, 0.1], driving_std_dps=0.1, sample_hz=250)
    with pytest.raises(ValueError, match="not stationary"):
        ARNoise(model="ar", coefficients=[1.0], driving_std_dps=0.1, sample_hz=250)
    ARNoise(model="ar", coefficients=[1.9, -0.95], driving_std_dps=0.1, sample_hz=250)


def test_white_hold_needs_ieee_noise() -> None:
    with pytest.raises(ValidationError, match="white_hold_s"):
        GyroConfig(preset=None, white_hold_s=0.01)
    GyroConfig(noise=ieee(noise_density_dps_rthz=0.01), white_hold_s=0.01)


def test_unknown_keys_and_negative_values_are_refused() -> None:
    with pytest.raises(ValidationError):
        GyroConfig(arw_deg_rth=2.0)
    with pytest.raises(ValidationError):
        GyroConfig(noise=ieee(noise_density_dps_rthz=-1.0))


# --------------------------------------------------------------------------- presets


def test_presets_are_listed_and_cite_their_source() -> None:
    names = list_presets()
    assert {"seed_gyro", "adis16405", "mpu6050"} <= set(names)
    for name in names:
        cfg = resolve_gyro(GyroConfig(preset=name))
        assert cfg.source and len(cfg.source) > 40
        assert cfg.noise is not None


def test_preset_with_override() -> None:
    cfg = resolve_gyro(GyroConfig(preset="adis16405", bandwidth_hz=100.0, latency_s=0.001))
    assert cfg.bandwidth_hz == 100.0 and cfg.latency_s == 0.001
    assert cfg.noise.noise_density_dps_rthz == 0.05  # kept from the preset
    assert cfg.quantization_dps == 0.05
    # a user noise replaces the preset noise as a whole (no merge of terms)
    cfg = resolve_gyro(GyroConfig(preset="adis16405", noise=ieee(noise_density_dps_rthz=0.01)))
    assert cfg.noise.noise_density_dps_rthz == 0.01
    assert cfg.noise.bias_instability_dph == 0.0
    cfg = resolve_gyro(
        GyroConfig(
            preset="adis16405",
            noise={"model": "ar", "coefficients": [0.5], "driving_std_dps": 0.1, "sample_hz": 100},
        )
    )
    assert isinstance(cfg.noise, ARNoise)


def test_resolve_is_idempotent() -> None:
    once = resolve_gyro(GyroConfig(preset="mpu6050", latency_s=0.002))
    assert resolve_gyro(once) == once


def test_unknown_preset() -> None:
    with pytest.raises(ScenarioError) as info:
        resolve_gyro(GyroConfig(preset="nope"), file="scen.yaml")
    err = info.value
    assert err.key == "gyro.preset" and err.file == "scen.yaml"
    assert "unknown preset 'nope'; known: " in err.message
    assert "adis16405" in err.message and "seed_gyro" in err.message
    with pytest.raises(ScenarioError):
        resolve_gyro(GyroConfig(preset="../gyros/adis16405"))


def test_cross_checks_run_on_the_merged_config() -> None:
    # the noise comes from the preset: valid once merged
    cfg = resolve_gyro(GyroConfig(preset="adis16405", white_hold_s=0.001))
    assert cfg.white_hold_s == 0.001 and isinstance(cfg.noise, IEEENoise)
    # an AR preset cannot hold IEEE white noise
    with pytest.raises(ScenarioError) as info:
        resolve_gyro(GyroConfig(preset="seed_gyro", white_hold_s=0.01), file="s.yaml")
    assert info.value.key == "gyro.white_hold_s"


def test_adis16405_derived_arw_matches_datasheet() -> None:
    cfg = resolve_gyro(GyroConfig(preset="adis16405"))
    arw = gyro.derived_arw_deg_rth(cfg.noise.noise_density_dps_rthz)
    assert arw == pytest.approx(2.0, rel=0.1)  # data sheet: 2.0 deg/sqrt(h)


def test_mpu6050_total_rms_matches_datasheet() -> None:
    """Data sheet: 0.05 deg/s-rms total noise at DLPF 100 Hz, from 0.005 deg/s/sqrt(Hz)."""
    e = gyro_error(GyroConfig(preset="mpu6050"), [1, 2], 60_000, 2000.0, 1000.0)
    assert np.std(e) / DEG == pytest.approx(0.05, rel=0.10)


def test_seed_gyro_reproduces_the_seed_numbers() -> None:
    """Raw std 0.1763 deg/s; the section-4 Kalman filter (AR(2) model) leaves 0.0712."""
    cfg = resolve_gyro(GyroConfig(preset="seed_gyro"))
    nz = cfg.noise
    z = gyro_error(cfg, [1, 2, 3, 4], 250 * 400, 250.0, 250.0) / DEG
    assert np.std(z) == pytest.approx(0.1763, rel=0.03)
    # the seed's filter: state (x(k), x(k-1)), Phi from a1, a2, Q = sigma_w^2, R = floor^2,
    # steady-state gain, output C x_hat(k|k)
    a1, a2 = nz.coefficients
    phi = np.array([[a1, a2], [1.0, 0.0]])
    c = np.array([[1.0, 0.0]])
    q = np.diag([nz.driving_std_dps**2, 0.0])
    r = np.array([[nz.white_floor_std_dps**2]])
    p = linalg.solve_discrete_are(phi.T, c.T, q, r)
    k = p @ c.T / (c @ p @ c.T + r)
    a_f = (np.eye(2) - k @ c) @ phi
    num, den = signal.ss2tf(a_f, k, c, np.zeros((1, 1)))
    filt = signal.lfilter(num[0], den, z, axis=0)[2000:]
    assert np.std(filt) == pytest.approx(0.0712, rel=0.05)


# ------------------------------------------------------------- record and semantics


def test_shape_determinism_and_batch() -> None:
    cfg = GyroConfig(preset="adis16405", bias_dps=(0.1, -0.2))
    a = gyro_error(cfg, [7, 8], 500, 2000.0, 1000.0)
    assert a.shape == (500, 2, 2) and a.dtype == np.float64
    np.testing.assert_array_equal(a, gyro_error(cfg, [7, 8], 500, 2000.0, 1000.0))
    one = np.concatenate([gyro_error(cfg, [s], 500, 2000.0, 1000.0) for s in (7, 8)], axis=1)
    np.testing.assert_array_equal(a, one)
    assert not np.array_equal(a[:, 0], a[:, 1])  # runs differ
    assert not np.array_equal(a[:, :, 0], a[:, :, 1])  # axes differ
    assert gyro_error(cfg, [], 10, 2000.0, 1000.0).shape == (10, 0, 2)


def test_longer_run_starts_with_the_same_noise() -> None:
    cfg = GyroConfig(preset="seed_gyro")
    a = gyro_error(cfg, [3], 1000, 2000.0, 1000.0)
    b = gyro_error(cfg, [3], 3000, 2000.0, 1000.0)
    np.testing.assert_array_equal(a, b[:1000])


def test_no_noise_gives_the_bias() -> None:
    e = gyro_error(GyroConfig(bias_dps=(1.0, -2.0)), [0], 5, 100.0, 100.0)
    np.testing.assert_allclose(e[:, 0, :], np.tile([DEG, -2 * DEG], (5, 1)))


def test_white_allan_at_one_second_in_datasheet_units() -> None:
    nd, fs = 0.05, 200.0
    e = gyro_error(GyroConfig(noise=ieee(noise_density_dps_rthz=nd)), [1], 400_000, fs, fs)
    av = []
    for ax in range(2):
        _, ad, _, _ = allantools.oadev(e[:, 0, ax] / DEG, rate=fs, data_type="freq", taus=[1.0])
        av.append(ad[0] ** 2)
    assert math.sqrt(np.mean(av)) == pytest.approx(nd / math.sqrt(2), rel=0.05)


def test_bias_instability_and_rrw_in_datasheet_units() -> None:
    """B in deg/h gives an Allan floor 0.664 B; K in deg/h/sqrt(h) gives K sqrt(tau/3)."""
    fs, taus = 5.0, np.array([30.0, 100.0, 300.0])
    cfg = GyroConfig(noise=ieee(bias_instability_dph=20.0))
    e = gyro_error(cfg, [1, 2, 3, 4], 50_000, fs, fs) / DEG * 3600.0  # deg/h
    av = [
        allantools.oadev(e[:, r, a], rate=fs, data_type="freq", taus=taus)[1] ** 2 for r in range(4) for a in range(2)
    ]
    floor = np.sqrt(np.mean(av, axis=0))
    np.testing.assert_allclose(floor, 0.664 * 20.0, rtol=0.2)
    k = 3.0  # deg/h/sqrt(h) = (deg/h) / sqrt(3600 s)
    cfg = GyroConfig(noise=ieee(rate_random_walk_dph_rth=k))
    e = gyro_error(cfg, [1, 2, 3, 4], 50_000, fs, fs) / DEG * 3600.0
    av = [
        allantools.oadev(e[:, r, a], rate=fs, data_type="freq", taus=taus)[1] ** 2 for r in range(4) for a in range(2)
    ]
    rrw = np.sqrt(np.mean(av, axis=0)) / np.sqrt(taus / 3.0) * 60.0  # (deg/h)/sqrt(s) * 60
    np.testing.assert_allclose(rrw, k, rtol=0.2)


def test_white_variance_at_physics_rate_and_held() -> None:
    nd, fp = 0.02, 2000.0
    cfg = GyroConfig(noise=ieee(noise_density_dps_rthz=nd))
    e = gyro_error(cfg, [1], 200_000, fp, fp) / DEG
    assert np.var(e) == pytest.approx(nd**2 * fp / 2, rel=0.02)
    hold = 0.005  # 10 physics steps
    e = gyro_error(cfg.model_copy(update={"white_hold_s": hold}), [1], 200_000, fp, fp) / DEG
    assert np.var(e) == pytest.approx(nd**2 / (2 * hold), rel=0.03)
    blocks = e[:, 0, 0].reshape(-1, 10)
    assert np.all(blocks == blocks[:, :1])
    with pytest.raises(ValueError, match="white_hold_s"):
        gyro_error(cfg.model_copy(update={"white_hold_s": 0.00125}), [1], 10, fp, fp)


def test_bandwidth_limits_the_white_noise() -> None:
    nd, fn, z = 0.02, 40.0, 0.7071
    cfg = GyroConfig(noise=ieee(noise_density_dps_rthz=nd), bandwidth_hz=fn, bandwidth_damping=z)
    e = gyro_error(cfg, [2], 400_000, 8000.0, 1000.0) / DEG
    assert np.var(e) == pytest.approx(nd**2 * math.pi * fn / (4 * z), rel=0.03)


def test_output_rate_sample_and_hold() -> None:
    cfg = GyroConfig(noise=ieee(noise_density_dps_rthz=0.01), output_hz=250.0)
    e = gyro_error(cfg, [1], 400, 2000.0, 1000.0)[:, 0, 0].reshape(-1, 4)
    assert np.all(e == e[:, :1])
    assert np.all(np.diff(e[:, 0]) != 0)
    # output faster than control: the controller sees every 4th sample of the fast record
    fast = gyro_error(cfg.model_copy(update={"output_hz": 2000.0}), [1], 800, 2000.0, 2000.0)
    slow = gyro_error(cfg.model_copy(update={"output_hz": 2000.0}), [1], 200, 2000.0, 500.0)
    np.testing.assert_array_equal(slow, fast[::4])


@pytest.mark.parametrize("bandwidth", [None, 100.0])
def test_latency_shifts_the_noise(bandwidth: float | None) -> None:
    cfg = GyroConfig(preset="adis16405", bandwidth_hz=bandwidth)
    base = gyro_error(cfg, [5], 400, 2000.0, 1000.0)
    late = gyro_error(cfg.model_copy(update={"latency_s": 0.003}), [5], 400, 2000.0, 1000.0)
    np.testing.assert_allclose(late[3:], base[:-3], rtol=0, atol=1e-15)
    # 2.5 ms at 1 kHz output: the latest sample at or before k - 2.5 ms is k - 3 ms
    odd = gyro_error(cfg.model_copy(update={"latency_s": 0.0025}), [5], 400, 2000.0, 1000.0)
    np.testing.assert_allclose(odd, late, rtol=0, atol=1e-15)


def test_latency_longer_than_the_run_with_calibration() -> None:
    cfg = GyroConfig(preset="adis16405", startup_calibration_s=0.5)
    base = gyro_error(cfg, [4], 300, 2000.0, 1000.0)
    late = gyro_error(cfg.model_copy(update={"latency_s": 1.0}), [4], 1300, 2000.0, 1000.0)
    np.testing.assert_allclose(late[1000:], base, rtol=0, atol=1e-15)
    # a run shorter than the latency sees only samples from before t = 0
    short = gyro_error(cfg.model_copy(update={"latency_s": 1.0}), [4], 500, 2000.0, 1000.0)
    np.testing.assert_allclose(short, late[:500], rtol=0, atol=1e-15)


def test_calibration_removes_the_bias() -> None:
    nd, fo, t_cal = 0.05, 1000.0, 2.0
    cfg = GyroConfig(noise=ieee(noise_density_dps_rthz=nd), bias_dps=(3.0, -1.5), startup_calibration_s=t_cal)
    e = gyro_error(cfg, list(range(20)), 1000, fo, fo) / DEG
    means = e.mean(axis=0)  # (runs, axes)
    sigma = nd * math.sqrt(fo / 2)
    expect = sigma * math.sqrt(1 / (t_cal * fo) + 1 / 1000)
    assert np.sqrt(np.mean(means**2)) == pytest.approx(expect, rel=0.25)
    uncal = gyro_error(cfg.model_copy(update={"startup_calibration_s": 0.0}), [0], 1000, fo, fo)
    np.testing.assert_allclose(uncal[:, 0].mean(axis=0) / DEG, [3.0, -1.5], atol=0.02)


@pytest.mark.parametrize(
    ("physics", "control", "output", "match"),
    [
        (2000.0, 1000.0, 300.0, "physics_hz / output_hz"),
        (2000.0, 400.0, 500.0, "integer multiples"),
        (2000.0, 300.0, None, "physics_hz / control_hz"),
    ],
)
def test_rate_mismatch_is_refused(physics: float, control: float, output: float | None, match: str) -> None:
    cfg = GyroConfig(output_hz=output)
    with pytest.raises(ValueError, match=match):
        gyro_error(cfg, [1], 10, physics, control)


def test_ar_sample_rate_must_divide_physics() -> None:
    with pytest.raises(ValueError, match="sample_hz"):
        gyro_error(GyroConfig(preset="seed_gyro"), [1], 10, 1100.0, 1100.0)


# ----------------------------------------------------------------- deterministic path


def test_signal_matrix_scale_and_misalignment() -> None:
    cfg = GyroConfig(scale_factor_error_ppm=(1000.0, -500.0), misalignment_mrad=(2.0, -3.0))
    m = gyro_signal(cfg, 1000.0).matrix
    assert m.shape == (2, 3)
    np.testing.assert_allclose(m[0], 1.001 * np.array([math.sin(2e-3), 0, math.cos(2e-3)]))
    np.testing.assert_allclose(m[1], 0.9995 * np.array([math.sin(-3e-3), math.cos(-3e-3), 0]))
    ideal = gyro_signal(GyroConfig(), 1000.0)
    np.testing.assert_array_equal(ideal.matrix, [[0, 0, 1], [0, 1, 0]])
    assert ideal.lp_coeffs is None


def test_signal_lowpass_and_units() -> None:
    sig = gyro_signal(GyroConfig(preset="mpu6050", latency_s=0.002), 1000.0)
    b0, b1, b2, a1, a2 = sig.lp_coeffs
    assert (b0 + b1 + b2) / (1 + a1 + a2) == pytest.approx(1.0, rel=1e-12)
    # the continuous filter, to the accuracy of a first-order hold at fs/f = 10 and 50
    _, h = signal.freqz([b0, b1, b2], [1, a1, a2], worN=[20.0, 98.0], fs=1000.0)
    wn = 2 * math.pi * 98.0
    f = 2 * math.pi * np.array([20.0, 98.0])
    _, hc = signal.freqs([wn**2], [1.0, 2 * 0.7071 * wn, wn**2], worN=f)
    assert abs(h[0]) == pytest.approx(abs(hc[0]), rel=0.005)
    assert abs(h[1]) == pytest.approx(abs(hc[1]), rel=0.05)
    assert abs(hc[1]) == pytest.approx(1 / math.sqrt(2), rel=1e-3)  # -3 dB at 98 Hz
    assert sig.quantum_rad_s == pytest.approx(DEG / 131)
    assert sig.range_rad_s == pytest.approx(250 * DEG)
    assert sig.latency_s == 0.002 and sig.output_hz == 1000.0


def test_apply_output_quantises_then_saturates() -> None:
    sig = gyro_signal(GyroConfig(quantization_dps=0.05, range_dps=1.0), 1000.0)
    q = 0.05 * DEG
    y = np.array([0.26 * q, 0.74 * q, -1.6 * q, 2.0 * DEG, -5.0 * DEG])
    np.testing.assert_allclose(apply_output(y, sig), [0.0, q, -2 * q, DEG, -DEG])
    plain = gyro_signal(GyroConfig(range_dps=1.0), 1000.0)
    np.testing.assert_array_equal(apply_output(np.array([0.001, -0.01]), plain), [0.001, -0.01])
