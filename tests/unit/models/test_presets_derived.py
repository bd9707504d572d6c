"""Presets derived from others stay consistent with their derivation."""

from __future__ import annotations

import pytest

from models.gyro import GyroConfig, resolve_gyro
from models.noise import ar_at_rate


def test_seed_gyro_1khz_is_seed_gyro_at_1khz() -> None:
    src = resolve_gyro(GyroConfig(preset="seed_gyro")).noise
    dst = resolve_gyro(GyroConfig(preset="seed_gyro_1khz")).noise
    c, d, w = ar_at_rate(src.coefficients, src.driving_std_dps, src.white_floor_std_dps, src.sample_hz, 1000)
    assert dst.sample_hz == 1000
    assert dst.coefficients == pytest.approx(c, rel=1e-9)
    assert dst.driving_std_dps == pytest.approx(d, rel=1e-9)
    assert dst.white_floor_std_dps == pytest.approx(w, rel=1e-9)
