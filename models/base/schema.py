"""Shared base for every scenario section: strict pydantic models with units in key names.

Every section of a scenario (``gimbal``, ``motor``, ``gyro``, ...) is a subclass of
:class:`StrictModel`: unknown keys are refused, values are validated on assignment, and
non-finite floats are refused everywhere (``allow_inf_nan=False``).  Types are strict
(pydantic's strict mode): a number is an ``int`` or a ``float`` (an ``int`` is accepted where
a float belongs; a ``bool`` or a string such as ``"12"`` never is), a boolean is ``True`` or
``False`` (never ``"yes"`` nor ``1``), a string is a ``str``.  The one conversion kept: a
list is accepted where a tuple belongs (YAML has no tuples).  Each field carries a
``description``; ``docs/scenario-reference.md`` is generated from them.
"""

from __future__ import annotations

import functools
import types
from typing import Annotated, Any, Union, get_args, get_origin

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from models.base.errors import excerpt

__all__ = [
    "StrictModel",
    "NonNeg",
    "Pos",
    "Frac",
    "MAX_MAGNITUDE",
    "MIN_MAGNITUDE",
    "KeyedValueError",
    "error_message",
    "error_key",
    "base_message",
    "input_text",
    "insane_number",
    "sane_range_message",
]

#: Every number of a scenario is 0 or of magnitude in [MIN_MAGNITUDE, MAX_MAGNITUDE]: no
#: physical quantity of a gimbal loop in the units of its key (SI, deg, ppm, Hz, ...) comes
#: near either (the shipped scenarios and presets span 1e-5 ... 5e3), and within them the
#: arithmetic of the models (squares, products of three, rates times durations, exp of
#: ratios) stays finite in double precision.
MAX_MAGNITUDE = 1e12
MIN_MAGNITUDE = 1e-12


class KeyedValueError(ValueError):
    """A check of a validator that knows which key (relative to its field or model) is at
    fault.

    Pydantic keeps the exception in the error's ``ctx``; ``sim.core.scenario.validate``
    appends ``key`` to the location, so the message names the dotted key
    (``denoiser.params.cutoff_hz``, ``gimbal.imbalance_m.1``).
    """

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(message)


#: Why a string is not read as a number or a boolean (models/base/yamlio.py).
_NOT_A_STRING = {
    "float_type": "numbers are decimal (12, -3, 1.5, .5, 1e-3), finite, and not quoted",
    "int_type": "integers are decimal (12, -3), and not quoted",
    "bool_type": "booleans are true or false (lower case), not quoted",
}


def base_message(err: dict) -> str:
    """Pydantic's message for one error, without the input where pydantic quotes it whole."""
    if err["type"] == "union_tag_invalid":
        ctx = err.get("ctx", {})
        return f"{ctx.get('discriminator', 'the tag')} must be one of {ctx.get('expected_tags', '?')}"
    msg = err["msg"]
    return msg.removeprefix("Value error, ") if err["type"] == "value_error" else msg


def input_text(err: dict) -> str:
    """`` (got X)`` for one pydantic error (a short excerpt of the input; nothing for a
    missing key or a whole section), and for a string where a number or a boolean belongs,
    the rule of the strict YAML that made it a string."""
    if err["type"] == "union_tag_invalid":
        return f" (got {excerpt(err.get('ctx', {}).get('tag'))})"
    if "input" not in err or err["type"] == "missing" or isinstance(err["input"], dict):
        return ""
    got = f" (got {excerpt(err['input'])})"
    if isinstance(err["input"], str) and err["type"] in _NOT_A_STRING:
        got += "; " + _NOT_A_STRING[err["type"]]
    return got


def error_message(err: dict) -> str:
    """The message of one pydantic error (``ValidationError.errors()[i]``), input quoted."""
    return base_message(err) + input_text(err)


def error_key(err: dict) -> str:
    """The dotted location of one pydantic error, with the key a :class:`KeyedValueError`
    names inside it (``cutoff_hz`` for ``loc`` ``()``, ``1`` inside ``imbalance_m``)."""
    cause = err.get("ctx", {}).get("error")
    parts = [str(x) for x in err["loc"]]
    if isinstance(cause, KeyedValueError) and cause.key:
        parts.append(cause.key)
    return ".".join(parts)


def _tuples(value: Any, ann: Any) -> Any:
    """``value`` with every list that ``ann`` declares a tuple made a tuple (recursively
    through lists, dicts, unions and ``Annotated``); everything else unchanged."""
    origin = get_origin(ann)
    if origin is Annotated:
        return _tuples(value, get_args(ann)[0])
    if origin in (Union, types.UnionType):
        for arm in get_args(ann):
            out = _tuples(value, arm)
            if out is not value:
                return out
        return value
    args = get_args(ann)
    if origin is tuple and isinstance(value, (list, tuple)):
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_tuples(v, args[0]) for v in value)
        if args and len(args) == len(value):
            return tuple(_tuples(v, a) for v, a in zip(value, args, strict=True))
        return tuple(value)
    if origin is list and args and isinstance(value, list):
        out = [_tuples(v, args[0]) for v in value]
        return out if any(o is not v for o, v in zip(out, value, strict=True)) else value
    if origin is dict and len(args) == 2 and isinstance(value, dict):
        out = {k: _tuples(v, args[1]) for k, v in value.items()}
        return out if any(out[k] is not v for k, v in value.items()) else value
    return value


class StrictModel(BaseModel):
    """Base model of every scenario section: extra keys forbidden, floats finite, types strict."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        validate_assignment=True,
        frozen=False,
        use_attribute_docstrings=False,
        strict=True,
    )

    @model_validator(mode="before")
    @classmethod
    def _lists_as_tuples(cls, data: Any) -> Any:
        """A list where a field declares a tuple (strict mode takes only real tuples)."""
        if not isinstance(data, dict):
            return data
        fields = _tuple_fields(cls)
        if not fields or not any(k in data for k in fields):
            return data
        return {k: _tuples(v, fields[k]) if k in fields else v for k, v in data.items()}

    @field_validator("*", mode="after")
    @classmethod
    def _sane_magnitudes(cls, value: Any) -> Any:
        """Refuse a number (also inside a tuple, list or dict, at any depth) out of the sane
        range (:func:`insane_number`), naming where inside the value it is."""
        bad = insane_number(value)
        if bad is not None:
            raise KeyedValueError(bad[0], sane_range_message(bad[1]))
        return value


def sane_range_message(x: float | int) -> str:
    """Why the number ``x`` is refused by the shared bound (:func:`insane_number`)."""
    if isinstance(x, int):
        return (
            f"{float(x):.6g} is outside the sane range: an integer is at most {MAX_MAGNITUDE:g} in magnitude "
            "(docs/scenario-reference.md)"
        )
    return (
        f"{x:.6g} is outside the sane range: a number is 0 or of magnitude "
        f"{MIN_MAGNITUDE:g} to {MAX_MAGNITUDE:g} (docs/scenario-reference.md)"
    )


def insane_number(value: Any, _path: str = "") -> tuple[str, float | int] | None:
    """The first number of ``value`` out of the shared bound, with its dotted path inside
    ``value`` (``""`` for ``value`` itself, ``"1"`` for a tuple's second element,
    ``"cutoff_hz"`` for a dict's key), else None.

    The bound: a float is 0 or of magnitude in [:data:`MIN_MAGNITUDE`,
    :data:`MAX_MAGNITUDE`] (a non-finite float is outside it); an integer (not a bool) is
    at most :data:`MAX_MAGNITUDE` in magnitude.  Numbers are looked for through tuples,
    lists and dict values at any depth, and through the fields of a model that is not a
    :class:`StrictModel` (a plug-in's parameters); a :class:`StrictModel` checks its own.
    """
    if isinstance(value, bool):
        return None
    if isinstance(value, float):
        a = abs(value)
        return (_path, value) if a != 0.0 and not MIN_MAGNITUDE <= a <= MAX_MAGNITUDE else None
    if isinstance(value, int):
        return (_path, value) if abs(value) > MAX_MAGNITUDE else None
    if isinstance(value, (tuple, list)):
        items: Any = enumerate(value)
    elif isinstance(value, dict):
        items = value.items()
    elif isinstance(value, BaseModel) and not isinstance(value, StrictModel):
        items = ((k, getattr(value, k, None)) for k in type(value).model_fields)
    else:
        return None
    for k, v in items:
        bad = insane_number(v, f"{_path}.{k}" if _path else str(k))
        if bad is not None:
            return bad
    return None


@functools.cache
def _tuple_fields(cls: type[BaseModel]) -> dict[str, Any]:
    """The fields of ``cls`` whose annotation holds a tuple, with their annotations."""
    return {name: f.annotation for name, f in cls.model_fields.items() if _has_tuple(f.annotation)}


def _has_tuple(ann: Any) -> bool:
    return get_origin(ann) is tuple or any(_has_tuple(a) for a in get_args(ann) if a is not Ellipsis)


#: A finite float >= 0.
NonNeg = Annotated[float, Field(ge=0.0)]
#: A finite float > 0.
Pos = Annotated[float, Field(gt=0.0)]
#: A finite float in [0, 1).
Frac = Annotated[float, Field(ge=0.0, lt=1.0)]
