"""``losim run --seeds N`` on a narrow terminal: more seeds than fit (or more than 4) get a
summary (mean ± 95 % CI per metric and axis, and the number diverged), not a table of
columns too narrow to hold a number."""

from __future__ import annotations

import re

import numpy as np
import pytest
from rich.console import Console

from sim import api
from sim.output.run_report import run_and_write
from sim.output.run_tables import MAX_SEED_COLUMNS, fits, run_table
from sim.studies.stats import mean_ci
from tests.paths import ROOT

PAPER = ROOT / "scenarios" / "paper_rate_noise.yaml"
SHORT = ["duration_s=3", "output.recording=false"]


@pytest.fixture(scope="module")
def runs16() -> list[dict]:
    return api.simulate(api.resolve(PAPER, SHORT), 16, full_record=False).metrics_list()


def render(table, width: int) -> str:
    con = Console(width=width, record=True)
    con.print(table)
    return con.export_text()


def test_the_choice() -> None:
    assert fits(1, 80) and fits(2, 200) and not fits(2, 80)
    assert not fits(MAX_SEED_COLUMNS + 1, 10_000)


def test_sixteen_seeds_on_80_columns_get_a_summary_of_mean_and_ci(runs16) -> None:
    text = render(run_table("p", runs16, 80), 80)
    assert "seed" not in text.split("\n", 3)[2]  # no per-seed column headers
    assert "16 ok, 0 diverged" in text
    assert "…" not in text  # no cell cut short
    vals = np.array([r["axes"]["elevation"]["jitter_rms_urad"] for r in runs16])
    m, h = mean_ci(vals)
    row = next(line for line in text.splitlines() if line.startswith("│ jitter RMS"))
    assert f"{m:.4g} ± {h:.2g}" in row
    for line in text.splitlines():
        if line.startswith("│ ") and not line.startswith("│   "):
            cells = [c.strip() for c in line.strip("│").split("│")]
            assert all(cells), line  # no empty column


def test_a_diverged_seed_is_counted_and_left_out_of_the_mean(runs16) -> None:
    runs = [dict(r) for r in runs16]
    runs[3] = {**runs[3], "status": "diverged", "time_s": 1.0, "axes": {"azimuth": {}, "elevation": {}}}
    text = render(run_table("p", runs, 80), 80)
    assert "15 ok, 1 diverged" in text
    vals = np.array([r["axes"]["azimuth"]["jitter_rms_urad"] for i, r in enumerate(runs16) if i != 3])
    m, _ = mean_ci(vals)
    assert f"{m:.4g} ±" in text


def test_few_seeds_on_a_wide_terminal_keep_one_column_per_seed(runs16) -> None:
    text = render(run_table("p", runs16[:2], 200), 200)
    assert "azimuth (seed 100)" in text or re.search(r"azimuth \(seed \d+\)", text)


def test_losim_run_on_an_80_column_terminal(monkeypatch, tmp_path, capsys) -> None:
    monkeypatch.setenv("COLUMNS", "80")
    assert run_and_write(PAPER, SHORT, tmp_path / "o", 6) == 0
    out = capsys.readouterr().out
    assert "6 seeds: mean ± 95 % CI" in out and "(seed " not in out
    assert max(len(line) for line in out.splitlines()) <= 80
