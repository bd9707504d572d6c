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

Which folder may be written (:func:`check_out_dir`, default or ``--out`` alike)
--------------------------------------------------------------------------------
losim replaces its output folder whole, so it refuses, before any work, a folder that:

* exists and is not a folder (a file, a device...);
* is ``/``, the current folder or one of its parents;
* exists, is not empty and has no marker file :data:`MARKER` (every folder losim writes
  has one): a folder losim did not write is never replaced nor added to (a folder that an
  older losim wrote, without the marker, is recognised by its summary file, one of
  :data:`LEGACY_SUMMARIES`, with nothing but files beside it);
* holds one of the command's input files (the scenario, a CSV), which the replacement
  would delete;
* cannot be created: a parent is a file, not writable, or a path component is longer than
  the file system allows.

The refusal is a :class:`~models.base.errors.ScenarioError` naming the folder (one line,
exit code 2 at the command line).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterable
from pathlib import Path

from models.base.errors import ScenarioError
from models.base.filename import file_name

__all__ = [
    "MARKER",
    "NAME_LIMIT",
    "OUT_ROOT",
    "check_out_dir",
    "check_replaceable",
    "default_out",
    "encloses_here",
    "ensure_output_dir",
    "existing_ancestor",
    "resolve_out",
    "is_losim_output",
    "safe_component",
]

#: File written into every output folder: "losim wrote this folder and may replace it".
MARKER = ".losim-output"
#: Root of the default output folders (relative to the current folder).
OUT_ROOT = Path("out")
#: Longest default folder name.
NAME_LIMIT = 80
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
MARKER_TEXT = (
    "This folder was written by losim. The next losim command that writes here replaces it\n"
    "as a whole (see docs/errors.md, 'What each command leaves on disk').\n"
)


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


def resolve_out(
    out: str | Path | None, inputs: Iterable[str | Path], name: Callable[[], str], suffix: str = ""
) -> Path:
    """The output folder of a command, checked (:func:`check_out_dir`) before any work:
    ``out`` (``--out``) if given, else :func:`default_out` of ``name()`` (the scenario's
    name, only read when needed) and ``suffix``.  A refusal names ``--out``, or no key for
    the default folder."""
    inputs = list(inputs)
    if out is not None:
        check_out_dir(out, inputs)
        return Path(out)
    dest = default_out(name(), suffix)
    check_out_dir(dest, inputs, key="")
    return dest


#: The summary file of each command's output folder as losim wrote it before the marker
#: existed (run, compare, analyze, denoise, sweep): such a folder is still losim's to replace.
LEGACY_SUMMARIES = ("metrics.json", "summary.json", "analyze.json", "denoise.json", "points.csv")


def is_losim_output(folder: str | Path) -> bool:
    """Whether ``folder`` carries losim's marker file, or (written by a losim from before
    the marker) one of :data:`LEGACY_SUMMARIES` beside nothing but files."""
    folder = Path(folder)
    if (folder / MARKER).is_file():
        return True
    try:
        with os.scandir(folder) as it:
            entries = list(it)
    except OSError:
        return False
    names = {e.name for e in entries}
    return bool(names.intersection(LEGACY_SUMMARIES)) and all(e.is_file(follow_symlinks=False) for e in entries)


def _is_empty(folder: Path) -> bool:
    with os.scandir(folder) as it:
        return next(it, None) is None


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


def check_replaceable(out: str | Path, key: str = "") -> None:
    """Refuse a folder losim must not replace or add to (:class:`ScenarioError`): a
    non-folder, ``/``, the current folder or a parent of it (:func:`encloses_here`), a
    non-empty folder without :data:`MARKER`.  A missing folder is fine."""
    shown = out
    p = Path(os.path.realpath(out))
    if where := encloses_here(p):
        raise ScenarioError(shown, key, f"is {where}; losim replaces its output folder whole: choose another")
    if not os.path.lexists(p):
        return
    if not p.is_dir():
        raise ScenarioError(shown, key, "exists and is not a folder (losim's output is a folder, replaced whole)")
    if not is_losim_output(p) and not _is_empty(p):
        raise ScenarioError(
            shown,
            key,
            f"is a folder that losim did not write (no {MARKER} in it) and is not empty; losim replaces "
            "its output folder whole: choose a new or empty folder, or remove this one",
        )


def check_out_dir(out: str | Path, inputs: Iterable[str | Path] = (), key: str = "--out") -> None:
    """Refuse, without creating anything, an output folder that cannot or must not be
    written (the rules of the module docstring); ``inputs`` are the command's input files,
    ``key`` is named in the message (``--out``; ``""`` for a default folder).

    Raises
    ------
    ScenarioError
        Naming ``out`` and the reason.
    """
    shown = out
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
    check_replaceable(out, key)
    for f in inputs:
        fp = Path(os.path.realpath(f))
        if p in fp.parents:
            raise ScenarioError(shown, key, f"holds the input {f}, which replacing the folder would delete")
    if not anc.is_dir():
        raise ScenarioError(shown, key, f"{anc} is a file, not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ScenarioError(shown, key, f"no permission to write in {anc}")


def ensure_output_dir(out: str | Path, inputs: Iterable[str | Path] = (), key: str = "--out") -> Path:
    """For an output folder that is added to rather than replaced (a sweep's): check it
    (:func:`check_out_dir`), create it and write the marker.  Returns it."""
    check_out_dir(out, inputs, key)
    p = Path(out)
    p.mkdir(parents=True, exist_ok=True)
    marker = p / MARKER
    if not marker.exists():
        marker.write_text(MARKER_TEXT, encoding="utf-8")
    return p
