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
    """Batches of 2, 1 and 2 seeds (one thread each, streamed) against one batch of 5 (two
    threads, the whole arrays kept): the same metrics and status bit for bit, the same PSD to
    1e-13 of its peak; and the recorded seed (index 2) run again alone, as the driver does
    for the recording, gives the trace of the whole batch bit for bit."""
    path = ROOT / "scenarios" / scenario
    sets = ["duration_s=3.2"]
    built = resolve_pinned(load_scenario(path, sets + denoiser), path, resolve(load_scenario(path, sets), path))
    seeds = [built.scenario.seed + i for i in range(5)]
    whole = simulate(built, seeds, full_record=True, psd=True)  # nthread=2
    parts = [run_batch(built, seeds[:2]), run_batch(built, seeds[2:3]), run_batch(built, seeds[3:])]
    merged = merge(built, seeds, parts)
    assert merged.rec is None and merged.metrics is not None
    assert np.array_equal(whole.status, merged.status) and merged.n_done == whole.n_done
    assert run_metrics(merged) == run_metrics(whole)
    for k, v in whole.metrics.items():
        assert np.array_equal(v, merged.metrics[k]), k
    assert merged.psd.n_runs == whole.psd.n_runs == 5
    np.testing.assert_allclose(merged.psd.total, whole.psd.total, rtol=0, atol=1e-13 * whole.psd.total.max())
    want = whole.trace(2)
    again = simulate(built, [seeds[2]], full_record=True).trace(0)
    for f in dataclasses.fields(want):
        if f.name != "name":
            assert np.array_equal(np.asarray(getattr(again, f.name)), np.asarray(getattr(want, f.name))), f.name


def test_seeds_per_task() -> None:
    """About two tasks per CPU, within the bounds, never more seeds than there are."""
    assert seeds_per_task(64, 2) == 16
    assert seeds_per_task(2, 2) == 2
    assert seeds_per_task(10_000, 2) == MAX_SEEDS_PER_TASK
    assert seeds_per_task(1000, 100) == 5
    assert seeds_per_task(8, 64) == 4
