"""One rule for ticks: a run has floor(T f + 1e-9) ticks, a window round(t f); the prediction's
run length is the simulated record's."""

from __future__ import annotations

from controllers.predict_weights import MetricSetup
from models.base.ticks import run_ticks, window_ticks
from sim.core.scenario import load_scenario


def test_rules() -> None:
    assert run_ticks(0.3, 1000.0) == 300  # 0.3 * 1000 = 299.99999999999994
    assert run_ticks(10.0007, 1000.0) == 10000  # the last whole tick that fits
    assert window_ticks(10.0007, 1000.0) == 10001
    assert window_ticks(0.0104, 1000.0) == 10


def test_prediction_run_length_is_the_scenario_s() -> None:
    p = "scenarios/quickstart.yaml"
    scn = load_scenario(p, ["duration_s=10.0007"])
    setup = MetricSetup(1000.0, 4000.0, 1.0, 1.0, 0.01, scn.duration_s)
    assert setup.t1 * 1000.0 == scn.n_ticks == 10000
