"""The gyro error of :func:`models.gyro_signal.gyro_error`, chunk by chunk.

:class:`GyroErrorStream` hands out the error seen at the next ``c`` control ticks, bit for
bit the rows of the whole record.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.gyro import GyroConfig
from models.gyro_signal import gyro_error

__all__ = ["GyroErrorStream"]


class GyroErrorStream:
    """The additive gyro error of a batch, ``(c, n_runs, 2)`` rad/s per call, in tick order.

    Parameters are those of :func:`models.gyro_signal.gyro_error`.
    """

    def __init__(
        self, cfg: GyroConfig, seeds: Sequence[int], n_ticks: int, physics_hz: float, control_hz: float
    ) -> None:
        self._all = gyro_error(cfg, seeds, n_ticks, physics_hz, control_hz)
        self._k = 0

    def next(self, c: int) -> np.ndarray:
        """The error at the next ``c`` ticks."""
        out = self._all[self._k : self._k + c]
        self._k += c
        return out
