"""The MuJoCo loop against the linear model of the loop (python-control).

With friction, imbalance, structural mode and noise off, small rate commands: step
overshoot within 3 % (percentage points of the final value), rise time within 3 % or one
physics step, frequency response within 0.5 dB and 5 degrees at 1, 5, 10, 20 and 40 Hz.
The cases cover the voltage amplifier with inductance (the seed's loop), a gyro bandwidth
filter with a cable spring (vehicle_vibration's drive), a current-mode amplifier, and gyro
latency (MuJoCo's sensor delay against the model's fractional-delay output).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.loop_probe import freq_pair, step_pair

FREQS = [1.0, 5.0, 10.0, 20.0, 40.0]
CASES = {
    "seed_loop": ("scenarios/paper_rate_noise.yaml", []),
    "vehicle_drive": ("scenarios/vehicle_vibration.yaml", []),
    "current_amp": (
        "scenarios/paper_rate_noise.yaml",
        ["motor.amplifier.mode=current", "motor.amplifier.current_limit_a=20", "controller.k_pwm=1"],
    ),
    # an optional block (controllers/blocks/prefilter.py): its compiled face in the MuJoCo
    # loop against its linear face inside the one interconnect
    "prefilter": ("scenarios/paper_rate_noise.yaml", ["blocks={prefilter: {cutoff_hz: 8}}"]),
    "gyro_latency": (
        "scenarios/vehicle_vibration.yaml",
        [
            "gyro.latency_s=0.00075",
            "controller.closed_loop=null",
            "controller.gains={azimuth: {kp: 30, ki: 1000}, elevation: {kp: 15, ki: 600}}",
        ],
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_step_matches_linear_model(case: str) -> None:
    path, sets = CASES[case]
    for axis, (sim, lin, built) in step_pair(path, sets).items():
        dt = 1.0 / built.scenario.physics_hz
        assert abs(sim.overshoot - lin.overshoot) <= 0.03, (axis, sim, lin)
        assert abs(sim.rise_s - lin.rise_s) <= max(0.03 * lin.rise_s, dt), (axis, sim, lin)
        # no sampling offset between the loop and its model (a one-tick shift would be 1 ms;
        # the integrator leads by about half a physics step)
        assert abs(sim.t50_s - lin.t50_s) <= dt, (axis, sim, lin)


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_frequency_response_matches_linear_model(case: str) -> None:
    path, sets = CASES[case]
    for axis, (h_sim, h_lin) in freq_pair(path, sets, FREQS).items():
        db = 20 * np.log10(np.abs(h_sim) / np.abs(h_lin))
        ph = np.degrees(np.angle(h_sim / h_lin))
        assert np.all(np.abs(db) <= 0.5), (axis, db)
        assert np.all(np.abs(ph) <= 5.0), (axis, ph)
