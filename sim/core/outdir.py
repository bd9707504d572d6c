"""Where a command writes: the default output folder and the rules for ``--out``.

Default folder
--------------
With no ``--out``, a command writes ``out/<name>`` (``run``, ``sweep``),
``out/<name>-compare`` or ``out/<name>-analyze``, where ``<name>`` is the scenario's (or
sweep's) ``name`` made into one safe file name by :func:`safe_component`: only
``A-Z a-z 0-9 . _ -`` (anything else becomes ``_``), no leading ``.`` or ``-``, at most
:data:`NAME_LIMIT` characters; a name that had to be changed gets ``-`` and 8 hex digits of
its hash appended, so two different names never share a folder.  The default folder is
therefore always one folder directly under ``out/``.

Who wrote a folder
------------------
Every folder losim writes holds the marker file :data:`MARKER`; its ``command:`` line names
the command that wrote it (one of :data:`COMMANDS`) and, for a sweep, a ``name:`` line the
sweep's name (:func:`marker_text`, :func:`read_marker`).  A command replaces only a folder
that the same command wrote (``run`` a ``run`` folder, ``compare`` a ``compare`` folder...),
and a sweep's folder is only ever added to by the same sweep (its resume, ``--fresh``): a
``run`` of a scenario named like a sweep never deletes the sweep's store.  A marker without
a ``command:`` line (written before it had one) is read from the folder's summary file
(``points.jsonl`` a sweep, ``metrics.json`` a run, ...).

Which folder may be written (:func:`check_out_dir`, default or ``--out`` alike)
--------------------------------------------------------------------------------
losim replaces its output folder whole, so it refuses, before any work, a folder that:

* cannot be reached or created (:mod:`sim.core.outpath`): a loop of symbolic links, a
  symbolic link to nothing, a component that is a file, a name longer than the file system
  allows, a place where files cannot really be created (read-only, no permission,
  ``/proc``), tried by creating and removing a probe there;
* exists and is not a folder (a file, a device...), or is a mount point (it cannot be
  renamed);
* is ``/``, the current folder or one of its parents;
* exists, is not empty and has no marker file :data:`MARKER`: a folder losim did not write
  is never replaced nor added to;
* was written by another command (see above);
* is inside another folder losim wrote (which its command would replace, or a sweep's);
* holds one of the command's input files (the scenario, a CSV, a file the scenario loads
  such as ``gimbal.model_file``), which the replacement would delete.

The refusal is a :class:`~models.base.errors.ScenarioError` naming the folder (one line,
exit code 2 at the command line).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from models.base.errors import ScenarioError
from models.base.filename import file_name
from sim.core.outpath import PROBE_TAG, path_problem, probe_writable

__all__ = [
    "COMMANDS",
    "MARKER",
    "NAME_LIMIT",
    "OUT_ROOT",
    "Writer",
    "check_out_dir",
    "check_replaceable",
    "default_out",
    "enclosing_output",
    "encloses_here",
    "ensure_output_dir",
    "existing_ancestor",
    "marker_text",
    "read_marker",
    "resolve_out",
    "safe_component",
]

#: File written into every output folder: "losim wrote this folder, this command may replace it".
MARKER = ".losim-output"
#: The commands that write an output folder (the ``command:`` line of the marker).
COMMANDS = ("run", "compare", "analyze", "sweep", "fit-gyro", "denoise")
#: Root of the default output folders (relative to the current folder).
OUT_ROOT = Path("out")
#: Longest default folder name.
NAME_LIMIT = 80
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
MARKER_TEXT = (
    "This folder was written by losim. The command named below replaces it as a whole when it\n"
    "writes here again (a sweep adds to it); other commands refuse it (see docs/errors.md,\n"
    "'What each command leaves on disk').\n"
)
#: A folder without a ``command:`` line in its marker: its command, from its summary file.
_LEGACY = (
    (("points.jsonl", "points.csv"), "sweep"),
    (("metrics.json",), "run"),
    (("compare.csv",), "compare"),
    (("analyze.json",), "analyze"),
    (("denoise.json",), "denoise"),
)
_MARKER_BYTES = 65536
#: Tag of the hidden temporary entries beside an output folder (``sim.core.atomic``).
TMP_TAG = ".losim-tmp."


def safe_component(name: str, limit: int = NAME_LIMIT) -> str:
    """``name`` as one safe file name (see the module docstring); never empty, never
    ``.``/``..``, never hidden, at most ``limit`` characters, different names never equal
    (:func:`models.base.filename.file_name`)."""
    return file_name(str(name), limit, _UNSAFE)


def default_out(name: str, suffix: str = "") -> Path:
    """``out/<safe name + suffix>``: the default output folder of a command."""
    return OUT_ROOT / safe_component(f"{name}{suffix}")


def existing_ancestor(path: str | Path) -> Path:
    """``path`` itself if it exists, else its nearest existing ancestor (absolute): the
    folder a new output would be created in.  ``os.path.exists`` is False for a name too
    long for the file system too."""
    anc = Path(path).absolute()
    while not os.path.exists(anc) and anc != anc.parent:
        anc = anc.parent
    return anc


# ----------------------------------------------------------------------------- the marker
@dataclass(frozen=True)
class Writer:
    """Who wrote an output folder, from its marker (:func:`read_marker`).

    ``command`` is one of :data:`COMMANDS`; ``""`` for a folder holding nothing but the
    marker (any command may replace it), ``"?"`` for a marker that does not say and a
    folder whose summary file does not tell either.  ``name`` is a sweep's name (None when
    unknown); ``legacy`` is True for a marker without a ``command:`` line.
    """

    command: str
    name: str | None = None
    legacy: bool = False

    def describe(self) -> str:
        """``losim sweep (sweep 'x')``, ``losim run``, ``an older losim``, ``losim (a folder
        holding nothing but its marker)``."""
        if self.command == "?":
            return "an older losim (its marker does not say which command)"
        if not self.command:
            return "losim (a folder holding nothing but its marker)"
        return f"losim {self.command}" + (f" (sweep '{self.name}')" if self.name is not None else "")


def marker_text(command: str, name: str | None = None) -> str:
    """The content of :data:`MARKER` for a folder written by ``command`` (a sweep: ``name``)."""
    if command not in COMMANDS:
        raise ValueError(f"not a command that writes a folder: {command!r}")
    return MARKER_TEXT + f"command: {command}\n" + (f"name: {json.dumps(name)}\n" if name is not None else "")


def _infer(folder: Path) -> str:
    names = {n for n in os.listdir(folder) if n != MARKER}
    if not names:
        return ""
    for files, command in _LEGACY:
        if names.intersection(files):
            return command
    if any(n.endswith("_fit.json") for n in names):
        return "fit-gyro"
    return "?"


def read_marker(folder: str | Path) -> Writer | None:
    """Who wrote ``folder`` (:class:`Writer`), or None when it has no marker file."""
    m = Path(folder) / MARKER
    if not m.is_file():
        return None
    try:
        with open(m, "rb") as fh:
            text = fh.read(_MARKER_BYTES).decode("utf-8", "replace")
    except OSError:
        return Writer("?")
    fields = {}
    for line in text.splitlines():
        k, sep, v = line.partition(":")
        if sep and k.strip() in ("command", "name"):
            fields.setdefault(k.strip(), v.strip())
    if "command" not in fields:
        try:
            return Writer(_infer(Path(folder)), legacy=True)
        except OSError:
            return Writer("?", legacy=True)
    name = None
    if "name" in fields:
        try:
            name = json.loads(fields["name"])
        except ValueError:
            name = fields["name"]
        name = name if isinstance(name, str) else str(name)
    return Writer(fields["command"], name)


def _write_marker(folder: Path, command: str, name: str | None) -> None:
    tmp = folder / f"{MARKER}.{os.getpid()}.tmp"
    tmp.write_text(marker_text(command, name), encoding="utf-8")
    os.replace(tmp, folder / MARKER)


# ----------------------------------------------------------------------------- the rules
def resolve_out(
    out: str | Path | None,
    inputs: Iterable[str | Path | tuple[str, str | Path]],
    name: Callable[[], str],
    suffix: str = "",
    *,
    command: str,
    writer_name: str | None = None,
    keep: bool = False,
) -> Path:
    """The output folder of ``command``, checked (:func:`check_out_dir`) before any work:
    ``out`` (``--out``) if given, else :func:`default_out` of ``name()`` (the scenario's
    name, only read when needed) and ``suffix``.  A refusal names ``--out``, or no key for
    the default folder."""
    inputs = list(inputs)
    kw = {"command": command, "name": writer_name, "keep": keep}
    if out is not None:
        check_out_dir(out, inputs, **kw)
        return Path(out)
    dest = default_out(name(), suffix)
    check_out_dir(dest, inputs, key="", **kw)
    return dest


def _refusal(shown: str | Path, key: str, command: str, name: str | None, w: Writer) -> ScenarioError:
    fix = "choose another --out, or delete that folder first"
    if w.command == "sweep":
        whose = f"sweep '{w.name}'" if w.name is not None else "a sweep"
        this = f" (this is sweep '{name}')" if command == "sweep" else ""
        return ScenarioError(
            shown,
            key,
            f"holds the results of {whose} (written by losim sweep: its store and report), which only "
            f"that sweep adds to{this}: {fix}",
        )
    return ScenarioError(
        shown,
        key,
        f"was written by {w.describe()}; losim {command} {'adds to' if command == 'sweep' else 'replaces'} "
        f"only a folder that losim {command} wrote: {fix}",
    )


def encloses_here(out: str | Path) -> str | None:
    """What ``out`` is if it is the current folder or one of its parents (``/`` included),
    which no command may write whatever they hold (the output folder is replaced whole);
    None otherwise.  The rule of :func:`check_replaceable` and of ``--out``
    (``sim.cli_options.out_dir``)."""
    p = Path(os.path.realpath(out))  # never raises (a loop of links: refused by the folder checks)
    cwd = Path(os.path.realpath(os.getcwd()))
    if p == cwd or p in cwd.parents:
        return "the root folder" if p == Path(p.anchor) else "the current folder or one of its parents"
    return None


def check_replaceable(out: str | Path, command: str, key: str = "", name: str | None = None) -> None:
    """Refuse a folder ``command`` must not replace or add to (:class:`ScenarioError`): a
    non-folder or a mount point, ``/``, the current folder or a parent of it
    (:func:`encloses_here`), a non-empty folder without :data:`MARKER`, a folder another
    command (or another sweep than ``name``) wrote.  A missing folder, an empty one, or one
    holding nothing but the marker is fine."""
    shown = out
    p = Path(os.path.realpath(out))
    if where := encloses_here(p):
        raise ScenarioError(shown, key, f"is {where}; losim replaces its output folder whole: choose another")
    if not os.path.lexists(p):
        return
    if not p.is_dir():
        raise ScenarioError(shown, key, "exists and is not a folder (losim's output is a folder, replaced whole)")
    if os.path.ismount(p):
        raise ScenarioError(
            shown,
            key,
            "is a mount point, which cannot be replaced (losim renames its output folder): choose a folder in it",
        )
    w = read_marker(p)
    try:
        rest = [n for n in os.listdir(p) if n != MARKER]
    except OSError as exc:
        raise ScenarioError(shown, key, f"cannot be read ({exc.strerror})") from None
    if w is None and rest:
        raise ScenarioError(
            shown,
            key,
            f"is a folder that losim did not write (no {MARKER} in it) and is not empty; losim replaces "
            "its output folder whole: choose a new or empty folder, or remove this one",
        )
    if w is None or w.command == "" or not rest:  # nothing in it to lose
        return
    if w.command != command or (command == "sweep" and None not in (w.name, name) and w.name != name):
        raise _refusal(shown, key, command, name, w)


def enclosing_output(path: str | Path) -> tuple[Path, Writer] | None:
    """The nearest folder above ``path`` (symbolic links resolved) that losim wrote, and who
    wrote it; None if there is none."""
    for a in Path(os.path.realpath(path)).parents:
        w = read_marker(a)
        if w is not None:
            return a, w
    return None


def _inputs(inputs: Iterable[str | Path | tuple[str, str | Path]]) -> list[tuple[str, Path]]:
    out = []
    for item in inputs:
        label, f = item if isinstance(item, tuple) else ("", item)
        out.append((label, Path(f)))
    return out


def _locations(f: Path) -> set[Path]:
    """Where the input ``f`` is: its own name (a link in a folder is deleted with it) and
    the file it points to."""
    a = Path(os.path.abspath(f))
    return {Path(os.path.realpath(f)), Path(os.path.realpath(a.parent)) / a.name}


def check_out_dir(
    out: str | Path,
    inputs: Iterable[str | Path | tuple[str, str | Path]] = (),
    key: str = "--out",
    *,
    command: str,
    name: str | None = None,
    keep: bool = False,
) -> None:
    """Refuse an output folder of ``command`` that cannot or must not be written (the rules
    of the module docstring), before any work; nothing is left behind (a probe folder is
    created and removed where the output will be created).

    ``inputs`` are the command's input files, each a path or a ``(label, path)`` pair naming
    it (``"gimbal.model_file of s.yaml"``); ``key`` is named in the message (``--out``; ``""``
    for a default folder); ``name`` is a sweep's name; ``keep`` is True for a folder that is
    added to (a sweep's: the probe goes into the folder itself when it exists).

    Raises
    ------
    ScenarioError
        Naming ``out`` and the reason.
    """
    shown = out
    for candidate in (out, os.path.realpath(out)):
        if (why := path_problem(candidate)) is not None:
            raise ScenarioError(shown, key, f"cannot be written: {why}")
    p = Path(os.path.realpath(out))
    anc = existing_ancestor(p)
    try:
        name_max = os.pathconf(anc, "PC_NAME_MAX") if anc.is_dir() else 255
    except (OSError, ValueError):
        name_max = 255
    for part in p.parts:
        if len(os.fsencode(part)) > name_max:
            raise ScenarioError(shown, key, f"the name '{part[:40]}...' is longer than {name_max} bytes")
    if len(os.fsencode(str(p))) >= 4000:
        raise ScenarioError(shown, key, "the path is too long")
    check_replaceable(out, command, key, name)
    if (enc := enclosing_output(p)) is not None:
        raise ScenarioError(
            shown,
            key,
            f"is inside {enc[0]}, a folder written by {enc[1].describe()} (replaced whole, or a sweep's): "
            "choose a folder outside it",
        )
    if TMP_TAG in p.name or p.name.startswith(PROBE_TAG):
        raise ScenarioError(
            shown, key, "is named like losim's hidden temporary folders, which are removed: choose another"
        )
    for label, f in _inputs(inputs):
        if not os.path.lexists(f):
            continue  # a missing input is refused by the command's own check
        if any(loc == p or p in loc.parents for loc in _locations(f)):
            what = f"{f} ({label})" if label else f"the input {f}"
            raise ScenarioError(
                shown,
                key,
                f"holds {what}, which replacing the folder would delete: move it out, or choose another --out",
            )
    where = p if keep and p.is_dir() else existing_ancestor(p.parent)
    if not where.is_dir():
        raise ScenarioError(shown, key, f"{where} is a file, not a folder")
    if (why := probe_writable(where)) is not None:
        raise ScenarioError(shown, key, f"cannot be written: {why}")


def ensure_output_dir(
    out: str | Path,
    inputs: Iterable[str | Path | tuple[str, str | Path]] = (),
    key: str = "--out",
    *,
    command: str = "sweep",
    name: str | None = None,
) -> Path:
    """For an output folder that is added to rather than replaced (a sweep's): check it
    (:func:`check_out_dir`), create it and write the marker (``command`` and ``name``; a
    marker without a ``command:`` line is completed).  Returns it."""
    check_out_dir(out, inputs, key, command=command, name=name, keep=True)
    p = Path(out)
    p.mkdir(parents=True, exist_ok=True)
    w = read_marker(p)
    if w is None or w.legacy or (w.name is None and name is not None):
        _write_marker(p, command, name)
    return p
