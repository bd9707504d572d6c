"""`losim bench` runs and reports its figures (a benchmark measures; this test only checks
that it runs and reports consistent numbers, never how fast)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sim.core.scenario import load_scenario
from sim.tools.bench import measure_single


def test_bench_reports_ratio() -> None:
    path = Path("scenarios/quickstart.yaml")
    r = measure_single(path, "lowpass", 2.5, 1)
    fp = load_scenario(path).physics_hz
    assert r["physics_hz"] == fp and r["n_steps"] == round(2.5 * fp)
    assert math.isfinite(r["single_cost_ratio"]) and r["single_cost_ratio"] > 0
    assert r["single_cost_ratio"] == r["loop_s"] / r["bare_s"]
    # the wall time per simulated second against a bare loop of the same model at 4 kHz
    assert r["wall_per_sim_s"] == r["loop_s"] / 2.5
    assert r["vs_bare_4khz"] == pytest.approx(r["loop_s"] / (r["bare_4khz_per_sim_s"] * 2.5), rel=1e-12)
