"""``notch``: a second-order IIR notch at a structural mode (LTI, unit DC gain).

``scipy.signal.iirnotch(frequency_hz, Q, fs=sample_hz)`` with ``Q = frequency_hz /
width_hz``: zeros on the unit circle at the notch frequency, poles at the same angle
inside it; ``width_hz`` is the -3 dB bandwidth of the notch.  Its numerator and
denominator have equal coefficient sums, so the DC gain is exactly 1 (in exact
arithmetic; within 1e-15 here).  Below the notch it lags a little (the phase a notch
costs at the loop's crossover is what makes a wide notch near the loop bandwidth
expensive): :meth:`LTIDenoiser.latency_s` and :func:`filters.wavelet_causal.frequency_response`
state it.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import scipy.signal

from filters.base import LTIDenoiser
from filters.params import NotchParams

__all__ = ["NotchParams", "NotchDenoiser"]


class NotchDenoiser(LTIDenoiser):
    """Second-order IIR notch (``scipy.signal.iirnotch``), as a state-space per axis."""

    name: ClassVar[str] = "notch"
    Params = NotchParams

    def __init__(self, params: NotchParams, sample_hz: float, n_axes: int = 2) -> None:
        super().__init__(sample_hz, n_axes)
        params.check_rate(sample_hz)
        self.params = params
        self.quality = params.frequency_hz / params.width_hz
        b, a = scipy.signal.iirnotch(params.frequency_hz, self.quality, fs=sample_hz)
        self.b, self.a = b, a
        aa, bb, cc, dd = scipy.signal.tf2ss(b, a)
        n = aa.shape[0]
        self.A = np.tile(aa, (n_axes, 1, 1))
        b2 = np.zeros((n, 2))
        b2[:, 0] = bb[:, 0]
        self.B = np.tile(b2, (n_axes, 1, 1))
        self.C = np.tile(cc[0], (n_axes, 1))
        self.D = np.tile(np.array([dd[0, 0], 0.0]), (n_axes, 1))
        self._x = np.zeros((1, n_axes, n))

    def describe(self) -> dict[str, Any]:
        """Name, notch frequency and width, latency and DC gain, for reports."""
        return {
            "name": self.name,
            "frequency_hz": self.params.frequency_hz,
            "width_hz": self.params.width_hz,
            "quality": self.quality,
            "latency_s": self.latency_s,
            "dc_gain": self.dc_gain(),
        }
