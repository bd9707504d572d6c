"""The seed's §2 Simulink experiment reproduced in the MuJoCo loop (paper_rate_noise).

White gyro noise of variance 0.0099 (deg/s)^2 held 0.01 s, through the 20 Hz / 0.513
loop built as eq. 2.  Pooled over 8 seeds x 50 s (400 s after warm-up), batch means over
5 s blocks give the CI.  The figures are set beside the seed's (0.0054, 0.546), the ideal
eq. 2 with held noise, and the linear model of the sampled loop actually simulated.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers.pi import inductance_for_cancellation
from controllers.seed_theory import bandlimited_ratio, eq11_bandwidth, held_ratio
from sim.core.resolve import resolve
from sim.core.results import predictions
from sim.core.runner import simulate
from sim.core.scenario import load_scenario
from sim.core.trace import AXES
from sim.studies.stats import block_values, mean_ci

PATH = "scenarios/paper_rate_noise.yaml"


@pytest.fixture(scope="module")
def paper_run():
    scn = load_scenario(PATH, ["duration_s=51"])
    built = resolve(scn, PATH)
    res = simulate(built, list(range(1, 9)))
    return built, res


def test_motor_cancels_the_mechanical_pole() -> None:
    """The scenario's inductances are the ones for which the PI zero cancels the
    mechanical pole (what makes the loop eq. 2)."""
    built = resolve(load_scenario(PATH), PATH)
    for axis in AXES:
        loop = built.loops[axis]
        want = inductance_for_cancellation(loop, built.scenario.controller.closed_loop)
        assert loop.motor.inductance_h == pytest.approx(want, rel=1e-6)
        poles = [p for p in built.reports[axis].poles_s if np.isfinite(p.real)]
        dominant = [p for p in poles if abs(p.imag) > 1]
        assert np.allclose(sorted(abs(p) for p in dominant), [2 * np.pi * 20] * 2, rtol=1e-9)


def test_seed_closed_forms() -> None:
    """Eq. 11 gives 372.9 rad/s, not the printed 132.734; held noise through eq. 2."""
    assert eq11_bandwidth(20, 0.513) == pytest.approx(372.914, rel=1e-5)
    assert bandlimited_ratio(20, 0.513) == pytest.approx(0.7419, rel=1e-3)
    assert held_ratio(20, 0.513, 0.01) == pytest.approx(0.5517, rel=1e-3)


@pytest.mark.slow
def test_rate_noise_matches_linear_prediction(paper_run) -> None:
    built, res = paper_run
    scn = built.scenario
    k0 = int(scn.metrics.warmup_s * scn.control_hz)
    block = int(5 * scn.control_hz)
    rate = np.degrees(res.signal("w_true")[k0:])
    noise = np.degrees(res.gyro_err[k0:])
    ev2_b = block_values(rate, block, lambda s: np.mean((s - s.mean(axis=1, keepdims=True)) ** 2, axis=1))
    s2_b = block_values(noise, block, lambda s: np.mean((s - s.mean(axis=1, keepdims=True)) ** 2, axis=1))
    ev2, ev2_h = mean_ci(ev2_b)
    ratio, ratio_h = mean_ci(ev2_b / s2_b)
    pred = predictions(res)
    for a, axis in enumerate(AXES):
        assert ev2_h[a] / ev2[a] <= 0.02, (axis, ev2[a], ev2_h[a])
        assert ratio_h[a] / ratio[a] <= 0.02
        p = pred[axis]["rate_noise_ratio"]
        assert abs(ratio[a] - p) / p <= 0.05, (axis, ratio[a], p)
        # sigma^2 as configured: the held noise of variance ND^2 / (2 h) = 0.0099
        s2, s2_h = mean_ci(s2_b[:, a])
        assert abs(s2 - 0.0099) <= max(3 * s2_h, 1e-4)
