"""``losim analyze`` and the predictions of the linear model against the MuJoCo loop.

1. Predicted against simulated (per-seed metrics, 95 % t-interval over the seeds) for
   paper_rate_noise, vehicle_vibration with its Coulomb friction off, and compare_paper's
   seed gyro with a steady-state ``kalman-ar2`` in the loop (gains set for it: the seed's
   20 Hz design leaves the Kalman loop at 0.3 deg of phase margin): the rate-noise variance
   within 5 %, the jitter RMS and the exposure jitter RMS within 10 %, each with a CI
   (half-width) narrower than its tolerance.  With vehicle_vibration's Coulomb friction on, the linearised prediction
   is only reported (printed with ``-s``): no tolerance.
2. The margins and bandwidth of analyze against those read from a frequency response
   identified in the simulator (within 1 dB and 5 deg; bandwidth within 3 %), and the
   isolation measured by base-rate sines within 1 dB of the predicted curve up to the
   loop bandwidth.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controllers.freq import freq_resp
from models.base.errors import ScenarioError
from sim.core.resolve import resolve
from sim.core.results import predictions, run_metrics
from sim.core.runner import simulate
from sim.core.scenario import load_scenario
from sim.core.trace import AXES
from sim.output.analyze_report import analyze_main
from sim.studies.analyze import analyze, measure_isolation
from sim.studies.stats import mean_ci

OFF = ["gimbal.friction.azimuth.coulomb_nm=0", "gimbal.friction.elevation.coulomb_nm=0"]
KALMAN = [
    "controller.closed_loop=null",
    "controller.gains={azimuth: {kp: 4, ki: 8}, elevation: {kp: 1.6, ki: 3.2}}",
    "denoiser={name: kalman-ar2, params: {from_gyro: true}}",
    "disturbance.base_rate.sines=[]",
]
#: (scenario, overrides, seeds, duration): sized so every CI is below its tolerance
PREDICT_CASES = {
    "paper_rate_noise": ("scenarios/paper_rate_noise.yaml", [], 8, 51.0),
    "vehicle_vibration_no_coulomb": ("scenarios/vehicle_vibration.yaml", OFF, 16, 27.0),
    "seed_gyro_kalman_ar2": ("scenarios/compare_paper.yaml", KALMAN, 16, 42.0),
}
TOL = {"rate_error_var_dps2": 0.05, "jitter_rms_urad": 0.10, "exposure_jitter_rms_urad": 0.10}


def _pred_vs_sim(path: str, sets: list[str], n_seeds: int, duration: float):
    scn = load_scenario(path, sets + [f"duration_s={duration}"])
    built = resolve(scn, path)
    res = simulate(built, list(range(100, 100 + n_seeds)))
    runs = run_metrics(res)
    pred = predictions(res)
    out = {}
    for axis in AXES:
        for key in TOL:
            v = np.array([r["axes"][axis][key] for r in runs])
            m, h = mean_ci(v)
            out[(axis, key)] = (float(m), float(h), pred[axis][key])
    return out


@pytest.mark.slow
@pytest.mark.parametrize("case", list(PREDICT_CASES))
def test_predicted_metrics_match_simulation(case: str) -> None:
    path, sets, n, dur = PREDICT_CASES[case]
    for (axis, key), (m, h, p) in _pred_vs_sim(path, sets, n, dur).items():
        tol = TOL[key]
        print(
            f"{case} {axis} {key}: sim {m:.5g} ± {h:.2g} ({100 * h / m:.1f} %), predicted {p:.5g} "
            f"({100 * (p - m) / m:+.1f} %)"
        )
        assert h / m < tol, (case, axis, key, m, h)
        assert abs(p - m) <= tol * m, (case, axis, key, m, p)


@pytest.mark.slow
def test_coulomb_friction_linearised_prediction_is_reported() -> None:
    """Coulomb friction on: the describing-function prediction beside the simulation.

    No tolerance (docs/paper-notes.md §6 explains the gap); the prediction must exist,
    be finite, and lie above the friction-free one (friction couples the base motion in).
    """
    path, sets, n, dur = "scenarios/vehicle_vibration.yaml", [], 8, 22.0
    on = _pred_vs_sim(path, sets, n, dur)
    off_b = resolve(load_scenario(path, OFF + [f"duration_s={dur}"]), path)
    from controllers.predict import predict_built

    off = predict_built(off_b)
    for (axis, key), (m, h, p) in on.items():
        print(f"coulomb on {axis} {key}: sim {m:.5g} ± {h:.2g}, linearised {p:.5g} ({100 * (p - m) / m:+.1f} %)")
        assert math.isfinite(p)
        if key == "jitter_rms_urad":
            assert p > off.axes[axis].metrics[key]


@pytest.fixture(scope="module")
def vehicle_analysis():
    return analyze("scenarios/vehicle_vibration.yaml", [])


@pytest.mark.slow
@pytest.mark.parametrize(
    "path,sets",
    [
        ("scenarios/vehicle_vibration.yaml", []),
        ("scenarios/paper_rate_noise.yaml", []),
        ("scenarios/compare_paper.yaml", KALMAN),
    ],
)
def test_margins_and_bandwidth_match_identified_loop(path: str, sets: list[str], request) -> None:
    """Margins and bandwidth against a loop identified in the simulator.

    The model of the continuous plant and the model as simulated (the plant integrated as
    MuJoCo does at physics_hz) both: margins within 0.1 deg and 0.05 dB, the resonance peak
    within 0.1 dB, crossover within 0.2 %, bandwidth within 0.5 % (measured at most 0.002
    deg, 0.002 dB, 0.016 dB, 0.02 %, 0.17 %).  With the winding integrated exactly
    (models.winding) the seed loop's gain margin, read at ~85 Hz, agrees too; with MuJoCo's
    dcmotor its current led by half a physics step, moving it by 2.5 dB, and the bounds
    were 5 deg, 1 dB, 1 dB, 3 %, 3 %.
    """
    res = (
        request.getfixturevalue("vehicle_analysis") if path.endswith("vehicle_vibration.yaml") else analyze(path, sets)
    )
    for axis in AXES:
        r = res.reports[axis]
        idf = res.identified.figures[axis]
        sim = res.simulated[axis]
        print(axis, "model", r.as_dict(), "\n  as simulated", sim, "\n  identified", idf)
        refs = [sim, r.as_dict()]
        for ref in refs:
            assert abs(idf["phase_margin_deg"] - ref["phase_margin_deg"]) <= 0.1
            assert abs(idf["gain_margin_db"] - ref["gain_margin_db"]) <= 0.05
            assert abs(idf["resonance_peak_db"] - ref["resonance_peak_db"]) <= 0.1
            assert idf["crossover_hz"] == pytest.approx(ref["crossover_hz"], rel=0.002)
            assert idf["bandwidth_hz"] == pytest.approx(ref["bandwidth_hz"], rel=0.005)
        assert abs(idf["phase_margin_deg"] - r.phase_margin_deg) <= 5.0
        # the identified open loop itself, around the crossover (a factor 3 either side)
        f = res.identified.f_hz[axis]
        h = freq_resp(res.loops[axis].open_loop(), 2 * np.pi * f)
        band = (f >= r.crossover_hz / 3) & (f <= 3 * r.crossover_hz)
        db = 20 * np.log10(np.abs(res.identified.loop[axis][band] / h[band]))
        ph = np.degrees(np.angle(res.identified.loop[axis][band] / h[band]))
        assert np.all(np.abs(db) <= 1.0) and np.all(np.abs(ph) <= 5.0), (axis, db, ph)


@pytest.mark.slow
def test_measured_isolation_matches_prediction_up_to_bandwidth(vehicle_analysis) -> None:
    res = vehicle_analysis
    for axis in AXES:
        bw = res.reports[axis].bandwidth_hz
        for b, (fm, hm) in res.measured[axis].items():
            if b not in res.iso_db[axis]:
                # no modelled path: the measured coupling is negligible
                assert np.all(20 * np.log10(np.abs(hm) + 1e-300) < -80), (axis, b)
                continue
            pdb = np.interp(np.log(fm), np.log(res.iso_f_hz), res.iso_db[axis][b])
            mdb = 20 * np.log10(np.abs(hm))
            sel = fm <= bw
            assert sel.sum() >= 8
            assert np.all(np.abs(mdb[sel] - pdb[sel]) <= 1.0), (axis, b, fm[sel], mdb[sel] - pdb[sel])


@pytest.mark.slow
def test_isolation_of_the_seed_loop() -> None:
    """No friction, no cable: the base rate reaches the payload only through the back-EMF
    and the armature; the measurement still follows the model."""
    path = "scenarios/paper_rate_noise.yaml"
    meas = measure_isolation(path, [], freqs=np.array([1.0, 5.0, 20.0]), inputs=("b_pitch",))
    res = analyze(path, [], simulate_checks=False)
    fm, hm = meas["elevation"]["b_pitch"]
    pdb = np.interp(np.log(fm), np.log(res.iso_f_hz), res.iso_db["elevation"]["b_pitch"])
    assert np.all(np.abs(20 * np.log10(np.abs(hm)) - pdb) <= 1.0)


@pytest.mark.slow
def test_analyze_main_writes_everything(tmp_path) -> None:
    out = tmp_path / "an"
    assert analyze_main("scenarios/paper_rate_noise.yaml", ["duration_s=20"], out) == 0
    for name in (
        "analyze.json",
        "isolation.csv",
        "budget.csv",
        "bode.png",
        "sensitivity.png",
        "isolation.png",
        "budget.png",
    ):
        assert (out / name).is_file(), name
    doc = json.loads((out / "analyze.json").read_text())
    for axis in AXES:
        assert doc["loop"][axis]["model"]["phase_margin_deg"] > 30
        assert "identified" in doc["loop"][axis]
        assert doc["prediction"]["axes"][axis]["metrics"]["jitter_rms_urad"] > 0
        assert set(doc["prediction"]["axes"][axis]["budget"]) == {"gyro_white"}


def test_analyze_main_bad_input(tmp_path) -> None:
    out = tmp_path / "bad"
    with pytest.raises(ScenarioError, match="control_hz"):
        analyze_main("scenarios/quickstart.yaml", ["control_hz=3000"], out)
    with pytest.raises(ScenarioError, match="denoiser"):
        analyze_main("scenarios/quickstart.yaml", ["denoiser.name=nope"], out)
    with pytest.raises(ScenarioError):
        analyze_main(tmp_path / "missing.yaml", [], out)
    assert not out.exists()
