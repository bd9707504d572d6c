"""Strict YAML: the one reader of every YAML file and value losim takes.

Scenarios, gyro and motor presets, sweep files, ``compare --configs`` files, ``--set`` values
and the values of a denoiser spec (``lowpass:cutoff_hz=80``) are all read by
:func:`load_yaml` / :func:`read_yaml`, which accept plain data only and refuse, as a
:class:`~models.base.errors.ScenarioError` naming the file and the dotted key:

* **Size.**  A file of more than :data:`MAX_BYTES` (1 MB) is refused before it is parsed.
  A document of more than :data:`MAX_NODES` (100,000) values *counting every alias
  expansion* is refused while it is parsed, so a "billion laughs" file of nested anchors
  costs a few milliseconds, not gigabytes.  Nesting deeper than :data:`MAX_DEPTH` (64)
  lists/mappings is refused (no ``RecursionError``).  An alias to the node that encloses it
  (a recursive structure) is refused; every other alias is read as a copy of its anchor.
* **Types** (the YAML 1.2 JSON schema, stricter than PyYAML's YAML 1.1 resolution):
  a plain scalar is a number only in decimal notation — an integer ``12``, ``-3``, ``+4``
  (no leading zeros: ``012`` is a string), a float ``1.5``, ``-0.25``, ``.5``, ``5.``,
  ``1e-3``, ``2.5E+6`` — and a float beyond the 64-bit range (``1e400``) is refused;
  ``true``/``false`` (lower case only) are booleans; ``null``, ``~`` and an empty value are
  null.  **Every other plain scalar is a string**: ``1:30``, ``0x10``, ``0o17``, ``1_000``,
  ``yes``, ``on``, ``True``, ``.inf``, ``.nan``, ``2024-01-01`` are strings, which the schema
  then refuses where a number or a boolean belongs.  Quoted and block scalars are strings.
* **Duplicate keys** are refused with both line numbers (YAML would keep the last).
* **Tags** (``!!python/object``, ``!!binary``, ``!!timestamp``, ``!!set``, ``!!str``, ``!foo``,
  even ``!``) are refused: quote a value to make it a string.  YAML merge keys (``<<``) are
  refused too.  A key must be a scalar.

Messages quote at most :data:`~models.base.errors.EXCERPT_CHARS` characters of the input.
:func:`dump_value` writes a Python value as one line that :func:`load_yaml` reads back as
the same value (``spec_overrides``' ``--set`` items); :func:`dump_yaml` writes a file.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any

import yaml
from yaml.events import (
    AliasEvent,
    MappingEndEvent,
    ScalarEvent,
    SequenceEndEvent,
    SequenceStartEvent,
    StreamEndEvent,
)

from models.base.errors import ScenarioError, excerpt

__all__ = [
    "MAX_BYTES",
    "MAX_NODES",
    "MAX_DEPTH",
    "load_yaml",
    "read_yaml",
    "read_yaml_cached",
    "dump_value",
    "dump_yaml",
    "is_file",
]

#: Largest YAML file read, bytes (a scenario is a few kB).
MAX_BYTES = 1_000_000
#: Most values (scalars, lists, mappings, keys included) in a document, aliases expanded.
MAX_NODES = 100_000
#: Deepest nesting of lists and mappings.
MAX_DEPTH = 64
#: Most digits of an integer.
MAX_INT_DIGITS = 100

_INT = re.compile(r"[-+]?(?:0|[1-9][0-9]*)\Z")
_FLOAT = re.compile(r"[-+]?(?:(?:0|[1-9][0-9]*)(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?\Z")
_NULL = ("null", "~", "")
_BOOL = {"true": True, "false": False}
_T = "tag:yaml.org,2002:"

try:  # libyaml's event parser (10x faster); the composition below is ours either way
    from yaml._yaml import CParser as _EventParser
except ImportError:  # pragma: no cover - PyYAML built without libyaml
    from yaml.parser import Parser
    from yaml.reader import Reader
    from yaml.scanner import Scanner

    class _EventParser(Reader, Scanner, Parser):  # type: ignore[no-redef]
        def __init__(self, stream: str) -> None:
            Reader.__init__(self, stream)
            Scanner.__init__(self)
            Parser.__init__(self)


def scalar_tag(value: str, plain: bool) -> str:
    """The tag a scalar resolves to under the strict rules (``int``, ``float``, ``bool``,
    ``null`` or ``str``, as ``tag:yaml.org,2002:...``)."""
    if not plain:
        return _T + "str"
    if value in _NULL:
        return _T + "null"
    if value in _BOOL:
        return _T + "bool"
    if _INT.match(value):
        return _T + "int"
    if _FLOAT.match(value):
        return _T + "float"
    return _T + "str"


def _tag_name(tag: str) -> str:
    return "!!" + tag[len(_T) :] if tag.startswith(_T) else tag


class _Builder:
    """Python values straight from the parser's events, every rule above checked on the way."""

    def __init__(self, text: str, file: str | Path | None, key: str) -> None:
        self.text = text
        self.events = _EventParser(text)
        self.file = file
        self.prefix = [key] if key else []
        self.nodes = 0
        self.anchors: dict[str, tuple[Any, int] | None] = {}  # None: still open

    def fail(self, path: list[str], message: str, mark: Any = None) -> ScenarioError:
        where = f" (at {_where(self.text, mark)})" if mark is not None else ""
        return ScenarioError(self.file, ".".join(self.prefix + path), message + where)

    def document(self) -> Any:
        ev = self.events
        ev.get_event()  # stream start
        if ev.check_event(StreamEndEvent):
            return None
        ev.get_event()  # document start
        value = self.value([], 0)
        ev.get_event()  # document end
        if not ev.check_event(StreamEndEvent):
            mark = ev.peek_event().start_mark
            raise self.fail([], "more than one YAML document (a second '---')", mark)
        return value

    def count(self, n: int, path: list[str], mark: Any) -> None:
        self.nodes += n
        if self.nodes > MAX_NODES:
            raise self.fail(
                path,
                f"more than {MAX_NODES:,} values once its aliases are expanded "
                f"(losim reads at most {MAX_NODES:,}: an input is plain data of a few kB)",
                mark,
            )

    def value(self, path: list[str], depth: int) -> Any:
        ev = self.events.get_event()
        mark = ev.start_mark
        if isinstance(ev, AliasEvent):
            return self.alias(ev, path)
        if ev.tag is not None:
            raise self.fail(
                path,
                f"YAML tag not allowed (only plain data is accepted; quote a value to make it a "
                f"string): {excerpt(_tag_name(ev.tag))[1:-1]}",
                mark,
            )
        anchor = ev.anchor
        if anchor is not None:
            if anchor in self.anchors:
                raise self.fail(path, f"anchor &{excerpt(anchor)[1:-1]} is defined twice", mark)
            self.anchors[anchor] = None
        start = self.nodes
        self.count(1, path, mark)
        if isinstance(ev, ScalarEvent):
            out = self.scalar(ev, path)
        else:
            if depth >= MAX_DEPTH:
                raise self.fail(path, f"nested deeper than {MAX_DEPTH} lists and mappings", mark)
            out = self.sequence(path, depth) if isinstance(ev, SequenceStartEvent) else self.mapping(path, depth)
        if anchor is not None:
            self.anchors[anchor] = (out, self.nodes - start)
        return out

    def alias(self, ev: AliasEvent, path: list[str]) -> Any:
        name = excerpt(ev.anchor)[1:-1]
        if ev.anchor not in self.anchors:
            raise self.fail(path, f"alias *{name} names no anchor before it", ev.start_mark)
        entry = self.anchors[ev.anchor]
        if entry is None:
            raise self.fail(path, f"alias *{name} is inside its own anchor (a recursive structure)", ev.start_mark)
        value, size = entry
        self.count(size, path, ev.start_mark)  # before copying: the budget bounds the copy
        return copy.deepcopy(value)

    def scalar(self, ev: ScalarEvent, path: list[str]) -> Any:
        text = ev.value
        tag = scalar_tag(text, bool(ev.implicit[0]))[len(_T) :]
        if tag == "str":
            return text
        if tag == "null":
            return None
        if tag == "bool":
            return _BOOL[text]
        if tag == "int":
            if len(text.lstrip("+-")) > MAX_INT_DIGITS:
                raise self.fail(path, f"an integer of more than {MAX_INT_DIGITS} digits", ev.start_mark)
            return int(text)
        number = float(text)
        if not math.isfinite(number):
            raise self.fail(path, f"{excerpt(text)} is beyond the range of a float (about 1.8e308)", ev.start_mark)
        return number

    def sequence(self, path: list[str], depth: int) -> list:
        out = []
        while not self.events.check_event(SequenceEndEvent):
            out.append(self.value(path + [str(len(out))], depth + 1))
        self.events.get_event()
        return out

    def mapping(self, path: list[str], depth: int) -> dict:
        out: dict = {}
        lines: dict = {}
        while not self.events.check_event(MappingEndEvent):
            kev = self.events.peek_event()
            key = self.value(path + ["<key>"], depth + 1)
            if isinstance(key, (list, dict)):
                raise self.fail(path, "a mapping key must be a scalar (a name or a number)", kev.start_mark)
            label = path + [str(key)]
            if key == "<<" and isinstance(kev, ScalarEvent) and kev.implicit[0]:
                raise self.fail(label, "YAML merge keys (<<) are not supported: write the keys out", kev.start_mark)
            if key in lines:
                one, two = lines[key], kev.start_mark
                at = (
                    _where(self.text, one).split("column")[0] + f"columns {one.column + 1} and {two.column + 1}"
                    if one.line == two.line
                    else f"lines {one.line + 1} and {two.line + 1}"
                )
                raise self.fail(label, f"duplicate key ({at}; YAML would keep the last)")
            lines[key] = kev.start_mark
            out[key] = self.value(label, depth + 1)
        self.events.get_event()
        return out


def load_yaml(text: str | bytes, file: str | Path | None = None, key: str = "") -> Any:
    """Parse one YAML document under the strict rules of this module.

    Parameters
    ----------
    text
        The YAML text (bytes are decoded as UTF-8); at most :data:`MAX_BYTES`.
    file
        The file it comes from, named in the error.
    key
        The dotted key the text is the value of (a ``--set`` value), prefixed to the keys
        named in the error.

    Returns
    -------
    Any
        Plain data: dict, list, str, int, float, bool, None (``None`` for an empty document).

    Raises
    ------
    ScenarioError
        Malformed YAML (with line and column), or any input the rules above refuse.
    """
    if isinstance(text, bytes):
        if len(text) > MAX_BYTES:
            raise _too_big(file, key, len(text))
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ScenarioError(file, key, f"not UTF-8 text (byte {exc.start})") from None
    if len(text) > MAX_BYTES or len(text.encode("utf-8", "surrogatepass")) > MAX_BYTES:
        raise _too_big(file, key, len(text.encode("utf-8", "surrogatepass")))
    builder = _Builder(text, file, key)
    try:
        return builder.document()
    except yaml.YAMLError as exc:
        raise ScenarioError(file, key, _malformed(exc, text)) from None


def is_file(path: str | Path) -> bool:
    """``Path.is_file`` that is false, not an ``OSError``, for a name the system refuses
    (too long, a NUL byte)."""
    try:
        return Path(path).is_file()
    except (OSError, ValueError):
        return False


def read_yaml(path: str | Path, key: str = "") -> Any:
    """Read a YAML file with :func:`load_yaml`, refusing one larger than :data:`MAX_BYTES`
    before reading it whole; an unreadable file is a :class:`ScenarioError` too."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            data = f.read(MAX_BYTES + 1)
    except (OSError, ValueError) as exc:
        raise ScenarioError(path, key, f"cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_BYTES:
        raise _too_big(path, key, None)
    return load_yaml(data, path, key)


#: Parsed files of :func:`read_yaml_cached`, by path: (stat signature, data).
_CACHE: dict[str, tuple[tuple[int, int, int, int], Any]] = {}


def read_yaml_cached(path: str | Path, key: str = "") -> Any:
    """:func:`read_yaml` of a file read again and again (the gyro and motor presets, once per
    validation of each point of a sweep): the parsed data is kept while the file's
    ``(device, inode, size, mtime_ns)`` stay the same (an edited preset is read anew).  The
    data returned is the cached object itself, shared by every caller: read it, never change
    it (copy what is to be changed)."""
    path = Path(path)
    try:
        st = path.stat()
    except (OSError, ValueError):
        return read_yaml(path, key)  # the same error as an uncached read
    sig = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
    hit = _CACHE.get(str(path))
    if hit is None or hit[0] != sig:
        hit = _CACHE[str(path)] = (sig, read_yaml(path, key))
    return hit[1]


def _too_big(file: str | Path | None, key: str, size: int | None) -> ScenarioError:
    got = f" ({size:,} bytes)" if size is not None else ""
    return ScenarioError(file, key, f"larger than {MAX_BYTES:,} bytes{got}: losim reads YAML of at most 1 MB")


def _where(text: str, mark: Any) -> str:
    """``line L, column C`` of a mark; for one-line text (a ``--set`` value) ``column C`` or
    ``the end``."""
    if "\n" in text.rstrip("\n"):
        return f"line {mark.line + 1}, column {mark.column + 1}"
    return "the end" if mark.line > 0 or mark.column >= len(text) else f"column {mark.column + 1}"


def _malformed(exc: yaml.YAMLError, text: str) -> str:
    mark = getattr(exc, "problem_mark", None)
    where = f" at {_where(text, mark)}" if mark is not None else ""
    problem = getattr(exc, "problem", None) or (str(exc).splitlines() or ["?"])[0]
    return f"malformed YAML{where}: {excerpt(str(problem))[1:-1]}"


class _Dumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` that quotes exactly the strings :func:`load_yaml` would not read
    back as strings (``'1e3'``, ``'true'``) and no others (``0x10``, ``yes`` stay plain)."""

    def resolve(self, kind: Any, value: Any, implicit: Any) -> str:
        if kind is yaml.ScalarNode:
            return scalar_tag(value, bool(implicit[0]))
        return super().resolve(kind, value, implicit)


def dump_value(value: Any) -> str:
    """``value`` as one line of YAML that :func:`load_yaml` reads back as ``value``."""
    text = yaml.dump(value, Dumper=_Dumper, default_flow_style=True, width=2**31 - 1, allow_unicode=True)
    return text.removesuffix("\n...\n").strip()


def dump_yaml(data: Any) -> str:
    """``data`` as a block-style YAML document that :func:`load_yaml` reads back as ``data``."""
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, width=100, allow_unicode=True)
