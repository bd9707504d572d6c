"""A prediction that fails after the run never loses the run's result: metrics.json keeps
the simulated metrics and records ``prediction_unavailable`` with the reason.

The failure found by the adversary (Coulomb friction of 1e50 N·m: python-control's
"algebraic loop detected" in the describing-function iteration, exit 3 after the whole
run) cannot be reached from a scenario any more (every number is 0 or 1e-12..1e12), so the
loop's plant is given that friction directly, as the bound no longer lets a scenario do.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from sim import api
from sim.core.results import predictions_or_reason, run_metrics
from sim.output.run_tables import footnotes
from tests.paths import ROOT

QUICK = ROOT / "scenarios" / "quickstart.yaml"


@pytest.fixture(scope="module")
def result():
    r = api.resolve(QUICK, ["duration_s=2.5", "output.recording=false"])
    return api.simulate(r, 1, full_record=False).result


def test_a_failing_prediction_is_recorded_not_raised(result) -> None:
    loops = {a: replace(lp, plant=replace(lp.plant, coulomb_nm=1e50)) for a, lp in result.built.loops.items()}
    res = replace(result, built=result.built.replace(loops=loops))
    pred, conf, why = predictions_or_reason(res)
    assert why.startswith("RuntimeError: algebraic loop detected")
    assert pred == {"azimuth": {}, "elevation": {}} and conf == {}
    (m,) = run_metrics(res)
    assert m["status"] == "ok" and m["prediction_unavailable"] == why
    assert m["axes"]["azimuth"]["jitter_rms_urad"] > 0 and "predicted" not in m["axes"]["azimuth"]
    assert any("prediction unavailable" in line and "algebraic loop" in line for line in footnotes([m]))
    assert api.RunMetrics.from_dict(m).prediction_unavailable == why


def test_a_sound_run_has_predictions_and_no_reason(result) -> None:
    pred, _conf, why = predictions_or_reason(result)
    assert why == "" and "jitter_rms_urad" in pred["elevation"]
    (m,) = run_metrics(result)
    assert "prediction_unavailable" not in m
