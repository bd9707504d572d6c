"""Hostile gyro records for ``losim fit-gyro``: a plausible static CSV, then broken.

:func:`gyro_csv` draws ``(file name, bytes, argv options, notes)``: a record of white
noise (a time column, a rate column, sometimes a ``movement`` column, ``#`` provenance
lines) of a drawn length, then edits: a constant or all-zero column, NaN / inf / 1e300 /
denormal / non-numeric cells, short and long rows, renamed or duplicated or missing
header, a time column that does not increase, CRLF, a BOM, a ``.gz`` name on plain text;
and the options ``--column``, ``--sample-hz`` and ``--units``, valid or not.
"""

from __future__ import annotations

import gzip

import numpy as np
from hypothesis import strategies as st

from tests.fuzz.strategies import uniform

CELLS = ["nan", "NaN", "inf", "-inf", "1e300", "-1e300", "1e-320", "", "abc", "0x10", "1,5", "1e400", " ", "--"]
HZ = ["100", "100", "100", "0", "-1", "nan", "inf", "1e308", "1e-308", "abc", "100.5", "1", "1e6", "-0"]
UNITS = ["dps", "dps", "dps", "rps", "deg", "", "DPS"]
EDITS = (
    "constant", "zeros", "cells", "short-row", "long-row", "rename-header", "dup-header", "no-header",
    "time-backwards", "time-is-rate", "scale-huge", "scale-tiny", "blank-lines", "crlf", "bom", "comment-after",
    "movement",
)  # fmt: skip


@st.composite
def gyro_csv(draw) -> tuple[str, bytes, list[str], list[str]]:
    """``(file name, content, [--column C, --sample-hz F, --units U], notes)``."""
    notes: list[str] = []
    n = draw(uniform([0, 1, 10, 999, 1000, 1200, 3000]))
    seed = draw(st.integers(0, 2**16))
    rng = np.random.default_rng(seed)
    rate_col = draw(uniform(["gx_dps", "g_rps", "rate"]))
    t = np.arange(n) / 100.0
    x = rng.normal(0.0, 0.05, n)
    cols = {"t_s": [f"{v:.6f}" for v in t], rate_col: [f"{v:.6g}" for v in x]}
    header: list[str] | None = list(cols)
    comments = ["# Source: fuzz", "# units: deg/s"]
    tail_comment = False
    crlf = bom = False
    blank = 0
    for _ in range(draw(st.integers(0, 3))):
        edit = draw(uniform(EDITS))
        notes.append(edit)
        if edit == "constant":
            c = draw(uniform(["0.5", "1e300", "-7"]))
            cols[rate_col] = [c] * n
            notes[-1] += f" ({c})"
        elif edit == "zeros":
            cols[rate_col] = ["0"] * n
        elif edit == "cells" and n:
            for _ in range(draw(st.integers(1, 5))):
                i = draw(st.integers(0, n - 1))
                c = draw(uniform(CELLS))
                col = draw(uniform(list(cols)))
                cols[col][i] = c
                notes[-1] += f" ({col} row {i}: {c!r})"
        elif edit == "short-row" and n:
            cols[rate_col][draw(st.integers(0, n - 1))] = None  # the row ends early
        elif edit == "long-row" and n:
            i = draw(st.integers(0, n - 1))
            cols[rate_col][i] = cols[rate_col][i] + ",1,2"
        elif edit == "rename-header" and header:
            header[-1] = draw(uniform(["", "gx dps", "gx_dps ", "ü", "t_s", "1.5", '"gx_dps"']))
            notes[-1] += f" ({header[-1]!r})"
        elif edit == "dup-header" and header:
            header = [header[-1]] * len(header)
        elif edit == "no-header":
            header = None
        elif edit == "time-backwards" and n > 2:
            cols["t_s"] = cols["t_s"][::-1]
        elif edit == "time-is-rate":
            cols[rate_col] = list(cols["t_s"])
        elif edit == "scale-huge":
            cols[rate_col] = [f"{v * 1e300:.6g}" for v in x]
        elif edit == "scale-tiny":
            cols[rate_col] = [f"{v * 1e-310:.6g}" for v in x]
        elif edit == "blank-lines":
            blank = draw(st.integers(1, 3))
        elif edit == "crlf":
            crlf = True
        elif edit == "bom":
            bom = True
        elif edit == "comment-after":
            tail_comment = True
        elif edit == "movement" and header is not None:
            moving = draw(uniform(["none", "all", "half"]))
            mv = {"none": [0] * n, "all": [1] * n, "half": [int(i >= n // 2) for i in range(n)]}[moving]
            cols["movement"] = [str(v) for v in mv]
            header = list(cols)
            notes[-1] += f" ({moving})"
    lines = list(comments)
    if header is not None:
        lines.append(",".join(header))
    names = list(cols)
    for i in range(n):
        cells = [cols[c][i] for c in names]
        if None in cells:
            cells = cells[: cells.index(None)]
        lines.append(",".join(cells))
        if blank and i % 97 == 0:
            lines += [""] * blank
        if tail_comment and i == n // 2:
            lines.append("# a comment in the data")
    text = ("\r\n" if crlf else "\n").join(lines) + "\n"
    data = (b"\xef\xbb\xbf" if bom else b"") + text.encode()
    name = draw(uniform(["rec.csv", "rec.csv", "rec.csv.gz", "rec.csv.gz", "rec.txt"]))
    if name.endswith(".gz") and draw(st.booleans()):
        data = gzip.compress(data, mtime=0)
    elif name.endswith(".gz"):
        notes.append("plain text named .gz")
    column = draw(uniform([rate_col] * 6 + ["t_s", "movement", "nope", "", rate_col + " "]))
    matching = "rps" if rate_col.endswith("_rps") else "dps"
    units = draw(uniform([matching] * 4 + UNITS))
    opts = ["--column", column, "--sample-hz", draw(uniform(HZ)), "--units", units]
    notes.insert(0, f"{n} rows, seed {seed}")
    return name, data, opts, notes
