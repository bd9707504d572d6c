"""The scenario's ``denoiser`` section (schema only), and the error of a bad one.

Kept apart from :mod:`filters.registry`, which imports every built-in denoiser (and with
them python-control, scipy, numba and PyWavelets, seconds of imports): the scenario schema
needs only this model, and a scenario that the schema refuses is refused without them.  The
name is checked against the registry when the denoiser is built
(:func:`filters.registry.make_denoiser`).
"""

from __future__ import annotations

from typing import Any

from pydantic import Field

from models.base.schema import StrictModel

__all__ = ["DenoiserConfig", "DenoiserSpecError"]


class DenoiserConfig(StrictModel):
    """The denoiser in the gyro feedback path."""

    name: str = Field("none", description="Registered denoiser name (see `known()`).")
    params: dict[str, Any] = Field(default_factory=dict, description="The denoiser's own parameters (see its Params).")


class DenoiserSpecError(ValueError):
    """Unknown denoiser or bad parameters; ``key`` is the dotted scenario key."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(message)
