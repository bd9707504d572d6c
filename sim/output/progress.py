"""Progress of a long simulation on stderr, with an estimate of the time left.

``losim run`` passes a :class:`RunProgress` as the runner's ``progress(k, n)`` callback
(``sim.core.runner.simulate`` calls it every few dozen ticks).  Nothing is shown for a run
that ends within :attr:`RunProgress.quiet_s` of wall time, so short runs, the tests and
the one-line error contract see an empty stderr.  After that:

* stderr a terminal: a rich bar (simulated time, percentage, elapsed, time left), removed
  when the run ends;
* otherwise (a log file, CI): one plain line every :attr:`RunProgress.every_s` seconds,
  ``losim run: 42% (252 of 600 s simulated), 31 s elapsed, about 43 s left``.

stdout is never touched (the tables and the ``wrote ...`` lines that scripts read).
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["RunProgress"]


def _dur(s: float) -> str:
    s = max(0.0, s)
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


class RunProgress:
    """A ``progress(k, n)`` callback that reports ticks ``k`` of ``n`` done (see the module)."""

    def __init__(
        self,
        label: str,
        control_hz: float,
        *,
        stream: TextIO | None = None,
        quiet_s: float = 2.0,
        every_s: float = 10.0,
    ) -> None:
        self.label = label
        self.control_hz = float(control_hz)
        self.stream = stream if stream is not None else sys.stderr
        self.quiet_s = quiet_s
        self.every_s = every_s
        self._t0 = time.monotonic()
        self._last_line = self._t0
        self._bar = None
        self._task = None
        try:
            self._tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self._tty = False

    def __enter__(self) -> RunProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def left_s(self, k: int, n: int, now: float | None = None) -> float:
        """The wall time left at the pace so far, s."""
        now = time.monotonic() if now is None else now
        if k <= 0:
            return float("inf")
        return (now - self._t0) * (n - k) / k

    def line(self, k: int, n: int, now: float | None = None) -> str:
        """The plain progress line."""
        now = time.monotonic() if now is None else now
        pct = 100.0 * k / n if n else 100.0
        return (
            f"losim {self.label}: {pct:.0f}% ({k / self.control_hz:.4g} of {n / self.control_hz:.4g} s simulated), "
            f"{_dur(now - self._t0)} elapsed, about {_dur(self.left_s(k, n, now))} left"
        )

    def __call__(self, k: int, n: int) -> None:
        now = time.monotonic()
        if now - self._t0 < self.quiet_s or k >= n:
            return
        if self._tty:
            self._update_bar(k, n)
        elif now - self._last_line >= self.every_s:
            self._last_line = now
            self.stream.write(self.line(k, n, now) + "\n")
            self.stream.flush()

    def _update_bar(self, k: int, n: int) -> None:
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

            hz = self.control_hz
            self._bar = Progress(
                TextColumn(f"losim {self.label}"),
                BarColumn(),
                TaskProgressColumn(),
                TextColumn("{task.fields[sim]}"),
                TimeElapsedColumn(),
                TextColumn("left"),
                TimeRemainingColumn(),
                console=Console(file=self.stream),
                transient=True,
            )
            self._bar.start()
            self._task = self._bar.add_task("run", total=n, sim="")
            self._sim = lambda kk: f"{kk / hz:.4g} / {n / hz:.4g} s"
        self._bar.update(self._task, completed=k, sim=self._sim(k))

    def close(self) -> None:
        """Remove the bar (if one was shown)."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
