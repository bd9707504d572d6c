"""YAML text for the fuzz tests: documents that a parser, not only a schema, has to judge.

A document is a tree of :class:`YMap` (ordered pairs, so a key may appear twice), lists
and scalars, plus three kinds of node that only YAML text can carry: :class:`Raw` (a
fragment written verbatim: a tag, a YAML 1.1 coercion bait, an alias bomb), :class:`Alias`
(``*name``) and :class:`Anchored` (``&name node``).  :func:`emit` writes it in block style
(flow style inside lists and for :class:`Raw` neighbours); :func:`mutate` and the
operations below edit a tree by path.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import yaml

Path_ = tuple[int, ...]  # a path: the position of each step (a pair of a YMap, an item of a list)


@dataclass
class YMap:
    """A mapping as ordered (key, value) pairs: duplicate keys can be written."""

    pairs: list[tuple[Any, Any]] = field(default_factory=list)


@dataclass(frozen=True)
class Raw:
    """A YAML fragment written as it is (one line, valid in flow context)."""

    text: str


@dataclass(frozen=True)
class Alias:
    """``*name``."""

    name: str


@dataclass
class Anchored:
    """``&name node``."""

    name: str
    node: Any


def from_python(obj: Any) -> Any:
    """A parsed YAML document (dicts, lists, scalars) as a tree of this module."""
    if isinstance(obj, dict):
        return YMap([(k, from_python(v)) for k, v in obj.items()])
    if isinstance(obj, list):
        return [from_python(v) for v in obj]
    return obj


def scalar_text(v: Any) -> str:
    """A Python scalar as YAML flow text (quoted when it must be)."""
    s = yaml.safe_dump([v], default_flow_style=True, allow_unicode=True, width=2**31 - 1)
    return s.strip()[1:-1]


def flow(node: Any) -> str:
    """``node`` in flow style."""
    if isinstance(node, Raw):
        return node.text
    if isinstance(node, Alias):
        return f"*{node.name}"
    if isinstance(node, Anchored):
        return f"&{node.name} {flow(node.node)}"
    if isinstance(node, YMap):
        return "{" + ", ".join(f"{flow(k)}: {flow(v)}" for k, v in node.pairs) + "}"
    if isinstance(node, (list, tuple)):
        return "[" + ", ".join(flow(v) for v in node) + "]"
    if isinstance(node, dict):
        return flow(from_python(node))
    return scalar_text(node)


def _block(node: YMap, indent: int) -> list[str]:
    pad = " " * indent
    lines = []
    for k, v in node.pairs:
        prefix = ""
        if isinstance(v, Anchored) and isinstance(v.node, (YMap, list)) and v.node:
            prefix, v = f" &{v.name}", v.node
        key = flow(k)
        if isinstance(v, YMap) and v.pairs:
            lines.append(f"{pad}{key}:{prefix}")
            lines += _block(v, indent + 2)
        elif isinstance(v, list) and v:
            lines.append(f"{pad}{key}:{prefix}")
            lines += [f"{pad}  - {flow(item)}" for item in v]
        else:
            lines.append(f"{pad}{key}:{prefix} {flow(v)}")
    return lines


def emit(doc: Any) -> str:
    """The document as YAML text."""
    if isinstance(doc, YMap):
        return "\n".join(_block(doc, 0)) + "\n"
    return flow(doc) + "\n"


def bomb(levels: int, fanout: int) -> Raw:
    """A billion-laughs alias bomb in one flow node: ``fanout ** levels`` leaves once expanded."""
    parts = [f"&b0 [{', '.join(['lol'] * fanout)}]"]
    for i in range(1, levels):
        parts.append(f"&b{i} [{', '.join([f'*b{i - 1}'] * fanout)}]")
    return Raw("[" + ", ".join(parts) + "]")


# --- paths -------------------------------------------------------------------------------


def paths(node: Any, prefix: Path_ = ()) -> list[Path_]:
    """Every node below ``node`` (not ``node`` itself), in emission order."""
    out: list[Path_] = []
    if isinstance(node, Anchored):
        node = node.node
    if isinstance(node, YMap):
        for i, (_, v) in enumerate(node.pairs):
            out.append((*prefix, i))
            out += paths(v, (*prefix, i))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((*prefix, i))
            out += paths(v, (*prefix, i))
    return out


def _unwrap(node: Any) -> Any:
    return node.node if isinstance(node, Anchored) else node


def get(doc: Any, path: Path_) -> Any:
    node = doc
    for i in path:
        node = _unwrap(node)
        node = node.pairs[i][1] if isinstance(node, YMap) else node[i]
    return node


def parent_of(doc: Any, path: Path_) -> Any:
    return _unwrap(get(doc, path[:-1]))


def dotted(doc: Any, path: Path_) -> str:
    """The dotted key of a path (list items by index), for reports and --set keys."""
    keys, node = [], doc
    for i in path:
        node = _unwrap(node)
        if isinstance(node, YMap):
            k, node = node.pairs[i]
            keys.append(str(k))
        else:
            keys.append(str(i))
            node = node[i]
    return ".".join(keys)


def replace(doc: Any, path: Path_, value: Any) -> None:
    par = parent_of(doc, path)
    if isinstance(par, YMap):
        par.pairs[path[-1]] = (par.pairs[path[-1]][0], value)
    else:
        par[path[-1]] = value


def delete(doc: Any, path: Path_) -> None:
    par = parent_of(doc, path)
    if isinstance(par, YMap):
        del par.pairs[path[-1]]
    else:
        del par[path[-1]]


def duplicate_key(doc: Any, path: Path_, value: Any) -> None:
    """Write the key at ``path`` a second time (at the end of its mapping) with ``value``."""
    par = parent_of(doc, path)
    if isinstance(par, YMap):
        par.pairs.append((par.pairs[path[-1]][0], value))


def insert(doc: YMap, keys: list[str], value: Any) -> None:
    """Set the dotted ``keys`` to ``value``, creating the mappings (and list items) on the way."""
    node: Any = doc
    for n, k in enumerate(keys):
        last = n == len(keys) - 1
        node = _unwrap(node)
        if isinstance(node, list) and k.isdigit():
            i = int(k)
            if i >= len(node):
                node.append(value if last else YMap())
                i = len(node) - 1
            elif last:
                node[i] = value
            if not last and not isinstance(_unwrap(node[i]), (YMap, list)):
                node[i] = YMap()
            node = node[i]
            continue
        if not isinstance(node, YMap):
            return  # a scalar on the way: nothing to insert into
        hit = [j for j, (key, _) in enumerate(node.pairs) if key == k]
        if last:
            if hit:
                node.pairs[hit[0]] = (k, value)
            else:
                node.pairs.append((k, value))
            return
        if not hit:
            node.pairs.append((k, YMap()))
            hit = [len(node.pairs) - 1]
        child = node.pairs[hit[0]][1]
        if not isinstance(_unwrap(child), (YMap, list)):
            node.pairs[hit[0]] = (k, YMap())
        node = node.pairs[hit[0]][1]


def anchor_alias(doc: Any, first: Path_, later: Path_, name: str, merge: bool = False) -> None:
    """Anchor the node at ``first`` and refer to it at ``later`` (or merge it in with ``<<``)."""
    target = get(doc, first)
    if not isinstance(target, Anchored):
        replace(doc, first, Anchored(name, target))
    else:
        name = target.name
    if merge:
        par = _unwrap(get(doc, later))
        if isinstance(par, YMap):
            par.pairs.append((Raw("<<"), Alias(name)))
            return
    replace(doc, later, Alias(name))


def clone(doc: Any) -> Any:
    return copy.deepcopy(doc)
