"""``h2_squared`` of a system whose only mode on the unit circle is hidden (the integrator of
a PI with ``ki = 0``: driven, never seen) is the norm of the rest, not infinity (the rate
noise ratio of a P controller read ``inf``); a visible unstable mode stays infinite."""

from __future__ import annotations

import control
import numpy as np
import pytest

from controllers.linear_loop import h2_squared

T = 1e-3


def test_a_hidden_integrator_leaves_the_norm_of_the_rest() -> None:
    stable = control.ss([[0.5]], [[1.0]], [[2.0]], [[0.1]], T)
    want = 4.0 / (1 - 0.25) + 0.01  # sum (2 * 0.5^k)^2 plus D^2
    assert h2_squared(stable) == pytest.approx(want, rel=1e-12)
    # an integrator driven by the input but not seen by the output (unobservable)
    unobs = control.ss([[0.5, 0.0], [0.0, 1.0]], [[1.0], [1.0]], [[2.0, 0.0]], [[0.1]], T)
    assert h2_squared(unobs) == pytest.approx(want, rel=1e-9)
    # driven through the coupling from the stable state, and seen: a real integrator
    coupled = control.ss([[0.5, 0.0], [0.3, 1.0]], [[1.0], [0.0]], [[2.0, 5.0]], [[0.1]], T)
    assert np.isinf(h2_squared(coupled))
    # seen but never driven (uncontrollable)
    hidden = control.ss([[0.5, 0.0], [0.0, 1.0]], [[1.0], [0.0]], [[2.0, 5.0]], [[0.1]], T)
    assert h2_squared(hidden) == pytest.approx(want, rel=1e-9)


def test_a_visible_unstable_mode_is_infinite() -> None:
    seen = control.ss([[0.5, 0.0], [0.0, 1.01]], [[1.0], [1.0]], [[2.0, 1.0]], [[0.0]], T)
    assert h2_squared(seen) == float("inf")
