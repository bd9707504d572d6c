"""A rate-command prefilter: a first-order low-pass on the rate command ``r``.

It shapes the command before the PI (a step becomes an exponential of time constant
``1/(2 pi f_c)``), so a commanded slew excites the loop less.  Discretised with the pole
matched to the continuous one (``p = exp(-2 pi f_c T)``, unit DC gain)::

    r_f[k] = r_f[k-1] + (1 - p) (r[k] - r_f[k-1])        i.e.   R_f(z) = (1 - p) z / (z - p)

It outputs ``r`` again, so every block after it (the PI) sees the filtered command; the
LOS error is still measured against the raw command.  Switched on by the scenario::

    blocks:
      prefilter: {cutoff_hz: 5}
"""

from __future__ import annotations

import math

import control
import numba as nb
import numpy as np

from controllers.blocks.base import Block, KernelFace
from controllers.blocks.params import PrefilterParams

__all__ = ["Prefilter", "PrefilterParams", "prefilter_block", "step"]

PARAMS = ("alpha",)
STATES = ("rf",)
ALPHA = 0
RF = 0


@nb.njit(cache=True, inline="always")
def step(P, S, r, a, p0, s0, rr):  # pragma: no cover - compiled
    """The filtered command of run ``r``, axis ``a``."""
    y = S[r, a, s0 + RF] + P[a, p0 + ALPHA] * (rr - S[r, a, s0 + RF])
    S[r, a, s0 + RF] = y
    return y


def prefilter_block(params: PrefilterParams, control_hz: float, n_axes: int = 2) -> Block:
    """The prefilter of every axis."""
    params.check_rate(control_hz)
    dt = 1.0 / control_hz
    p = math.exp(-2 * math.pi * params.cutoff_hz * dt)
    alpha = 1.0 - p
    # x = r_f[k-1]: the compiled state
    face = control.ss([[p]], [[alpha]], [[p]], [[alpha]], dt, inputs=["r"], outputs=["r"], name="prefilter")
    return Block(
        name="prefilter",
        inputs=("r",),
        outputs=("r",),
        linear_faces=tuple(face for _ in range(n_axes)),
        kernel=KernelFace(
            module=__name__, function="step", params=PARAMS, values=np.full((n_axes, 1), alpha), states=STATES
        ),
        meta={"cutoff_hz": params.cutoff_hz, "pole": p},
    )


class Prefilter:
    """The optional block ``blocks.prefilter`` (registered in ``controllers.blocks.registry``)."""

    name = "prefilter"
    Params = PrefilterParams
    after = "command"
    description = "First-order low-pass on the rate command (cutoff_hz)."

    @classmethod
    def build(cls, params: PrefilterParams, scenario) -> Block:
        """The block for ``scenario``'s control rate."""
        return prefilter_block(params, scenario.control_hz)
