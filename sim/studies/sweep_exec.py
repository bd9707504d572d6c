"""The executors of a sweep: a local process pool whose workers die with the sweep, or Ray.

``local``: a ``spawn`` :class:`concurrent.futures.ProcessPoolExecutor` whose initializer
asks the kernel to kill each worker when the sweep process dies
(:func:`sim.core.lifecycle.die_with_parent`), so a ``SIGKILL`` of ``losim sweep`` leaves no
worker; an aborted sweep kills its workers rather than wait for their points.  ``ray``:
``ray.remote`` tasks on the cluster at ``address``, or on a local cluster that
:func:`sim.core.raycluster.start_ray` starts under a watchdog and :meth:`RayTasks.__exit__`
stops (a ``SIGKILL`` of the sweep takes that local cluster down too: the watchdog ends it).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from models.base.errors import ScenarioError
from sim.core.lifecycle import die_with_parent

__all__ = ["WORKER_MB", "check_memory", "LocalPool", "RayTasks"]


#: Memory of one local worker with losim imported and a short point run, MB (measured
#: 280-390 MB; a long run needs more, see the run's own estimate).
WORKER_MB = 400


def check_memory(n_workers: int, sweep: Path | None = None, point_bytes: int = 0, available: int | None = None) -> None:
    """Refuse more local workers than the machine's memory can hold while all of them run.

    ``n_workers`` x (:data:`WORKER_MB` + ``point_bytes``, the largest
    :func:`sim.core.limits.estimate_run_bytes` of a point; 0 before the points are resolved)
    must be at most :data:`sim.core.limits.MEMORY_FRACTION` of ``available`` (default
    :func:`sim.core.limits.available_memory_bytes`).
    """
    from sim.core.limits import MEMORY_FRACTION, available_memory_bytes

    have = available_memory_bytes() if available is None else int(available)
    allowed = MEMORY_FRACTION * have
    each = WORKER_MB * 2**20 + int(point_bytes)
    if n_workers * each > allowed:
        what = f"{WORKER_MB} MB each" + (f" plus {point_bytes / 2**30:.2f} GB for its point" if point_bytes else "")
        raise ScenarioError(
            sweep,
            "--workers",
            f"{n_workers} workers need about {n_workers * each / 2**30:.1f} GB ({what}); "
            f"{have / 2**30:.1f} GB is available and a sweep may plan to use {MEMORY_FRACTION:.0%} of it: "
            f"use at most {max(1, int(allowed // each))}" + (" or shorten the points" if point_bytes else ""),
        )


class LocalPool:
    """A spawn process pool whose workers die with this process."""

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def __enter__(self) -> LocalPool:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        # spawn, not fork: MuJoCo's batch thread pool and numba do not survive a fork
        self.ex = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=mp.get_context("spawn"),
            initializer=die_with_parent,
            initargs=(os.getpid(),),
        )
        return self

    def imap(self, fn: Callable, args: list[tuple]) -> Iterator[tuple[int, Any]]:
        from concurrent.futures import as_completed

        futs = {self.ex.submit(fn, *a): i for i, a in enumerate(args)}
        for f in as_completed(futs):
            yield futs[f], f.result()

    def __exit__(self, exc_type, *exc: object) -> None:
        if exc_type is not None:  # aborted: do not wait for the points still running
            for p in list(getattr(self.ex, "_processes", {}).values()):
                p.kill()
        self.ex.shutdown(wait=True, cancel_futures=True)


class RayTasks:
    """Ray tasks on the cluster at ``address`` (a local cluster, started and stopped here,
    when none is given and Ray is not initialised yet)."""

    def __init__(self, address: str | None) -> None:
        self.address = address
        self.started = False

    def __enter__(self) -> RayTasks:
        from sim.core.raycluster import start_ray  # a local cluster under a watchdog: it dies with us

        self.started = start_ray(self.address)
        return self

    def imap(self, fn: Callable, args: list[tuple]) -> Iterator[tuple[int, Any]]:
        import ray

        task = ray.remote(fn)
        refs = {task.remote(*a): i for i, a in enumerate(args)}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield refs[done[0]], ray.get(done[0])

    def __exit__(self, *exc: object) -> None:
        if self.started:
            from sim.core.raycluster import stop_ray

            stop_ray()
