"""The seeds of ``losim compare`` spread over an executor (``--executor ray``) in batches.

Each configuration's seeds are cut into batches of :func:`seeds_per_task` seeds; each batch
is one task, :func:`run_batch`: one ``mujoco.batch`` of its seeds with one thread (the
executor supplies the parallelism).  A run draws only from its own seed's named RNG
streams and the copies of a batch are independent, so a seed's arrays do not depend on the
batch it ran in: :func:`merge` joins the batches of a configuration, in seed order, into the
:class:`~sim.core.runner.SimResult` the local run would have given, and the metrics are
computed from it in the driver exactly as for the local run (bit for bit the same numbers).

The tasks return the base record (LOS, rates, drive: what the metrics and the PSD plot
read), not the whole sensor row; the one task whose batch holds
``output.record_seed_index`` runs with the full record and returns that seed's
:class:`~sim.core.trace.RunTrace` for the recording.

Why a task returns a :class:`BatchOut` and not the :class:`~sim.core.runner.SimResult` it
computed: a ``SimResult`` carries its ``built`` (the whole :class:`~sim.core.resolve.Resolved`:
the MJCF, the loops with their state-space models, the blocks), which the driver already
holds and which every task would otherwise pickle back; its ``seeds`` and indices are the
whole configuration's, a batch's are its own (``reasons`` keyed by the index in the batch,
offset by :func:`merge`); its record may be the full one, a batch's is the base record; and
a batch has a trace of the recorded seed, which a ``SimResult`` computes from its full
record.  So ``BatchOut`` is the arrays of a ``SimResult`` without its ``built``, with the
trace; :func:`merge` makes the configuration's ``SimResult`` from them, unsettled, so that
its outcome (``sim.core.results.settle``) is decided in the driver from the merged arrays,
as for a local run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim.core.resolve import Resolved
from sim.core.runner import SimResult, simulate
from sim.core.trace import RunTrace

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
    """What a task sends back: the base record of its seeds, their gyro error, status,
    reasons (keyed by the index in the batch) and ticks done; the recorded seed's trace
    (a :class:`~sim.core.runner.SimResult` without its ``built``: see the module docstring)."""

    rec: np.ndarray
    gyro_err: np.ndarray
    cmd: np.ndarray
    status: np.ndarray
    reasons: dict[int, str] = field(default_factory=dict)
    n_done: int = 0
    trace: RunTrace | None = None


def run_batch(built: Resolved, seeds: list[int], record_index: int | None) -> BatchOut:
    """Run ``seeds`` as one batch with one thread (a task); ``record_index`` (in the batch)
    is the seed whose trace is returned for the recording (None: no trace)."""
    res = simulate(built, seeds, full_record=record_index is not None, nthread=1)
    trace = res.trace(record_index) if record_index is not None and res.n_done > 1 else None
    base = np.ascontiguousarray(res.rec[:, :, : built.layout.n_rec_base])
    return BatchOut(base, res.gyro_err, res.cmd, res.status, dict(res.reasons), res.n_done, trace)


def merge(built: Resolved, seeds: list[int], parts: list[BatchOut]) -> SimResult:
    """The batches of one configuration, in seed order, as one :class:`SimResult` (base record)."""
    n_done = max(p.n_done for p in parts)
    reasons: dict[int, str] = {}
    off = 0
    for p in parts:
        reasons.update({off + i: r for i, r in p.reasons.items()})
        off += p.status.size
    rec = np.concatenate([p.rec for p in parts], axis=1)
    gerr = np.concatenate([p.gyro_err for p in parts], axis=1)
    status = np.concatenate([p.status for p in parts])
    return SimResult(built, list(seeds), rec, gerr, parts[0].cmd, status, reasons, n_done=n_done)


def simulate_batched(
    ex,
    builds: dict[str, Resolved],
    seeds: list[int],
    record_index: int | None,
    progress: Callable[[str, int, int], None] | None = None,
    per_task: int | None = None,
) -> dict[str, tuple[SimResult, RunTrace | None]]:
    """Every configuration of ``builds`` on ``seeds`` through the executor ``ex`` (entered;
    ``imap`` and ``cpus``), in batches of :func:`seeds_per_task`; per configuration its merged
    result and the trace of seed index ``record_index`` (None: no recording).
    ``progress(name, seeds_done, n_seeds)`` is called as batches finish; ``per_task`` fixes
    the seeds per task (default: :func:`seeds_per_task` of the executor's CPUs)."""
    per = min(len(seeds), per_task) if per_task else seeds_per_task(len(seeds), ex.cpus())
    jobs: list[tuple[str, int, int]] = []  # configuration, first seed index, end
    args: list[tuple] = []
    for name, built in builds.items():
        for lo in range(0, len(seeds), per):
            hi = min(len(seeds), lo + per)
            rec_i = record_index - lo if record_index is not None and lo <= record_index < hi else None
            jobs.append((name, lo, hi))
            args.append((built, seeds[lo:hi], rec_i))
    parts: dict[str, dict[int, BatchOut]] = {name: {} for name in builds}
    done = dict.fromkeys(builds, 0)
    for i, out in ex.imap(run_batch, args):
        name, lo, hi = jobs[i]
        parts[name][lo] = out
        done[name] += hi - lo
        if progress is not None:
            progress(name, done[name], len(seeds))
    result = {}
    for name, built in builds.items():
        ordered = [parts[name][lo] for lo in sorted(parts[name])]
        trace = next((p.trace for p in ordered if p.trace is not None), None)
        result[name] = (merge(built, seeds, ordered), trace)
    return result
