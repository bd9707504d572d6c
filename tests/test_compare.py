"""``losim compare``: outputs, common random numbers, and the drift check of the statistics."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from sim.core.trace import AXES
from sim.output.compare_report import write_outputs
from sim.output.recording import read_recording_summary
from sim.output.recording_paths import entity_prefix
from sim.studies.compare import run_compare

P = Path("scenarios/compare_paper.yaml")


@pytest.fixture(scope="module")
def cr():
    # the scenario's deterministic base sines are dropped here (random base motion kept):
    # being the same on every seed, their leakage through the loop adds a denoiser-dependent
    # but seed-independent part to the LS drift slope of a finite window, which a paired
    # difference then shows with a tiny CI (6.3 +- 0.6 urad/s on azimuth for kalman-ar2
    # with them; -0.10 +- 0.57 without).  See the drift test.
    return run_compare(
        P, ["none", "lowpass", "kalman-ar2:from_gyro=true"], 6, ["duration_s=12", "disturbance.base_rate.sines=[]"]
    )


@pytest.mark.slow
def test_outputs(cr, tmp_path: Path) -> None:
    write_outputs(cr, tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "compare.csv")))
    assert len(rows) == 3 * 6 * 2
    assert {r["denoiser"] for r in rows} == {"none", "lowpass", "kalman-ar2:from_gyro=true"}
    summ = json.loads((tmp_path / "summary.json").read_text())
    ax = summ["denoisers"]["lowpass"]["axes"]["elevation"]
    assert {"mean", "ci95", "diff_to_ref", "diff_ci95"} <= set(ax["jitter_rms_urad"])
    assert "drift_rms_urad_per_s" in ax and "phase_margin_deg" in ax["loop"]
    for png in ("los_psd.png", "jitter_box.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    ents = read_recording_summary(tmp_path / "recording.rrd")
    for den in cr.runs:
        prefix = entity_prefix(den)
        assert any(e.startswith(f"{prefix}/plots/los_error") for e in ents), (den, prefix)


@pytest.mark.slow
def test_common_random_numbers(cr) -> None:
    """Every denoiser saw the very same gyro noise on every seed."""
    ref = cr.runs["none"].result.gyro_err
    for run in cr.runs.values():
        assert np.array_equal(run.result.gyro_err, ref)


@pytest.mark.slow
def test_drift_does_not_depend_on_a_denoiser_with_dc_gain(cr) -> None:
    """Below the loop bandwidth the PI integrator drives the denoised feedback to the
    command: with any DC gain g != 0 the payload rate settles at minus the gyro's
    low-frequency error, whatever the denoiser.  The paired drift difference to none must
    be small against the drift itself, its CI containing 0 (with the random base motion;
    a deterministic base sine breaks this, see the fixture)."""
    for den in ("lowpass", "kalman-ar2:from_gyro=true"):
        for axis in AXES:
            d = cr.summary["denoisers"][den]["axes"][axis]["drift_diff_to_ref"]
            rms = cr.summary["denoisers"]["none"]["axes"][axis]["drift_rms_urad_per_s"]
            assert abs(d["mean"]) <= d["ci95"] + 0.02 * rms, (den, axis, d, rms)
