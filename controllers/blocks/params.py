"""The parameters of the built-in optional blocks (schema only), light to import.

As :mod:`filters.params` for the denoisers: a block's module imports python-control and
numba (seconds), its ``Params`` lives here, so a ``blocks.<name>`` section whose parameters
are wrong is refused before those are imported
(:func:`controllers.blocks.registry.check_block_params`).  A ``Params`` may define
``check_rate(control_hz)`` (raising ``ValueError``), which the block's build runs too.
"""

from __future__ import annotations

from pydantic import Field

from models.base.schema import Pos, StrictModel

__all__ = ["PrefilterParams"]


class PrefilterParams(StrictModel):
    """Parameters of ``blocks.prefilter``."""

    cutoff_hz: Pos = Field(description="Corner frequency of the first-order command low-pass, Hz.")

    def check_rate(self, control_hz: float) -> None:
        """The corner below the Nyquist frequency ``control_hz / 2``."""
        if self.cutoff_hz >= control_hz / 2:
            raise ValueError(f"cutoff_hz ({self.cutoff_hz:g}) must be below control_hz / 2 ({control_hz / 2:g})")
