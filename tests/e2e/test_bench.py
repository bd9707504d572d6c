"""`losim bench` runs and reports its figures (a benchmark measures; this test only checks
that it runs and reports consistent numbers, never how fast)."""

from __future__ import annotations

import math
from pathlib import Path

from sim.tools.bench import measure_single


def test_bench_reports_ratio() -> None:
    r = measure_single(Path("scenarios/quickstart.yaml"), "lowpass", 2.5, 1)
    assert r["n_steps"] == 10000
    assert math.isfinite(r["single_cost_ratio"]) and r["single_cost_ratio"] > 0
    assert r["single_cost_ratio"] == r["loop_s"] / r["bare_s"]
