"""The gyro error does not depend on the physics rate (issue 10, item 4, first bullet).

A gyro's ND is its one-sided density at its output: its output samples (at ``output_hz``,
or at the control ticks) have variance ``ND^2 f / 2`` whatever ``physics_hz`` is, and the
whole record is generated on the output grid, so it is bit-identical across physics rates
for the same seed (docs/conventions.md §3).  The oracle is a few lines of numpy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.predict_spectra import gyro_noise_psd
from models.gyro import GyroConfig
from models.gyro_signal import gyro_error

DEG = math.pi / 180.0
ND = 0.01  # deg/s/sqrt(Hz)


@pytest.mark.parametrize("output_hz", [None, 500.0, 2000.0])
@pytest.mark.parametrize("physics_hz", [2000.0, 8000.0])
def test_white_output_variance_is_nd2_f_over_2(physics_hz: float, output_hz: float | None) -> None:
    """The audit's case: ND 0.01 gave 0.0149 / 0.0283 deg/s at 2 / 8 kHz physics, 1 kHz ticks."""
    fc = 1000.0
    cfg = GyroConfig(noise={"model": "ieee", "noise_density_dps_rthz": ND}, output_hz=output_hz)
    fo = output_hz or fc
    e = gyro_error(cfg, [1, 2], 100_000, physics_hz, fc) / DEG  # (ticks, runs, axes), deg/s
    fs = fc  # rate of the samples looked at
    if fo < fc:  # each output sample held over fc / fo ticks: take one per output sample
        e, fs = e[:: int(fc / fo)], fo
    x = e.reshape(e.shape[0], -1)
    assert np.var(x) == pytest.approx(ND**2 * fo / 2, rel=0.02)
    # flat one-sided periodogram in two halves of the band (numpy only): ND^2 at the
    # output rate; a faster output read at every (fo / fc)-th sample aliases into the ticks
    seg = x[: (x.shape[0] // 1000) * 1000].T.reshape(-1, 1000)
    p = 2.0 * np.abs(np.fft.rfft(seg, axis=1)) ** 2 / (fs * seg.shape[1])
    p = p.mean(axis=0)[1:-1]
    half = p.size // 2
    np.testing.assert_allclose([p[:half].mean(), p[half:].mean()], ND**2 * max(fo / fc, 1.0), rtol=0.03)


GYROS = {
    "white": {"noise": {"model": "ieee", "noise_density_dps_rthz": ND}},
    "adis16405 (low-pass, flicker, latency, calibration)": {
        "preset": "adis16405",
        "latency_s": 0.002,
        "startup_calibration_s": 0.05,
    },
    "held white, slow output": {
        "noise": {"model": "ieee", "noise_density_dps_rthz": ND, "rate_random_walk_dph_rth": 5.0},
        "white_hold_s": 0.004,
        "output_hz": 250.0,
    },
    "fast output, low-pass": {
        "noise": {"model": "ieee", "noise_density_dps_rthz": ND, "bias_instability_dph": 10.0},
        "output_hz": 4000.0,
        "bandwidth_hz": 300.0,
    },
    "AR held from 250 Hz": {"preset": "seed_gyro"},
    "AR at 100 Hz output": {"preset": "fitted_adis16405_imu1_z_ar"},
}


@pytest.mark.parametrize("name", list(GYROS))
def test_gyro_error_is_bit_identical_across_physics_rates(name: str) -> None:
    cfg = GyroConfig.model_validate(GYROS[name])
    runs = [gyro_error(cfg, [3, 4], 3000, fp, 1000.0) for fp in (4000.0, 8000.0, 16000.0)]
    assert np.std(runs[0]) > 0
    for r in runs[1:]:
        np.testing.assert_array_equal(r, runs[0])


@pytest.mark.parametrize("name", list(GYROS))
def test_prediction_does_not_depend_on_the_physics_rate(name: str) -> None:
    cfg = GyroConfig.model_validate(GYROS[name])
    f = np.geomspace(0.01, 499.0, 500)
    a, b = (gyro_noise_psd(cfg, fp, 1000.0, f) for fp in (4000.0, 16000.0))
    assert set(a) == set(b)
    for k in a:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12)


def test_predicted_white_density_at_the_ticks_is_nd() -> None:
    cfg = GyroConfig(noise={"model": "ieee", "noise_density_dps_rthz": ND})
    s = gyro_noise_psd(cfg, 8000.0, 1000.0, np.array([1.0, 100.0, 450.0]))["gyro_white"]
    np.testing.assert_allclose(s, (ND * DEG) ** 2, rtol=1e-12)
