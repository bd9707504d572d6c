"""The PI rate controller as a loop block (the law and its design: ``controllers.pi``).

Compiled face, per run and axis (``controllers.pi`` states the law)::

    e = egain (r - yf)            egain = comp K_VS
    x = x_prev + (ki T) e ;  u = sat(kp e + x, +-u_max) ;  clamp anti-windup of x

Linear face: ``u = egain C(z) (r - yf)``, ``C(z) = kp + ki T z / (z - 1)``
(backward-rectangle integrator; saturation and anti-windup are not in it).
"""

from __future__ import annotations

import control
import numba as nb
import numpy as np

from controllers.blocks.base import Block, KernelFace

__all__ = ["pi_block", "pi_tf", "step", "PARAMS"]

PARAMS = ("egain", "kp", "kit", "umax", "aw")
STATES = ("integ",)
EGAIN, KP, KIT, UMAX, AW = range(len(PARAMS))
INTEG = 0


@nb.njit(cache=True, inline="always")
def step(P, S, r, a, p0, s0, rr, yf):  # pragma: no cover - compiled
    """The PI of run ``r``, axis ``a``: returns the controller output ``u``."""
    e = P[a, p0 + EGAIN] * (rr - yf)
    x = S[r, a, s0 + INTEG] + P[a, p0 + KIT] * e
    u = P[a, p0 + KP] * e + x
    um = P[a, p0 + UMAX]
    if u > um:
        u = um
    elif u < -um:
        u = -um
    if P[a, p0 + AW] > 0.0:
        lo = -um - P[a, p0 + KP] * e
        hi = um - P[a, p0 + KP] * e
        if x > hi:
            x = hi
        elif x < lo:
            x = lo
    S[r, a, s0 + INTEG] = x
    return u


def pi_tf(kp: float, ki: float, t: float) -> control.TransferFunction:
    """Discrete PI of the kernel: ``C(z) = kp + ki T z / (z - 1)``."""
    return control.tf([kp + ki * t, -kp], [1.0, -1.0], t)


def _linear(egain: float, kp: float, ki: float, dt: float) -> control.StateSpace:
    c = control.tf2ss(pi_tf(kp, ki, dt))
    sel = np.array([[egain, -egain]])
    return control.ss(c.A, c.B @ sel, c.C, c.D @ sel, dt, inputs=["r", "yf"], outputs=["u"], name="pi")


def pi_block(
    egain: list[float], kp: list[float], ki: list[float], umax: list[float], anti_windup: bool, control_hz: float
) -> Block:
    """The PI of every axis (per-axis lists of the error gain, gains and output limit)."""
    n = len(kp)
    dt = 1.0 / control_hz
    vals = np.array([[egain[a], kp[a], ki[a] / control_hz, umax[a], 1.0 if anti_windup else 0.0] for a in range(n)])
    return Block(
        name="pi",
        inputs=("r", "yf"),
        outputs=("u",),
        linear_faces=tuple(_linear(egain[a], kp[a], ki[a], dt) for a in range(n)),
        kernel=KernelFace(module=__name__, function="step", params=PARAMS, values=vals, states=STATES),
        meta={
            "egain": list(egain),
            "kp": list(kp),
            "ki": list(ki),
            "umax": list(umax),
            "anti_windup": anti_windup,
            "control_hz": control_hz,
        },
    )


def with_gains(block: Block, axis: int, kp: float, ki: float) -> Block:
    """The PI block with other gains on one axis."""
    m = block.meta
    kps, kis = list(m["kp"]), list(m["ki"])
    kps[axis], kis[axis] = float(kp), float(ki)
    return pi_block(m["egain"], kps, kis, m["umax"], m["anti_windup"], m["control_hz"])
