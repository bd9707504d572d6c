"""A text made into one file name: bounded in length, different texts never equal.

The one rule behind every name losim makes from a text it is given: the default output
folder from a scenario's ``name`` (``sim.core.outdir.safe_component``), the hidden
temporary names beside an output folder (``sim.core.atomic.short_stem``), a fitted gyro
preset from its record's file and column (``sim.tools.fitgyro.preset_name``).  File names
are at most 255 bytes, so a long text is cut; a cleaned or cut text keeps its start and
gets ``-`` and 8 hex digits of the SHA-256 of the whole text, so that two different texts
never give the same name (a collision would put two results in one folder).
"""

from __future__ import annotations

import hashlib
import re

__all__ = ["HASH_DIGITS", "file_name"]

#: Hex digits of the hash a changed name ends with (after ``-``).
HASH_DIGITS = 8


def file_name(text: str, limit: int, unsafe: re.Pattern[str] | None = None, fallback: str = "unnamed") -> str:
    """``text`` as one file name of at most ``limit`` bytes (UTF-8).

    With ``unsafe``, every run of characters it matches becomes ``_`` and leading ``.`` and
    ``-`` are dropped (no hidden name, no option-like name).  A text that comes out
    unchanged and within ``limit`` is returned as it is; otherwise its cleaned start (or
    ``fallback`` if nothing is left), cut to ``limit - 9`` bytes, plus ``-`` and
    :data:`HASH_DIGITS` hex digits of the SHA-256 of ``text``.  Lone surrogates (a file name
    that is not UTF-8) are hashed as they are, not lost.
    """
    raw = text.encode("utf-8", "surrogatepass")
    s = unsafe.sub("_", text).lstrip(".-") if unsafe is not None else text
    enc = s.encode("utf-8", "surrogatepass")
    if s == text and 0 < len(enc) <= limit:
        return s
    head = enc[: limit - HASH_DIGITS - 1].decode("utf-8", "ignore") or fallback
    return head + "-" + hashlib.sha256(raw).hexdigest()[:HASH_DIGITS]
