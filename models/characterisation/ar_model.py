"""An AR(p) description of a gyro record, as the ``noise: {model: ar}`` of a preset.

The least-squares fit itself (seed section 3, eq. 14-16) and the AIC/BIC order choice are
:mod:`models.characterisation.ar_fit`'s; this module only applies them to a recording and turns the result
into :class:`models.gyro.ARNoise`, the schema the simulator generates AR noise from.

Conventions: the record is in deg/s at ``sample_hz``; the AR model describes the WHOLE
zero-rate noise (no separate white floor: ``white_floor_std_dps = 0``), so its driving
std is the eq. 16 residual std, in deg/s, at ``sample_hz``.  An AR model is tied to the
rate it was fitted at: the simulator generates it at ``sample_hz`` and holds it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import ValidationError

from models.characterisation.ar_fit import OrderSelection, select_order
from models.gyro import ARNoise
from models.noise import ar_psd, ar_roots

__all__ = ["ARDescription", "fit_ar_description"]


@dataclass(frozen=True)
class ARDescription:
    """An AR(p) fit of a gyro record and, if it is stationary, its :class:`ARNoise`.

    Attributes
    ----------
    selection
        Every candidate order with its AIC/BIC (:class:`models.characterisation.ar_fit.OrderSelection`).
    sample_hz
        Rate the model was fitted at, Hz.
    segment
        Index of the record segment the fit used (the longest; lags never straddle a gap).
    noise
        The chosen fit as ``ARNoise`` (deg/s), or None when it is not stationary.
    problem
        Why ``noise`` is None, else "".
    """

    selection: OrderSelection
    sample_hz: float
    segment: int
    noise: ARNoise | None
    problem: str

    @property
    def order(self) -> int:
        """The chosen ``p``."""
        return self.selection.best_order

    def psd(self, f: np.ndarray) -> np.ndarray:
        """One-sided PSD of the chosen AR model at ``f`` (Hz), (deg/s)^2/Hz."""
        best = self.selection.best
        return ar_psd(best.coefficients, best.driving_std, self.sample_hz, f)

    def table(self) -> list[dict[str, float | int | list[float]]]:
        """One row per candidate order: order, AIC, BIC, driving std, coefficients."""
        return [
            {
                "order": p,
                "aic": fit.aic,
                "bic": fit.bic,
                "driving_std_dps": fit.driving_std,
                "coefficients": list(fit.coefficients),
            }
            for p, fit in sorted(self.selection.fits.items())
        ]


def fit_ar_description(
    segments: Sequence[np.ndarray],
    sample_hz: float,
    *,
    max_order: int = 8,
    criterion: Literal["aic", "bic"] = "bic",
) -> ARDescription:
    """Fit AR(1..max_order) by least squares to the longest segment and choose the order.

    Parameters
    ----------
    segments
        Zero-rate record segments, deg/s (one for a continuous record).  Only the longest
        is used: a lag regression across a gap between segments would be wrong, and
        :func:`models.characterisation.ar_fit.select_order` takes one record.
    sample_hz
        Their sample rate, Hz.
    max_order, criterion
        Passed to :func:`models.characterisation.ar_fit.select_order` (BIC: the consistent choice).

    Returns
    -------
    ARDescription
    """
    seg = int(np.argmax([len(s) for s in segments]))
    sel = select_order(np.asarray(segments[seg], dtype=float), max_order, criterion=criterion, demean=True)
    best = sel.best
    noise, problem = None, ""
    worst = float(np.max(np.abs(ar_roots(best.coefficients))))
    try:
        noise = ARNoise(
            model="ar",
            coefficients=[float(c) for c in best.coefficients],
            driving_std_dps=float(best.driving_std),
            sample_hz=float(sample_hz),
            white_floor_std_dps=0.0,
        )
    except ValidationError:
        problem = f"AR({best.order}) fit is not stationary (largest root |z| = {worst:.6g})"
    return ARDescription(selection=sel, sample_hz=float(sample_hz), segment=seg, noise=noise, problem=problem)
