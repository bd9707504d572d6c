"""Durations in ticks, one rule each (ground floor: imports nothing of losim).

Time is an integer tick count (``docs/conventions.md`` §5).  A run of ``duration_s`` at
``rate_hz`` has :func:`run_ticks` ticks (the last whole tick that fits, with a 1e-9
tolerance for a product like ``0.1 * 1000`` that lands a hair below an integer); a window
or an interval inside a run (warm-up, jitter window, exposure) is the nearest whole number
of ticks, :func:`window_ticks`.  The scenario, the metrics and the prediction all count
with these two.
"""

from __future__ import annotations

import math

__all__ = ["run_ticks", "window_ticks"]


def run_ticks(duration_s: float, rate_hz: float) -> int:
    """Ticks in a run: ``floor(duration_s * rate_hz + 1e-9)``."""
    return int(math.floor(duration_s * rate_hz + 1e-9))


def window_ticks(seconds: float, rate_hz: float) -> int:
    """Ticks in a window or interval: ``round(seconds * rate_hz)``."""
    return int(round(seconds * rate_hz))
