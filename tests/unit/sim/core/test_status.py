"""The one place a run's status is decided (``sim.core.status``): every caller agrees."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from sim.core import loop_checks, status
from sim.core.status import DIVERGED, FINISHED, OK, UNSTABLE_STATUS, overall_status, run_status, status_of


@pytest.mark.parametrize(
    ("tick", "unstable", "want"),
    [(-1, "", OK), (-1, "pole at ...", UNSTABLE_STATUS), (0, "", DIVERGED), (7, "pole at ...", DIVERGED)],
)
def test_a_divergence_wins_over_an_unstable_loop(tick: int, unstable: str, want: str) -> None:
    assert status_of(tick, unstable) == want
    assert (want in FINISHED) is (want != DIVERGED)


def test_the_metrics_entry_carries_the_time_and_the_reason() -> None:
    res = SimpleNamespace(status=[-1, 250], reasons={1: "rate beyond the limit"}, built=None)
    res.built = SimpleNamespace(scenario=SimpleNamespace(control_hz=1000))
    assert run_status(res, 0, "") == {"status": OK}
    assert run_status(res, 0, "why") == {"status": UNSTABLE_STATUS, "reason": "why"}
    assert run_status(res, 1, "why") == {"status": DIVERGED, "time_s": 0.25, "reason": "rate beyond the limit"}


@pytest.mark.parametrize(
    ("runs", "want"),
    [([OK, OK], OK), ([OK, UNSTABLE_STATUS], UNSTABLE_STATUS), ([UNSTABLE_STATUS, DIVERGED], DIVERGED), ([], OK)],
)
def test_a_batch_is_its_worst_run(runs: list[str], want: str) -> None:
    assert overall_status(runs) == want
    assert overall_status(iter(runs)) == want  # any iterable, read once


def test_loop_checks_re_exports_the_same_names() -> None:
    for name in ("FINISHED", "UNSTABLE_STATUS", "overall_status"):
        assert getattr(loop_checks, name) is getattr(status, name)
