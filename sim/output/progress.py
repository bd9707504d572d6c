"""Progress of a long command on stderr, with an estimate of the time left: one mechanism for
``run``, ``compare`` and ``sweep``.

A :class:`Progress` has named tasks (``run``: the run; ``compare``: one per configuration;
``sweep``: its points), each updated with ``update(task, k, n)`` (``k`` of ``n`` done);
``progress(k, n)`` updates the task named like the progress itself, which is what the
runner's callback takes (``sim.core.runner.simulate`` calls it every few dozen ticks).
Nothing is shown before :attr:`Progress.quiet_s` of wall time, so short commands, the tests
and the one-line error contract see an empty stderr.  After that:

* stderr a terminal: a rich bar per task (percentage, what is done, elapsed, time left),
  removed when the command ends;
* otherwise (a log file, CI): one plain line every :attr:`Progress.every_s` seconds, for
  the task updated last, ``losim run: 42% (252 of 600 s simulated), 31 s elapsed, about 43
  s left`` (``losim compare: lowpass 50% (4 of 8 seeds), ...``).

stdout is never touched (the tables and the ``wrote ...`` lines that scripts read).  The
time left is the task's pace since its first update, ``(t - t0) * (n - k) / (k - k0)``
(``k0`` done at ``t0``: 0 at the command's start for its own task; what a task had done
before it was first seen is not counted as done in no time), and none is given (``time left
not yet known``) until that pace is meaningful: :attr:`Progress.pace_s` of wall time and a
step done since ``t0``.
:class:`RunProgress` is the progress of one simulation, counted in simulated seconds.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

__all__ = ["Progress", "RunProgress", "counted"]


def _dur(s: float) -> str:
    s = max(0.0, s)
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


def counted(unit: str) -> Callable[[int, int], str]:
    """``done(k, n)`` for counted things: ``"3 of 8 seeds"``."""
    return lambda k, n: f"{k} of {n} {unit}"


class Progress:
    """Progress of the named tasks of one command (see the module docstring).

    Parameters
    ----------
    label
        The command (``run``, ``compare``, ``sweep``): ``losim LABEL: ...``.
    done
        ``done(k, n)``: what ``k`` of ``n`` is in words (default ``"k of n"``).
    done_by_task
        ``done`` for the tasks that count something else (a sweep's points, and its
        resolutions: ``{"loops resolved": counted("resolutions")}``), by task name.
    stream, quiet_s, every_s
        Where it is shown (stderr), after how much wall time, and how often off a terminal.
    """

    def __init__(
        self,
        label: str,
        done: Callable[[int, int], str] | None = None,
        *,
        done_by_task: dict[str, Callable[[int, int], str]] | None = None,
        stream: TextIO | None = None,
        quiet_s: float = 2.0,
        every_s: float = 10.0,
    ) -> None:
        self.label = label
        self.done = done or (lambda k, n: f"{k} of {n}")
        self.done_by_task = dict(done_by_task or {})
        self.stream = stream if stream is not None else sys.stderr
        self.quiet_s = quiet_s
        self.every_s = every_s
        self._t0 = time.monotonic()
        self._last_line = self._t0
        self._starts: dict[str, tuple[float, int]] = {}  # task -> (wall time, steps done) when first seen
        self._bar = None
        self._tasks: dict[str, int] = {}
        try:
            self._tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self._tty = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __call__(self, k: int, n: int) -> None:
        """The progress of the task named like the command (the runner's callback)."""
        self.update(self.label, k, n)

    def _done(self, task: str, k: int, n: int) -> str:
        return self.done_by_task.get(task, self.done)(k, n)

    #: Wall time a task's pace is measured over before its time left is estimated, s.
    pace_s = 2.0

    def left_s(self, k: int, n: int, now: float | None = None, task: str | None = None) -> float | None:
        """The wall time left of ``task`` at its pace since it was first seen, s; None while
        that pace is not meaningful (less than :attr:`pace_s` of it, or no step done in it)."""
        now = time.monotonic() if now is None else now
        task = self.label if task is None else task
        t0, k0 = self._starts.get(task, (self._t0, 0) if task == self.label else (now, k))
        if k - k0 <= 0 or now - t0 < self.pace_s:
            return None
        return (now - t0) * max(0, n - k) / (k - k0)

    def line(self, k: int, n: int, now: float | None = None, task: str | None = None) -> str:
        """The plain progress line of ``task`` (default: the command's own)."""
        now = time.monotonic() if now is None else now
        task = self.label if task is None else task
        pct = 100.0 * k / n if n else 100.0
        name = "" if task == self.label else f"{task} "
        left = self.left_s(k, n, now, task)
        eta = "time left not yet known" if left is None else f"about {_dur(left)} left"
        return f"losim {self.label}: {name}{pct:.0f}% ({self._done(task, k, n)}), {_dur(now - self._t0)} elapsed, {eta}"

    def update(self, task: str, k: int, n: int) -> None:
        """``k`` of the ``n`` steps of ``task`` are done."""
        now = time.monotonic()
        self._starts.setdefault(task, (self._t0, 0) if task == self.label else (now, k))
        if now - self._t0 < self.quiet_s or (k >= n and task not in self._tasks):
            return
        if self._tty:
            self._update_bar(task, k, n)
        elif k < n and now - self._last_line >= self.every_s:
            self._last_line = now
            self.stream.write(self.line(k, n, now, task) + "\n")
            self.stream.flush()

    def _update_bar(self, task: str, k: int, n: int) -> None:
        if self._bar is None:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                Progress,
                TaskProgressColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TaskProgressColumn(),
                TextColumn("{task.fields[done]}"),
                TimeElapsedColumn(),
                TextColumn("left"),
                TimeRemainingColumn(),
                console=Console(file=self.stream),
                transient=True,
            )
            self._bar.start()
        if task not in self._tasks:
            desc = f"losim {self.label}" + ("" if task == self.label else f" {task}")
            self._tasks[task] = self._bar.add_task(desc, total=n, done="")
        self._bar.update(self._tasks[task], completed=k, total=n, done=self._done(task, k, n))

    def close(self) -> None:
        """Remove the bars (if any were shown)."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


class RunProgress(Progress):
    """The progress of one simulation, ticks ``k`` of ``n`` shown as simulated seconds
    (``losim run``; the runner's ``progress(k, n)``)."""

    def __init__(self, label: str, control_hz: float, **kw) -> None:
        hz = self.control_hz = float(control_hz)
        super().__init__(label, lambda k, n: f"{k / hz:.4g} of {n / hz:.4g} s simulated", **kw)
