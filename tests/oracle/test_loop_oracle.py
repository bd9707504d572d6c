"""The MuJoCo loop against the linear model of the loop (python-control).

With friction, imbalance, structural mode and noise off, small rate commands: step
overshoot within 0.02 percentage points of the final value, rise time within 0.02 %, the
50 % crossing within 2 us, frequency response within 0.01 dB and 0.05 degrees at 1, 5, 10,
20 and 40 Hz.  Measured (the winding integrated exactly, models.winding; at the
scenarios' physics rates, 1 kHz for the seed loop, 8 kHz for vehicle_vibration; at 4 kHz
alike): at most 2e-5, 6e-5, 0.4 us, 0.0013 dB, 0.008 deg; with MuJoCo's dcmotor (explicit
current, 4 kHz) they were 0.015, 1.1 %, 112 us, 0.20 dB, 2.9 deg (the bounds then: 3 %, 3 %,
one physics step, 0.5 dB, 5 deg).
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
    for axis, (sim, lin, _built) in step_pair(path, sets).items():
        assert abs(sim.overshoot - lin.overshoot) <= 2e-4, (axis, sim, lin)
        assert abs(sim.rise_s - lin.rise_s) <= 2e-4 * lin.rise_s, (axis, sim, lin)
        # no sampling offset between the loop and its model (a one-tick shift would be 1 ms;
        # the dcmotor's explicit current led by about half a physics step, 90-112 us)
        assert abs(sim.t50_s - lin.t50_s) <= 2e-6, (axis, sim, lin)


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_frequency_response_matches_linear_model(case: str) -> None:
    path, sets = CASES[case]
    for axis, (h_sim, h_lin) in freq_pair(path, sets, FREQS).items():
        db = 20 * np.log10(np.abs(h_sim) / np.abs(h_lin))
        ph = np.degrees(np.angle(h_sim / h_lin))
        assert np.all(np.abs(db) <= 0.01), (axis, db)
        assert np.all(np.abs(ph) <= 0.05), (axis, ph)
