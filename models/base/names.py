"""Which characters a name may hold: the scenario's ``name``, a ``compare --configs``
configuration name, an output folder (``--out``).

A name is printed on one line (tables, the one-line errors of docs/errors.md), written into
CSV cells and JSON, and made into a folder name.  :func:`forbidden_char` finds the first
character that would break one of those or show something other than what it is: the
Unicode categories :data:`FORBIDDEN_CATEGORIES`, that is control characters (``Cc``: tab,
newline, DEL U+007F, NEL U+0085...), format characters (``Cf``: zero-width spaces, the
bidirectional overrides that reorder what is shown), lone surrogates (``Cs``, which cannot
be written as UTF-8), and the line and paragraph separators U+2028 / U+2029 (``Zl``,
``Zp``), which ``str.splitlines`` and many terminals treat as line breaks.
"""

from __future__ import annotations

import unicodedata

__all__ = ["FORBIDDEN_CATEGORIES", "forbidden_char"]

#: Unicode categories a name may not hold.
FORBIDDEN_CATEGORIES = {
    "Cc": "the control character",
    "Cf": "the invisible format character",
    "Cs": "the lone surrogate",
    "Zl": "the line separator",
    "Zp": "the paragraph separator",
}


def forbidden_char(text: str) -> str | None:
    """The first forbidden character of ``text`` described (``"the control character
    U+007F"``), or None when there is none."""
    for c in text:
        what = FORBIDDEN_CATEGORIES.get(unicodedata.category(c))
        if what is not None:
            return f"{what} U+{ord(c):04X}"
    return None
