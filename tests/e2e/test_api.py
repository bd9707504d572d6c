"""The result objects of ``sim.api``: they hold what ``metrics.json`` holds, and a diverged
run says so (status, time, reason) in the objects, the arrays and the dictionary."""

from __future__ import annotations

import json
import math
from dataclasses import FrozenInstanceError

import numpy as np
import pytest

from sim import api
from sim.core.results import _clean
from tests.paths import DATA

MINIMAL = DATA / "scenarios" / "minimal.yaml"
DIVERGE = [
    "motor.amplifier.supply_v=1e4",
    "controller.closed_loop=null",
    "controller.gains={azimuth: {kp: 1e4, ki: 0}, elevation: {kp: 1e4, ki: 0}}",
    "controller.allow_unstable=true",  # an unstable linear loop is refused up front without it
]


@pytest.fixture(scope="module")
def resolved():
    return api.resolve(MINIMAL, sets=["output.recording=false"])


@pytest.fixture(scope="module")
def run(resolved):
    return api.simulate(resolved, seeds=2)


@pytest.fixture(scope="module")
def diverged():
    # seed 2 diverges within 0.2 s, seed 1 runs to the end in a violent limit cycle below the
    # divergence rate (which seeds escape depends on the noise: with the exact winding of
    # issue 10 seeds 3 and 4 swapped; the explicit current destabilised every seed sooner)
    return api.simulate(api.resolve(MINIMAL, sets=["output.recording=false", *DIVERGE]), seeds=[2, 1])


def same(a, b) -> bool:
    """Equal, NaN equal to NaN (a ratio of a zero variance is NaN)."""
    return json.dumps(_clean(a), sort_keys=True) == json.dumps(_clean(b), sort_keys=True)


def test_arrays_and_status(run, resolved) -> None:
    n = resolved.n_ticks
    assert run.seeds == (3, 4) and run.n_runs == 2
    assert run.status == ("ok", "ok") and run.ok and run.diverged_at_s == (None, None)
    assert run.time_s.shape == (n,) and run.time_s[1] == pytest.approx(1 / resolved.scenario.control_hz)
    assert run.los_error_urad.shape == (n, 2, 2)
    assert np.isfinite(run.los_error_urad).all()
    assert run.signal_dps("w_true").shape == (n, 2, 2)
    # the LOS error array and the jitter metric describe the same thing
    assert 1 < run.metrics[0].azimuth.jitter_rms_urad < np.abs(run.los_error_urad[:, 0, 0]).max() * 2


def test_metrics_objects_equal_the_metrics_json_dict(run) -> None:
    doc = run.metrics_dict()
    assert list(doc) == ["scenario", "seed", "status", "loop_warnings", "runs", "parameters"]
    assert doc["loop_warnings"] == run.loop_warnings == []
    assert doc["status"] == "ok" and doc["scenario"] == "cli_minimal"
    assert len(run.metrics) == 2
    for m, d in zip(run.metrics, doc["runs"], strict=True):
        assert same(m.as_dict(), d)
        assert m.seed == d["seed"] and m.ok
        for axis in ("azimuth", "elevation"):
            a = m[axis]
            assert a is getattr(m, axis) is m.axes[axis]
            for k in api.METRIC_KEYS:
                assert same(getattr(a, k), d["axes"][axis][k]), k
            assert a.predicted is not None
            assert same(a.predicted.as_dict(), d["axes"][axis]["predicted"])
    with pytest.raises(FrozenInstanceError):
        run.metrics[0].azimuth.jitter_rms_urad = 0.0
    # one seed: the per-run keys at the top level, as losim run writes them
    one = api.simulate(run.resolved, seeds=[run.seeds[0]]).metrics_dict()
    assert list(one) == ["scenario", "seed", "status", "loop_warnings", "axes", "predicted_confidence", "parameters"]
    assert same(one["axes"], doc["runs"][0]["axes"])


def test_predict_matches_the_run_predictions(run, resolved) -> None:
    pred = api.predict(resolved)
    assert pred.applies and pred.reasons == ()
    for axis in ("azimuth", "elevation"):
        got = run.metrics[0][axis].predicted
        assert pred.axes[axis].jitter_rms_urad == pytest.approx(got.jitter_rms_urad, rel=1e-12)
        assert pred.axes[axis].drift_rms_urad_per_s == pytest.approx(got.drift_rms_urad_per_s, rel=1e-12)
    assert set(pred.detail.axes) == {"azimuth", "elevation"}
    lp = api.resolve(MINIMAL, sets=["denoiser.name=wavelet-causal"])
    no = api.predict(lp)
    assert not no.applies and no.azimuth is None and "not LTI" in no.reasons[0]


def test_diverged_run(diverged) -> None:
    hz = diverged.scenario.control_hz
    assert diverged.status == ("diverged", "unstable_linear") and not diverged.ok
    t = diverged.diverged_at_s[0]
    assert 0 < t < 0.5 and diverged.diverged_at_s[1] is None
    assert t == diverged.result.status[0] / hz
    bad, good = diverged.metrics
    assert bad.status == "diverged" and not bad.ok and bad.time_s == t
    assert isinstance(bad.reason, str) and "diverge" in bad.reason
    assert all(getattr(bad.azimuth, k) is None for k in api.METRIC_KEYS)
    assert good.status == "unstable_linear" and not good.ok and good.time_s is None
    assert "pole at s=" in good.reason and "allow_unstable" in good.reason
    assert good.azimuth.jitter_rms_urad is not None
    doc = diverged.metrics_dict()
    assert doc["status"] == "diverged"
    assert doc["runs"][0]["time_s"] == t and doc["runs"][0]["reason"] == bad.reason
    assert "time_s" not in doc["runs"][1]
    assert same(bad.as_dict(), doc["runs"][0]) and same(good.as_dict(), doc["runs"][1])


def test_write_is_metrics_json(tmp_path, run) -> None:
    out = api.write(run, tmp_path / "out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert sorted(p.name for p in out.iterdir()) == [".losim-output", "metrics.json"]  # no recording; the marker
    got = json.loads((out / "metrics.json").read_text())
    assert got == json.loads(json.dumps(_clean(run.metrics_dict())))
    assert math.isfinite(got["runs"][0]["axes"]["azimuth"]["jitter_rms_urad"])


def test_write_refuses_a_recording_without_full_record(tmp_path) -> None:
    res = api.resolve(MINIMAL, sets=["duration_s=1.6"])  # output.recording: true
    run = api.simulate(res)
    assert run.seeds == (res.scenario.seed,)
    with pytest.raises(ValueError, match="full_record=True"):
        api.write(run, tmp_path / "out")
    assert list(tmp_path.iterdir()) == []


def test_a_streamed_run_writes_its_recording_and_keeps_no_arrays(tmp_path, monkeypatch) -> None:
    """``keep=False`` (as ``losim run``): the metrics of the kept run, bit for bit; the
    recording written while the run went, put into the output folder by ``write``; no array
    (a clear error); the temporary recording gone once the run is."""
    import gc
    import tempfile

    from sim.output.recording import read_recording_summary

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    res = api.resolve(MINIMAL, sets=["duration_s=2.2"])  # output.recording: true
    kept = api.simulate(res, seeds=2, full_record=True)
    streamed = api.simulate(res, seeds=2, full_record=True, keep=False)
    assert streamed.metrics == kept.metrics and not streamed.kept and kept.kept
    with pytest.raises(ValueError, match="keep=True"):
        streamed.los_error_urad  # noqa: B018
    temps = sorted((tmp_path / "tmp").iterdir())
    assert len(temps) == 2 and all(p.name.startswith("losim-recording-") for p in temps)
    out = api.write(streamed, tmp_path / "out")
    rows = read_recording_summary(out / "recording.rrd")
    assert rows[f"/{res.scenario.denoiser.name}/plots/los_error/azimuth"] == res.n_ticks
    del kept, streamed
    gc.collect()
    assert list((tmp_path / "tmp").iterdir()) == []
    assert (out / "recording.rrd").stat().st_size > 100_000


def test_a_diverged_run_is_recorded_up_to_the_tick_it_diverged_at(tmp_path) -> None:
    """The last chunk is held back until the run ends: the recording stops just before the
    tick the run diverged at (no blank or non-finite rows after it)."""
    from sim.output.recording import read_recording_summary

    res = api.resolve(MINIMAL, sets=DIVERGE)  # output.recording: true
    run = api.simulate(res, seeds=[2], full_record=True, keep=False)  # seed 2 diverges (the fixture above)
    k = int(run.result.status[0])
    assert run.status == ("diverged",) and 0 < k < res.n_ticks
    out = api.write(run, tmp_path / "out")
    rows = read_recording_summary(out / "recording.rrd")
    assert rows[f"/{res.scenario.denoiser.name}/plots/los_error/azimuth"] == k


def test_bad_arguments(resolved) -> None:
    scn = api.load(MINIMAL, sets=["duration_s=2"])
    assert scn.duration_s == 2
    with pytest.raises(TypeError, match="load"):
        api.resolve(scn, sets=["seed=1"])
    with pytest.raises(TypeError, match="Resolved"):
        api.simulate(scn)
    with pytest.raises(ValueError):
        api.simulate(resolved, seeds=0)
    from models.base.errors import ScenarioError

    with pytest.raises(ScenarioError, match="duration_s"):
        api.load(MINIMAL, sets=["duration_s=ten"])
