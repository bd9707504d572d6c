"""The CSV rate profile of the base motion: reading, checking and sampling it at the ticks.

Holds the reader of a :class:`models.disturbance.RateProfile` file (header row, comment
and blank lines skipped, time relative to the first row, every cell checked, time strictly
increasing) and its linear interpolation at the control ticks (optionally repeated), which
:func:`models.base_motion.base_motion` adds to the base rate.  Every problem is a
:class:`models.base.errors.ScenarioError` naming the file and the key.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from models.base.errors import ScenarioError, number
from models.base.schema import MAX_MAGNITUDE
from models.base.textfile import not_regular, read_text
from models.disturbance import RateProfile

__all__ = ["ProfileRates", "profile_rates", "check_profile", "MAX_PROFILE_BYTES"]

_DEG = math.pi / 180.0


# --------------------------------------------------------------------------- CSV profile

#: The largest base-rate profile CSV read, bytes (docs/errors.md, Limits): about a million
#: rows of time and three rates, read and checked in a few seconds.
MAX_PROFILE_BYTES = 32 * 2**20


def _read_profile(
    prof: RateProfile,
    scenario_dir: Path,
    scenario_file: str | Path | None,
    key: str,
) -> tuple[Path, np.ndarray, dict[str, np.ndarray]]:
    """Read and check a profile CSV; returns (path, time_s, {axis: rate in the file's units})."""
    path = Path(prof.file)
    if not path.is_absolute():
        path = Path(scenario_dir) / path
    if (why := not_regular(path, "profile CSV")) is not None and why.startswith("no such"):  # (else the read names it)
        raise ScenarioError(
            scenario_file if scenario_file is not None else path,
            f"{key}.file",
            f"profile CSV {str(path)!r} not found (a relative path is taken from the "
            f"scenario's folder {str(scenario_dir)!r})",
        )
    why = "about a million rows, every value checked; resample it more coarsely"
    text = read_text(path, f"{key}.file", MAX_PROFILE_BYTES, "profile CSV", why)
    rows = _Rows(text, path, f"{key}.file")
    header = [c.strip() for c in rows.cells(0)]
    wanted = [(prof.time_column, f"{key}.time_column")] + [
        (col, f"{key}.columns.{axis}") for axis, col in prof.columns.items()
    ]
    index: dict[str, int] = {}
    for col, col_key in wanted:
        hits = [i for i, h in enumerate(header) if h == col]
        if not hits:
            raise ScenarioError(
                path,
                col_key,
                f"column {col!r} not found; columns present: {', '.join(map(repr, header))}",
            )
        if len(hits) > 1:
            raise ScenarioError(path, col_key, f"column {col!r} appears {len(hits)} times")
        index[col] = hits[0]
    if rows.n - 1 < 2:
        raise ScenarioError(path, f"{key}.file", f"needs at least 2 data rows, has {rows.n - 1}")
    values = rows.values([(col, index[col]) for col, _ in wanted])
    t = values[:, 0]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ScenarioError(
            path,
            f"{key}.file",
            f"time column {prof.time_column!r} is not strictly increasing: line {rows.line(i + 1)} "
            f"has {number(t[i])} s after {number(t[i - 1])} s on line {rows.line(i)}",
        )
    rates = {axis: values[:, c + 1] for c, axis in enumerate(prof.columns)}
    return path, t - t[0], rates


class _Rows:
    """The header and data rows of a CSV text: blank lines, lines of empty cells and lines
    whose first cell starts with ``#`` skipped.  Row 0 is the header.

    Without quotes (the common case) the text's lines are kept as strings and the numbers
    are converted by NumPy's C parser, column by column (a million rows in a few seconds;
    a list of cells per row made the garbage collector walk every row again and again, 12 s
    for 900 000 rows); a text with quotes (``"..."``, a cell holding a comma or a line break)
    goes through :mod:`csv`.  Either way the first bad field is named by its line.
    """

    def __init__(self, text: str, path: Path, key: str) -> None:
        self.path, self.key = path, key
        self._csv: list[list[str]] | None = None
        if '"' in text:
            try:
                parsed = [(n, row) for n, row in enumerate(csv.reader(io.StringIO(text, newline="")), start=1)]
            except csv.Error as exc:
                raise ScenarioError(path, key, f"cannot read the CSV: {exc}") from None
            kept = [(n, r) for n, r in parsed if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
            self._lines_no = [n for n, _ in kept]
            self._csv = [r for _, r in kept]
            self._text: list[str] = []
        else:
            self._text = text.splitlines()
            self._lines_no = [
                n + 1
                for n, ln in enumerate(self._text)
                if ln.replace(",", "").strip() and not ln.lstrip().startswith("#")
            ]
        if not self._lines_no:
            raise ScenarioError(path, key, "the CSV is empty (no header row)")

    @property
    def n(self) -> int:
        """Rows, the header included."""
        return len(self._lines_no)

    def line(self, r: int) -> int:
        """The file's line number of row ``r``."""
        return self._lines_no[r]

    def cells(self, r: int) -> list[str]:
        """The cells of row ``r``."""
        return self._csv[r] if self._csv is not None else self._text[self._lines_no[r] - 1].split(",")

    def values(self, cols: list[tuple[str, int]]) -> np.ndarray:
        """The columns ``cols`` (name, field index) of the data rows as floats, ``(rows - 1,
        len(cols))``; the first field missing, not a number, not finite or beyond the sane
        range refused with its line."""
        idx = [j for _col, j in cols]
        out = None
        if self._csv is None:
            body = "\n".join(self._text[n - 1] for n in self._lines_no[1:])
            try:
                out = np.loadtxt(io.StringIO(body), delimiter=",", comments=None, usecols=idx, ndmin=2, dtype=float)
            except ValueError:
                out = None  # walked below, for the line and the field at fault
        if out is None or out.shape != (self.n - 1, len(cols)):
            out = np.empty((self.n - 1, len(cols)))
            for r in range(1, self.n):
                row = self.cells(r)
                for c, (col, j) in enumerate(cols):
                    if j >= len(row):
                        raise ScenarioError(
                            self.path,
                            self.key,
                            f"line {self.line(r)}: {len(row)} fields, column {col!r} is field {j + 1}",
                        )
                    try:
                        out[r - 1, c] = float(row[j])
                    except ValueError:
                        raise ScenarioError(
                            self.path,
                            self.key,
                            f"line {self.line(r)}, column {col!r}: {row[j].strip()!r} is not a number",
                        ) from None
        for c, (col, j) in enumerate(cols):
            bad = np.flatnonzero(~np.isfinite(out[:, c]))
            if bad.size:
                r = int(bad[0]) + 1
                cell = self.cells(r)[j].strip()
                raise ScenarioError(self.path, self.key, f"line {self.line(r)}, column {col!r}: {cell!r} is not finite")
            big = np.flatnonzero(np.abs(out[:, c]) > MAX_MAGNITUDE)
            if big.size:
                r = int(big[0]) + 1
                raise ScenarioError(
                    self.path,
                    self.key,
                    f"line {self.line(r)}, column {col!r}: {out[r - 1, c]:.6g} is outside the sane range of a number "
                    f"(magnitude at most {MAX_MAGNITUDE:g})",
                )
        return out


def check_profile(
    prof: RateProfile,
    scenario_dir: Path,
    scenario_file: str | Path | None,
    key: str,
    n_ticks: int,
    control_hz: float,
) -> dict[str, float]:
    """Read and check the profile CSV as a run of ``n_ticks`` control ticks reads it (the same
    reader and the same length check as :func:`profile_rates`, without the interpolation);
    return the largest ``|rate|`` per axis, deg/s.  ``losim validate`` and every command
    call it before any work (``sim.core.resolve``)."""
    path, t, rates = _read_profile(prof, scenario_dir, scenario_file, key)
    _check_span(prof, path, key, float(t[-1]), (n_ticks - 1) / float(control_hz), n_ticks)
    scale = 1.0 if prof.units == "dps" else 1.0 / _DEG
    return {axis: float(np.max(np.abs(r))) * scale for axis, r in rates.items()}


def _check_span(prof: RateProfile, path: Path, key: str, span: float, needed: float, n_ticks: int) -> None:
    """A profile covers the run, or repeats (and then spans some time)."""
    if prof.repeat:
        return  # span > 0: the time column strictly increases over at least 2 rows
    if needed > span * (1.0 + 1e-12) + 1e-12:
        raise ScenarioError(
            path,
            f"{key}.file",
            f"the profile covers {span:g} s but the run needs {needed:g} s "
            f"({n_ticks} ticks); lengthen the profile or set {key}.repeat: true",
        )


class ProfileRates:
    """A profile read and checked once (:func:`profile_rates`), then interpolated at any ticks.

    ``t_last`` is the time of the run's last tick, ``n_ticks`` its ticks (named in the
    error of a profile shorter than the run without ``repeat``).
    """

    def __init__(
        self,
        prof: RateProfile,
        scenario_dir: Path,
        scenario_file: str | Path | None,
        key: str,
        t_last: float,
        n_ticks: int,
    ) -> None:
        path, self._t, self._rates = _read_profile(prof, scenario_dir, scenario_file, key)
        self._span = float(self._t[-1])
        self._repeat = prof.repeat
        _check_span(prof, path, key, self._span, t_last, n_ticks)
        self._scale = _DEG if prof.units == "dps" else 1.0

    def at(self, t_ticks: np.ndarray) -> dict[str, np.ndarray]:
        """Profile rates at the times ``t_ticks``, rad/s, per axis (linear interpolation)."""
        tq = np.mod(t_ticks, self._span) if self._repeat else np.minimum(t_ticks, self._span)
        return {axis: self._scale * np.interp(tq, self._t, r) for axis, r in self._rates.items()}


def profile_rates(
    prof: RateProfile,
    scenario_dir: Path,
    scenario_file: str | Path | None,
    key: str,
    t_ticks: np.ndarray,
) -> dict[str, np.ndarray]:
    """Profile rates at the ticks, rad/s, per axis (linear interpolation, optional repeat)."""
    return ProfileRates(prof, scenario_dir, scenario_file, key, float(t_ticks[-1]), t_ticks.size).at(t_ticks)
