"""Tests of the offline study (sim/tools/denoise*.py): the AR(2)+floor fit, the optical reference, the
spec parser, the seed's Table 1 in shape and its 0.5 Hz test, and ``denoise_main`` end to end
on small fixtures written here."""

from __future__ import annotations

import csv
import gzip
import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from models.base.errors import ScenarioError
from models.gyro import GyroConfig, resolve_gyro
from models.gyro_signal import gyro_error
from models.noise import ar_roots, ar_stationary_cov
from sim.tools import denoise, denoise_filters, denoise_signals, denoise_study

SEED = resolve_gyro(GyroConfig(preset="seed_gyro"))


@pytest.fixture(scope="module")
def study() -> denoise_study.StudyResult:
    """The synthetic part once (the seed_gyro preset; about 7 s)."""
    return denoise_study.run_study([], "gyro_x_dps", 250.0, "dps", list(denoise_filters.DEFAULT_DENOISERS))


def _row(rows: list[dict], denoiser: str, record: str = "") -> dict:
    return next(r for r in rows if r["denoiser"] == denoiser and record in r["record"])


# ------------------------------------------------------------------------------ helpers


def test_fit_ar2_floor_recovers_the_seed_preset() -> None:
    x = np.degrees(gyro_error(SEED, [3], 400_000, 250.0, 250.0)[:, 0, 0])
    fit = denoise_signals.fit_ar2_floor(x, 250.0)
    n = SEED.noise
    assert fit.white_floor_std_dps == pytest.approx(n.white_floor_std_dps, rel=0.02)
    f_true = -np.log(np.abs(ar_roots(n.coefficients))) * 250 / (2 * np.pi)
    f_fit = -np.log(np.abs(ar_roots(fit.coefficients))) * 250 / (2 * np.pi)
    np.testing.assert_allclose(np.sort(f_fit).mean(), np.sort(f_true).mean(), rtol=0.15)
    var = ar_stationary_cov(fit.coefficients, fit.driving_std_dps)[0, 0]
    assert math.sqrt(var) == pytest.approx(0.0820, rel=0.1)


def test_optical_rate_recovers_a_known_body_rate() -> None:
    fs = 200.0
    t = np.arange(4000) / fs
    w = np.column_stack([np.sin(2 * np.pi * 0.4 * t), 0.3 + 0 * t, 0.5 * np.cos(2 * np.pi * 1.1 * t)])
    q = _integrate(w, fs)
    q[1000:1003] = np.nan
    est = denoise_signals.optical_rate(t, q)
    ok = np.all(np.isfinite(est), axis=1)
    assert not ok[1000:1004].any() and ok.sum() > 3900
    np.testing.assert_allclose(est[ok][5:-5], w[ok][5:-5], atol=2e-3)


def test_parse_denoisers_refuses_bad_specs() -> None:
    specs = denoise_filters.parse_denoisers(["wavelet:level=6:coarse_factor=2", "kalman-ar2"])
    assert specs[0].overrides == {"level": 6, "coarse_factor": 2} and specs[1].name == "kalman-ar2"
    with pytest.raises(ScenarioError, match="unknown denoiser 'kalman'; known: .*kalman-colored"):
        denoise_filters.parse_denoisers(["kalman"])
    with pytest.raises(ScenarioError, match="not key=value"):
        denoise_filters.parse_denoisers(["wavelet:level"])
    with pytest.raises(ScenarioError, match="--denoisers: no denoiser"):
        denoise_filters.parse_denoisers([])


# ------------------------------------------------------------------- the seed's Table 1


def test_table1_reproduces_the_seed_in_shape(study) -> None:
    """Calibrated: raw std 0.1763 and Kalman std 0.0712.  Predicted: the rest (docs/denoisers.md)."""
    t1 = study.table1
    raw, kal, wav = (_row(t1, d, "seed_gyro") for d in ("raw", "kalman-ar2", "wavelet"))
    n = denoise_study.N_REPEATS
    assert raw[f"std_dps_avg{n}"] == pytest.approx(0.1763, abs=0.002)  # calibration 1
    assert kal[f"std_dps_avg{n}"] == pytest.approx(0.0712, abs=0.003)  # calibration 2
    assert abs(kal[f"mean_dps_avg{n}"]) < 2e-4  # the mean stays ~0
    # prediction: Kalman barely touches the band below 5 Hz, the wavelet removes it too
    assert kal["low_std_dps_avg50"] > 0.75 * raw["low_std_dps_avg50"]
    assert wav["low_std_dps_avg50"] < 0.75 * kal["low_std_dps_avg50"]
    assert wav[f"std_dps_avg{n}"] == pytest.approx(0.050, abs=0.006)  # the seed prints 0.0161
    assert wav[f"std_dps_avg{n}"] < kal[f"std_dps_avg{n}"]


def test_the_dynamic_test_shows_what_removing_the_low_band_costs(study) -> None:
    d = {r["denoiser"]: r for r in study.dynamic}
    assert d["raw"]["gain_0.5hz"] == pytest.approx(1.0, abs=0.05)
    assert d["kalman-ar2"]["gain_0.5hz"] == pytest.approx(0.78, abs=0.03)  # the seed filter's DC gain 0.8
    assert d["kalman-colored"]["gain_0.5hz"] == pytest.approx(1.0, abs=0.03)  # it knows the drive
    assert d["kalman-colored"]["error_low_rms_dps"] < 0.5 * d["raw"]["error_low_rms_dps"]
    assert d[denoise_study.U0]["gain_0.5hz"] < 0.5  # without the drive the motion is "disturbance"
    e = {r["denoiser"]: r for r in study.error}
    assert e["kalman-ar2"]["error_low_rms_dps"] > 2 * e["raw"]["error_low_rms_dps"]
    assert e["kalman-colored"]["error_low_rms_dps"] < 0.7 * e["raw"]["error_low_rms_dps"]


def test_gain_and_phase_at_1_5_20_hz(study) -> None:
    r = {x["denoiser"]: x for x in study.response if x["record"] == "seed_gyro"}
    assert r["kalman-ar2"]["method"] == "transfer function"
    assert r["kalman-ar2"]["gain_1hz"] == pytest.approx(0.80, abs=0.01)
    assert r["kalman-ar2"]["lag_deg_5hz"] > 40
    assert r["wavelet"]["method"].startswith("measured")
    assert r["wavelet-causal"]["gain_1hz"] == pytest.approx(1.0, abs=0.05)


def test_colored_vs_ar2_sweep(study) -> None:
    rows = {(r["disturbance_nm_rthz"], r["motion"]): r for r in study.colored_vs_ar2}
    lo = rows[(1e-5, "no drive")]
    assert lo["kalman-colored error_low_rms_dps"] < 0.2 * lo["kalman-ar2 error_low_rms_dps"]
    hi = rows[(1e-2, "no drive")]  # disturbance dominates: nothing to separate, it passes the gyro
    assert hi["kalman-colored error_low_rms_dps"] == pytest.approx(hi["raw error_low_rms_dps"], rel=0.05)


# ------------------------------------------------------------------------- end to end


def _integrate(w: np.ndarray, fs: float) -> np.ndarray:
    """Orientations (w, x, y, z) whose midpoint body rates are ``w`` (rad/s)."""
    rot = [Rotation.identity()]
    for k in range(1, w.shape[0]):
        rot.append(rot[-1] * Rotation.from_rotvec(0.5 * (w[k - 1] + w[k]) / fs))
    q = Rotation.concatenate(rot).as_quat()
    return q[:, [3, 0, 1, 2]]


def _broad_like(path, fs: float = 200.0, seconds: float = 60.0) -> np.ndarray:
    n = int(seconds * fs)
    t = np.arange(n) / fs
    move = ((t >= 15) & (t < 45)).astype(int)
    env = np.clip(np.minimum(t - 15, 45 - t), 0, 1) * move
    w = np.column_stack([1.5 * env * np.sin(2 * np.pi * 0.6 * t), 0.4 * env, 0 * t])
    q = _integrate(w, fs)
    q[100:160] = np.nan  # an optical dropout in a rest phase
    rng = np.random.default_rng(0)
    g = w + 0.002 * rng.standard_normal(w.shape)
    with gzip.open(path, "wt", newline="") as fh:
        fh.write("# BROAD-like fixture: rotation about x and y, optical quaternions\n")
        wr = csv.writer(fh)
        wr.writerow(
            ["t_s", "gyro_x_rps", "gyro_y_rps", "gyro_z_rps", "quat_w", "quat_x", "quat_y", "quat_z", "movement"]
        )
        for k in range(n):
            wr.writerow([f"{t[k]:.6f}", *(f"{v:.9g}" for v in g[k]), *(f"{v:.9g}" for v in q[k]), move[k]])
    return w


def test_denoise_main_end_to_end(tmp_path, capsys) -> None:
    static = tmp_path / "static.csv"
    x = np.degrees(gyro_error(SEED, [9], 6000, 250.0, 250.0)[:, 0, 0]) + 0.3
    static.write_text("t_s,gyro_x_dps\n" + "".join(f"{k / 250:.4f},{v:.6f}\n" for k, v in enumerate(x)))
    broad = tmp_path / "broad.csv.gz"
    _broad_like(broad)
    out = tmp_path / "out"
    assert denoise.denoise_main([static], "gyro_x_dps", 250.0, "dps", ["kalman-ar2", "wavelet"], out) == 0
    names = {p.name for p in out.iterdir()}
    assert {"table1.csv", "dynamic.csv", "error.csv", "response.csv", "colored_vs_ar2.csv", "denoise.json"} <= names
    assert {"psd_seed_gyro_static.png", "psd_static_gyro_x_dps.png", "dynamic.png"} <= names
    data = json.loads((out / "denoise.json").read_text())
    rows = [r for r in data["table1"] if r["record"].startswith("static_gyro_x_dps")]
    assert [r["denoiser"] for r in rows] == ["raw", "kalman-ar2", "wavelet"]
    assert abs(rows[0]["mean_dps"]) < 1e-9  # demeaned (0.3 deg/s removed)
    assert data["models"]["static_gyro_x_dps"]["removed_mean_dps"] == pytest.approx(x.mean(), abs=1e-5)
    assert "Table 1" in capsys.readouterr().out
    # a BROAD-like record: static phases, and the error against its optical reference
    out2 = tmp_path / "out2"
    denoise.denoise_main([broad], "gyro_x_rps", 200.0, "rps", ["wavelet-causal", "kalman-colored"], out2)
    data = json.loads((out2 / "denoise.json").read_text())
    err = {r["denoiser"]: r for r in data["error"] if "optical" in r["record"]}
    assert set(err) == {"raw", "wavelet-causal", denoise_study.U0}
    assert err["raw"]["error_rms_dps"] < 0.3  # gyro noise 0.11 deg/s + the reference's own error
    assert err["raw"]["truth_std_dps"] > 20
    assert err[denoise_study.U0]["error_low_rms_dps"] > 10 * err["raw"]["error_low_rms_dps"]  # u = 0 removes motion
    assert abs(data["models"]["broad_gyro_x_rps"]["optical"]["lag_samples"]) < 0.3


def test_denoise_main_refuses_bad_input(tmp_path) -> None:
    f = tmp_path / "s.csv"
    f.write_text("gyro_x_dps\n" + "0.1\n" * 2000)
    with pytest.raises(ScenarioError, match="no column 'gyro_q'"):
        denoise.denoise_main([f], "gyro_q", 100.0, "dps", ["wavelet"], tmp_path / "o")
    with pytest.raises(ScenarioError, match="unknown denoiser"):
        denoise.denoise_main([f], "gyro_x_dps", 100.0, "dps", ["nope"], tmp_path / "o")
    with pytest.raises(ScenarioError, match="--out"):
        denoise.denoise_main([f], "gyro_x_dps", 100.0, "dps", ["wavelet"], f)
    with pytest.raises(ScenarioError, match="wavelet: level"):
        denoise_study.run_study([], "x", 250.0, "dps", ["wavelet:level=0"])
    assert not (tmp_path / "o").exists()
