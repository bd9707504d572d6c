"""Tests of the base motion (models/disturbance*.py, models/base_motion.py): rate and vibration commands."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import integrate, signal

from models.base.errors import ScenarioError
from models.base_motion import base_motion
from models.disturbance import STANDARD_GRAVITY, AccelPSD, DisturbanceConfig, RatePSD
from models.disturbance_psd import psd_integral, rate_psd_at

DATA = Path(__file__).parent / "data"
FS = 1000.0
DEG = math.pi / 180.0

# A rising-then-falling rate PSD, (deg/s)^2/Hz: 5 Hz .. 80 Hz.
RATE_TABLE = [[5.0, 0.02], [20.0, 0.2], [80.0, 0.002]]
# A flat acceleration PSD, g^2/Hz: 10 Hz .. 100 Hz.
ACCEL_TABLE = [[10.0, 0.01], [100.0, 0.01]]


def _cfg(data: dict) -> DisturbanceConfig:
    return DisturbanceConfig.model_validate(data)


def _quad_table(component: RatePSD | AccelPSD, weight=lambda f: 1.0) -> float:
    """Independent oracle: adaptive quadrature of the interpolated table, segment by segment."""
    fr = [row[0] for row in component.psd]
    total = 0.0
    for a, b in zip(fr[:-1], fr[1:], strict=True):
        total += integrate.quad(lambda f: rate_psd_at(component, f) * weight(f), a, b)[0]
    return total


@pytest.fixture(scope="module")
def random_motion():
    cfg = _cfg(
        {
            "base_rate": {"random": [{"axis": "pitch", "psd": RATE_TABLE}]},
            "linear_vibration": {"random": [{"axis": "z", "psd": ACCEL_TABLE}]},
        }
    )
    bm = base_motion(cfg, seeds=list(range(8)), n_ticks=2**17, control_hz=FS, scenario_dir=DATA)
    return cfg, bm


def _welch(x: np.ndarray, nperseg: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD (one-sided) of records (n_ticks, n_runs), averaged over the runs."""
    f, p = signal.welch(x.T, fs=FS, nperseg=nperseg, axis=-1)
    return f, p.mean(axis=0)


# --------------------------------------------------------------------------- PSD table


def test_psd_table_is_log_log_and_zero_outside():
    c = RatePSD(axis="roll", psd=RATE_TABLE)
    np.testing.assert_allclose(rate_psd_at(c, [5.0, 20.0, 80.0]), [0.02, 0.2, 0.002])
    # The geometric mean of two rows' frequencies gets the geometric mean of their values.
    np.testing.assert_allclose(rate_psd_at(c, math.sqrt(5 * 20)), math.sqrt(0.02 * 0.2))
    alpha = math.log(0.002 / 0.2) / math.log(80 / 20)
    np.testing.assert_allclose(rate_psd_at(c, 40.0), 0.2 * (40 / 20) ** alpha)
    assert np.all(rate_psd_at(c, [0.1, 4.999, 80.001, 400.0]) == 0.0)


def test_psd_table_segment_with_zero_end_is_zero_inside():
    c = RatePSD(axis="roll", psd=[[1.0, 1.0], [2.0, 0.0], [4.0, 1.0]])
    assert rate_psd_at(c, 1.5) == 0.0 and rate_psd_at(c, 3.0) == 0.0
    assert rate_psd_at(c, 1.0) == 1.0
    assert psd_integral(c) == 0.0


def test_psd_integral_matches_quadrature():
    for table in (RATE_TABLE, [[1.0, 1.0], [10.0, 0.1]], [[2.0, 3.0], [3.0, 3.0], [9.0, 1e-3]]):
        c = RatePSD(axis="yaw", psd=table)
        assert psd_integral(c) == pytest.approx(_quad_table(c), rel=1e-9)
    c = RatePSD(axis="yaw", psd=RATE_TABLE)
    part = integrate.quad(lambda f: rate_psd_at(c, f), 10.0, 20.0)[0]
    assert psd_integral(c, 10.0, 20.0) == pytest.approx(part, rel=1e-9)


# --------------------------------------------------------------------------- random rates


def test_random_rate_psd_matches_table_in_band_and_far_below_outside(random_motion):
    cfg, bm = random_motion
    comp = cfg.base_rate.random[0]
    f, p = _welch(bm.rate_rad_s[:, :, 1])
    ref = rate_psd_at(comp, f) * DEG**2
    # Groups of adjacent bins, away from the table's sharp band edges (window leakage).
    edges = np.geomspace(6.0, 75.0, 8)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        m = (f >= lo) & (f < hi)
        assert m.sum() >= 4
        err_db = 10 * np.log10(p[m].mean() / ref[m].mean())
        assert abs(err_db) < 1.0, f"{lo:.1f}-{hi:.1f} Hz: {err_db:+.2f} dB"
    floor = ref[(f >= 5) & (f <= 80)].min()
    above = (f >= 120) & (f <= 450)
    assert p[above].max() < 1e-4 * floor
    # Below the band: a finer resolution keeps the 5 Hz edge's window leakage away.
    f2, p2 = _welch(bm.rate_rad_s[:, :, 1], nperseg=16384)
    below = (f2 > 0.2) & (f2 < 3.0)
    assert p2[below].max() < 1e-3 * floor
    # The other axes carry nothing.
    assert np.all(bm.rate_rad_s[:, :, [0, 2]] == 0.0)


def test_random_rate_variance_equals_table_integral(random_motion):
    cfg, bm = random_motion
    comp = cfg.base_rate.random[0]
    x = bm.rate_rad_s[:, :, 1]
    expected = _quad_table(comp) * DEG**2
    assert x.var() == pytest.approx(expected, rel=0.03)
    assert abs(x.mean()) < 0.01 * math.sqrt(expected)


def test_random_rate_is_gaussian(random_motion):
    _, bm = random_motion
    x = bm.rate_rad_s[:, :, 1].ravel()
    z = (x - x.mean()) / x.std()
    assert np.mean(z**4) == pytest.approx(3.0, abs=0.1)  # kurtosis of a Gaussian
    assert abs(np.mean(z**3)) < 0.05


# --------------------------------------------------------------------------- random vibration


def test_random_vibration_velocity_psd_is_accel_psd_over_omega_squared(random_motion):
    cfg, bm = random_motion
    comp = cfg.linear_vibration.random[0]
    v = bm.velocity_m_s[:, :, 2]
    f, p = _welch(v)
    f, p = f[1:], p[1:]  # no DC bin
    ref = rate_psd_at(comp, f) * STANDARD_GRAVITY**2 / (2 * np.pi * f) ** 2
    edges = np.geomspace(12.0, 90.0, 7)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        m = (f >= lo) & (f < hi)
        err_db = 10 * np.log10(p[m].mean() / ref[m].mean())
        assert abs(err_db) < 1.0, f"{lo:.1f}-{hi:.1f} Hz: {err_db:+.2f} dB"
    expected = _quad_table(comp, lambda f: 1.0 / (2 * np.pi * f) ** 2) * STANDARD_GRAVITY**2
    assert v.var() == pytest.approx(expected, rel=0.03)


def test_random_vibration_does_not_wander_off(random_motion):
    cfg, bm = random_motion
    comp = cfg.linear_vibration.random[0]
    v = bm.velocity_m_s[:, :, 2]
    assert abs(v.mean()) < 1e-3 * v.std()
    pos = np.cumsum(v, axis=0) / FS
    sigma_pos = math.sqrt(_quad_table(comp, lambda f: 1.0 / (2 * np.pi * f) ** 4) * STANDARD_GRAVITY**2)
    # The held velocity integrates to a bounded, zero-mean oscillation (no random walk).
    pos = pos - pos.mean(axis=0)
    assert np.abs(pos).max() < 6 * sigma_pos
    assert pos.std() == pytest.approx(sigma_pos, rel=0.1)
    # Finite differences of the velocity have the acceleration's variance (g^2 -> m/s^2).
    acc = np.diff(v, axis=0) * FS
    assert acc.var() == pytest.approx(psd_integral(comp) * STANDARD_GRAVITY**2, rel=0.05)


# --------------------------------------------------------------------------- sines


def test_rate_sines_are_exact_and_add_up():
    cfg = _cfg(
        {
            "base_rate": {
                "sines": [
                    {"axis": "roll", "amplitude_dps": 2.0, "frequency_hz": 1.5, "phase_deg": 30},
                    {"axis": "roll", "amplitude_dps": 0.5, "frequency_hz": 7.0},
                    {"axis": "yaw", "amplitude_dps": 1.0, "frequency_hz": 0.25, "phase_deg": -90},
                ]
            }
        }
    )
    n = 4000
    bm = base_motion(cfg, [1, 2], n, FS, DATA)
    assert bm.rate_rad_s.shape == (n, 2, 3) and bm.velocity_m_s.shape == (n, 2, 3)
    t = np.arange(n) / FS
    roll = 2.0 * DEG * np.sin(2 * np.pi * 1.5 * t + np.pi / 6) + 0.5 * DEG * np.sin(2 * np.pi * 7.0 * t)
    yaw = 1.0 * DEG * np.sin(2 * np.pi * 0.25 * t - np.pi / 2)
    for run in range(2):
        np.testing.assert_allclose(bm.rate_rad_s[:, run, 0], roll, rtol=0, atol=1e-14)
        np.testing.assert_allclose(bm.rate_rad_s[:, run, 2], yaw, rtol=0, atol=1e-14)
    assert np.all(bm.rate_rad_s[:, :, 1] == 0) and np.all(bm.velocity_m_s == 0)
    assert bm.rate_rad_s[0, 0, 2] == pytest.approx(-DEG)  # phase -90 deg at t = 0


def test_accel_sine_gives_zero_mean_velocity_of_amplitude_a_over_omega():
    a, f, phase = 3.0, 5.0, 40.0
    cfg = _cfg(
        {"linear_vibration": {"sines": [{"axis": "y", "amplitude_mps2": a, "frequency_hz": f, "phase_deg": phase}]}}
    )
    n = 2000  # 10 whole periods
    v = base_motion(cfg, [0], n, FS, DATA).velocity_m_s[:, 0, 1]
    w = 2 * np.pi * f
    t = np.arange(n) / FS
    np.testing.assert_allclose(v, -(a / w) * np.cos(w * t + phase * DEG), rtol=0, atol=1e-14)
    assert np.abs(v).max() == pytest.approx(a / w, rel=1e-4)
    assert abs(v.mean()) < 1e-12
    # The derivative of the velocity is the specified acceleration.
    dv = np.gradient(v, 1 / FS)[1:-1]
    np.testing.assert_allclose(dv, a * np.sin(w * t[1:-1] + phase * DEG), rtol=0, atol=1e-3 * a)


@pytest.mark.parametrize(
    ("section", "key"),
    [("base_rate", "amplitude_dps"), ("linear_vibration", "amplitude_mps2")],
)
def test_sine_at_or_above_nyquist_is_refused(section, key):
    axis = "roll" if section == "base_rate" else "x"
    cfg = _cfg({section: {"sines": [{"axis": axis, key: 1.0, "frequency_hz": 500.0}]}})
    with pytest.raises(ScenarioError, match=rf"disturbance\.{section}\.sines\.0\.frequency_hz"):
        base_motion(cfg, [0], 100, FS, DATA, scenario_file="s.yaml")


def test_psd_table_above_nyquist_is_refused():
    cfg = _cfg({"base_rate": {"random": [{"axis": "roll", "psd": [[600, 1], [700, 1]]}]}})
    with pytest.raises(ScenarioError, match=r"disturbance\.base_rate\.random\.0\.psd"):
        base_motion(cfg, [0], 100, FS, DATA, scenario_file="s.yaml")


# --------------------------------------------------------------------------- CSV profile


def _profile_cfg(file: str, **kw) -> DisturbanceConfig:
    prof = {"file": file, "columns": {"roll": "roll_dps", "pitch": "pitch_dps"}} | kw
    return _cfg({"base_rate": {"profile_csv": prof}})


def test_csv_profile_is_linearly_interpolated_at_the_ticks():
    fs = 10.0
    bm = base_motion(_profile_cfg("base_rate_profile.csv"), [0, 1], 21, fs, DATA)
    t = np.arange(21) / fs
    roll = 10.0 * t  # the ramp
    pitch = np.where(t <= 1.0, 4.0 * t, 4.0 * (2.0 - t))  # the triangle
    for run in range(2):
        np.testing.assert_allclose(bm.rate_rad_s[:, run, 0], roll * DEG, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(bm.rate_rad_s[:, run, 1], pitch * DEG, rtol=1e-12, atol=1e-15)
    assert np.all(bm.rate_rad_s[:, :, 2] == 0.0)  # yaw_dps is not mapped


def test_csv_profile_units_rps_repeat_and_sum_with_sines():
    fs = 4.0
    cfg = _cfg(
        {
            "base_rate": {
                "sines": [{"axis": "roll", "amplitude_dps": 1.0, "frequency_hz": 0.5}],
                "profile_csv": {
                    "file": str(DATA / "base_rate_profile.csv"),  # absolute path
                    "columns": {"roll": "pitch_dps"},
                    "units": "rps",
                    "repeat": True,
                },
            }
        }
    )
    n = 25  # 6 s: three periods of the 2 s profile
    r = base_motion(cfg, [0], n, fs, Path("/nonexistent")).rate_rad_s[:, 0, 0]
    t = np.arange(n) / fs
    tm = np.mod(t, 2.0)
    triangle = np.where(tm <= 1.0, 4.0 * tm, 4.0 * (2.0 - tm))  # rad/s
    np.testing.assert_allclose(r, triangle + DEG * np.sin(np.pi * t), rtol=1e-12, atol=1e-14)


def test_csv_profile_exactly_as_long_as_the_run_is_accepted():
    # 2.0 s of profile: 21 ticks at 10 Hz end at t = 2.0 s exactly.
    base_motion(_profile_cfg("base_rate_profile.csv"), [0], 21, 10.0, DATA)


CSV_ERRORS = [
    # (file, extra profile keys, n_ticks, key in the error, fragment of the message)
    ("no_such_profile.csv", {}, 5, "file", "not found"),
    ("base_rate_profile.csv", {"columns": {"roll": "p_dps"}}, 5, "columns.roll", "roll_dps"),
    ("base_rate_profile.csv", {"time_column": "t"}, 5, "time_column", "columns present"),
    ("base_rate_profile_bad_value.csv", {"columns": {"roll": "roll_dps"}}, 5, "file", "line 3"),
    ("base_rate_profile_nan.csv", {"columns": {"roll": "roll_dps"}}, 5, "file", "line 4"),
    (
        "base_rate_profile_time_not_increasing.csv",
        {"columns": {"roll": "roll_dps"}},
        5,
        "file",
        "line 4",
    ),
    ("base_rate_profile_short_row.csv", {}, 5, "file", "line 3"),
    ("base_rate_profile.csv", {}, 22, "file", "repeat"),
]


@pytest.mark.parametrize(("file", "extra", "n_ticks", "key", "fragment"), CSV_ERRORS)
def test_csv_profile_errors_name_file_and_key(file, extra, n_ticks, key, fragment):
    cfg = _profile_cfg(file, **extra)
    with pytest.raises(ScenarioError) as info:
        base_motion(cfg, [0], n_ticks, 10.0, DATA, scenario_file=DATA / "scenario.yaml")
    err = info.value
    line = str(err)
    assert err.key == f"disturbance.base_rate.profile_csv.{key}"
    assert err.key in line and fragment in line
    assert file in line  # the CSV is named (as the file at fault, or in the message)
    if file == "no_such_profile.csv":
        assert err.file == str(DATA / "scenario.yaml")
    else:
        assert err.file == str(DATA / file)


def test_csv_empty_and_header_only_are_refused(tmp_path):
    (tmp_path / "empty.csv").write_text("# only a comment\n\n")
    (tmp_path / "header.csv").write_text("time_s,roll_dps\n0,1\n")
    for name, fragment in [("empty.csv", "empty"), ("header.csv", "at least 2 data rows")]:
        cfg = _cfg({"base_rate": {"profile_csv": {"file": name, "columns": {"roll": "roll_dps"}}}})
        with pytest.raises(ScenarioError, match=fragment) as info:
            base_motion(cfg, [0], 2, 10.0, tmp_path)
        assert name in str(info.value) and "profile_csv.file" in str(info.value)


# --------------------------------------------------------------------------- determinism


def _mixed_cfg() -> DisturbanceConfig:
    return _cfg(
        {
            "base_rate": {
                "sines": [{"axis": "yaw", "amplitude_dps": 1.0, "frequency_hz": 2.0}],
                "random": [
                    {"axis": "pitch", "psd": RATE_TABLE},
                    {"axis": "pitch", "psd": [[0.5, 0.1], [3.0, 0.1]]},
                    {"axis": "roll", "psd": [[1.0, 0.05], [40.0, 0.05]]},
                ],
            },
            "linear_vibration": {"random": [{"axis": "x", "psd": ACCEL_TABLE}, {"axis": "z", "psd": ACCEL_TABLE}]},
        }
    )


def test_batch_equals_one_by_one_and_is_reproducible():
    cfg, seeds, n = _mixed_cfg(), [3, 11, 12345], 3000
    batch = base_motion(cfg, seeds, n, FS, DATA)
    again = base_motion(cfg, seeds, n, FS, DATA)
    assert np.array_equal(batch.rate_rad_s, again.rate_rad_s)
    assert np.array_equal(batch.velocity_m_s, again.velocity_m_s)
    for i, s in enumerate(seeds):
        one = base_motion(cfg, [s], n, FS, DATA)
        assert np.array_equal(batch.rate_rad_s[:, i], one.rate_rad_s[:, 0])
        assert np.array_equal(batch.velocity_m_s[:, i], one.velocity_m_s[:, 0])
    # Different seeds give different noise; x and z vibration are independent streams.
    assert not np.allclose(batch.rate_rad_s[:, 0, 1], batch.rate_rad_s[:, 1, 1])
    vx, vz = batch.velocity_m_s[:, 0, 0], batch.velocity_m_s[:, 0, 2]
    assert abs(np.corrcoef(vx, vz)[0, 1]) < 0.2


def test_each_component_has_its_own_stream():
    n = 3000
    full = base_motion(_mixed_cfg(), [7], n, FS, DATA)
    roll = {"axis": "roll", "psd": [[1.0, 0.05], [40.0, 0.05]]}
    only_roll = _cfg({"base_rate": {"random": [roll]}})
    alone = base_motion(only_roll, [7], n, FS, DATA)
    # Removing the pitch components and the sine leaves the roll noise untouched.
    assert np.array_equal(full.rate_rad_s[:, 0, 0], alone.rate_rad_s[:, 0, 0])


def test_no_disturbance_and_empty_batch():
    bm = base_motion(DisturbanceConfig(), [1, 2, 3], 10, FS, DATA)
    assert bm.rate_rad_s.shape == (10, 3, 3) and not bm.rate_rad_s.any()
    assert not bm.velocity_m_s.any()
    empty = base_motion(_mixed_cfg(), [], 10, FS, DATA)
    assert empty.rate_rad_s.shape == (10, 0, 3)


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "data",
    [
        {"base_rate": {"sines": [{"axis": "roll", "amplitude_dps": -1, "frequency_hz": 1}]}},
        {"base_rate": {"sines": [{"axis": "roll", "amplitude_dps": 1, "frequency_hz": 0}]}},
        {"base_rate": {"sines": [{"axis": "heave", "amplitude_dps": 1, "frequency_hz": 1}]}},
        {"base_rate": {"random": [{"axis": "roll", "psd": [[10, 1], [5, 1]]}]}},
        {"base_rate": {"random": [{"axis": "roll", "psd": [[5, 1], [5, 1]]}]}},
        {"base_rate": {"random": [{"axis": "roll", "psd": [[5, 1]]}]}},
        {"base_rate": {"random": [{"axis": "roll", "psd": [[5, -1], [10, 1]]}]}},
        {"base_rate": {"random": [{"axis": "roll", "psd": [[0, 1], [10, 1]]}]}},
        {"base_rate": {"sines": [], "bogus": 1}},
        {"base_rate": {"profile_csv": {"file": "a.csv", "columns": {}}}},
        {"base_rate": {"profile_csv": {"file": "a.csv", "columns": {"roll": "r"}, "units": "rpm"}}},
        {"linear_vibration": {"sines": [{"axis": "x", "amplitude_mps2": -2, "frequency_hz": 1}]}},
        {"linear_vibration": {"random": [{"axis": "z", "psd": [[20, 1], [10, 1]]}]}},
        {"linear_vibration": {"random": [{"axis": "roll", "psd": [[1, 1], [10, 1]]}]}},
        {"unknown_section": {}},
        {"base_rate": {"sines": [{"axis": "roll", "amplitude_dps": math.nan, "frequency_hz": 1}]}},
    ],
)
def test_invalid_config_is_refused(data):
    with pytest.raises(ValidationError):
        DisturbanceConfig.model_validate(data)


def test_non_increasing_table_error_names_the_row():
    with pytest.raises(ValidationError, match="strictly increasing"):
        RatePSD(axis="pitch", psd=[[1, 1], [2, 1], [2, 1]])
