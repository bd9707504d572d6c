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


@pytest.mark.parametrize(
    ("args", "where"),
    [
        (["--batch-duration-s", "0.5"], "bench: --batch-duration-s: 0.5 s is 500 control ticks"),
        (
            ["--batch-denoisers", "none,lowpass:cutoff_hz=1e6"],
            "bench: --batch-denoisers: 'lowpass:cutoff_hz=1e6': deno",
        ),
        (["--batch-denoisers", "none,lowpass:nokey=1"], "bench: --batch-denoisers: 'lowpass:nokey=1': denoiser.params"),
        (["--duration-s", "0.5"], "bench: --duration-s: 0.5 s is 500 control ticks"),
        (["--batch-scenario", "nope.yaml"], "nope.yaml: no such scenario file"),
        # (a streamed batch is flat in its runs and its length: 10000 runs of 1e4 s are only slow)
        (["--batch-runs", "10001"], "bench: --batch-runs: Input should be less than or equal to 10000"),
        (["--batch-runs", "-5"], "bench: --batch-runs: Input should be greater than or equal to 0"),
    ],
)
def test_every_option_is_checked_before_any_timing(args: list[str], where: str) -> None:
    """A bad batch option used to be refused only after the single-loop timing (16 s): now
    every loop is built first, and nothing is timed (no measurement line printed)."""
    from typer.testing import CliRunner

    from sim.cli import app

    r = CliRunner().invoke(app, ["bench", *args])
    assert r.exit_code == 2, r.output
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1 and line.startswith("losim: ") and where in line, line
    assert "steps=" not in r.stdout and "batch of" not in r.stdout
