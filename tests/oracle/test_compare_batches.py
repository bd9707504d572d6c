"""A seed's run does not depend on the batch it runs in: ``losim compare --executor ray`` cuts
the seeds into batches (``sim.studies.compare_batches``) and must give the numbers of the
one-batch local run bit for bit.  Here the batches run in this process (no Ray)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim.core.resolve import resolve, resolve_pinned
from sim.core.results import run_metrics
from sim.core.runner import simulate
from sim.core.scenario import load_scenario
from sim.studies.compare_batches import MAX_SEEDS_PER_TASK, merge, run_batch, seeds_per_task
from tests.paths import ROOT


@pytest.mark.parametrize(
    ("scenario", "denoiser"),
    [
        ("quickstart.yaml", ["denoiser.name=none"]),  # compiled kernel only
        ("vehicle_vibration.yaml", ["denoiser.name=none"]),  # base motion drawn per seed
        ("compare_paper.yaml", ["denoiser.name=kalman-ar2", "denoiser.params={from_gyro: true}"]),  # Python block
    ],
)
def test_batches_give_the_numbers_of_one_batch(scenario: str, denoiser: list[str]) -> None:
    """Batches of 2, 1 and 2 seeds (one thread each) against one batch of 5 (two threads):
    the same record, gyro error, metrics, and the recorded seed's trace, bit for bit."""
    path = ROOT / "scenarios" / scenario
    sets = ["duration_s=3.2"]
    built = resolve_pinned(load_scenario(path, sets + denoiser), path, resolve(load_scenario(path, sets), path))
    seeds = [built.scenario.seed + i for i in range(5)]
    whole = simulate(built, seeds, full_record=True)  # nthread=2
    parts = [run_batch(built, seeds[:2], None), run_batch(built, seeds[2:3], 0), run_batch(built, seeds[3:], None)]
    merged = merge(built, seeds, parts)
    nb = built.layout.n_rec_base
    assert np.array_equal(whole.rec[:, :, :nb], merged.rec)
    assert np.array_equal(whole.gyro_err, merged.gyro_err)
    assert np.array_equal(whole.status, merged.status) and merged.n_done == whole.n_done
    assert run_metrics(merged) == run_metrics(whole)
    assert parts[0].trace is None and parts[1].trace is not None
    want = whole.trace(2)
    for f in dataclasses.fields(want):
        assert np.array_equal(np.asarray(getattr(parts[1].trace, f.name)), np.asarray(getattr(want, f.name))), f.name


def test_seeds_per_task() -> None:
    """About two tasks per CPU, within the bounds, never more seeds than there are."""
    assert seeds_per_task(64, 2) == 16
    assert seeds_per_task(2, 2) == 2
    assert seeds_per_task(10_000, 2) == MAX_SEEDS_PER_TASK
    assert seeds_per_task(1000, 100) == 5
    assert seeds_per_task(8, 64) == 4
