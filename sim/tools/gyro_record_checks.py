"""Is a CSV column a gyro's rate record at rest?  The checks of ``fit-gyro`` and ``denoise`` input.

:func:`sim.tools.gyro_record.read_record` reads one column as the rate of a gyro at rest
(noise about a bias); a column that cannot be one would still give an Allan curve, an AR
fit and a preset, all nonsense.  These checks refuse it with a
:class:`models.base.errors.ScenarioError` against ``--column`` (or ``--units``) saying
what the column looks like:

* :func:`fit_failures`: a record that passes these checks but whose fit fails anyway (a
  figure outside the sane range, a singular system) is refused as the column and rate;
* :func:`check_column_name`: the time column or the rest flag named as the rate column;
* :func:`check_rate_values`: values beyond :data:`MAX_RATE_DPS` (no gyro measures that:
  the column is not a rate in deg/s, or ``--units`` is wrong), a constant column (a gyro at
  rest records noise), a column whose noise (standard deviation about its mean) is below
  :data:`MIN_NOISE_DPS` (subnormal or tiny values: their squares underflow, and the fitted
  terms would be outside the sane range of every scenario number), a column that never
  decreases or never increases (a time stamp, a sample counter, a ramp: not a stationary
  record).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from models.base.errors import ScenarioError
from models.base.schema import base_message

__all__ = ["MAX_RATE_DPS", "MIN_NOISE_DPS", "check_column_name", "check_rate_values", "fit_failures"]

#: Largest |rate| accepted, deg/s: beyond the widest MEMS gyro ranges (+-20000 deg/s).
MAX_RATE_DPS: float = 1e5
#: Smallest noise (standard deviation of the samples analysed about their mean) accepted,
#: deg/s: the quietest navigation-grade gyros show some 1e-5 deg/s per sample; below 1e-9 the
#: Allan variances and PSDs (squares of the values) approach the float64 underflow and the
#: fitted figures leave the sane range of a scenario number (1e-12 .. 1e12).
MIN_NOISE_DPS: float = 1e-9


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
    scale = max(abs(lo), abs(hi))
    std = float(np.std(used_dps / scale)) * scale  # scaled: the squares of 1e-200 underflow
    if not std >= MIN_NOISE_DPS:
        tiny = " (subnormal values)" if scale < np.finfo(float).tiny else ""
        raise ScenarioError(
            file,
            "--column",
            f"column '{column}' has a noise of {std:.3g} deg/s (standard deviation about its mean, "
            f"{used_dps.size} samples; largest |value| {scale:.3g} deg/s{tiny}), below {MIN_NOISE_DPS:g} deg/s: too "
            "small to fit (no gyro is that quiet; the Allan and PSD statistics underflow): not a rate record in "
            "deg/s, or --units is wrong",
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


@contextmanager
def fit_failures(file: Path, column: str, sample_hz: float) -> Iterator[None]:
    """A fit of a record that :func:`read_record` accepted but whose numbers the fit cannot
    carry (a figure outside the sane range of a preset's numbers, a non-finite statistic,
    a singular system) is refused as that input, one line naming the column and the rate,
    not left as a traceback."""
    try:
        with np.errstate(all="ignore"):
            yield
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # ValidationError is a ValueError
        why = _why(exc)
        raise ScenarioError(
            file,
            "--column",
            f"column '{column}' at --sample-hz {sample_hz:g} cannot be fitted ({why}): its statistics at that rate "
            "overflow, or give figures outside the sane range of a number; check --sample-hz and --units",
        ) from None


def _why(exc: Exception) -> str:
    """A short reason for a failed fit: a pydantic error's first message, else the exception's."""
    errors = getattr(exc, "errors", None)
    if callable(errors):
        try:
            err = errors()[0]
            return f"{'.'.join(str(x) for x in err['loc'])}: {base_message(err)}"
        except Exception:  # noqa: BLE001 - best effort
            pass
    return f"{type(exc).__name__}: {' '.join(str(exc).split())[:160]}"
