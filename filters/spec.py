"""The denoiser spec of the command line and of sweep files, parsed in this one place.

A spec is ``name`` or ``name:key=value:key=value`` (``lowpass:cutoff_hz=80:order=4``): a
registered denoiser name, then its parameters, each value read by the strict YAML rules of
:mod:`models.base.yamlio` (``80`` a number, ``true`` a bool, ``[1, 2]`` a list, ``{a: 1}``
a mapping, ``db4`` a string, ``null`` none; ``0x10`` or ``yes`` are strings, which the
denoiser's parameters then refuse where a number or a boolean belongs).
A list of specs is comma-separated.  A ``:`` or ``,`` inside brackets, braces or quotes
belongs to a value, so list and mapping values need no escaping
(``none,wavelet-causal:thresholds_dps=[0.1,0.05]:levels=2``,
``kalman-colored:plants=[{inertia_kgm2: 0.02, viscous_nms_per_rad: 0.001}]``), and a
string that holds one is quoted (``x:label='a,b:c'``).  :func:`format_denoiser_spec` writes
a spec that reads back as the same name and parameters.

``losim compare``, ``losim sweep`` (``denoisers:``), ``losim bench`` and ``losim denoise``
all read specs with :func:`parse_denoiser_spec`; the first three turn the parameters into
scenario overrides with :func:`spec_overrides`.
"""

from __future__ import annotations

import json
from typing import Any

from models.base.errors import ScenarioError, excerpt
from models.base.yamlio import dump_value, load_yaml

__all__ = [
    "SpecError",
    "parse_denoiser_spec",
    "split_denoiser_specs",
    "format_denoiser_spec",
    "spec_overrides",
]

_CLOSE = {"[": "]", "{": "}"}


class SpecError(ValueError):
    """A malformed denoiser spec; the message quotes the spec and says what is wrong."""


def _split_top(text: str, sep: str) -> list[str]:
    """``text`` split at each ``sep`` outside brackets, braces and quotes (YAML's flow
    collections and its single- and double-quoted scalars: ``''`` and a backslash escape).

    Raises
    ------
    SpecError
        A bracket closed by the wrong kind, closed without an opening, or left open; a quote
        left open.
    """
    out: list[str] = []
    stack: list[str] = []
    cur: list[str] = []
    quote = ""
    prev = ""  # the last character of the current part that is not a space
    i = 0
    while i < len(text):
        ch = text[i]
        if quote:
            if quote == '"' and ch == "\\" and i + 1 < len(text):
                cur.append(text[i : i + 2])
                i += 2
                continue
            if ch == quote:
                if quote == "'" and text[i + 1 : i + 2] == "'":  # '' is a quote inside '...'
                    cur.append("''")
                    i += 2
                    continue
                quote = ""
        elif ch in "'\"" and prev in ("", "=", "[", "{", ",", ":"):  # a quote opens a scalar only
            quote = ch
        elif ch in _CLOSE:
            stack.append(ch)
        elif ch in "]}":
            if not stack:
                raise SpecError(f"'{text}': '{ch}' without its opening bracket")
            if _CLOSE[stack.pop()] != ch:
                raise SpecError(f"'{text}': '{ch}' closes a bracket of another kind")
        elif ch == sep and not stack:
            out.append("".join(cur))
            cur, prev = [], ""
            i += 1
            continue
        cur.append(ch)
        if not ch.isspace():
            prev = ch
        i += 1
    if quote:
        raise SpecError(f"'{text}': unclosed quote {quote}")
    if stack:
        raise SpecError(f"'{text}': unclosed bracket '{stack[-1]}'")
    out.append("".join(cur))
    return out


def parse_denoiser_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``name[:key=value]...`` -> ``(name, {key: value})``, each value read as strict YAML.

    Parameters
    ----------
    spec : str
        The spec, e.g. ``"lowpass:cutoff_hz=80"``.  Whitespace around the name, the keys and
        the values is ignored, and so is an empty part (``"none:"``).

    Returns
    -------
    name : str
        The denoiser name (not checked against the registry here).
    params : dict
        Its parameters, in the order given.

    Raises
    ------
    SpecError
        No name, a part that is not ``key=value``, an empty key or value, a key given
        twice, a value that is not YAML, or unbalanced brackets or quotes.
    """
    quoted = excerpt(str(spec))
    name, *parts = (p.strip() for p in _split_top(str(spec), ":"))
    if not name:
        raise SpecError(f"{quoted}: no denoiser name (a spec is name or name:key=value:key=value)")
    params: dict[str, Any] = {}
    for item in parts:
        if not item:
            continue
        if "=" not in item:
            hint = " (quote a value that holds ':' or ',')" if params else ""  # likely a value's tail
            raise SpecError(f"{quoted}: parameter {excerpt(item)} is not key=value{hint}")
        key, raw = (s.strip() for s in item.split("=", 1))
        if not key:
            raise SpecError(f"{quoted}: parameter {excerpt(item)} has no key")
        if not raw:
            hint = f"write {excerpt(key)[1:-1]}=null for none"
            raise SpecError(f"{quoted}: parameter {excerpt(key)} has no value ({hint})")
        if key in params:
            raise SpecError(f"{quoted}: parameter {excerpt(key)} is given twice")
        try:
            params[key] = load_yaml(raw)
        except ScenarioError as exc:
            raise SpecError(f"{quoted}: value of {excerpt(key)}: {exc.message}") from None
    return name, params


def split_denoiser_specs(text: str) -> list[str]:
    """A comma-separated list of specs -> the specs (empty ones dropped); a comma inside
    ``[]``, ``{}`` or quotes belongs to a value.

    Raises
    ------
    SpecError
        Unbalanced brackets or quotes.
    """
    return [s.strip() for s in _split_top(text, ",") if s.strip()]


def format_denoiser_spec(name: str, params: dict[str, Any]) -> str:
    """The spec ``name:key=value...`` that :func:`parse_denoiser_spec` reads back as
    ``(name, params)``: values as one-line YAML, a string double-quoted when it holds a
    ``:``, a ``,``, a bracket, a quote or a line break."""
    parts = [name]
    for key, value in params.items():
        text = dump_value(value)
        if isinstance(value, str) and any(c in text for c in ":,[]{}'\"\n"):
            text = json.dumps(value)  # a YAML double-quoted scalar, on one line
        parts.append(f"{key}={text}")
    return ":".join(parts)


def spec_overrides(params: dict[str, Any], prefix: str = "denoiser.params") -> list[str]:
    """The ``--set`` items (``prefix.key=value``) that give a scenario the spec's parameters.

    Each key is set on its own, so the scenario's other denoiser parameters stay unless the
    caller resets them (``denoiser.params={}``).
    """
    return [f"{prefix}.{k}={dump_value(v)}" for k, v in params.items()]
