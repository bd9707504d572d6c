"""The Gauss-Markov bank of :func:`models.noise.flicker`, compiled (numba).

Imported on first use only (numba's import is not free).  Bit for bit the recursion
``scipy.signal.lfilter([1], [1, -phi], w, zi=[phi x0])`` computes, ``y[n] = w[n] + phi
y[n-1]`` (``lfilter``'s delay ``0 w - (-phi) y`` is ``phi y`` exactly), summed over the
corners in their order, as the loop over ``lfilter`` calls did.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def bank(w_f: np.ndarray, w_b: np.ndarray, phi: np.ndarray, x0: np.ndarray, n_neg: int) -> np.ndarray:
    """Sum over the corners of each process at samples ``-n_neg ... n_pos - 1``.

    ``w_f`` ``(n_pos, nc)``: the innovations from ``t = 0`` forward; ``w_b`` ``(n_neg - 1,
    nc)``: backward from ``t = -2``; ``x0`` ``(nc,)``: the state at ``t = -1``.
    """
    n_pos, nc = w_f.shape
    out = np.zeros(n_neg + n_pos)
    for i in range(nc):
        p = phi[i]
        if n_neg > 0:
            out[n_neg - 1] += x0[i]
            y = x0[i]
            for m in range(w_b.shape[0]):
                y = w_b[m, i] + p * y
                out[n_neg - 2 - m] += y
        y = x0[i]
        for n in range(n_pos):
            y = w_f[n, i] + p * y
            out[n_neg + n] += y
    return out
