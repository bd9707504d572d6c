"""The gyro signal path as a loop block: scale factor and misalignment, the bandwidth
biquad, the additive gyro error, quantisation and range (``models.gyro.GyroSignal``).

Compiled face (per run and axis, at tick ``k``; conventions in ``docs/conventions.md`` §6)::

    w = M[a] . sensordata[gyro]              scale factor, misalignment (sensor at t_k - latency)
    w = biquad(w)                            DF2T, (b0, b1, b2, a1, a2) at the control rate
    y = w + n_gyro[k]                        the precomputed additive error (models.gyro)
    y = q round(y / q)                       quantisation (q > 0), then saturation at +-range

Linear face: ``g = F(z) w_gyro + n_gyro`` with ``F`` the biquad (the noise enters after the
filter: it is generated, filtered and sampled by ``models.gyro``).  Scale factor,
misalignment, quantisation and range are not in the linear face.
"""

from __future__ import annotations

import math

import control
import numba as nb
import numpy as np

from controllers.blocks.base import Block, KernelFace

__all__ = ["gyro_block", "step", "PARAMS", "STATES"]

PARAMS = ("m0", "m1", "m2", "b0", "b1", "b2", "a1", "a2", "lp_on", "quantum", "range")
STATES = ("lp1", "lp2")
_P = {n: i for i, n in enumerate(PARAMS)}
M0, M1, M2, B0, B1, B2, A1, A2, LP_ON, QUANTUM, RANGE = (_P[n] for n in PARAMS)
LP1, LP2 = 0, 1


@nb.njit(cache=True, inline="always")
def step(P, S, r, a, p0, s0, wx, wy, wz, n):  # pragma: no cover - compiled
    """One gyro sample of run ``r``, axis ``a``; returns ``(g, ok)``."""
    w = P[a, p0 + M0] * wx + P[a, p0 + M1] * wy + P[a, p0 + M2] * wz
    if P[a, p0 + LP_ON] > 0.0:  # DF2T biquad
        y = P[a, p0 + B0] * w + S[r, a, s0 + LP1]
        S[r, a, s0 + LP1] = P[a, p0 + B1] * w - P[a, p0 + A1] * y + S[r, a, s0 + LP2]
        S[r, a, s0 + LP2] = P[a, p0 + B2] * w - P[a, p0 + A2] * y
        w = y
    y = w + n
    if not math.isfinite(y):  # before quantising: floor(NaN) is undefined in numba
        return y, False
    q = P[a, p0 + QUANTUM]
    if q > 0.0:
        y = q * math.floor(y / q + 0.5)
    rng = P[a, p0 + RANGE]
    if y > rng:
        y = rng
    elif y < -rng:
        y = -rng
    return y, math.isfinite(y)


def _linear(lp: np.ndarray | None, dt: float) -> control.StateSpace:
    if lp is None:
        a, b, c, d = np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.array([[1.0, 1.0]])
    else:
        b0, b1, b2, a1, a2 = (float(x) for x in lp)
        f = control.tf2ss(control.tf([b0, b1, b2], [1.0, a1, a2], dt))
        a, c = f.A, f.C
        b = np.hstack([f.B, np.zeros((f.B.shape[0], 1))])
        d = np.array([[float(f.D[0, 0]), 1.0]])
    return control.ss(a, b, c, d, dt, inputs=["w_gyro", "n_gyro"], outputs=["g"], name="gyro")


def gyro_block(signal, control_hz: float, n_axes: int = 2) -> Block:
    """The gyro path of every axis from a ``models.gyro.GyroSignal``."""
    dt = 1.0 / control_hz
    vals = np.zeros((n_axes, len(PARAMS)))
    for a in range(n_axes):
        vals[a, M0 : M2 + 1] = signal.matrix[a]
        if signal.lp_coeffs is not None:
            vals[a, B0 : A2 + 1] = signal.lp_coeffs
            vals[a, LP_ON] = 1.0
        vals[a, QUANTUM] = signal.quantum_rad_s
        vals[a, RANGE] = signal.range_rad_s
    lp = None if signal.lp_coeffs is None else np.asarray(signal.lp_coeffs, float)
    face = _linear(lp, dt)
    return Block(
        name="gyro",
        inputs=("w_gyro", "n_gyro"),
        outputs=("g",),
        linear_faces=tuple(face for _ in range(n_axes)),
        kernel=KernelFace(
            module=__name__,
            function="step",
            params=PARAMS,
            values=vals,
            states=STATES,
            inputs=("gyro_x", "gyro_y", "gyro_z", "n_gyro"),
            checks_finite=True,
        ),
        meta={"lp_coeffs": lp},
    )
