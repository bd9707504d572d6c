"""Is a CSV column a gyro's rate record at rest?  The checks of ``fit-gyro`` and ``denoise`` input.

:func:`sim.tools.gyro_record.read_record` reads one column as the rate of a gyro at rest
(noise about a bias); a column that cannot be one would still give an Allan curve, an AR
fit and a preset, all nonsense.  These checks refuse it with a
:class:`models.base.errors.ScenarioError` against ``--column`` (or ``--units``) saying
what the column looks like:

* :func:`check_column_name`: the time column or the rest flag named as the rate column;
* :func:`check_rate_values`: values beyond :data:`MAX_RATE_DPS` (no gyro measures that:
  the column is not a rate in deg/s, or ``--units`` is wrong), a constant column (a gyro at
  rest records noise), a column that never decreases or never increases (a time stamp, a
  sample counter, a ramp: not a stationary record).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models.base.errors import ScenarioError

__all__ = ["MAX_RATE_DPS", "check_column_name", "check_rate_values"]

#: Largest |rate| accepted, deg/s: beyond the widest MEMS gyro ranges (+-20000 deg/s).
MAX_RATE_DPS: float = 1e5


def check_column_name(file: Path, column: str, time_columns: tuple[str, ...], rest_column: str) -> None:
    """Refuse the time column or the rest flag given as ``--column``."""
    if column in time_columns:
        raise ScenarioError(
            file, "--column", f"'{column}' is the time column, not a rate; give the column of the gyro's rate"
        )
    if column == rest_column:
        raise ScenarioError(
            file, "--column", f"'{column}' is the rest flag (0 = at rest), not a rate; give the gyro's rate column"
        )


def check_rate_values(file: Path, column: str, x_dps: np.ndarray, used_dps: np.ndarray, first_line: int) -> None:
    """Refuse a column ``x_dps`` (deg/s, every data row; ``used_dps`` the samples analysed)
    that is not the record of a gyro at rest (module docstring).  ``first_line`` is the
    file's line number of the first data row, for the messages."""
    big = np.flatnonzero(~(np.abs(x_dps) <= MAX_RATE_DPS))
    if big.size:
        r = int(big[0])
        raise ScenarioError(
            file,
            "--column",
            f"line {first_line + r} (data row {r + 1}): {x_dps[r]:.6g} deg/s in column '{column}' is beyond any "
            f"gyro's range (|rate| <= {MAX_RATE_DPS:g} deg/s): not a rate record, or --units is wrong",
        )
    lo, hi = float(np.min(used_dps)), float(np.max(used_dps))
    if lo == hi:
        raise ScenarioError(
            file,
            "--column",
            f"column '{column}' is constant ({lo:.6g} deg/s in all {used_dps.size} samples analysed): a gyro at "
            "rest records noise about its bias, so this is not a rate record (or the sensor was not running)",
        )
    d = np.diff(x_dps)
    if np.all(d >= 0) or np.all(d <= 0):
        way = "increases" if x_dps[-1] > x_dps[0] else "decreases"
        raise ScenarioError(
            file,
            "--column",
            f"column '{column}' never {'decreases' if way == 'increases' else 'increases'}: it {way} from "
            f"{x_dps[0]:.6g} to {x_dps[-1]:.6g} over {x_dps.size} rows, like a time stamp, a counter or a ramp, "
            "not the noise of a gyro at rest",
        )
