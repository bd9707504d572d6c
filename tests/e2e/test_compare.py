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
from tests.paths import DATA

LAUGHS = DATA / "scenarios" / "billion_laughs.yaml"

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
    assert {r["config"] for r in rows} == {"none", "lowpass", "kalman-ar2:from_gyro=true"}
    assert {r["denoiser"] for r in rows} == {"none", "lowpass", "kalman-ar2"}
    assert {r["gains"] for r in rows} == {"pinned"}
    summ = json.loads((tmp_path / "summary.json").read_text())
    ax = summ["configs"]["lowpass"]["axes"]["elevation"]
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
    """Every denoiser saw the very same gyro noise on every seed (its variance, accumulated
    while each configuration ran, is the same number; the seeds' are different)."""
    ref = cr.runs["none"].result.metrics["gyro_noise_var_dps2"]
    assert np.unique(ref[:, 0]).size == ref.shape[0]
    for run in cr.runs.values():
        assert np.array_equal(run.result.metrics["gyro_noise_var_dps2"], ref)


@pytest.mark.slow
def test_drift_does_not_depend_on_a_denoiser_with_dc_gain(cr) -> None:
    """Below the loop bandwidth the PI integrator drives the denoised feedback to the
    command: with any DC gain g != 0 the payload rate settles at minus the gyro's
    low-frequency error, whatever the denoiser.  The paired drift difference to none must
    be small against the drift itself, its CI containing 0 (with the random base motion;
    a deterministic base sine breaks this, see the fixture)."""
    for den in ("lowpass", "kalman-ar2:from_gyro=true"):
        for axis in AXES:
            d = cr.summary["configs"][den]["axes"][axis]["drift_diff_to_ref"]
            rms = cr.summary["configs"]["none"]["axes"][axis]["drift_rms_urad_per_s"]
            assert abs(d["mean"]) <= d["ci95"] + 0.02 * rms, (den, axis, d, rms)


# ------------------------------------------------------------------ --configs

Q = Path("scenarios/quickstart.yaml")
QCONFIGS = Path("scenarios/configs/quickstart_loops.yaml")
QSETS = ["duration_s=3", "output.recording=false"]


@pytest.fixture(scope="module")
def qcr():
    from sim.studies.compare import load_configs, run_configs

    return run_configs(Q, load_configs(QCONFIGS), 2, QSETS, full_record=False, configs_file=QCONFIGS)


@pytest.mark.slow
def test_configs_keys_and_gains(qcr, tmp_path: Path) -> None:
    names = ["reference", "faster-loop", "lowpass", "prefilter"]
    assert list(qcr.runs) == names and qcr.reference == "reference"
    summ = qcr.summary["configs"]
    assert list(summ) == names
    assert {n: summ[n]["gains"] for n in names} == {
        "reference": "designed",
        "faster-loop": "designed",
        "lowpass": "pinned",
        "prefilter": "designed",
    }
    assert summ["lowpass"]["overrides"] == ["denoiser.name=lowpass"]
    ref = summ["reference"]["pi"]
    assert summ["lowpass"]["pi"] == ref  # pinned: the reference's gains, bit for bit
    for axis in AXES:
        assert summ["faster-loop"]["pi"][axis]["kp"] != ref[axis]["kp"]
        assert summ["faster-loop"]["pi"][axis]["ki"] != ref[axis]["ki"]
    # the pinned loop's report is that of its own loop (the lowpass in it), with the gains
    lp = qcr.runs["lowpass"].built
    assert lp.scenario.controller.closed_loop is None
    assert lp.reports["azimuth"].kp == ref["azimuth"]["kp"]
    assert lp.reports["azimuth"].phase_margin_deg < qcr.runs["reference"].built.reports["azimuth"].phase_margin_deg
    write_outputs(qcr, tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "compare.csv")))
    assert len(rows) == 4 * 2 * 2
    assert [r["config"] for r in rows[::4]] == names
    assert {r["gains"] for r in rows if r["config"] == "lowpass"} == {"pinned"}
    assert json.loads((tmp_path / "summary.json").read_text())["configs"]["lowpass"]["gains"] == "pinned"


@pytest.mark.slow
def test_configs_reference_is_a_plain_run(qcr) -> None:
    """The reference configuration's metrics are those of ``losim run`` on the same seeds."""
    from sim.output.run_report import run_scenario

    _, _, runs = run_scenario(Q, QSETS, 2, full_record=False)
    got = qcr.runs["reference"].metrics
    assert [m["seed"] for m in got] == [m["seed"] for m in runs] == qcr.seeds
    for a, b in zip(got, runs, strict=True):
        assert a["axes"] == b["axes"]


def _compare_cli(args: list[str]):
    from typer.testing import CliRunner

    from sim.cli import app

    return CliRunner().invoke(app, ["compare", str(Q), "--seeds", "2", *args])


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("- a\n- b\n", "cfg.yaml: a configs file maps"),
        ("ref: []\nfast: controller.closed_loop.natural_hz=30\n", "cfg.yaml: fast: a list of KEY=VALUE"),
        ("ref: []\nfast: [controller.closed_loop.natural_hz]\n", "cfg.yaml: fast: controller.closed_loop.natural_hz:"),
        ("ref: []\nbad: [gyro.no_such_key=1]\n", "cfg.yaml: bad: gyro.no_such_key: unknown key"),
        (
            "ref: []\nfast: [controller.closed_loop.natural_hz=400]\n",
            "cfg.yaml: fast: controller.closed_loop.natural_hz:",
        ),
        ("ref: [denoiser.name=nope]\nb: []\n", "cfg.yaml: ref: denoiser"),
        # what a configuration cannot change, and counts
        ("ref: []\nb: [seed=3]\n", "cfg.yaml: b: seed: cannot vary per configuration: every configuration runs on"),
        ("ref: []\nb: [duration_s=4]\n", "cfg.yaml: b: duration_s: cannot vary per configuration"),
        ("ref: []\nb: [metrics.window_s=0.5]\n", "cfg.yaml: b: metrics.window_s: cannot vary per configuration"),
        ("ref: []\nb: ['output={recording: false}']\n", "cfg.yaml: b: output: cannot vary per configuration"),
        ("ref: []\nb: [name=x]\n", "cfg.yaml: b: name: cannot vary per configuration"),
        ("ref: []\n", "cfg.yaml: only one configuration: a comparison needs at least two"),
        ("".join(f"c{i}: [seed={i}]\n" for i in range(65)), "cfg.yaml: 65 configurations is more than the limit of 64"),
        # the same simulation twice: after validation, presets merged, parameters completed
        (
            "a: [denoiser.name=lowpass]\nb: [denoiser.name=lowpass, denoiser.params.cutoff_hz=150]\n",
            "cfg.yaml: b: the configuration b is the same simulation as a",
        ),
        ("ref: []\nb: [controller.closed_loop.natural_hz=25]\n", "cfg.yaml: b: the configuration b is the same"),
        ("ref: [\n", "cfg.yaml: malformed YAML"),
        # strict YAML: duplicates, alias bombs, tags refused; a hex number is a string
        ("ref: []\nfast: []\nref: [duration_s=3]\n", "cfg.yaml: ref: duplicate key (lines 1 and 3;"),
        (LAUGHS.read_text(), "once its aliases are expanded"),
        ("ref: !!python/object/apply:os.system [echo hi]\n", "cfg.yaml: ref: YAML tag not allowed"),
        (
            "ref: []\nfast: [controller.closed_loop.natural_hz=0x10]\n",
            "cfg.yaml: fast: controller.closed_loop.natural_hz: Input should be a valid number (got '0x10')",
        ),
    ],
)
def test_configs_file_errors(tmp_path: Path, text: str, where: str) -> None:
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(text)
    out = tmp_path / "out"
    r = _compare_cli(["--configs", str(cfg), "--out", str(out), "--set", "duration_s=3"])
    assert r.exit_code == 2, r.output
    line = r.stderr.strip() if hasattr(r, "stderr") else r.output.strip()
    assert len(line.splitlines()) == 1 and line.startswith(f"losim: {tmp_path}/"), line
    assert where in line, line
    assert not out.exists()


@pytest.mark.parametrize(
    ("spec", "where"),
    [
        ("lowpass:cutoff_hz=0x10", "denoiser.params.cutoff_hz: Input should be a valid number (got '0x10')"),
        ("lowpass:cutoff_hz=yes", "denoiser.params.cutoff_hz: Input should be a valid number (got 'yes')"),
        ("lowpass:cutoff_hz=!!float 80", "YAML tag not allowed"),
    ],
)
def test_denoiser_spec_values_are_strict(tmp_path: Path, spec: str, where: str) -> None:
    out = tmp_path / "out"
    r = _compare_cli(["--denoisers", f"none,{spec}", "--out", str(out), "--set", "duration_s=3"])
    assert r.exit_code == 2, r.output
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1 and where in line, line
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "where"),
    [
        (["--configs", str(QCONFIGS), "--denoisers", "none,lowpass"], "compare: --denoisers: not with --configs"),
        (["--denoisers", "lowpass"], "compare: --denoisers: only one denoiser: a comparison needs at least two"),
        (["--denoisers", ",".join(f"lowpass:cutoff_hz={i + 10}" for i in range(65))], "65 denoisers is more than"),
        (["--denoisers", "none,none:"], "compare: --denoisers: 'none:' is the same denoiser as 'none'"),
        (["--seeds", "1e9"], "compare: --seeds: Input should be a valid integer"),
        (["--seeds", "-1"], "compare: --seeds: Input should be greater than or equal to 2"),
        (["--seeds-per-task", "0", "--executor", "ray"], "compare: --seeds-per-task: Input should be greater than"),
    ],
)
def test_what_compare_would_ignore_or_repeat_is_refused(tmp_path: Path, args: list[str], where: str) -> None:
    """Options that would be silently ignored, a comparison of one, duplicates: one line, exit 2."""
    out = tmp_path / "out"
    r = _compare_cli([*args, "--out", str(out)])
    assert r.exit_code == 2, r.output
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1 and line.startswith("losim: ") and where in line, line
    assert not out.exists()


def test_configs_file_missing(tmp_path: Path) -> None:
    r = _compare_cli(["--configs", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2 and "none.yaml: no such configs file" in r.stderr
    assert not (tmp_path / "out").exists()
