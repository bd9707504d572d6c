"""The refactor invariant: the simulated metrics of every shipped scenario (and of variants that
exercise every loop path) are those recorded on the commit the architecture work started from.

``tests/data/golden/metrics.json`` was written by ``tests/data/golden/generate.py`` on commit
b610b9c (2 seeds, 4 s, no recording); a commit that changes numbers on purpose re-records the
cases it moves (``generate.py OUT --keep-unmoved``) and says in its message which and why
(issue 10: the gyro noise on the output grid, the exact winding).  Bit for bit where possible;
never more than 1e-9
relative (a re-built linear model may move the designed gains by ~1e-15, which Coulomb
friction can amplify).
"""

from __future__ import annotations

import json
import math

import pytest

from sim.output.run_report import run_scenario
from tests.paths import ROOT

ROOT = ROOT
GOLDEN = json.loads((ROOT / "tests/data/golden/metrics.json").read_text())
REL = 1e-9


@pytest.mark.parametrize("case", sorted(GOLDEN))
def test_golden_metrics(case: str) -> None:
    want = GOLDEN[case]
    path = ROOT / "scenarios" / f"{want['scenario']}.yaml"
    _, _, runs = run_scenario(path, ["duration_s=4", "output.recording=false", *want["sets"]], 2, full_record=False)
    assert [r["seed"] for r in runs] == [r["seed"] for r in want["runs"]]
    for got, exp in zip(runs, want["runs"], strict=True):
        assert got["status"] == exp["status"]
        for axis, metrics in exp["axes"].items():
            have = {k: v for k, v in got["axes"][axis].items() if k != "predicted"}
            assert set(have) == set(metrics), (case, axis)
            for key, v in metrics.items():
                g = have[key]
                assert math.isclose(g, v, rel_tol=REL, abs_tol=0.0), (case, got["seed"], axis, key, g, v)
