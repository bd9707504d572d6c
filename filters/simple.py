"""The two plain denoisers: ``none`` (identity) and ``lowpass`` (Butterworth)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import scipy.signal

from filters.base import LTIDenoiser
from filters.params import LowpassParams, NoneParams

__all__ = ["NoneDenoiser", "LowpassDenoiser", "NoneParams", "LowpassParams"]


class NoneDenoiser(LTIDenoiser):
    """The identity: the gyro sample goes straight to the PI (``y = x``)."""

    name: ClassVar[str] = "none"
    Params = NoneParams

    def __init__(self, params: NoneParams, sample_hz: float, n_axes: int = 2) -> None:
        super().__init__(sample_hz, n_axes)
        self.params = params


class LowpassDenoiser(LTIDenoiser):
    """Digital Butterworth low-pass of ``order`` at ``cutoff_hz`` (bilinear, prewarped;
    ``scipy.signal.butter(..., fs=sample_hz, output="ss")``), unit DC gain."""

    name: ClassVar[str] = "lowpass"
    Params = LowpassParams

    def __init__(self, params: LowpassParams, sample_hz: float, n_axes: int = 2) -> None:
        super().__init__(sample_hz, n_axes)
        params.check_rate(sample_hz)
        z, p, k = scipy.signal.butter(params.order, params.cutoff_hz, fs=sample_hz, output="zpk")
        a, b, c, d = scipy.signal.zpk2ss(z, p, k)
        n = a.shape[0]
        self.A = np.tile(a, (n_axes, 1, 1))
        bb = np.zeros((n, 2))
        bb[:, 0] = b[:, 0]
        self.B = np.tile(bb, (n_axes, 1, 1))
        self.C = np.tile(c[0], (n_axes, 1))
        self.D = np.tile(np.array([d[0, 0], 0.0]), (n_axes, 1))
        self.params = params
