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
    "check_denoiser_params",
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
#: numba; ``tests/unit/filters/test_registry.py`` checks each class's ``name``), and their
#: ``Params`` in the light :mod:`filters.params` (a parameter refused costs no import either).
BUILTINS = {
    "none": ("filters.simple:NoneDenoiser", "NoneParams"),
    "lowpass": ("filters.simple:LowpassDenoiser", "LowpassParams"),
    "kalman-ar2": ("filters.kalman_ar2:KalmanAR2Denoiser", "KalmanAR2Params"),
    "kalman-colored": ("filters.kalman_colored:KalmanColoredDenoiser", "KalmanColoredParams"),
    "notch": ("filters.notch:NotchDenoiser", "NotchParams"),
    "wavelet": ("filters.wavelet:WaveletDenoiser", "WaveletParams"),
    "wavelet-causal": ("filters.wavelet_causal:CausalWaveletDenoiser", "CausalWaveletParams"),
}
for _name, (_target, _params) in BUILTINS.items():
    REGISTRY.register_lazy(_name, _target, f"filters.params:{_params}")
#: The built-ins that are offline (non-causal: ``offline = True``), refused in the loop
#: without importing them (``tests/unit/filters/test_registry.py`` checks the set).
OFFLINE_BUILTINS = frozenset({"wavelet"})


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
    params = _params(cls.Params, given, sample_hz)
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
        raise DenoiserSpecError("denoiser.name", _offline_message(cfg.name))
    return den


def _offline_message(name: str) -> str:
    return f"'{name}' is an offline (non-causal) denoiser; it cannot run in the loop"


def _params(params_cls: type, given: dict, sample_hz: float, derived: bool = False) -> Any:
    """``params_cls(**given)``, checked as :func:`make_denoiser` checks it (the schema, the
    sane range of every number, ``check_rate(sample_hz)`` if the class has it); ``derived``:
    some parameters are still to be derived from the gyro or the plant, so a missing one,
    and the checks of the whole, are left to :func:`make_denoiser`.  Returns None then."""
    try:
        params = params_cls(**given)
    except ValidationError as exc:
        errs = [e for e in exc.errors() if not (derived and e.get("type") == "missing")]
        if not errs:
            return None
        loc = error_key(errs[0])  # empty for a check across parameters
        key = f"denoiser.params.{loc}" if loc else "denoiser.params"
        raise DenoiserSpecError(key, error_message(errs[0])) from None
    if derived:
        return None
    bad = insane_number(params)  # a plug-in's Params that is not a StrictModel: its defaults too
    if bad is not None:
        raise DenoiserSpecError(".".join(k for k in ("denoiser.params", bad[0]) if k), sane_range_message(bad[1]))
    check = getattr(params, "check_rate", None)
    if callable(check):
        try:
            check(sample_hz)
        except ValueError as exc:
            raise DenoiserSpecError("denoiser.params", str(exc)) from None
    return params


def check_denoiser_params(cfg: DenoiserConfig, sample_hz: float, gyro: Any = None) -> None:
    """Refuse the configured denoiser's name (unknown, or an offline built-in) or its
    parameters as :func:`make_denoiser` would (in the loop),
    before its class (and its libraries: python-control, scipy, numba, PyWavelets) is
    imported: a built-in's ``Params`` is in :mod:`filters.params`
    (:meth:`filters.plugins.Registry.params_class`); a plug-in is loaded.

    ``from_gyro`` with a ``Params`` that derives itself (``params_from_gyro(gyro,
    sample_hz)``, ``kalman-ar2``'s) and ``gyro`` (the resolved ``models.gyro.GyroConfig``)
    given: the derived parameters are checked with the given ones, as they will be built.
    Otherwise parameters given beside ``from_gyro`` / ``from_plant`` are checked on their own
    (the derived ones complete them when the denoiser is built)."""
    if cfg.name not in REGISTRY:
        raise DenoiserSpecError("denoiser.name", REGISTRY.unknown_message(cfg.name))
    if cfg.name in OFFLINE_BUILTINS and REGISTRY.origin(cfg.name) == "built-in":
        raise DenoiserSpecError("denoiser.name", _offline_message(cfg.name))
    try:
        params_cls = REGISTRY.params_class(cfg.name)
    except PluginError as exc:
        raise DenoiserSpecError("denoiser.name", str(exc)) from None
    given = dict(cfg.params)
    from_gyro, from_plant = bool(given.pop("from_gyro", False)), bool(given.pop("from_plant", False))
    derive = getattr(params_cls, "params_from_gyro", None)
    if from_gyro and not from_plant and gyro is not None and callable(derive):
        try:
            given = {**derive(gyro, sample_hz).model_dump(), **given}
        except ValueError as exc:
            raise DenoiserSpecError("denoiser.params.from_gyro", str(exc)) from None
        from_gyro = False
    _params(params_cls, given, sample_hz, from_gyro or from_plant)
