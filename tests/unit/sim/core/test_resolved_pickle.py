"""``Resolved`` is picklable (docs/architecture.md): a round trip through pickle simulates
to the same records and metrics.  python-control's own ``StateSpace`` does not pickle
(0.10: lambdas), so the blocks' linear faces are pickled by their matrices and labels
(``controllers.blocks.base``)."""

from __future__ import annotations

import pickle
from pathlib import Path

import control
import numpy as np

from sim.core.resolve import resolve
from sim.core.results import run_metrics
from sim.core.runner import simulate
from sim.core.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[4]


def test_a_state_space_round_trips_with_its_labels() -> None:
    sys = control.ss([[0.5]], [[1.0]], [[2.0]], [[0.1]], 0.001, inputs=["u"], outputs=["y"], states=["x"], name="s")
    got = pickle.loads(pickle.dumps(sys))
    for m in "ABCD":
        np.testing.assert_array_equal(getattr(got, m), getattr(sys, m))
    assert (got.dt, got.input_labels, got.output_labels, got.state_labels, got.name) == (
        0.001,
        ["u"],
        ["y"],
        ["x"],
        "s",
    )


def test_resolved_round_trip_simulates_identically() -> None:
    scn = load_scenario(ROOT / "scenarios" / "quickstart.yaml").model_copy(update={"duration_s": 0.5})
    res = resolve(scn, None)
    back = pickle.loads(pickle.dumps(res))
    assert [b.name for b in back.blocks] == [b.name for b in res.blocks]
    a, b = simulate(res, [1, 2]), simulate(back, [1, 2])
    np.testing.assert_array_equal(a.rec, b.rec)
    np.testing.assert_array_equal(a.status, b.status)
    assert run_metrics(a) == run_metrics(b)
