"""Tests of the gyro characterisation (sim/tools/fitgyro.py, gyro_record.py, gyro_fit.py, models/characterisation/).

Oracles: records simulated by the gyro model itself (models.gyro_signal.gyro_error) with known
IEEE Std 952 terms; the closed-form Allan relations of docs/conventions.md §2; the ADIS16405
data sheet for one real recording.  Seeds are fixed, so every statistical test is
deterministic; tolerances are several standard errors wide.
"""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest

from models.base.errors import ScenarioError
from models.base.yamlio import read_yaml
from models.characterisation import allan_deviation, allan_fit
from models.gyro import GyroConfig, list_presets, resolve_gyro
from models.gyro_signal import gyro_error
from sim.tools import fitgyro, gyro_fit, gyro_record
from tests.paths import ROOT

DATA = ROOT.parent / "shared" / "data" / "gyro"
FS = 100.0


def simulate(nd: float, b_dph: float = 0.0, k: float = 0.0, n: int = 200_000, seed: int = 7) -> np.ndarray:
    """A zero-rate record in deg/s at FS with white density nd, bias instability b, RRW k."""
    cfg = GyroConfig(
        output_hz=FS,
        white_hold_s=1.0 / FS,
        noise={
            "model": "ieee",
            "noise_density_dps_rthz": nd,
            "bias_instability_dph": b_dph,
            "rate_random_walk_dph_rth": k,
        },
    )
    return np.degrees(gyro_error(cfg, [seed], n, FS, FS)[:, 0, 0])


def write_csv(path: Path, cols: dict[str, np.ndarray], comments: tuple[str, ...] = ("test fixture",)) -> Path:
    names = list(cols)
    rows = np.column_stack([cols[c] for c in names])
    text = "".join(f"# {c}\n" for c in comments) + ",".join(names) + "\n"
    text += "\n".join(",".join(f"{v:.9g}" for v in r) for r in rows) + "\n"
    if path.suffix == ".gz":
        path.write_bytes(gzip.compress(text.encode()))
    else:
        path.write_text(text)
    return path


# ------------------------------------------------------------------ the Allan fit


def test_model_relations() -> None:
    """The fitted terms follow docs/conventions.md §2: ND/sqrt(2 tau), floor 0.664 B, K sqrt(tau/3)."""
    c = np.zeros(5)
    nd, b, k = 0.05, 0.01, 0.002
    c[1], c[2], c[3] = (nd / math.sqrt(2)) ** 2, 2 * math.log(2) / math.pi * b**2, k**2 / 3
    curve = allan_deviation.AllanCurve(
        taus_s=np.array([1.0]), m=np.array([100]), adev=np.array([1.0]), n_terms=np.array([1.0]),
        sample_hz=100.0, lengths=(10_000,),
    )  # fmt: skip
    fit = allan_fit.AllanFit(c, {}, curve, np.array([True]), np.array([1.0]), 0)
    assert fit.model_adev(2.0, ["angle_random_walk"]) == pytest.approx(nd / math.sqrt(4.0))
    assert fit.model_adev(50.0, ["bias_instability"]) == pytest.approx(0.664 * b, rel=1e-3)
    assert fit.model_adev(3.0, ["rate_random_walk"]) == pytest.approx(k)


def test_white_noise_density_recovered() -> None:
    x = simulate(0.05)
    fit = allan_fit.fit_allan(allan_deviation.allan_curve(x, FS))
    assert fit.noise_density == pytest.approx(0.05, rel=0.05)
    arw = fit.terms["angle_random_walk"]
    assert arw.low * math.sqrt(2) <= fit.noise_density <= arw.high * math.sqrt(2)
    # no flicker in the record: B stays small (its floor below a tenth of the white noise at 100 s)
    assert 0.664 * fit.bias_instability < 0.1 * 0.05 / math.sqrt(200.0)


def test_bias_instability_recovered() -> None:
    nd, b = 0.01, 20.0
    fit = allan_fit.fit_allan(allan_deviation.allan_curve(simulate(nd, b, n=400_000, seed=11), FS))
    assert fit.noise_density == pytest.approx(nd, rel=0.05)
    assert fit.bias_instability * 3600 == pytest.approx(b, rel=0.20)
    term = fit.terms["bias_instability"]
    assert term.detected and term.low * 3600 <= b <= term.high * 3600


def test_rest_segments_are_pooled_not_joined() -> None:
    x = simulate(0.02, n=60_000, seed=3)
    # a big step between the halves: joined, it would add a huge low-frequency term
    segs = [x[:30_000], x[30_000:] + 5.0]
    curve = allan_deviation.allan_curve(segs, FS)
    assert curve.lengths == (30_000, 30_000)
    fit = allan_fit.fit_allan(curve)
    assert fit.noise_density == pytest.approx(0.02, rel=0.05)
    assert fit.terms["rate_random_walk"].value * 216_000 < 50.0


# ------------------------------------------------------------ the command, end to end


@pytest.fixture(scope="module")
def fitted(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """fit-gyro on a simulated gzipped CSV: ND 0.02 deg/s/rtHz, B 15 deg/h, 1000 s at 100 Hz."""
    d = tmp_path_factory.mktemp("fit")
    x = simulate(0.02, 15.0, n=100_000, seed=5)
    f = write_csv(d / "sim_gyro.csv.gz", {"t_s": np.arange(x.size) / FS, "rate_dps": x}, ("Source: simulated",))
    assert fitgyro.fit_gyro_main(f, "rate_dps", FS, "dps", d / "out") == 0
    report = json.loads((d / "out" / "sim_gyro_rate_dps_fit.json").read_text())
    return d / "out", report


def test_outputs_written_and_presets_load(fitted: tuple[Path, dict]) -> None:
    out, report = fitted
    names = {p.name for p in out.iterdir()}
    stem = "sim_gyro_rate_dps"
    assert {f"{stem}.yaml", f"{stem}_ar.yaml", f"{stem}_fit.json", f"{stem}_psd.png", f"{stem}_allan.png"} <= names
    for png in ("psd", "allan"):
        assert (out / f"{stem}_{png}.png").read_bytes()[:4] == b"\x89PNG"
    ieee = GyroConfig.model_validate(read_yaml(out / f"{stem}.yaml"))
    ar = GyroConfig.model_validate(read_yaml(out / f"{stem}_ar.yaml"))
    assert ieee.noise.model == "ieee" and ar.noise.model == "ar"
    assert ieee.noise.noise_density_dps_rthz == pytest.approx(0.02, rel=0.05)
    assert ieee.output_hz == FS and ieee.white_hold_s == pytest.approx(1 / FS)
    assert "Source: simulated" in ieee.source
    terms = report["allan"]["terms"]
    value_key = {
        "quantization": "Q_deg",
        "angle_random_walk": "N_deg_rts",
        "bias_instability": "B_dph",
        "rate_random_walk": "K_dph_rth",
        "rate_ramp": "R_dph_ph",
    }
    assert set(terms) == set(value_key)
    for name, t in terms.items():
        assert t["low95"] <= t[value_key[name]] <= t["high95"]
    assert terms["bias_instability"]["B_dph"] == pytest.approx(15.0, rel=0.5)
    assert report["ar"]["order"] >= 1 and len(report["ar"]["candidates"]) == 8
    assert report["timing"]["rate_hz"] == pytest.approx(FS, rel=1e-9)


def test_round_trip_of_a_fitted_preset(fitted: tuple[Path, dict]) -> None:
    """10x the fitted data, simulated from the preset: ADEV inside the model's chi^2 95 %
    interval at every tau, PSD within 1 dB in every 1/10-decade band."""
    _, report = fitted
    rt = report["round_trip"]
    assert rt["record_samples"] * rt["n_records"] == 10 * report["n_used"]
    assert rt["n_records"] == 1  # one record 10x as long
    assert all(rt["inside_fit_band"]), rt
    assert rt["psd_max_abs_db"] <= 1.0
    assert rt["passed"]
    # the stricter band (the simulated record's own EDF) holds at nearly every tau
    assert np.mean(rt["inside_sim_band"]) >= 0.8


# -------------------------------------------------------------------------- input


@pytest.fixture
def good_csv(tmp_path: Path) -> Path:
    return write_csv(tmp_path / "g.csv", {"t_s": np.arange(2000) / FS, "gx_dps": simulate(0.05, n=2000)})


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


@pytest.mark.parametrize(
    ("edit", "column", "rate", "units", "key", "match"),
    [
        ("missing", "gx_dps", FS, "dps", "", "no such CSV file"),
        ("noheader", "gx_dps", FS, "dps", "", "line 1 should name the columns, got numbers"),
        (None, "gz_dps", FS, "dps", "--column", r"no column 'gz_dps'; columns: t_s, gx_dps"),
        ("text", "gx_dps", FS, "dps", "--column", r"line 10 \(data row 8\): 'abc' in column 'gx_dps' is not a number"),
        ("nan", "gx_dps", FS, "dps", "--column", r"line 10 \(data row 8\): nan in column 'gx_dps' is not finite"),
        ("fields", "gx_dps", FS, "dps", "--column", "line 10: 3 fields, the header has 2"),
        (None, "gx_dps", 0.0, "dps", "--sample-hz", "must be a finite number > 0"),
        (None, "gx_dps", -5.0, "dps", "--sample-hz", "must be a finite number > 0"),
        (None, "gx_dps", float("nan"), "dps", "--sample-hz", "must be a finite number > 0"),
        (None, "gx_dps", 200.0, "dps", "--sample-hz", r"disagrees with the timestamps by \+100.0 %"),
        (None, "gx_dps", FS, "deg", "--units", "unknown units 'deg'; known: dps"),
        (None, "gx_dps", FS, "rps", "--units", "named in dps, but --units is rps"),
        ("short", "gx_dps", FS, "dps", "--column", "record too short: 500 samples, the fit needs at least 1000"),
        ("time", "gx_dps", FS, "dps", "t_s", "line 10: time does not increase"),
    ],
)
def test_input_errors(
    good_csv: Path, edit: str | None, column: str, rate: float, units: str, key: str, match: str
) -> None:
    f = good_csv
    lines = _lines(f)  # line 1 comment, line 2 header, line 3 = data row 1
    if edit == "missing":
        f = f.with_name("nope.csv")
    elif edit in ("text", "nan", "fields", "time"):
        t, v = lines[9].split(",")
        lines[9] = {"text": f"{t},abc", "nan": f"{t},nan", "fields": f"{t},{v},1", "time": f"0,{v}"}[edit]
        f.write_text("\n".join(lines) + "\n")
    elif edit == "noheader":
        f.write_text("\n".join(lines[2:]) + "\n")
    elif edit == "short":
        f.write_text("\n".join(lines[:502]) + "\n")
    with pytest.raises(ScenarioError, match=match) as err:
        fitgyro.fit_gyro_main(f, column, rate, units, f.parent / "out")
    assert err.value.key == key
    assert err.value.file == str(f)


def test_out_must_be_a_folder(good_csv: Path) -> None:
    with pytest.raises(ScenarioError, match="not a folder") as err:
        fitgyro.fit_gyro_main(good_csv, "gx_dps", FS, "dps", good_csv)
    assert err.value.key == "--out"


def test_irregular_host_timestamps_are_checked_not_resampled(tmp_path: Path) -> None:
    """Bursty arrival times (as the MPU6050 log): the rate comes from the span, not the median."""
    rng = np.random.default_rng(1)
    n = 5000
    k = np.arange(n)
    burst = (k // 6) * 6 / 99.3 + 0.3 * np.sin(k / 800.0) * 0.1  # 6 samples per read, slow wander
    t = burst + (k % 6) * 0.002 + rng.uniform(0, 0.001, n)
    x = simulate(0.02, n=n)
    f = write_csv(tmp_path / "m.csv", {"t_s": t, "g_dps": x})
    rec = gyro_record.read_record(f, "g_dps", 100.0, "dps")
    tc = rec.timing
    assert tc.rate_hz == pytest.approx(99.3, rel=2e-3)
    assert tc.median_dt_s == pytest.approx(0.002, abs=0.001)  # the median would say ~500 Hz
    assert tc.given_error == pytest.approx(100.0 / tc.rate_hz - 1.0)
    assert tc.residual_max_s > 0.01
    np.testing.assert_allclose(rec.segments[0], x, rtol=1e-8, atol=1e-9)  # as written: nothing interpolated


def test_rest_segments_from_movement_column(tmp_path: Path) -> None:
    n = 9000
    move = np.zeros(n)
    move[3000:5000] = 1
    x = np.radians(simulate(0.02, n=n))
    x[3000:5000] += 1.0  # rotation during the movement phase
    f = write_csv(tmp_path / "b.csv.gz", {"t_s": np.arange(n) / FS, "g_rps": x, "movement": move})
    rec = gyro_record.read_record(f, "g_rps", FS, "rps")
    trim = int(gyro_record.REST_TRIM_S * FS)
    assert rec.starts == [trim, 5000 + trim]
    assert [len(s) for s in rec.segments] == [3000 - 2 * trim, 4000 - 2 * trim]
    np.testing.assert_allclose(rec.segments[0], np.degrees(x[trim : 3000 - trim]))
    fit = gyro_fit.fit_record(rec, FS)
    assert fit.nd_dps_rthz == pytest.approx(0.02, rel=0.08)
    assert fit.allan.curve.lengths == (2800, 3800)


def test_quantum_detected_and_removed_from_white() -> None:
    q = 0.05
    x = np.round(simulate(0.05, n=20_000) / q) * q
    assert gyro_record._quantum(x) == pytest.approx(q, rel=1e-9)
    assert gyro_record._quantum(simulate(0.05, n=2000)) == 0.0


# ------------------------------------------------------------------ shipped presets


def test_fitted_presets_ship_and_run() -> None:
    names = [n for n in list_presets() if n.startswith("fitted_")]
    assert {"fitted_adis16405_imu1_z", "fitted_mpu6050_z"} <= set(names)
    for name in names:
        cfg = resolve_gyro(GyroConfig(preset=name))
        assert "Fitted by 'losim fit-gyro" in cfg.source and "licence" in cfg.source.lower()
        e = np.degrees(gyro_error(cfg, [1], 4000, 2000.0, 2000.0)[:, 0, 0])
        assert np.all(np.isfinite(e)) and e.std() > 0


# -------------------------------------------------------------------- real data


ADIS = DATA / "adis16405_static_imu1_100hz.csv.gz"


@pytest.mark.skipif(not ADIS.is_file(), reason="shared ADIS16405 log not present")
@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_adis16405_log_lands_near_the_data_sheet(axis: str) -> None:
    """ADIS16405 data sheet: ND 0.05 deg/s/sqrt(Hz), in-run bias stability 0.007 deg/s (the
    Allan minimum, so B = 0.007 / 0.664 = 37.95 deg/h at most).  The whole 2.8 h static log
    #1, each axis: ND within a factor 1.25, the Allan minimum within a factor 1.5, B within a
    factor 2 (the log's x, y, z give about 0.057, 0.059, 0.055 / 0.0052, 0.0084, 0.0081 /
    29, 37, 22 deg/h)."""
    rec = gyro_record.read_record(ADIS, f"gyro_{axis}_dps", FS, "dps")
    assert rec.n_used == 1_000_000 and rec.quantum_dps == pytest.approx(0.05, rel=1e-6)
    fit = allan_fit.fit_allan(allan_deviation.allan_curve(rec.segments, FS))
    assert 0.05 / 1.25 <= fit.noise_density <= 0.05 * 1.25
    _, amin = fit.allan_minimum
    assert 0.007 / 1.5 <= amin <= 0.007 * 1.5
    b_ds = 0.007 * 3600 / 0.664
    assert b_ds / 2 <= fit.bias_instability * 3600 <= b_ds * 2


# ------------------------------------------- bias instability as named, preset vs data


def test_both_bias_instabilities_are_reported_named(fitted: tuple[Path, dict]) -> None:
    out, report = fitted
    bi = report["allan"]["bias_instability"]
    amin = report["allan"]["allan_minimum"]["adev_dps"]
    assert bi["allan_minimum_over_0664_dph"] == pytest.approx(amin / 0.664 * 3600, rel=1e-12)
    assert bi["fitted_B_dph"] == pytest.approx(report["allan"]["terms"]["bias_instability"]["B_dph"], rel=1e-12)
    assert bi["allan_minimum_over_0664_dph"] != bi["fitted_B_dph"]  # two figures, not one
    header = (out / "sim_gyro_rate_dps.yaml").read_text()
    assert "(Allan minimum / 0.664)" in header and "fitted flicker coefficient" in header


def test_the_round_trip_is_checked_against_the_data_too(fitted: tuple[Path, dict]) -> None:
    _, report = fitted
    rt = report["round_trip"]
    np.testing.assert_allclose(rt["data_adev_dps"], report["allan"]["adev_dps"], rtol=1e-12)
    np.testing.assert_allclose(
        rt["ratio_to_data"], np.array(rt["adev_dps"]) / np.array(rt["data_adev_dps"]), rtol=1e-12
    )
    dec = rt["ratio_to_data_at_decades"]
    assert {"0.01", "0.1", "1", "10", "100"} <= set(dec)
    # simulated from the model that made it: the data and the preset agree at every decade
    # but the sparsest (a few Allan pairs at 100 s of 1000 s)
    assert all(0.9 < dec[t] < 1.1 for t in ("0.01", "0.1", "1", "10")), dec
    assert "holds down to one sample" in rt["small_tau"]


@pytest.mark.skipif(not (DATA / "adis16405_static_imu2_100hz.csv.gz").is_file(), reason="shared log not present")
def test_adis16405_imu2_x_bias_instability_both_ways_and_the_small_tau_gap() -> None:
    """ADIS16405 imu2 x: fitted B 30.3 deg/h [8.7, 43.4], but Allan minimum / 0.664 = 47.6 deg/h
    (outside that interval: the two are different figures); the preset's ADEV at 0.01 s is
    0.397 against the data's 0.318 (the sensor's own filtering below the first fitted tau)."""
    rec = gyro_record.read_record(DATA / "adis16405_static_imu2_100hz.csv.gz", "gyro_x_dps", FS, "dps")
    fit = gyro_fit.fit_record(rec, FS)
    b = fit.allan.terms["bias_instability"]
    assert fit.b_dph == pytest.approx(30.3, abs=0.1)
    assert fit.bias_instability_allan_min_dph == pytest.approx(47.6, abs=0.1)
    assert not (b.low * 3600 <= fit.bias_instability_allan_min_dph <= b.high * 3600)
    ieee, _ = fitgyro.preset_dicts(fit)
    rt = gyro_fit.round_trip(fit, ieee, factor=1)
    assert rt.taus_s[0] == pytest.approx(0.01)
    assert rt.data_adev[0] == pytest.approx(0.318, abs=0.002)
    assert rt.adev[0] == pytest.approx(0.397, abs=0.005)
    assert rt.ratio_at_decades()[0.01] == pytest.approx(1.25, abs=0.03)
    assert "sensor's own filtering" in rt.small_tau_note()
    assert all(0.85 < rt.ratio_at_decades()[t] < 1.15 for t in (0.1, 1.0, 10.0))
