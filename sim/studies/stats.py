"""Confidence intervals of simulated means (batch means over blocks and seeds)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["mean_ci", "block_values"]


def block_values(x: np.ndarray, block: int, fn) -> np.ndarray:
    """``fn`` applied to consecutive blocks of ``block`` samples along axis 0 of ``x``
    (``(n, runs, ...)``), returned as ``(n_blocks * runs, ...)``: the batch-means samples."""
    nb = x.shape[0] // block
    seg = x[: nb * block].reshape((nb, block) + x.shape[1:])
    v = fn(seg)  # reduces axis 1
    return v.reshape((nb * x.shape[1],) + x.shape[2:])


def mean_ci(values: np.ndarray, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Mean and Student-t half-width of the CI over axis 0 (independent samples)."""
    v = np.asarray(values, float)
    n = v.shape[0]
    m = v.mean(axis=0)
    if n < 2:
        return m, np.full_like(m, math.inf)
    from scipy import stats  # here, not at the top: importing scipy.stats costs about a second

    h = stats.t.ppf(0.5 + level / 2, n - 1) * v.std(axis=0, ddof=1) / math.sqrt(n)
    return m, h
