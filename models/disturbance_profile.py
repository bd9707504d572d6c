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

from models.base.errors import ScenarioError
from models.base.schema import MAX_MAGNITUDE
from models.base.textfile import read_text
from models.base.yamlio import is_file
from models.disturbance import RateProfile

__all__ = ["profile_rates", "check_profile", "MAX_PROFILE_BYTES"]

_DEG = math.pi / 180.0


# --------------------------------------------------------------------------- CSV profile

#: The largest base-rate profile CSV read, bytes (docs/errors.md, Limits).
MAX_PROFILE_BYTES = 64 * 2**20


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
    if not is_file(path):
        raise ScenarioError(
            scenario_file if scenario_file is not None else path,
            f"{key}.file",
            f"profile CSV {str(path)!r} not found (a relative path is taken from the "
            f"scenario's folder {str(scenario_dir)!r})",
        )
    why = "about a million rows: it is parsed row by row with every value checked; resample it more coarsely"
    text = read_text(path, f"{key}.file", MAX_PROFILE_BYTES, "profile CSV", why)
    try:
        lines = [
            (n, row)
            for n, row in enumerate(csv.reader(io.StringIO(text, newline="")), start=1)
            if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
        ]
    except csv.Error as exc:
        raise ScenarioError(path, f"{key}.file", f"cannot read the CSV: {exc}") from None
    if not lines:
        raise ScenarioError(path, f"{key}.file", "the CSV is empty (no header row)")
    header = [c.strip() for c in lines[0][1]]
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
    data = lines[1:]
    if len(data) < 2:
        raise ScenarioError(path, f"{key}.file", f"needs at least 2 data rows, has {len(data)}")
    values = np.empty((len(data), len(wanted)))
    for r, (line_no, row) in enumerate(data):
        for c, (col, _) in enumerate(wanted):
            j = index[col]
            if j >= len(row):
                raise ScenarioError(
                    path,
                    f"{key}.file",
                    f"line {line_no}: {len(row)} fields, column {col!r} is field {j + 1}",
                )
            cell = row[j].strip()
            try:
                x = float(cell)
            except ValueError:
                raise ScenarioError(
                    path, f"{key}.file", f"line {line_no}, column {col!r}: {cell!r} is not a number"
                ) from None
            if not math.isfinite(x):
                raise ScenarioError(path, f"{key}.file", f"line {line_no}, column {col!r}: {cell!r} is not finite")
            if abs(x) > MAX_MAGNITUDE:
                raise ScenarioError(
                    path,
                    f"{key}.file",
                    f"line {line_no}, column {col!r}: {x:.6g} is outside the sane range of a number "
                    f"(magnitude at most {MAX_MAGNITUDE:g})",
                )
            values[r, c] = x
    t = values[:, 0]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ScenarioError(
            path,
            f"{key}.file",
            f"time column {prof.time_column!r} is not strictly increasing: line {data[i][0]} "
            f"has {t[i]:g} s after {t[i - 1]:g} s on line {data[i - 1][0]}",
        )
    rates = {axis: values[:, c + 1] for c, axis in enumerate(prof.columns)}
    return path, t - t[0], rates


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


def profile_rates(
    prof: RateProfile,
    scenario_dir: Path,
    scenario_file: str | Path | None,
    key: str,
    t_ticks: np.ndarray,
) -> dict[str, np.ndarray]:
    """Profile rates at the ticks, rad/s, per axis (linear interpolation, optional repeat)."""
    path, t, rates = _read_profile(prof, scenario_dir, scenario_file, key)
    span = float(t[-1])
    _check_span(prof, path, key, span, float(t_ticks[-1]), t_ticks.size)
    tq = np.mod(t_ticks, span) if prof.repeat else np.minimum(t_ticks, span)
    scale = _DEG if prof.units == "dps" else 1.0
    return {axis: scale * np.interp(tq, t, r) for axis, r in rates.items()}
