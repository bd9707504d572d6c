"""Registry of denoisers by name (built-ins and plug-ins), and the scenario's ``denoiser`` section.

:data:`REGISTRY` is a :class:`filters.plugins.Registry` of group ``losim.denoisers``: the
built-in denoisers, plus every class that an installed distribution declares as an entry
point of that group (``name = package.module:Class``; ``docs/plugins.md``).  Plug-ins are
discovered on the first lookup, imported on the first lookup of their name, and checked
against :class:`filters.base.Denoiser` (:func:`plugin_problems`); a broken one is reported as
one message naming the entry point (:class:`filters.plugins.PluginError`), which
:func:`make_denoiser` turns into a :class:`DenoiserSpecError` against ``denoiser.name``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from pydantic import ValidationError

from filters.config import DenoiserConfig, DenoiserSpecError
from filters.plugins import PluginError, Registry
from models.base.schema import error_key, error_message, insane_number, sane_range_message

if TYPE_CHECKING:
    from filters.base import Denoiser

__all__ = [
    "DenoiserConfig",
    "DenoiserSpecError",
    "GROUP",
    "REGISTRY",
    "register",
    "make_denoiser",
    "known",
    "denoiser_class",
    "plugin_problems",
]

#: Entry-point group of the denoiser plug-ins.
GROUP = "losim.denoisers"


def plugin_problems(name: str, cls: type) -> list[str]:
    """What keeps the plug-in class ``cls``, registered as ``name``, from being a denoiser:
    the :class:`filters.base.Denoiser` protocol (:func:`filters.conformance.protocol_problems`),
    and ``cls.name`` equal to the entry-point name."""
    from filters.conformance import protocol_problems

    out = protocol_problems(cls)
    if not out and cls.name != name:
        out.append(f"its name attribute is '{cls.name}', not the entry-point name '{name}'")
    return out


REGISTRY = Registry(GROUP, "denoiser", check=plugin_problems)


def register(cls: type) -> type:
    """Add a built-in denoiser class (with ``name`` and ``Params``) to the registry."""
    return REGISTRY.register(cls)


#: The built-in denoisers, imported on the first lookup of their name (the registry knows
#: their names without them: a name it refuses costs no import of python-control, scipy or
#: numba; ``tests/unit/filters/test_registry.py`` checks each class's ``name``).
BUILTINS = {
    "none": "filters.simple:NoneDenoiser",
    "lowpass": "filters.simple:LowpassDenoiser",
    "kalman-ar2": "filters.kalman_ar2:KalmanAR2Denoiser",
    "kalman-colored": "filters.kalman_colored:KalmanColoredDenoiser",
    "notch": "filters.notch:NotchDenoiser",
    "wavelet": "filters.wavelet:WaveletDenoiser",
    "wavelet-causal": "filters.wavelet_causal:CausalWaveletDenoiser",
}
for _name, _target in BUILTINS.items():
    REGISTRY.register_lazy(_name, _target)


def known() -> list[str]:
    """Names of the registered denoisers, built-in and plug-in."""
    return REGISTRY.known()


def denoiser_class(name: str) -> type:
    """The class registered as ``name`` (a plug-in is imported and checked on first use).

    Raises
    ------
    DenoiserSpecError
        Against ``denoiser.name``: ``"unknown denoiser 'x'; known: ..."``, or a broken
        plug-in's message (which names its entry point and what is wrong).
    """
    if name not in REGISTRY:
        raise DenoiserSpecError("denoiser.name", REGISTRY.unknown_message(name))
    try:
        return REGISTRY[name]
    except PluginError as exc:
        raise DenoiserSpecError("denoiser.name", str(exc)) from None


def make_denoiser(
    cfg: DenoiserConfig, sample_hz: float, n_axes: int = 2, gyro: Any = None, plant: Any = None
) -> Denoiser:
    """Build the configured denoiser, refusing unknown names and bad parameters.

    ``params.from_gyro: true`` asks a denoiser that models the gyro (``kalman-ar2``) to take
    its model from the scenario's resolved gyro (``gyro``, a ``models.gyro.GyroConfig``);
    parameters given beside it override the derived ones.
    """
    cls = denoiser_class(cfg.name)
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
        loc = error_key(err)  # empty for a check across parameters
        key = f"denoiser.params.{loc}" if loc else "denoiser.params"
        raise DenoiserSpecError(key, error_message(err)) from None
    bad = insane_number(params)  # a plug-in's Params that is not a StrictModel: its defaults too
    if bad is not None:
        raise DenoiserSpecError(".".join(k for k in ("denoiser.params", bad[0]) if k), sane_range_message(bad[1]))
    try:
        den = cls(params, sample_hz, n_axes)
    except ValueError as exc:
        raise DenoiserSpecError("denoiser.params", str(exc)) from None
    from filters.conformance import instance_problems

    if problems := instance_problems(den):
        raise DenoiserSpecError(
            "denoiser.name", f"denoiser '{cfg.name}' ({REGISTRY.origin(cfg.name)}): " + "; ".join(problems)
        )
    if getattr(den, "offline", False):
        raise DenoiserSpecError(
            "denoiser.name", f"'{cfg.name}' is an offline (non-causal) denoiser; it cannot run in the loop"
        )
    return den
