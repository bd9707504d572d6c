"""The denoiser spec of the command line and of sweep files, parsed in this one place.

A spec is ``name`` or ``name:key=value:key=value`` (``lowpass:cutoff_hz=80:order=4``): a
registered denoiser name, then its parameters, each value read by the strict YAML rules of
:mod:`models.base.yamlio` (``80`` a number, ``true`` a bool, ``[1, 2]`` a list, ``db4`` a
string, ``null`` none; ``0x10`` or ``yes`` are strings, which the denoiser's parameters
then refuse where a number or a boolean belongs).  A value cannot hold
``:`` (use ``--set denoiser.params.KEY=VALUE`` for one that does).  A list of specs is
comma-separated, and a comma inside brackets belongs to a value
(``none,wavelet-causal:thresholds_dps=[0.1,0.05]``).

``losim compare``, ``losim sweep`` (``denoisers:``), ``losim bench`` and ``losim denoise``
all read specs with :func:`parse_denoiser_spec`; the first three turn the parameters into
scenario overrides with :func:`spec_overrides`.
"""

from __future__ import annotations

from typing import Any

from models.base.errors import ScenarioError, excerpt
from models.base.yamlio import dump_value, load_yaml

__all__ = ["SpecError", "parse_denoiser_spec", "split_denoiser_specs", "spec_overrides"]


class SpecError(ValueError):
    """A malformed denoiser spec; the message quotes the spec and says what is wrong."""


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
        twice, or a value that is not YAML.
    """
    quoted = excerpt(str(spec))
    name, *parts = (p.strip() for p in str(spec).split(":"))
    if not name:
        raise SpecError(f"{quoted}: no denoiser name (a spec is name or name:key=value:key=value)")
    params: dict[str, Any] = {}
    for item in parts:
        if not item:
            continue
        if "=" not in item:
            raise SpecError(f"{quoted}: parameter {excerpt(item)} is not key=value")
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
    ``[]`` or ``{}`` belongs to a value.

    Raises
    ------
    SpecError
        Unbalanced brackets.
    """
    out, depth, cur = [], 0, []
    for ch in text:
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
            if depth < 0:
                raise SpecError(f"{excerpt(text)}: '{ch}' without its opening bracket")
        if ch == "," and depth == 0:
            out.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    if depth:
        raise SpecError(f"{excerpt(text)}: unclosed bracket")
    out.append("".join(cur))
    return [s.strip() for s in out if s.strip()]


def spec_overrides(params: dict[str, Any], prefix: str = "denoiser.params") -> list[str]:
    """The ``--set`` items (``prefix.key=value``) that give a scenario the spec's parameters.

    Each key is set on its own, so the scenario's other denoiser parameters stay unless the
    caller resets them (``denoiser.params={}``).
    """
    return [f"{prefix}.{k}={dump_value(v)}" for k, v in params.items()]
