"""Registry of denoisers by name, and the scenario's ``denoiser`` section."""

from __future__ import annotations

from typing import Any

from pydantic import Field, ValidationError

from filters.base import Denoiser
from filters.kalman_ar2 import KalmanAR2Denoiser
from filters.kalman_colored import KalmanColoredDenoiser
from filters.notch import NotchDenoiser
from filters.simple import LowpassDenoiser, NoneDenoiser
from filters.wavelet import WaveletDenoiser
from filters.wavelet_causal import CausalWaveletDenoiser
from models.base.schema import StrictModel

__all__ = ["DenoiserConfig", "REGISTRY", "register", "make_denoiser", "known"]

REGISTRY: dict[str, type] = {}


def register(cls: type) -> type:
    """Add a denoiser class (with ``name`` and ``Params``) to the registry."""
    REGISTRY[cls.name] = cls
    return cls


for _cls in (
    NoneDenoiser,
    LowpassDenoiser,
    KalmanAR2Denoiser,
    KalmanColoredDenoiser,
    NotchDenoiser,
    WaveletDenoiser,
    CausalWaveletDenoiser,
):
    register(_cls)


def known() -> list[str]:
    """Names of the registered denoisers."""
    return sorted(REGISTRY)


class DenoiserConfig(StrictModel):
    """The denoiser in the gyro feedback path."""

    name: str = Field("none", description="Registered denoiser name (see `known()`).")
    params: dict[str, Any] = Field(default_factory=dict, description="The denoiser's own parameters (see its Params).")


class DenoiserSpecError(ValueError):
    """Unknown denoiser or bad parameters; ``key`` is the dotted scenario key."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(message)


def make_denoiser(
    cfg: DenoiserConfig, sample_hz: float, n_axes: int = 2, gyro: Any = None, plant: Any = None
) -> Denoiser:
    """Build the configured denoiser, refusing unknown names and bad parameters.

    ``params.from_gyro: true`` asks a denoiser that models the gyro (``kalman-ar2``) to take
    its model from the scenario's resolved gyro (``gyro``, a ``models.gyro.GyroConfig``);
    parameters given beside it override the derived ones.
    """
    if cfg.name not in REGISTRY:
        raise DenoiserSpecError("denoiser.name", f"unknown denoiser '{cfg.name}'; known: {', '.join(known())}")
    cls = REGISTRY[cfg.name]
    given = dict(cfg.params)
    if given.pop("from_gyro", False):
        derive = getattr(cls, "params_from_gyro", None)
        if derive is None:
            raise DenoiserSpecError("denoiser.params.from_gyro", f"'{cfg.name}' cannot take its model from the gyro")
        if gyro is None:
            raise DenoiserSpecError("denoiser.params.from_gyro", "no gyro model to take it from")
        try:
            given = {**derive(gyro, sample_hz).model_dump(), **given}
        except ValueError as exc:
            raise DenoiserSpecError("denoiser.params.from_gyro", str(exc)) from None
    if given.pop("from_plant", False):
        derive = getattr(cls, "params_from_plant", None)
        if derive is None:
            raise DenoiserSpecError("denoiser.params.from_plant", f"'{cfg.name}' cannot take its model from the plant")
        if gyro is None or plant is None:
            raise DenoiserSpecError("denoiser.params.from_plant", "no gyro and loop plant to take it from")
        try:
            given = {**derive(gyro, sample_hz, plant).model_dump(), **given}
        except ValueError as exc:
            raise DenoiserSpecError("denoiser.params.from_plant", str(exc)) from None
    try:
        params = cls.Params(**given)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"])
        raise DenoiserSpecError(f"denoiser.params.{loc}", err["msg"]) from None
    try:
        den = cls(params, sample_hz, n_axes)
    except ValueError as exc:
        raise DenoiserSpecError("denoiser.params", str(exc)) from None
    if getattr(den, "offline", False):
        raise DenoiserSpecError(
            "denoiser.name", f"'{cfg.name}' is an offline (non-causal) denoiser; it cannot run in the loop"
        )
    return den
