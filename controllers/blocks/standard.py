"""The standard loop of one axis from plain numbers (no scenario): gyro path, denoiser, PI,
amplifier, for studies and tests; ``sim.core.resolve`` builds the same blocks from a scenario."""

from __future__ import annotations

import math

import numpy as np

from controllers.linear_loop import AxisLoop
from models.gimbal import AxisPlant, MotorParams

__all__ = ["standard_loop"]


def standard_loop(
    plant: AxisPlant,
    motor: MotorParams,
    amplifier: str,
    control_hz: float,
    *,
    k_vs: float = 1.0,
    k_pwm: float = 1.0,
    gyro_lp: tuple[float, float, float, float, float] | None = None,
    latency_s: float = 0.0,
    denoiser=None,
    kp: float = 0.0,
    ki: float = 0.0,
    u_max: float = math.inf,
) -> AxisLoop:
    """The loop of one axis from plain numbers (gyro path, denoiser, PI, amplifier), for
    studies and tests that have no scenario; ``sim.core.resolve`` builds the same blocks
    from a scenario."""
    from types import SimpleNamespace

    from controllers.blocks.amplifier import amplifier_block
    from controllers.blocks.denoiser import denoiser_block
    from controllers.blocks.gyro_path import gyro_block
    from controllers.blocks.pi import pi_block
    from filters.simple import NoneDenoiser

    sig = SimpleNamespace(
        matrix=np.array([[0.0, 0.0, 1.0]]),
        lp_coeffs=None if gyro_lp is None else np.asarray(gyro_lp, float),
        quantum_rad_s=0.0,
        range_rad_s=math.inf,
    )
    den = denoiser if denoiser is not None else NoneDenoiser(NoneDenoiser.Params(), control_hz, 1)
    gain = k_pwm * (motor.k if amplifier == "current" else 1.0)
    egain = (1.0 / plant.sensor_gain) * k_vs
    blocks = (
        gyro_block(sig, control_hz, n_axes=1),
        denoiser_block(den, control_hz, n_axes=1),
        pi_block([egain], [kp], [ki], [u_max], True, control_hz),
        amplifier_block([gain], control_hz),
    )
    return AxisLoop(plant, motor, amplifier, control_hz, latency_s, blocks, 0)
