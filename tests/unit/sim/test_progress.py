"""One progress mechanism for run, compare and sweep (``sim.output.progress``)."""

from __future__ import annotations

import io

from sim.output.progress import Progress, RunProgress, counted


def test_named_tasks_are_reported_off_a_terminal_with_their_own_pace() -> None:
    buf = io.StringIO()
    p = Progress("compare", stream=buf, quiet_s=0.0, every_s=0.0)
    p.update("none × 8 seeds", 2, 8)
    p.update("none × 8 seeds", 8, 8)  # a task's end: no line
    p.update("lowpass × 8 seeds", 4, 8)
    lines = buf.getvalue().splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("losim compare: none × 8 seeds 25% (2 of 8), ")
    assert lines[1].startswith("losim compare: lowpass × 8 seeds 50% (4 of 8), ")
    # no estimate on a task's first sight: what it had done then took no time that was seen
    assert all(line.endswith(", time left not yet known") for line in lines)
    # the time left is the task's own pace, from its first update (4 of 8 done then)
    t, k0 = p._starts["lowpass × 8 seeds"]
    assert k0 == 4
    assert p.left_s(6, 8, t + 10.0, "lowpass × 8 seeds") == 10.0
    assert p.left_s(4, 8, t + 10.0, "lowpass × 8 seeds") is None  # no step since
    assert p.left_s(6, 8, t + 1.0, "lowpass × 8 seeds") is None  # too short a time to tell


def test_no_about_0_s_left_before_the_pace_is_known() -> None:
    """The command's own task counts from its start with nothing done; the first lines,
    before :attr:`Progress.pace_s` of it, give no estimate rather than "about 0 s left"."""
    buf = io.StringIO()
    p = Progress("run", stream=buf, quiet_s=0.0, every_s=0.0)
    p(1, 100)
    assert buf.getvalue().rstrip().endswith("time left not yet known"), buf.getvalue()
    assert "about 0 s" not in buf.getvalue()
    assert p.left_s(50, 100, p._t0 + 10.0) == 10.0


def test_counted_units_and_the_single_task_form() -> None:
    buf = io.StringIO()
    p = Progress("sweep", counted("points"), stream=buf, quiet_s=0.0, every_s=0.0)
    p(3, 12)  # the callback form: the command's own task, no task name in the line
    assert buf.getvalue().startswith("losim sweep: 25% (3 of 12 points), ")


def test_a_task_may_count_something_else() -> None:
    """A sweep's resolutions are not its points: the task says what it counts."""
    buf = io.StringIO()
    res = "loops resolved"
    p = Progress("sweep", counted("points"), done_by_task={res: counted("resolutions")}, stream=buf, quiet_s=0.0)
    p.every_s = 0.0
    p.update(res, 1, 4)
    p.update("points checked", 5, 10)
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("losim sweep: loops resolved 25% (1 of 4 resolutions), ")
    assert lines[1].startswith("losim sweep: points checked 50% (5 of 10 points), ")


def test_quiet_at_first_and_throttled() -> None:
    buf = io.StringIO()
    p = Progress("sweep", stream=buf, quiet_s=3600.0)
    p(1, 2)
    assert buf.getvalue() == ""
    p = Progress("sweep", stream=buf, quiet_s=0.0, every_s=3600.0)
    p(1, 2)
    assert buf.getvalue() == ""  # the first line waits for every_s too


def test_run_progress_counts_simulated_seconds() -> None:
    buf = io.StringIO()
    RunProgress("run", 1000.0, stream=buf, quiet_s=0.0, every_s=0.0)(250, 1000)
    assert buf.getvalue().startswith("losim run: 25% (0.25 of 1 s simulated), ")


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_terminal_a_bar_per_task_removed_at_the_end() -> None:
    buf = _Tty()
    with Progress("compare", stream=buf, quiet_s=0.0) as p:
        p.update("a", 1, 4)
        p.update("b", 2, 4)
        assert set(p._tasks) == {"a", "b"}
    assert p._bar is None
