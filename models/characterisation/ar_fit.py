"""Least-squares AR(p) fit of a gyro record and order selection (seed §3, eq. 14-16).

The seed models the zero-rate gyro output as ``x(k) = sum_i a_i x(k-i) + w(k)`` (eq. 14),
fits AR(2) (eq. 15) and estimates the driving variance from the residuals (eq. 16).  It
publishes neither its coefficients nor its data; this module is how a record of ours
(``../shared/data/gyro/`` or a simulated one) becomes the numbers that
``filters.kalman_ar2`` needs.

Conventions: the fit regresses ``x(k)`` on ``x(k-1) ... x(k-p)`` for ``k = p+1 ... N``
(1-based, as eq. 16), by :func:`numpy.linalg.lstsq`; the residual variance divides the
sum of squares by the number of residuals, ``N - p``, exactly as eq. 16 does for ``p = 2``.
The record is in whatever unit it comes in; the driving std comes out in that unit, at the
record's sample rate (an AR model is tied to the rate it was fitted at).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from models.base.errors import check_finite

__all__ = ["ARFit", "OrderSelection", "fit_ar", "select_order"]


@dataclass(frozen=True)
class ARFit:
    """Result of :func:`fit_ar`.

    Attributes
    ----------
    coefficients
        ``a_1 ... a_p`` of eq. 14 (dimensionless).
    residual_variance
        ``sigma_w^2`` of eq. 16, (record unit)^2.
    n_residuals
        Number of residuals the variance is averaged over (``N - p``, or ``N - p_max``
        inside :func:`select_order`).
    mean
        The mean removed before the fit (0 when ``demean`` was false).
    aic, bic
        Gaussian information criteria ``n ln(sigma_w^2) + 2 p`` and ``n ln(sigma_w^2) + p ln n``
        with ``n = n_residuals``.
    """

    coefficients: tuple[float, ...]
    residual_variance: float
    n_residuals: int
    mean: float
    aic: float
    bic: float

    @property
    def order(self) -> int:
        """``p``."""
        return len(self.coefficients)

    @property
    def driving_std(self) -> float:
        """``sqrt(sigma_w^2)``, the driving std of eq. 16 (record unit)."""
        return math.sqrt(self.residual_variance)

    @property
    def roots(self) -> np.ndarray:
        """Roots of ``z^p - a_1 z^(p-1) - ... - a_p`` (all inside the unit circle when stationary)."""
        return np.roots(np.concatenate([[1.0], -np.asarray(self.coefficients)]))


@dataclass(frozen=True)
class OrderSelection:
    """Result of :func:`select_order`: every candidate fit, and the chosen order."""

    criterion: str
    fits: dict[int, ARFit] = field(default_factory=dict)
    best_order: int = 0

    @property
    def best(self) -> ARFit:
        """The fit of the chosen order."""
        return self.fits[self.best_order]


def _fit(x: np.ndarray, order: int, start: int, mean: float) -> ARFit:
    n = x.size
    if order < 1:
        raise ValueError(f"AR order must be >= 1, got {order}")
    if n - start < 2 * order + 1:
        raise ValueError(f"record of {n} samples is too short for an AR({order}) fit")
    y = x[start:]
    # row k: x(k-1) ... x(k-p)
    lags = np.column_stack([x[start - i : n - i] for i in range(1, order + 1)])
    coef, *_ = np.linalg.lstsq(lags, y, rcond=None)
    resid = y - lags @ coef
    m = y.size
    var = float(resid @ resid / m)  # eq. 16: mean of the squared residuals
    logv = math.log(var) if var > 0 else -math.inf
    return ARFit(
        coefficients=tuple(float(c) for c in coef),
        residual_variance=var,
        n_residuals=m,
        mean=mean,
        aic=m * logv + 2 * order,
        bic=m * logv + order * math.log(m),
    )


def _prepare(x: np.ndarray, demean: bool) -> tuple[np.ndarray, float]:
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"an AR fit takes a 1-D record, got shape {x.shape}")
    check_finite(x)
    mean = float(x.mean()) if demean else 0.0
    return x - mean, mean


def fit_ar(x: np.ndarray, order: int = 2, *, demean: bool = True) -> ARFit:
    """Least-squares AR(p) fit (seed eq. 14; eq. 15-16 for ``p = 2``).

    Parameters
    ----------
    x
        1-D record (e.g. a zero-rate gyro record, deg/s), finite.
    order
        ``p``.
    demean
        Remove the record's mean first (the seed's record has zero mean, Table 1).

    Returns
    -------
    ARFit
        Coefficients, the eq. 16 residual variance, AIC and BIC.

    Raises
    ------
    models.base.errors.DivergenceError
        On a non-finite sample (naming its index).
    """
    xc, mean = _prepare(x, demean)
    return _fit(xc, order, order, mean)


def select_order(
    x: np.ndarray,
    max_order: int = 8,
    *,
    criterion: Literal["aic", "bic"] = "bic",
    demean: bool = True,
) -> OrderSelection:
    """Fit AR(1) ... AR(max_order) on the same residual span and choose by AIC or BIC.

    Every candidate regresses ``x(k)`` for ``k > max_order`` only, so the likelihoods compare
    the same samples (otherwise a lower order would be credited with more residuals).

    Parameters
    ----------
    x
        1-D record, finite.
    max_order
        Highest order tried.
    criterion
        ``"aic"`` (Akaike) or ``"bic"`` (Schwarz; consistent, the default).
    demean
        Remove the mean first.
    """
    if criterion not in ("aic", "bic"):
        raise ValueError(f"unknown criterion '{criterion}'; known: aic, bic")
    xc, mean = _prepare(x, demean)
    fits = {p: _fit(xc, p, max_order, mean) for p in range(1, max_order + 1)}
    best = min(fits, key=lambda p: getattr(fits[p], criterion))
    return OrderSelection(criterion=criterion, fits=fits, best_order=best)
