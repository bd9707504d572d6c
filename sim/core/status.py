"""A run's status, decided in one place: ``ok``, ``diverged`` or ``unstable_linear``.

Every run of a batch ends with one of three statuses (docs/errors.md, exit codes 0 and 1):

* :data:`DIVERGED` when the loop's checks stopped it (``SimResult.status[i]``, the control
  tick it diverged at, is ``>= 0``; its ``reason`` says why);
* else :data:`UNSTABLE_STATUS` when it finished but its linear loop is unstable and
  ``controller.allow_unstable`` let it run (:func:`sim.core.loop_checks.unstable_reason`);
* else :data:`OK`.

The first two are not: :data:`OK` and :data:`UNSTABLE_STATUS` are the :data:`FINISHED`
statuses (the run's metrics are computed); a batch's
status (``metrics.json``'s top ``status``, a sweep point's) is :func:`overall_status`.
This module is light (no NumPy): the command line and the reports import it.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = [
    "OK",
    "DIVERGED",
    "UNSTABLE_STATUS",
    "FINISHED",
    "status_of",
    "run_status",
    "run_statuses",
    "overall_status",
]

#: A run that finished with a stable linear loop.
OK = "ok"
#: A run the loop's checks stopped (a true rate beyond the limit, a non-finite value, a
#: MuJoCo instability, metrics that overflow).
DIVERGED = "diverged"
#: The status of a run that finished with an unstable linear loop (``controller.allow_unstable``).
UNSTABLE_STATUS = "unstable_linear"
#: The statuses of a run that finished (its metrics are computed); ``diverged`` is the other.
FINISHED = (OK, UNSTABLE_STATUS)


def status_of(diverged_tick: int, unstable: str) -> str:
    """The status of one run: :data:`DIVERGED` if ``diverged_tick >= 0`` (the tick it
    diverged at; ``-1`` when it finished), else :data:`UNSTABLE_STATUS` if ``unstable`` (the
    reason of :func:`sim.core.loop_checks.unstable_reason`) is not empty, else :data:`OK`."""
    if diverged_tick >= 0:
        return DIVERGED
    return UNSTABLE_STATUS if unstable else OK


def _unstable(res: Any) -> str:
    from sim.core.loop_checks import unstable_reason

    return unstable_reason(res.built.loops, res.built.reports)


def run_status(res: Any, i: int, unstable: str | None = None) -> dict:
    """The status part of run ``i``'s ``metrics.json`` entry for the result ``res`` (a
    ``SimResult``, settled): ``{"status": "diverged", "time_s": T, "reason": R}``,
    ``{"status": "unstable_linear", "reason": R}`` or ``{"status": "ok"}``.  ``unstable`` is
    :func:`sim.core.loop_checks.unstable_reason` of ``res``'s loops (computed if not given)."""
    unstable = _unstable(res) if unstable is None else unstable
    tick = int(res.status[i])
    status = status_of(tick, unstable)
    if status == DIVERGED:
        return {
            "status": DIVERGED,
            "time_s": float(tick / res.built.scenario.control_hz),
            "reason": res.reasons.get(i, DIVERGED),
        }
    if status == UNSTABLE_STATUS:
        return {"status": UNSTABLE_STATUS, "reason": unstable}
    return {"status": OK}


def run_statuses(res: Any) -> tuple[str, ...]:
    """The status of every run of ``res`` (a ``SimResult``, settled), :func:`status_of` each."""
    unstable = _unstable(res)
    return tuple(status_of(int(s), unstable) for s in res.status)


def overall_status(statuses: Iterable[str]) -> str:
    """The status of a batch (``metrics.json``'s top ``status``, a sweep point's):
    :data:`DIVERGED` if a run diverged, else :data:`UNSTABLE_STATUS` if a run has it, else
    :data:`OK`."""
    statuses = set(statuses)
    if DIVERGED in statuses:
        return DIVERGED
    return UNSTABLE_STATUS if UNSTABLE_STATUS in statuses else OK
