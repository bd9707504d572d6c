"""The strict-YAML part of the contract: what a run must not have accepted.

Issue 9 asks for one strict loader (scenarios, presets, sweep files, configuration files,
``--set`` values): numbers only in decimal notation, booleans only ``true``/``false``,
every other plain scalar a string; duplicate keys refused; the schema's numbers and
booleans strict (no string ``"2"`` for a number, no ``yes`` for a boolean).  A fuzz case
cannot see what the loader built, but it can see the text it gave: when the command
succeeded although the text held a duplicate key, or a YAML 1.1 form (``0x10``, ``1:30``,
``yes``, a quoted number...) where the schema wants a number or a boolean, the input was
accepted where it had to be refused.  :func:`strict_violations` names those.

The keys that want a number or a boolean come from docs/scenario-reference.md (generated
from the schema; tests/e2e/test_docs.py keeps it current).
"""

from __future__ import annotations

import re
from functools import cache

import yaml

from tests.paths import ROOT

_DEC_INT = re.compile(r"[-+]?[0-9]+")
_DEC_FLOAT = re.compile(r"[-+]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][-+]?[0-9]+)?")
_FINITE_WORDS = {"null", "~", ""}


@cache
def typed_keys() -> list[tuple[re.Pattern, str]]:
    """``(pattern of a dotted key, "num" | "bool")`` for every scenario key that wants one."""
    out = []
    for line in (ROOT / "docs/scenario-reference.md").read_text().splitlines():
        m = re.match(r"\| `([a-z_<>.0-9]+)` \| ([^|]+) \|", line)
        if not m:
            continue
        key = re.escape(m.group(1)).replace(re.escape("<i>"), r"\d+").replace(re.escape("<axis>"), r"[^.]+")
        typ = m.group(2).strip()
        if typ.startswith(("float", "int")):
            out.append((re.compile(key), "num"))
        elif typ.startswith("bool"):
            out.append((re.compile(key), "bool"))
        elif typ.startswith(("[float", "list of float")):
            out.append((re.compile(key + r"\.\d+"), "num"))
        elif typ.startswith("list of [float"):
            out.append((re.compile(key + r"\.\d+\.\d+"), "num"))
        elif "-> float" in typ:
            out.append((re.compile(key + r"\.[^.]+"), "num"))
    return out


def kind_of(dotted: str) -> str | None:
    for pat, kind in typed_keys():
        if pat.fullmatch(dotted):
            return kind
    return None


def lax(node: yaml.ScalarNode, kind: str) -> str | None:
    """Why ``node`` is not a strict number (``kind`` "num") or boolean ("bool"), or None."""
    text = node.value
    what = "number" if kind == "num" else "boolean"
    if node.tag != "tag:yaml.org,2002:str" and (node.style or not node.tag.startswith("tag:yaml.org,2002:")):
        return None  # an explicit tag on a quoted scalar, or a local tag: not this rule's business
    if node.style:
        return f"the string {text!r} taken for a {what}"
    if kind == "num":
        if node.tag == "tag:yaml.org,2002:bool":
            return f"the boolean {text!r} taken for a number"
        if text.lower() in _FINITE_WORDS or _DEC_INT.fullmatch(text) or _DEC_FLOAT.fullmatch(text):
            return None
        if text.lower() in (".inf", "+.inf", "-.inf", ".nan"):
            return None  # refused as not finite: not this rule's business
        if node.tag in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float", "tag:yaml.org,2002:bool"):
            return f"YAML 1.1 form {text!r} taken for a number"
        return None  # a string: the schema refuses it unless it is lax
    if text in ("true", "false") or text.lower() in ("null", "~", ""):
        return None
    if node.tag in ("tag:yaml.org,2002:bool", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float"):
        return f"{text!r} taken for a boolean"
    return None


def _walk(node, path: str, seen: set[int], out: list[str]) -> None:
    if id(node) in seen:
        return
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        first: dict[str, int] = {}
        for k, v in node.value:
            if not isinstance(k, yaml.ScalarNode) or k.tag == "tag:yaml.org,2002:merge":
                continue
            line = k.start_mark.line + 1
            if k.value in first:
                out.append(f"duplicate key {path + '.' if path else ''}{k.value} (lines {first[k.value]} and {line})")
            first.setdefault(k.value, line)
            _walk(v, f"{path}.{k.value}" if path else k.value, seen, out)
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            _walk(v, f"{path}.{i}" if path else str(i), seen, out)
    elif isinstance(node, yaml.ScalarNode) and path:
        kind = kind_of(path)
        why = lax(node, kind) if kind else None
        if why:
            out.append(f"{path}: {why}")


def problems(text: str | bytes, prefix: str = "") -> list[str]:
    """Duplicate keys, and lax numbers or booleans at typed keys, in one YAML document
    (``prefix``: the dotted key the document sits at, for a ``--set`` value)."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except (yaml.YAMLError, ValueError, RecursionError):
        return []  # not YAML: the command must refuse it, and the contract checks that
    out: list[str] = []
    if node is not None:
        _walk(node, prefix, set(), out)
    return out


def set_problems(item: str) -> list[str]:
    """:func:`problems` of one ``--set KEY=VALUE``."""
    key, eq, value = item.partition("=")
    return problems(value, key.strip()) if eq else []


def strict_violations(code: int, scenario_text: bytes | None = None, sets: list[str] = ()) -> list[str]:
    """Rules of the strict loader broken by a command that exited ``code`` on these inputs."""
    if code != 0:
        return []
    found = problems(scenario_text) if scenario_text is not None else []
    for s in sets:
        found += set_problems(s)
    return [f"accepted: {p}" for p in found]
