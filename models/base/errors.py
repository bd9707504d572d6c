"""Errors that the command line turns into one clear line and exit code 2."""

from __future__ import annotations

import reprlib
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ScenarioError", "DivergenceError", "check_finite", "excerpt", "number", "EXCERPT_CHARS"]

#: At most this many characters of an input value are quoted in a message.
EXCERPT_CHARS = 80
#: A message (and a key) longer than this is cut: one line stays one short line.
MESSAGE_CHARS = 600
KEY_CHARS = 160


class _PlainRepr(reprlib.Repr):
    """:mod:`reprlib` quoting numpy scalars as the plain numbers they are (numpy 2's repr is
    ``np.float64(0.5)``, not what a message should show)."""

    def repr1(self, x: Any, level: int) -> str:
        if isinstance(x, np.generic):
            return repr(x.item())
        return super().repr1(x, level)


_REPR = _PlainRepr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 6, 6, 4
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = EXCERPT_CHARS, EXCERPT_CHARS, EXCERPT_CHARS


def _cut(text: str, limit: int) -> str:
    text = " ".join(text.split()) if "\n" in text or "\r" in text else text
    return text if len(text) <= limit else text[: limit - 3] + "..."


def excerpt(value: Any, limit: int = EXCERPT_CHARS) -> str:
    """A short, one-line quotation of an input value for an error message.

    A string is quoted as written (cut to ``limit`` characters, line breaks and runs of blanks
    shown as one space); anything else as a ``repr`` that never expands more than a few
    levels or elements (:mod:`reprlib`), so a huge or deeply nested input costs nothing to
    quote.
    """
    if isinstance(value, str):
        quoted = repr(value[:limit])
        if len(quoted) > limit + 2:  # escapes (\\x00 is four characters): quote fewer
            quoted = repr(value[: limit // 4])
        cut = len(quoted) < len(repr(value))
        return quoted[:-1] + "..." + quoted[-1] if cut else quoted
    try:
        return _cut(_REPR.repr(value), limit)
    except Exception:  # noqa: BLE001 - a broken __repr__ must not hide the real error
        return f"<{type(value).__name__}>"


def number(x: Any) -> str:
    """A number for a message, as plain text that reads back as the same value: ``%g`` when
    it does (``0.497``, ``0``, ``1e-300``, ``inf``), else the shortest exact form (``repr``:
    ``1000.0001``), never numpy's ``np.float64(0.497)``; anything else as :func:`excerpt`."""
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return excerpt(x)
    if isinstance(x, int):
        return str(x) if abs(x) < 10**15 else f"{float(x):.6g}"
    short = f"{x:g}"
    return short if x != x or float(short) == x else repr(x)


class ScenarioError(Exception):
    """A scenario (or a file it names) is invalid.

    Parameters
    ----------
    file
        The file at fault (the scenario YAML, or a CSV/MJCF file it names).
    key
        Dotted key path inside the scenario (``gyro.noise.noise_density_dps_rthz``), or
        ``""`` when the whole file is at fault (malformed YAML, missing file).
    message
        What is wrong and what is allowed.
    """

    def __init__(self, file: str | Path | None, key: str, message: str) -> None:
        self.file = str(file) if file is not None else "<scenario>"
        # bounded whatever the input: a key or a message quoting a 10 MB value stays one short line
        self.key = _cut(str(key), KEY_CHARS)
        self.message = _cut(str(message), MESSAGE_CHARS)
        super().__init__(self.one_line())

    def __reduce__(self):
        # picklable across process pools / Ray (the default would call __init__(message))
        return (ScenarioError, (self.file, self.key, self.message))

    def one_line(self) -> str:
        """The single line printed by the CLI: ``FILE: KEY: MESSAGE``."""
        file = _cut(self.file, KEY_CHARS * 2)
        where = f"{file}: {self.key}" if self.key else file
        return f"{where}: {self.message}"


class DivergenceError(RuntimeError):
    """Raised by offline processing on non-finite input; carries the first bad index."""

    def __init__(self, index: int, message: str) -> None:
        self.index = index
        super().__init__(message)

    def __reduce__(self):
        return (DivergenceError, (self.index, self.args[0]))


def check_finite(xs: np.ndarray) -> None:
    """Raise :class:`DivergenceError` naming the first sample index that is not finite."""
    bad = ~np.isfinite(xs)
    if bad.any():
        idx = int(np.argmax(bad.reshape(bad.shape[0], -1).any(axis=1)))
        raise DivergenceError(idx, f"non-finite input at sample index {idx}")
