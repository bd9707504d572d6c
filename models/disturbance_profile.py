"""The CSV rate profile of the base motion: reading, checking and sampling it at the ticks.

Holds the reader of a :class:`models.disturbance.RateProfile` file (header row, comment
and blank lines skipped, time relative to the first row, every cell checked, time strictly
increasing) and its linear interpolation at the control ticks (optionally repeated), which
:func:`models.base_motion.base_motion` adds to the base rate.  Every problem is a
:class:`models.base.errors.ScenarioError` naming the file and the key.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from models.base.errors import ScenarioError
from models.base.yamlio import is_file
from models.disturbance import RateProfile

__all__ = ["ProfileRates", "profile_rates"]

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
    size = path.stat().st_size
    if size > MAX_PROFILE_BYTES:
        raise ScenarioError(
            path,
            f"{key}.file",
            f"{size / 2**20:.4g} MiB; a profile CSV may have at most {MAX_PROFILE_BYTES / 2**20:g} MiB (about a "
            "million rows: it is parsed row by row with every value checked); resample it more coarsely",
        )
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            lines = [
                (n, row)
                for n, row in enumerate(csv.reader(fh), start=1)
                if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
            ]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ScenarioError(path, f"{key}.file", f"cannot read the CSV: {exc}") from exc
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
        if not prof.repeat and t_last > self._span * (1.0 + 1e-12) + 1e-12:
            raise ScenarioError(
                path,
                f"{key}.file",
                f"the profile covers {self._span:g} s but the run needs {t_last:g} s "
                f"({n_ticks} ticks); lengthen the profile or set {key}.repeat: true",
            )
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
