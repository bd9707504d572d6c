"""The gyro error and the base motion generated chunk by chunk are, bit for bit, the rows
of the whole records (``models.gyro_stream.GyroErrorStream``, ``models.base_motion.
BaseMotionStream``): every noise component, the calibration, latency and output rates
above and below the ticks, chunks of one tick, of odd sizes and of the whole run."""

from __future__ import annotations

import numpy as np
import pytest

from models.base_motion import BaseMotionStream, base_motion
from models.disturbance import DisturbanceConfig
from models.gyro import GyroConfig
from models.gyro_signal import gyro_error
from models.gyro_stream import GyroErrorStream
from tests.paths import DATA

IEEE = {"model": "ieee", "noise_density_dps_rthz": 0.01}
CONFIGS = {
    "adis16405 (white, flicker, low-pass), calibrated": dict(preset="adis16405", startup_calibration_s=0.5),
    "latency across t = 0": dict(preset="adis16405", latency_s=0.0037, startup_calibration_s=0.2),
    "adxrs453": dict(preset="adxrs453"),
    "AR(2) and its floor (seed gyro)": dict(preset="seed_gyro"),
    "held white, flicker, rate random walk": dict(
        noise={**IEEE, "rate_random_walk_dph_rth": 3.0, "bias_instability_dph": 10.0}, white_hold_s=0.002
    ),
    "rate random walk and bias": dict(noise={**IEEE, "rate_random_walk_dph_rth": 30.0}, bias_dps=(0.1, -0.2)),
    "output slower than the ticks": dict(preset="adis16405", output_hz=500.0, latency_s=0.004),
    "output faster than the ticks": dict(
        preset="adis16405", output_hz=2000.0, startup_calibration_s=1.0, latency_s=0.001
    ),
    "white through a low-pass, latency": dict(noise=IEEE, bandwidth_hz=80.0, latency_s=0.003),
}
N = 601


def _chunks(n: int) -> list[list[int]]:
    return [[n], [1] * 40 + [n - 40], [13] * (n // 13) + [n % 13], [300, 1, 0, n - 301]]


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_gyro_error_in_chunks_is_the_whole_record(name: str) -> None:
    cfg = GyroConfig(**CONFIGS[name])
    want = gyro_error(cfg, [3, 11], N, 4000.0, 1000.0)
    for sizes in _chunks(N):
        st = GyroErrorStream(cfg, [3, 11], N, 4000.0, 1000.0)
        got = np.concatenate([st.next(c) for c in sizes])
        assert np.array_equal(got, want), sizes


def test_base_motion_in_chunks_is_the_whole_record() -> None:
    """Sines, a random rate and a random vibration (FFT records), and a CSV profile."""
    cfg = DisturbanceConfig(
        base_rate={
            "sines": [{"axis": "yaw", "amplitude_dps": 5.0, "frequency_hz": 0.5}],
            "random": [{"axis": "pitch", "psd": [[1, 0.05], [10, 0.05], [50, 0.005]]}],
            "profile_csv": {"file": "base_rate_profile.csv", "columns": {"roll": "roll_dps"}, "repeat": True},
        },
        linear_vibration={
            "sines": [{"axis": "z", "amplitude_mps2": 0.3, "frequency_hz": 7.0}],
            "random": [{"axis": "x", "psd": [[5, 1e-4], [100, 1e-4]]}],
        },
    )
    n = 3001
    whole = base_motion(cfg, [1, 2], n, 1000.0, DATA)
    for sizes in _chunks(n):
        st = BaseMotionStream(cfg, [1, 2], n, 1000.0, DATA)
        k, parts = 0, []
        for c in sizes:
            parts.append(st.chunk(k, k + c))
            k += c
        assert np.array_equal(np.concatenate([p.rate_rad_s for p in parts]), whole.rate_rad_s)
        assert np.array_equal(np.concatenate([p.velocity_m_s for p in parts]), whole.velocity_m_s)
