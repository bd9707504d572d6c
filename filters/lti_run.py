"""One axis of an LTI denoiser run over a 1-D record from a zero state, compiled (numba).

Holds :func:`run_lti`, the recursion of :meth:`filters.base.LTIDenoiser.step` for long
offline records (the consistency check of ``kalman-colored``, the offline denoise study).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from filters.base import LTIDenoiser

__all__ = ["run_lti"]


@nb.njit(cache=True)
def _ss_loop(a, b, c, d, z, u, out):  # pragma: no cover - compiled
    n = a.shape[0]
    s = np.zeros(n)
    s2 = np.zeros(n)
    for k in range(z.shape[0]):
        y = d[0] * z[k] + d[1] * u[k]
        for i in range(n):
            y += c[i] * s[i]
        out[k] = y
        for i in range(n):
            acc = b[i, 0] * z[k] + b[i, 1] * u[k]
            for j in range(n):
                acc += a[i, j] * s[j]
            s2[i] = acc
        for i in range(n):
            s[i] = s2[i]


def run_lti(den: LTIDenoiser, z: np.ndarray, u: np.ndarray | None = None, axis: int = 0) -> np.ndarray:
    """One axis of an LTI denoiser over a 1-D record from a zero state, compiled.

    The same recursion as :meth:`filters.base.LTIDenoiser.step` (so it equals ``process`` on
    that axis to rounding); for long records, where ``process`` stepping in Python is slow.
    """
    a, b, c, d = (np.ascontiguousarray(x, dtype=float) for x in (den.A[axis], den.B[axis], den.C[axis], den.D[axis]))
    z = np.ascontiguousarray(z, dtype=float)
    u = np.zeros_like(z) if u is None else np.ascontiguousarray(u, dtype=float)
    out = np.empty_like(z)
    _ss_loop(a, b, c, d, z, u, out)
    return out
