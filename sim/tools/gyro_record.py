"""A zero-rate gyro recording read from a CSV: one rate column, its timing, its rest segments.

Holds :class:`TimingCheck`, :class:`GyroRecord` and :func:`read_record` (used by
``losim fit-gyro``, :mod:`sim.tools.fitgyro`, and by ``losim denoise``,
:mod:`sim.tools.denoise`), with the constants of the checks.  What the file's layout
means:

* comment lines start with ``#`` and are kept as provenance; the first other line names
  the columns;
* a time column (``t_s``, ``t``, ``time``, ``time_s``, ``timestamp``) is not used to
  resample: the record is taken as uniformly sampled at ``sample_hz`` (a sensor samples on
  its own clock; host timestamps say when samples ARRIVED).  It is checked instead: the
  rate it implies (least-squares slope of time against sample index) must agree with
  ``sample_hz`` within 5 %, and the jitter about that uniform grid is reported;
* a ``movement`` column (BROAD trials) selects the rest segments, ``movement == 0``, each
  trimmed by 1 s at both ends; segments are analysed separately and pooled, never joined.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from models.base.errors import ScenarioError, number
from models.base.schema import MAX_MAGNITUDE, MIN_MAGNITUDE
from models.base.textfile import check_regular, read_text, size_text, text_size_estimate
from sim.tools.gyro_record_checks import check_column_name, check_rate_values

__all__ = [
    "MIN_SAMPLES",
    "REST_TRIM_S",
    "RATE_TOLERANCE",
    "TIME_COLUMNS",
    "REST_COLUMN",
    "TimingCheck",
    "GyroRecord",
    "read_record",
    "check_records_memory",
    "MAX_RECORD_BYTES",
    "RECORD_MEMORY_FACTOR",
]

#: Shortest record (or rest segment) analysed, samples.
MIN_SAMPLES: int = 1000
#: Trimmed from both ends of every rest segment, s (the sensor is picked up or set down).
REST_TRIM_S: float = 1.0
#: Largest disagreement between ``sample_hz`` and the rate the timestamps imply.
RATE_TOLERANCE: float = 0.05
#: The largest record read (bytes of CSV text, after gunzip): 1 GiB, some 30 million rows.
MAX_RECORD_BYTES: int = 2**30
#: Memory a record takes while it is read and parsed, in units of its text's size (the text,
#: its lines, the column's strings, the floats): "about ten times its size".
RECORD_MEMORY_FACTOR: int = 10
TIME_COLUMNS: tuple[str, ...] = ("t_s", "t", "time", "time_s", "timestamp")
REST_COLUMN: str = "movement"


# ---------------------------------------------------------------------------- input


@dataclass(frozen=True)
class TimingCheck:
    """What a time column says about the sampling (times in s).

    ``rate_hz`` is ``1 / slope`` of the least-squares line time = t0 + slope * index;
    ``residual_*`` are the timestamps' deviations from that uniform grid (the jitter);
    ``given_error`` is ``sample_hz / rate_hz - 1``.
    """

    column: str
    n: int
    span_s: float
    rate_hz: float
    median_dt_s: float
    mean_dt_s: float
    min_dt_s: float
    max_dt_s: float
    std_dt_s: float
    residual_rms_s: float
    residual_max_s: float
    given_hz: float
    given_error: float


@dataclass(frozen=True)
class GyroRecord:
    """A rate column read from a recording, in deg/s, split into analysed segments."""

    file: Path
    column: str
    units: str
    segments: list[np.ndarray]
    starts: list[int]
    n_rows: int
    comments: list[str]
    timing: TimingCheck | None
    rest_column: str | None
    quantum_dps: float
    mean_dps: float

    @property
    def n_used(self) -> int:
        """Samples analysed (over all segments)."""
        return sum(len(s) for s in self.segments)


_WHY = "the record is read whole, at about ten times its size in memory; cut it into pieces"


def check_records_memory(files: list[Path], available: int | None = None) -> None:
    """Refuse, before any is read, records whose reading would not fit in memory: read one
    after the other, each at :data:`RECORD_MEMORY_FACTOR` times its text's size
    (:func:`models.base.textfile.text_size_estimate`, at most :data:`MAX_RECORD_BYTES`), the
    others' samples kept meanwhile (less than their text); at most
    :data:`sim.core.limits.MEMORY_FRACTION` of ``available`` (default: ``MemAvailable``).

    Raises
    ------
    ScenarioError
        Against a file missing, not a regular file or beyond the cap (its size, or the
        size its gzip trailer records); against the largest one, beyond the memory.
    """
    from sim.core.limits import check_in_memory

    sizes = []
    for f in files:
        check_regular(f, "", MAX_RECORD_BYTES, "CSV", _WHY)
        est = text_size_estimate(f)
        if est > MAX_RECORD_BYTES:  # a gzip trailer's size is at most the text's
            raise ScenarioError(
                f,
                "",
                f"more than {size_text(MAX_RECORD_BYTES)} once decompressed (its gzip trailer records {est} bytes); "
                f"at most {size_text(MAX_RECORD_BYTES)} of CSV text is read ({_WHY})",
            )
        sizes.append(est)
    if not sizes:
        return
    big = max(range(len(sizes)), key=sizes.__getitem__)
    need = RECORD_MEMORY_FACTOR * sizes[big] + sum(sizes) - sizes[big]
    times = f"{size_text(sizes[big])} of CSV text, about {RECORD_MEMORY_FACTOR} times that in memory"
    what = f"reading the record ({times})"
    if len(files) > 1:
        what = f"reading {len(files)} records (the largest {times} while it is read)"
    check_in_memory(need, files[big], "", what, "cut the record into pieces or free some memory", available)


def _open_text(file: Path) -> list[str]:
    """The record's lines (:func:`models.base.textfile.read_text`: the cap, gzip, BOM, UTF-8),
    once :func:`check_records_memory` has found room for them."""
    check_records_memory([file])
    return read_text(file, "", MAX_RECORD_BYTES, "CSV", _WHY).splitlines()


def _column(file: Path, lines: list[str], first: int, idx: int, ncol: int, key: str, name: str) -> np.ndarray:
    """Column ``idx`` of the data lines ``lines[first:]`` as floats; errors name the line."""
    vals: list[str] = []
    for ln, line in enumerate(lines[first:], start=first + 1):
        parts = line.split(",")
        if len(parts) != ncol:
            raise ScenarioError(file, key, f"line {ln}: {len(parts)} fields, the header has {ncol}")
        vals.append(parts[idx])
    text = "".join(vals)
    try:  # plain decimal ASCII only: Python's float() also reads '1_000' and non-ASCII digits
        if not text.isascii() or "_" in text:
            raise ValueError
        x = np.array(vals, dtype=float)
    except ValueError:
        for r, v in enumerate(vals):
            try:
                if not v.isascii() or "_" in v:
                    raise ValueError
                float(v)
            except ValueError:
                raise ScenarioError(
                    file, key, f"line {first + r + 1} (data row {r + 1}): '{v}' in column '{name}' is not a number"
                ) from None
        raise
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size == x.size and x.size:
        raise ScenarioError(
            file, key, f"every value of column '{name}' ({x.size} data rows) is not finite ({vals[0]}, ...): no data"
        )
    if bad.size:
        r = int(bad[0])
        raise ScenarioError(
            file, key, f"line {first + r + 1} (data row {r + 1}): {vals[r]} in column '{name}' is not finite"
        )
    return x


def _timing(file: Path, t: np.ndarray, name: str, first: int, sample_hz: float) -> TimingCheck:
    dt = np.diff(t)
    if np.any(dt <= 0):
        r = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise ScenarioError(
            file, name, f"line {first + r + 1}: time does not increase ({number(t[r - 1])} -> {number(t[r])})"
        )
    k = np.arange(t.size, dtype=float)
    slope, t0 = np.polyfit(k, t, 1)
    resid = t - (t0 + slope * k)
    rate = 1.0 / slope
    err = sample_hz / rate - 1.0
    if abs(err) > RATE_TOLERANCE:
        pct = f"{100 * err:+.1f}" if abs(err) < 1e4 else f"{100 * err:+.3g}"  # one short line
        raise ScenarioError(
            file,
            "--sample-hz",
            f"{sample_hz:g} Hz disagrees with the timestamps by {pct} %: column '{name}' has "
            f"{t.size} samples over {t[-1] - t[0]:.6g} s, i.e. {rate:.6g} Hz (median interval "
            f"{np.median(dt):.6g} s)",
        )
    return TimingCheck(
        column=name,
        n=int(t.size),
        span_s=float(t[-1] - t[0]),
        rate_hz=float(rate),
        median_dt_s=float(np.median(dt)),
        mean_dt_s=float(dt.mean()),
        min_dt_s=float(dt.min()),
        max_dt_s=float(dt.max()),
        std_dt_s=float(dt.std()),
        residual_rms_s=float(np.sqrt(np.mean(resid**2))),
        residual_max_s=float(np.max(np.abs(resid))),
        given_hz=float(sample_hz),
        given_error=float(err),
    )


def _quantum(x: np.ndarray) -> float:
    """The output LSB if the values sit on a grid ``u0 + k q`` (1 % of q), else 0."""
    u = np.unique(x)
    if u.size < 3:
        return 0.0
    q0 = float(np.min(np.diff(u)))
    k = np.round((u - u[0]) / q0)
    if np.max(np.abs((u - u[0]) / q0 - k)) > 0.01:
        return 0.0
    return float(np.sum(k * (u - u[0])) / np.sum(k * k))


def _rest_segments(file: Path, move: np.ndarray, first: int, sample_hz: float) -> list[tuple[int, int]]:
    bad = np.flatnonzero((move != 0) & (move != 1))
    if bad.size:
        r = int(bad[0])
        raise ScenarioError(file, REST_COLUMN, f"line {first + r + 1}: movement must be 0 or 1, got {move[r]:g}")
    rest = np.concatenate(([0], (move == 0).astype(np.int8), [0]))
    edges = np.flatnonzero(np.diff(rest))
    trim = round(REST_TRIM_S * sample_hz)
    return [
        (a + trim, b - trim) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a - 2 * trim >= MIN_SAMPLES
    ]


def read_record(file: Path, column: str, sample_hz: float, units: str) -> GyroRecord:
    """Read one rate column of a (gzipped) CSV recording, in deg/s.

    Raises
    ------
    ScenarioError
        Missing or unreadable file (key ``""``); unknown column, with the list of columns
        (``--column``); a value that is not a number or not finite, naming its line
        (``--column``); ``sample_hz <= 0`` or disagreeing with the file's timestamps
        (``--sample-hz``); unknown units or units that contradict the column's name
        (``--units``); a record (or every rest segment) shorter than :data:`MIN_SAMPLES`; a
        column that is not a gyro's rate at rest (:mod:`sim.tools.gyro_record_checks`: the
        time column, values beyond any gyro's range, constant, monotonic).
    """
    file = Path(file)
    if not (isinstance(sample_hz, int | float) and math.isfinite(sample_hz) and sample_hz > 0):
        raise ScenarioError(file, "--sample-hz", f"the sample rate must be a finite number > 0 Hz, got {sample_hz!r}")
    if not MIN_MAGNITUDE <= sample_hz <= MAX_MAGNITUDE:
        raise ScenarioError(
            file,
            "--sample-hz",
            f"{sample_hz:g} Hz is outside the sane range of every number, {MIN_MAGNITUDE:g} to {MAX_MAGNITUDE:g}",
        )
    if units not in ("dps", "rps"):
        raise ScenarioError(file, "--units", f"unknown units '{units}'; known: dps (deg/s), rps (rad/s)")
    lines = _open_text(file)
    comments = [ln[1:].strip() for ln in lines if ln.startswith("#")]
    body = [i for i, ln in enumerate(lines) if ln.strip() and not ln.startswith("#")]
    if not body:
        raise ScenarioError(file, "", "no header row and no data")
    hdr_i = body[0]
    names = [c.strip() for c in lines[hdr_i].split(",")]
    if all(re.fullmatch(r"[-+0-9.eE]+|nan|inf", c) for c in names):
        raise ScenarioError(file, "", f"line {hdr_i + 1} should name the columns, got numbers: {lines[hdr_i][:60]}")
    if column not in names:
        raise ScenarioError(file, "--column", f"no column '{column}'; columns: {', '.join(names)}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ScenarioError(file, "", f"line {hdr_i + 1}: the column name '{dup[0]}' is given twice; names must differ")
    check_column_name(file, column, TIME_COLUMNS, REST_COLUMN)
    for suffix, u in (("_rps", "rps"), ("_dps", "dps")):
        if column.endswith(suffix) and units != u:
            raise ScenarioError(file, "--units", f"column '{column}' is named in {u}, but --units is {units}")
    data = lines[hdr_i + 1 :]
    while data and not data[-1].strip():
        data.pop()
    lines = lines[: hdr_i + 1] + data
    first = hdr_i + 1
    if any(ln.startswith("#") for ln in data):
        raise ScenarioError(file, "", "comment lines after the header are not supported")
    ncol = len(names)
    if len(lines) <= first:
        raise ScenarioError(file, "--column", f"no data rows after the header (line {hdr_i + 1})")
    x = _column(file, lines, first, names.index(column), ncol, "--column", column)
    with np.errstate(over="ignore"):  # an overflow to inf is refused by check_rate_values
        x = np.degrees(x) if units == "rps" else x
    timing = None
    tname = next((c for c in TIME_COLUMNS if c in names), None)
    if tname is not None:
        t = _column(file, lines, first, names.index(tname), ncol, tname, tname)
        timing = _timing(file, t, tname, first, float(sample_hz))
    rest = None
    spans = [(0, x.size)]
    if REST_COLUMN in names:
        rest = REST_COLUMN
        move = _column(file, lines, first, names.index(REST_COLUMN), ncol, REST_COLUMN, REST_COLUMN)
        spans = _rest_segments(file, move, first, float(sample_hz))
        if not spans:
            raise ScenarioError(
                file,
                "--column",
                f"no rest segment ({REST_COLUMN} == 0) of at least {MIN_SAMPLES} samples after trimming "
                f"{REST_TRIM_S:g} s at each end",
            )
    elif x.size < MIN_SAMPLES:
        raise ScenarioError(
            file, "--column", f"record too short: {x.size} samples, the fit needs at least {MIN_SAMPLES}"
        )
    segs = [x[a:b] for a, b in spans]
    used = np.concatenate(segs)
    check_rate_values(file, column, x, used, first + 1)
    return GyroRecord(
        file=file,
        column=column,
        units=units,
        segments=segs,
        starts=[a for a, _ in spans],
        n_rows=int(x.size),
        comments=comments,
        timing=timing,
        rest_column=rest,
        quantum_dps=_quantum(used),
        mean_dps=float(used.mean()),
    )
