"""The motor amplifier as a loop block: ``drive = gain u``.

``gain`` is ``K_PWM`` (volts per controller unit) for a voltage amplifier, and
``K_PWM K`` (N·m per unit: the dcmotor's ``input="ff"`` torque command through the motor
constant ``K``) for a current amplifier.  The output limit is the PI's ``u_max``, the same
limit as the MJCF's ``ctrlrange`` (``models.gimbal.build_mjcf``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from controllers.blocks.base import Block, KernelFace, gain_ss

__all__ = ["amplifier_block", "step"]

PARAMS = ("gain",)
GAIN = 0


@nb.njit(cache=True, inline="always")
def step(P, S, r, a, p0, s0, u):  # pragma: no cover - compiled
    """The drive of run ``r``, axis ``a``."""
    return P[a, p0 + GAIN] * u


def amplifier_block(gain: list[float], control_hz: float) -> Block:
    """The amplifier of every axis (per-axis gains)."""
    dt = 1.0 / control_hz
    vals = np.array([[g] for g in gain])
    return Block(
        name="amplifier",
        inputs=("u",),
        outputs=("drive",),
        linear_faces=tuple(gain_ss(g, dt, "u", "drive", "amplifier") for g in gain),
        kernel=KernelFace(module=__name__, function="step", params=PARAMS, values=vals),
        meta={"gain": list(gain)},
    )
