"""The denoiser as a loop block (the denoisers themselves: ``filters``).

An LTI denoiser (``filters.base.LTIDenoiser``) has both faces from the same matrices: per
axis ``x' = A x + B [g, drive_prev]``, ``yf = C x + D [g, drive_prev]`` (the second input,
the drive of the previous tick, is zero in ``B``/``D`` unless the denoiser ``needs_input``).
Any other denoiser is stepped from Python between the compiled segments of the tick; its
linear face is the identity (its gain design treats it as absent; its margins come from
identification in the simulator, ``sim.studies.identify``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from controllers.blocks.base import Block, KernelFace, gain_ss
from filters.base import LTIDenoiser

__all__ = ["denoiser_block", "lti_step"]


@nb.njit(cache=True, inline="always")
def lti_step(P, S, r, a, p0, s0, DA, DB, DC, DD, g, up):  # pragma: no cover - compiled
    """One sample of the state-space denoiser of run ``r``, axis ``a`` (state ``S[r, a,
    s0 : s0 + n]``, scratch ``s0 + n : s0 + 2 n``)."""
    nd = DA.shape[1]
    y = DD[a, 0] * g + DD[a, 1] * up
    for i in range(nd):
        y += DC[a, i] * S[r, a, s0 + i]
    if nd > 0:
        for i in range(nd):
            acc = DB[a, i, 0] * g + DB[a, i, 1] * up
            for j in range(nd):
                acc += DA[a, i, j] * S[r, a, s0 + j]
            S[r, a, s0 + nd + i] = acc
        for i in range(nd):
            S[r, a, s0 + i] = S[r, a, s0 + nd + i]
    return y


def _lti_face(den: LTIDenoiser, a: int, dt: float):
    import control

    A, B, C, D = (np.asarray(m, float) for m in (den.A[a], den.B[a], den.C[a], den.D[a]))
    if den.needs_input:
        return control.ss(A, B, C[None, :], D[None, :], dt, inputs=["g", "drive_prev"], outputs=["yf"], name="denoiser")
    # the transfer function's own realisation (``LTIDenoiser.transfer_function``): the same
    # system as (A, B, C, D), realised as the design has always used it
    f = control.tf2ss(den.transfer_function(a))
    return control.ss(f.A, f.B, f.C, f.D, dt, inputs=["g"], outputs=["yf"], name="denoiser")


def denoiser_block(den, control_hz: float, n_axes: int = 2) -> Block:
    """The block of a denoiser instance (compiled if LTI, else stepped from Python)."""
    dt = 1.0 / control_hz
    if isinstance(den, LTIDenoiser):
        da, db, dc, dd = den.state_space()
        nd = da.shape[1]
        states = tuple(f"x{i}" for i in range(nd)) + tuple(f"x{i}_next" for i in range(nd))
        return Block(
            name="denoiser",
            inputs=("g", "drive_prev") if den.needs_input else ("g",),
            outputs=("yf",),
            linear_faces=tuple(_lti_face(den, a, dt) for a in range(n_axes)),
            kernel=KernelFace(
                module=__name__,
                function="lti_step",
                states=states,
                values=np.zeros((n_axes, 0)),
                arrays=(("DA", da), ("DB", db), ("DC", dc), ("DD", dd)),
                inputs=("g", "drive_prev"),
            ),
            meta={"denoiser": den, "lti": True},
        )
    ident = gain_ss(1.0, dt, "g", "yf", "denoiser")
    return Block(
        name="denoiser",
        inputs=("g",),
        outputs=("yf",),
        linear_faces=tuple(ident for _ in range(n_axes)),
        kernel=None,
        meta={"denoiser": den, "lti": False, "needs_input": bool(den.needs_input)},
    )
