"""The seeds of ``losim compare`` spread over an executor (``--executor ray``) in batches.

Each configuration's seeds are cut into batches of :func:`seeds_per_task` seeds; each batch
is one task, :func:`run_batch`: one streamed run of its seeds with one thread (the executor
supplies the parallelism).  A run draws only from its own seed's named RNG streams and the
copies of a batch are independent, so a seed's numbers do not depend on the batch it ran
in: :func:`merge` joins the batches of a configuration, in seed order, into the
:class:`~sim.core.runner.SimResult` the local run would have given (its metrics bit for bit;
the LOS-error PSD, a sum over the seeds, to ~1e-15).

The tasks return what the driver reads: the per-seed metrics, status and reasons, the PSD
summed over the seeds that finished; not the record.  The recording is made in the driver
(``sim.studies.compare``: the recorded seed run again, streamed to the recording).

Why a task returns a :class:`BatchOut` and not the :class:`~sim.core.runner.SimResult` it
computed: a ``SimResult`` carries its ``built`` (the whole :class:`~sim.core.resolve.Resolved`:
the MJCF, the loops with their state-space models, the blocks), which the driver already
holds and which every task would otherwise pickle back; its ``seeds`` and indices are the
whole configuration's, a batch's are its own (``reasons`` keyed by the index in the batch,
offset by :func:`merge`).  A run's outcome (a finished run whose metrics are not finite
ends diverged) is settled inside its task, by the runner, per run: the same as in a local
run of the same seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim.core.resolve import Resolved
from sim.core.runner import LosPsd, SimResult, simulate

__all__ = ["MAX_SEEDS_PER_TASK", "MIN_SEEDS_PER_TASK", "seeds_per_task", "run_batch", "merge", "simulate_batched"]

#: A task runs at most this many seeds (its memory grows with seeds x ticks) ...
MAX_SEEDS_PER_TASK = 32
#: ... and at least this many when there are enough (a batch amortises the per-tick cost).
MIN_SEEDS_PER_TASK = 4


def seeds_per_task(n_seeds: int, cpus: int) -> int:
    """Seeds per task: about two tasks per CPU for each configuration (so that a slow task
    does not leave CPUs idle at the end), between :data:`MIN_SEEDS_PER_TASK` and
    :data:`MAX_SEEDS_PER_TASK`, never more than ``n_seeds``."""
    per = math.ceil(n_seeds / max(1, 2 * cpus))
    return max(1, min(n_seeds, MAX_SEEDS_PER_TASK, max(MIN_SEEDS_PER_TASK, per)))


@dataclass
class BatchOut:
    """What a task sends back: the metrics of its seeds (``(runs, 2)`` per metric, or None),
    status, reasons (keyed by the index in the batch), ticks done, the LOS-error PSD."""

    metrics: dict[str, np.ndarray] | None
    status: np.ndarray
    reasons: dict[int, str] = field(default_factory=dict)
    n_done: int = 0
    psd: LosPsd | None = None


def run_batch(built: Resolved, seeds: list[int]) -> BatchOut:
    """Run ``seeds`` as one streamed batch with one thread (a task)."""
    res = simulate(built, seeds, nthread=1, keep=False, psd=True)
    return BatchOut(res.metrics, res.status, dict(res.reasons), res.n_done, res.psd)


def merge(built: Resolved, seeds: list[int], parts: list[BatchOut]) -> SimResult:
    """The batches of one configuration, in seed order, as one :class:`SimResult` (no arrays)."""
    n_done = max(p.n_done for p in parts)
    reasons: dict[int, str] = {}
    off = 0
    for p in parts:
        reasons.update({off + i: r for i, r in p.reasons.items()})
        off += p.status.size
    status = np.concatenate([p.status for p in parts])
    metrics = None
    keys = next((list(p.metrics) for p in parts if p.metrics is not None), None)
    if keys is not None:
        nan = {id(p): np.full((p.status.size, 2), np.nan) for p in parts}
        metrics = {k: np.concatenate([p.metrics[k] if p.metrics else nan[id(p)] for p in parts]) for k in keys}
    psd = None
    for p in parts:
        if p.psd is not None:
            if psd is None:
                psd = LosPsd(p.psd.f, p.psd.total.copy(), p.psd.n_runs)
            else:
                psd.total += p.psd.total
                psd.n_runs += p.psd.n_runs
    return SimResult(built, list(seeds), status, reasons, n_done, metrics, psd=psd)


def simulate_batched(
    ex,
    builds: dict[str, Resolved],
    seeds: list[int],
    progress: Callable[[str, int, int], None] | None = None,
    per_task: int | None = None,
) -> dict[str, SimResult]:
    """Every configuration of ``builds`` on ``seeds`` through the executor ``ex`` (entered;
    ``imap`` and ``cpus``), in batches of :func:`seeds_per_task`; per configuration its merged
    result.  ``progress(name, seeds_done, n_seeds)`` is called as batches finish; ``per_task``
    fixes the seeds per task (default: :func:`seeds_per_task` of the executor's CPUs)."""
    per = min(len(seeds), per_task) if per_task else seeds_per_task(len(seeds), ex.cpus())
    jobs: list[tuple[str, int, int]] = []  # configuration, first seed index, end
    args: list[tuple] = []
    for name, built in builds.items():
        for lo in range(0, len(seeds), per):
            hi = min(len(seeds), lo + per)
            jobs.append((name, lo, hi))
            args.append((built, seeds[lo:hi]))
    parts: dict[str, dict[int, BatchOut]] = {name: {} for name in builds}
    done = dict.fromkeys(builds, 0)
    for i, out in ex.imap(run_batch, args):
        name, lo, hi = jobs[i]
        parts[name][lo] = out
        done[name] += hi - lo
        if progress is not None:
            progress(name, done[name], len(seeds))
    return {name: merge(b, seeds, [parts[name][lo] for lo in sorted(parts[name])]) for name, b in builds.items()}
