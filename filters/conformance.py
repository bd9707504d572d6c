"""Conformance of a class to the :class:`filters.base.Denoiser` protocol, checked explicitly.

``runtime_checkable`` ``isinstance`` only tests that names exist; the registry needs more
to turn a broken plug-in into one clear message instead of an ``AttributeError`` mid-run:
:func:`protocol_problems` checks a class (every member present, of its kind, with a
signature that takes every call the protocol allows), :func:`instance_problems` what
``__init__`` must have set.  The contract is read from the protocol classes themselves
(:func:`_contract`), so the check cannot drift from the declaration.
"""

from __future__ import annotations

import functools
import inspect
from typing import Any

from pydantic import BaseModel

from filters.base import Denoiser, GyroDerived, PlantDerived

__all__ = ["protocol_problems", "instance_problems"]

_P = inspect.Parameter
_POSITIONAL = (_P.POSITIONAL_ONLY, _P.POSITIONAL_OR_KEYWORD)


def _is_classvar(annotation: Any) -> bool:
    text = annotation if isinstance(annotation, str) else repr(annotation)
    return text.startswith(("ClassVar", "typing.ClassVar"))


def _contract(proto: type) -> dict[str, dict[str, Any]]:
    """The members a protocol class declares, by kind, read from the class itself (so the
    check cannot drift from the declaration): class and instance attributes from its
    annotations, properties, methods (with ``__init__``) and classmethods with signatures."""
    ann = proto.__dict__.get("__annotations__", {})
    out: dict[str, dict[str, Any]] = {"class": {}, "instance": {}, "property": {}, "method": {}, "classmethod": {}}
    for name, a in ann.items():
        out["class" if _is_classvar(a) else "instance"][name] = a
    for name, obj in proto.__dict__.items():
        if isinstance(obj, property):
            out["property"][name] = obj
        elif isinstance(obj, classmethod):
            out["classmethod"][name] = inspect.signature(obj.__func__)
        elif inspect.isfunction(obj) and (name == "__init__" or not name.startswith("_")):
            if obj.__qualname__ == f"{proto.__qualname__}.{name}":  # not typing's own __init__
                out["method"][name] = inspect.signature(obj)
    return out


def _fmt(name: str, sig: inspect.Signature) -> str:
    parts = []
    for p in sig.parameters.values():
        s = {_P.VAR_POSITIONAL: "*", _P.VAR_KEYWORD: "**"}.get(p.kind, "") + p.name
        parts.append(s if p.default is _P.empty else f"{s}={p.default!r}")
    return f"{name}({', '.join(parts)})"


def _same_default(a: Any, b: Any) -> bool:
    try:
        return a is b or bool(a == b)
    except Exception:  # an array default, say: not the protocol's
        return False


def _accepts(impl: inspect.Signature, proto: inspect.Signature, first_is_bound: bool) -> bool:
    """Whether ``impl`` takes every call ``proto`` allows: the same positional names in the
    same order (the first, ``self``/``cls``, under any name when ``first_is_bound``), the same
    defaults; extra parameters only with a default (or ``*args``/``**kwargs``)."""
    ip = [p for p in impl.parameters.values() if p.kind in _POSITIONAL]
    pp = [p for p in proto.parameters.values() if p.kind in _POSITIONAL]
    var_pos = any(p.kind is _P.VAR_POSITIONAL for p in impl.parameters.values())
    var_kw = any(p.kind is _P.VAR_KEYWORD for p in impl.parameters.values())
    for i, p in enumerate(pp):
        if i >= len(ip):
            if not (var_pos and var_kw):
                return False
            continue
        q = ip[i]
        if q.name != p.name and not (i == 0 and first_is_bound):
            return False
        if p.default is not _P.empty and (q.default is _P.empty or not _same_default(q.default, p.default)):
            return False
    if any(q.default is _P.empty for q in ip[len(pp) :]):
        return False
    return not any(p.kind is _P.KEYWORD_ONLY and p.default is _P.empty for p in impl.parameters.values())


def _signature(obj: Any) -> inspect.Signature | None:
    try:
        return inspect.signature(obj)
    except (TypeError, ValueError):
        return None


def _class_attr_problem(cls: type, name: str) -> str | None:
    value = getattr(cls, name)
    if name == "name" and not (isinstance(value, str) and value):
        return f"name must be a non-empty str, not {value!r}"
    if name == "Params" and not (isinstance(value, type) and issubclass(value, BaseModel)):
        return f"Params must be a pydantic model class (a models.base.schema.StrictModel), not {value!r}"
    if name in ("needs_input", "offline") and not isinstance(value, bool):
        return f"{name} must be a bool, not {value!r}"
    return None


def _problems(cls: type, proto: type) -> list[str]:
    c = _contract(proto)
    out = []
    for name in c["class"]:
        if not hasattr(cls, name):
            out.append(f"missing class attribute {name}")
        elif (why := _class_attr_problem(cls, name)) is not None:
            out.append(why)
    for name in c["property"]:
        if not hasattr(cls, name):
            out.append(f"missing property {name}")
            continue
        raw = inspect.getattr_static(cls, name)
        number = isinstance(raw, (int, float)) and not isinstance(raw, bool)
        if not (number or isinstance(raw, (property, functools.cached_property))):
            out.append(f"{name} must be a property (or a number), not {type(raw).__name__}")
    for name, sig in c["method"].items():
        if name == "__init__":
            got = _signature(cls)
            want = sig.replace(parameters=list(sig.parameters.values())[1:])
            if got is not None and not _accepts(got, want, first_is_bound=False):
                out.append(f"constructor {_fmt('', got)} does not match the protocol's {_fmt('', want)}")
            continue
        if not hasattr(cls, name):
            out.append(f"missing method {_fmt(name, sig)}")
            continue
        raw = inspect.getattr_static(cls, name)
        if not inspect.isfunction(raw):
            out.append(f"{name} must be a plain method {_fmt(name, sig)}, not a {type(raw).__name__}")
            continue
        got = _signature(raw)
        if got is not None and not _accepts(got, sig, first_is_bound=True):
            out.append(f"{_fmt(name, got)} does not match the protocol's {_fmt(name, sig)}")
    for name, sig in c["classmethod"].items():
        raw = inspect.getattr_static(cls, name)
        if not isinstance(raw, classmethod):
            out.append(f"{name} must be a classmethod {_fmt(name, sig)}, not a {type(raw).__name__}")
            continue
        got = _signature(raw.__func__)
        if got is not None and not _accepts(got, sig, first_is_bound=True):
            out.append(f"{_fmt(name, got)} does not match the protocol's {_fmt(name, sig)}")
    return out


def protocol_problems(cls: Any) -> list[str]:
    """What keeps ``cls`` from being a :class:`Denoiser` class (empty: it conforms).

    Checks every class attribute (present, of its kind), property, method and the
    constructor of :class:`Denoiser` (present, and a signature that takes every call the
    protocol allows: the same parameter names in the same order, the same defaults, extra
    parameters only with defaults), and the signatures of the optional
    :class:`GyroDerived` / :class:`PlantDerived` classmethods when the class has them.
    Instance attributes are checked on an instance (:func:`instance_problems`).

    Parameters
    ----------
    cls : object
        The class to check (anything else is one problem).

    Returns
    -------
    list of str
        One line per problem, e.g. ``"missing method step(self, x, u=None)"``.
    """
    if not isinstance(cls, type):
        return [f"is a {type(cls).__name__}, not a class"]
    out = _problems(cls, Denoiser)
    for proto in (GyroDerived, PlantDerived):
        (name,) = _contract(proto)["classmethod"]
        if hasattr(cls, name):
            out += _problems(cls, proto)
    return out


def instance_problems(den: Any) -> list[str]:
    """The :class:`Denoiser` instance attributes that ``den`` lacks after ``__init__``
    (empty: it has them all).

    Parameters
    ----------
    den : object
        A built denoiser.

    Returns
    -------
    list of str
        One line per problem, e.g. ``"no attribute params after __init__ (set self.params)"``.
    """
    out = []
    for name in _contract(Denoiser)["instance"]:
        if not hasattr(den, name):
            out.append(f"no attribute {name} after __init__ (set self.{name})")
    if hasattr(den, "params") and not isinstance(den.params, BaseModel):
        out.append(f"params must be its Params instance, not {type(den.params).__name__}")
    return out
