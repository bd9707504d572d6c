"""Generate ``docs/scenario-reference.md`` from the scenario schema and the denoiser registry.

The reference is made from the code, never written by hand: every key of
:class:`sim.core.scenario.Scenario` and of the models nested in it, with its dotted path, type,
default, constraints and description (the pydantic ``Field``), then every built-in denoiser
of :data:`filters.registry.REGISTRY` with its ``Params`` (not the installed plug-ins).
``tests/e2e/test_docs.py`` holds the
committed file equal to :func:`generate`, so it cannot go stale.

Paths use the ``--set`` syntax: ``a.b.c``; ``<i>`` stands for a list index
(``disturbance.base_rate.sines.<i>.axis``), ``<axis>`` for a key of a mapping whose keys
are axis names (``gimbal.friction.<axis>.coulomb_nm``), and a discriminated union
(``gyro.noise``, chosen by ``model: ieee | ar``) gets one section per variant.

Usage::

    python -m sim.tools.docgen            # (re)write docs/scenario-reference.md
    python -m sim.tools.docgen --check    # exit 1 if the committed file is stale
"""

from __future__ import annotations

import argparse
import re
import sys
import types
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from annotated_types import Ge, Gt, Le, Lt, MaxLen, MinLen
from pydantic import BaseModel
from pydantic.fields import FieldInfo

__all__ = ["FieldDoc", "Section", "sections", "iter_fields", "generate", "main", "DEFAULT_OUT"]

#: Where the reference is written (relative to the project root).
DEFAULT_OUT = Path(__file__).resolve().parents[2] / "docs" / "scenario-reference.md"

_AXIS_NAMES = {"azimuth", "elevation", "roll", "pitch", "yaw", "x", "y", "z"}


@dataclass(frozen=True)
class FieldDoc:
    """One key of the reference: its dotted path and the pydantic field behind it."""

    path: str
    name: str
    model: type[BaseModel]
    info: FieldInfo


@dataclass(frozen=True)
class Section:
    """One model at one (possibly placeholder) path: a table of the reference."""

    path: str  # "" for the top level
    model: type[BaseModel]
    variant: str | None = None  # "model: ieee" for a member of a discriminated union
    also: tuple[str, ...] = ()  # the concrete paths a placeholder stands for

    def fields(self) -> list[FieldDoc]:
        """The model's keys with their full dotted paths."""
        pre = f"{self.path}." if self.path else ""
        return [FieldDoc(pre + name, name, self.model, info) for name, info in self.model.model_fields.items()]


# ------------------------------------------------------------------------ annotations
def _is_model(t: Any) -> bool:
    return isinstance(t, type) and issubclass(t, BaseModel)


def _strip_annotated(t: Any) -> tuple[Any, list[Any]]:
    """``Annotated[X, FieldInfo(...)]`` -> ``(X, constraints)``."""
    meta: list[Any] = []
    while get_origin(t) is Annotated:
        base, *extra = get_args(t)
        for e in extra:
            meta.extend(getattr(e, "metadata", [e]))
        t = base
    return t, meta


def _union_args(t: Any) -> tuple[Any, ...] | None:
    if get_origin(t) in (Union, types.UnionType):
        return get_args(t)
    return None


def _tags(model: type[BaseModel], discriminator: str) -> tuple[Any, ...]:
    fld = model.model_fields.get(discriminator)
    return get_args(fld.annotation) if fld is not None else ()


def _num(x: Any) -> str:
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def _constraints(meta: list[Any], base: Any = None) -> list[str]:
    lo = next((m.min_length for m in meta if isinstance(m, MinLen)), None)
    hi = next((m.max_length for m in meta if isinstance(m, MaxLen)), None)
    out = []
    if lo is not None and lo == hi:
        out.append(f"exactly {lo} items")
        meta = [m for m in meta if not isinstance(m, (MinLen, MaxLen))]
    for m in meta:
        if isinstance(m, Gt):
            out.append(f"> {_num(m.gt)}")
        elif isinstance(m, Ge):
            out.append(f">= {_num(m.ge)}")
        elif isinstance(m, Lt):
            out.append(f"< {_num(m.lt)}")
        elif isinstance(m, Le):
            out.append(f"<= {_num(m.le)}")
        elif isinstance(m, MinLen) and base is str:
            out.append("non-empty" if m.min_length == 1 else f"at least {m.min_length} characters")
        elif isinstance(m, MinLen):
            out.append(f"at least {m.min_length} item{'s' if m.min_length != 1 else ''}")
        elif isinstance(m, MaxLen):
            out.append(f"at most {m.max_length} items")
    return out


def _type(t: Any, path: str = "") -> str:
    """Readable type of an annotation, with the constraints of container items inlined."""
    t, meta = _strip_annotated(t)
    inline = " ".join(_constraints(meta, t))
    base = _type_base(t, path)
    return f"{base} {inline}" if inline else base


def _type_base(t: Any, path: str) -> str:
    if t is Any:
        return "any"
    if t is type(None):
        return "null"
    if t in (float, int, bool, str):
        return t.__name__
    if get_origin(t) is Literal:
        return " or ".join(f"`{a}`" for a in get_args(t))
    if _is_model(t):
        return f"section (`{path}`)" if path else "section"
    args = _union_args(t)
    if args is not None:
        some = " or ".join(_type(a, path) for a in args if a is not type(None))
        return f"{some}, or null" if type(None) in args else some
    origin = get_origin(t)
    if origin is tuple:
        items = get_args(t)
        if len(items) == 2 and items[1] is Ellipsis:
            return f"list of {_type(items[0])}"
        return "[" + ", ".join(_type(a) for a in items) + "]"
    if origin is list:
        (item,) = get_args(t)
        return f"list of {_type(item, f'{path}.<i>' if path else '')}"
    if origin is dict:
        k, v = get_args(t)
        return f"mapping {_type(k)} -> {_type(v, _dict_path(path, k) if path else '')}"
    return getattr(t, "__name__", str(t))


def _dict_path(path: str, key_type: Any) -> str:
    keys = get_args(_strip_annotated(key_type)[0]) if get_origin(_strip_annotated(key_type)[0]) is Literal else ()
    name = "axis" if keys and set(keys) <= _AXIS_NAMES else "key"
    return f"{path}.<{name}>"


def _nested(t: Any, path: str) -> Iterator[tuple[str, type[BaseModel], str | None]]:
    """The models inside an annotation, with the path (placeholders) each one lives at."""
    t, _ = _strip_annotated(t)
    if _is_model(t):
        yield path, t, None
        return
    args = _union_args(t)
    if args is not None:
        for a in args:
            yield from _nested(a, path)
        return
    origin = get_origin(t)
    if origin is list:
        yield from _nested(get_args(t)[0], f"{path}.<i>")
    elif origin is dict:
        k, v = get_args(t)
        yield from _nested(v, _dict_path(path, k))
    elif origin is tuple:
        for a in get_args(t):
            if a is not Ellipsis:
                yield from _nested(a, path)


# --------------------------------------------------------------------------- sections
def sections(root: type[BaseModel] | None = None) -> list[Section]:
    """Every model of the schema, depth first, at its dotted path.

    A model used at several paths that differ in one segment only (``motor.azimuth`` and
    ``motor.elevation``) is one section at a placeholder path (``motor.<axis>``).
    """
    if root is None:
        from sim.core.scenario import Scenario

        root = Scenario
    found: list[tuple[str, type[BaseModel], str | None]] = []

    def walk(path: str, model: type[BaseModel], variant: str | None) -> None:
        found.append((path, model, variant))
        for name, info in model.model_fields.items():
            sub = f"{path}.{name}" if path else name
            disc = info.discriminator if isinstance(info.discriminator, str) else None
            for p, m, _ in _nested(info.annotation, sub):
                tag = None
                if disc is not None:
                    tags = _tags(m, disc)
                    tag = f"{disc}: {' | '.join(map(str, tags))}" if tags else None
                walk(p, m, tag)

    walk("", root, None)
    # merge a model met at sibling paths into one placeholder section
    by_model: dict[tuple[type, str | None], list[str]] = {}
    for path, model, variant in found:
        by_model.setdefault((model, variant), []).append(path)
    out: list[Section] = []
    done: set[tuple[type, str | None]] = set()
    for path, model, variant in found:
        key = (model, variant)
        paths = by_model[key]
        if len(paths) == 1:
            out.append(Section(path, model, variant))
            continue
        merged = _merge_paths(paths)
        if merged is None:
            out.append(Section(path, model, variant))
        elif key not in done:
            done.add(key)
            out.append(Section(merged, model, variant, tuple(paths)))
    return out


def _merge_paths(paths: list[str]) -> str | None:
    parts = [p.split(".") for p in paths]
    if len({len(p) for p in parts}) != 1:
        return None
    diff = [i for i in range(len(parts[0])) if len({p[i] for p in parts}) > 1]
    if len(diff) != 1:
        return None
    i = diff[0]
    values = {p[i] for p in parts}
    merged = list(parts[0])
    merged[i] = "<axis>" if values <= _AXIS_NAMES else "<key>"
    return ".".join(merged)


def _denoiser_params() -> list[tuple[str, type, type[BaseModel]]]:
    from filters.registry import REGISTRY

    builtins = REGISTRY.builtins  # not the installed plug-ins: the reference is the same everywhere
    return [(name, builtins[name], builtins[name].Params) for name in sorted(builtins)]


def iter_fields() -> Iterator[FieldDoc]:
    """Every documented key: the scenario schema's, then each denoiser's ``Params``."""
    for sec in sections():
        yield from sec.fields()
    for name, _, params in _denoiser_params():
        for fd in Section("denoiser.params", params).fields():
            yield FieldDoc(fd.path, fd.name, params, fd.info)
        del name


# ---------------------------------------------------------------------------- render
def _text(s: str | None) -> str:
    """One line of Markdown: whitespace collapsed, RST literals as code, pipes escaped."""
    s = " ".join((s or "").split()).replace("``", "`")
    s = re.sub(r":[a-z]+:`~?([^`]+)`", r"`\1`", s)  # Sphinx roles -> code
    return s.replace("|", "\\|")


def _summary(cls: type) -> str:
    doc = (cls.__doc__ or "").strip()
    return _text(doc.split("\n\n")[0]) if doc else ""


def _flow(v: Any) -> str:
    """A value in YAML flow style, as it would be written in a scenario."""
    if isinstance(v, BaseModel):
        v = v.model_dump()
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_flow(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_flow(x) for x in v) + "]"
    if isinstance(v, str):
        return repr(v) if v == "" or re.search(r"[:#{}\[\],]|^\s|\s$", v) else v
    return str(v)


def _default(info: FieldInfo) -> str:
    if info.is_required():
        return "**required**"
    v = info.get_default(call_default_factory=True)
    if isinstance(v, BaseModel) and v == type(v)():
        return "its keys' defaults"
    return f"`{_flow(v)}`"


def _variants(t: Any, disc: str, path: str) -> str:
    """Type of a discriminated union: its variants by tag."""
    args = _union_args(t) or (t,)
    parts = []
    for a in args:
        m = _strip_annotated(a)[0]
        if _is_model(m):
            tags = " or ".join(f"`{tag}`" for tag in _tags(m, disc))
            parts.append(f"section `{path}` with `{disc}:` {tags} ({m.__name__})")
    out = "one of: " + "; ".join(parts)
    return out + "; or null" if type(None) in args else out


def _row(fd: FieldDoc) -> str:
    info = fd.info
    base, meta = _strip_annotated(info.annotation)
    if isinstance(info.discriminator, str):
        typ = _variants(base, info.discriminator, fd.path)
    else:
        typ = _type(base, fd.path)
    cons = _constraints(list(info.metadata) + meta, base)
    cells = [f"`{fd.path}`", _text(typ), _default(info), _text(", ".join(cons)) or "", _text(info.description)]
    return "| " + " | ".join(cells) + " |"


_HEAD = "| key | type | default | constraints | description |\n|---|---|---|---|---|"


def _section_md(sec: Section, level: int = 2) -> list[str]:
    title = f"`{sec.path}`" if sec.path else "Top level"
    if sec.variant:
        title += f" with `{sec.variant}`"
    lines = [f"{'#' * level} {title} ({sec.model.__name__})", ""]
    if summary := _summary(sec.model):
        lines += [summary, ""]
    if sec.also:
        lines += ["Stands for " + ", ".join(f"`{p}`" for p in sec.also) + ".", ""]
    flds = sec.fields()
    if flds:
        lines += [_HEAD, *(_row(fd) for fd in flds), ""]
    else:
        lines += ["No keys.", ""]
    return lines


def generate() -> str:
    """The text of ``docs/scenario-reference.md``."""
    from models.gyro import list_presets as gyro_presets
    from models.motor import list_motor_presets

    lines = [
        "<!-- Generated by `python -m sim.tools.docgen` from the pydantic schema (sim.core.scenario.Scenario)",
        "     and filters.registry.REGISTRY. Do not edit: tests/e2e/test_docs.py fails when it is stale. -->",
        "",
        "# Scenario reference",
        "",
        "A scenario is a YAML mapping of plain data, read by strict rules (models/base/yamlio.py):",
        "",
        "- a number is written in decimal: an integer `12`, `-3` (no leading zero: `012` is a",
        "  string) or a float `1.5`, `.5`, `5.`, `1e-3`, `2.5E+6`; a boolean is `true` or `false`",
        "  (lower case); `null`, `~` or an empty value is null. **Every other plain scalar is a",
        "  string**: `1:30`, `0x10`, `0o17`, `1_000`, `yes`, `on`, `True`, `.inf`, `.nan`,",
        "  `2024-01-01` are strings, and a string is refused where a number or a boolean belongs",
        '  (the schema never converts one: `"12"` is not a number, `true` is not a number);',
        "- a key given twice in one mapping is refused (with both line numbers), and so are YAML",
        "  tags (`!!python/...`, `!!binary`, `!!set`, `!!str`, `!foo`: quote a value to make it a",
        "  string) and merge keys (`<<`);",
        "- a file is at most 1 MB, a document at most 100,000 values counting every expansion of an",
        "  alias (`*name`, read as a copy of its anchor `&name`; an alias inside its own anchor is",
        "  refused), nested at most 64 lists and mappings deep.",
        "",
        "The same rules read gyro and motor presets, sweep files, `compare --configs` files, the",
        "values of `--set` and of a denoiser spec (`lowpass:cutoff_hz=80`). Every section refuses",
        "unknown keys, and every number must be sane: a float is finite and 0 or of magnitude 1e-12",
        "to 1e12, an integer at most 1e12 in magnitude (`models.base.schema.MIN_MAGNITUDE`,",
        "`MAX_MAGNITUDE`; the shipped values span 1e-5 to 5e3), wherever it is: a tuple or list",
        "element, a value of a mapping (`denoiser.params`, `blocks`), a plug-in's parameters with",
        "their defaults, a value of the profile CSV (magnitude), a float option of the command line",
        "(`--sample-hz`); the refusal names the element (`gimbal.imbalance_m.1`). That is on top of",
        "each key's own constraints. Every frequency is at most the Nyquist frequency of the rate",
        "that samples it and must complete at least 1e-6 cycles in `duration_s`",
        "(`sim.core.scenario_checks`). Units are in the key names (`_hz`, `_s`,",
        "`_dps`, `_nm`, ...); SI inside. Rates must be integer divisors of `physics_hz` (checked",
        "when the scenario is loaded). Any key can be overridden on the command line with",
        "`--set KEY=VALUE`, the value read by the same rules (`--set gyro.bias_dps=[0.1,0]`,",
        "`--set disturbance.base_rate.sines.0.amplitude_dps=3`).",
        "",
        "Paths: `<i>` is a list index (0-based), `<axis>` a key of a mapping by axis name, or one of",
        "sibling sections with the same keys. A section that is a choice of variants (`gyro.noise`)",
        "has one table per variant, chosen by its discriminator key (`model`).",
        "",
    ]
    for sec in sections():
        lines += _section_md(sec)
    lines += [
        "## Denoisers (`denoiser.name`)",
        "",
        "`denoiser.name` selects one of these (filters.registry.REGISTRY); `denoiser.params` takes",
        "that denoiser's own keys.  Installed plug-ins add their own names (docs/plugins.md).",
        "",
    ]
    for name, cls, params in _denoiser_params():
        kind = []
        kind.append("offline (never in the loop)" if getattr(cls, "offline", False) else "causal")
        if getattr(cls, "needs_input", False):
            kind.append("uses the motor drive as known input")
        from filters.base import LTIDenoiser

        if issubclass(cls, LTIDenoiser):
            kind.append("LTI (in the linear model of the loop)")
        lines += [f"### `{name}` ({cls.__name__})", ""]
        if summary := _summary(cls):
            lines += [summary, ""]
        lines += [f"Kind: {', '.join(kind)}.", ""]
        flds = [FieldDoc(fd.path, fd.name, params, fd.info) for fd in Section("denoiser.params", params).fields()]
        if flds:
            lines += [_HEAD, *(_row(fd) for fd in flds), ""]
        else:
            lines += ["No parameters.", ""]
    motors = list_motor_presets()
    lines += [
        "## Presets",
        "",
        "- `gyro.preset` (models/presets/gyros/): " + ", ".join(f"`{p}`" for p in gyro_presets()) + ".",
        "- `motor.<axis>.preset` (models/presets/motors/): " + ", ".join(f"`{p}`" for p in motors) + ".",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Write (or ``--check``) the reference; return the exit code."""
    ap = argparse.ArgumentParser(prog="python -m sim.tools.docgen", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output file (default: %(default)s)")
    ap.add_argument("--check", action="store_true", help="exit 1 if the file differs from the generated text")
    args = ap.parse_args(argv)
    text = generate()
    if args.check:
        ok = args.out.is_file() and args.out.read_text() == text
        print(f"{args.out}: {'up to date' if ok else 'STALE: run python -m sim.tools.docgen'}")
        return 0 if ok else 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
