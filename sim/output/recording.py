"""Write :class:`~sim.core.trace.RunTrace` objects to a rerun ``.rrd`` recording, and read it back.

Holds :func:`write_recording` (the time series under ``{prefix}/plots``, the scene of
:mod:`sim.output.recording_scene`, the info document and the blueprint of
:mod:`sim.output.recording_blueprint`) and :func:`read_recording_summary`.  The entity
layout is described in :mod:`sim.output.recording_paths`.
"""

from __future__ import annotations

import json
import os
import uuid
from collections import defaultdict
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import rerun as rr

from sim.core.trace import AXES, BASE_AXES, RunTrace
from sim.output.recording_blueprint import blueprint_for, eye_for
from sim.output.recording_paths import MOTOR_SERIES, RATE_SERIES, entity_prefix, time_column
from sim.output.recording_scene import log_scene

__all__ = [
    "read_recording_summary",
    "write_recording",
]

_SERIES_STYLE: dict[str, tuple[tuple[int, ...], float]] = {
    # leaf name -> (RGB or RGBA, line width in UI points).  The raw gyro is translucent: at
    # 1 kHz its noise would otherwise paint over the true and denoised rates.
    "true": ((40, 40, 40), 1.5),
    "gyro_raw": ((230, 120, 120, 140), 0.75),
    "denoised": ((30, 110, 220), 1.5),
    "command": ((40, 170, 70), 1.5),
    "voltage": ((200, 110, 20), 1.0),
    "current": ((120, 60, 190), 1.0),
    "azimuth": ((30, 110, 220), 1.0),
    "elevation": ((220, 60, 60), 1.0),
    "x": ((220, 60, 60), 1.0),
    "y": ((40, 170, 70), 1.0),
    "z": ((30, 110, 220), 1.0),
}

# Vehicle axes x, y, z are roll, pitch and yaw (see models.disturbance).
_BASE_AXIS_NAMES: dict[str, str] = {"x": "x (roll)", "y": "y (pitch)", "z": "z (yaw)"}

_FIELDS_N2 = (
    "rate_true_dps",
    "gyro_raw_dps",
    "gyro_denoised_dps",
    "command_dps",
    "los_error_urad",
    "motor_voltage_v",
    "motor_current_a",
)
_FIELDS_N3 = ("base_rate_dps", "base_pos_m", "payload_pos_m")
_FIELDS_N4 = ("base_quat_wxyz", "yoke_quat_wxyz", "payload_quat_wxyz")


def _check_trace(key: str, trace: RunTrace) -> int:
    """Validate the array shapes of ``trace`` and return its number of ticks."""
    t = np.asarray(trace.time_s)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"trace {key!r}: time_s must be a non-empty 1-D array, got {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ValueError(f"trace {key!r}: time_s must be finite and non-decreasing")
    n = t.size
    for names, width in ((_FIELDS_N2, 2), (_FIELDS_N3, 3), (_FIELDS_N4, 4)):
        for name in names:
            shape = np.shape(getattr(trace, name))
            if shape != (n, width):
                raise ValueError(f"trace {key!r}: {name} has shape {shape}, expected ({n}, {width})")
    return n


def _style(leaf: str, unit: str | None, label: str | None = None) -> rr.SeriesLines:
    """Static line style of a series; the legend shows ``label`` (default ``leaf``), with
    ``[unit]`` appended when given (for views whose series have different units)."""
    color, width = _SERIES_STYLE.get(leaf, ((128, 128, 128), 1.0))
    name = label or leaf
    if unit:
        name = f"{name} [{unit}]"
    return rr.SeriesLines(colors=[color], widths=[width], names=[name])


def _send_scalars(
    rec: rr.RecordingStream,
    path: str,
    time_col: rr.TimeColumn,
    values: np.ndarray,
    leaf: str,
    unit: str | None,
    label: str | None = None,
) -> None:
    """Send one scalar series as a column, with its static line style."""
    rec.log(path, _style(leaf, unit, label), static=True)
    rec.send_columns(
        path,
        indexes=[time_col],
        columns=rr.Scalars.columns(scalars=np.ascontiguousarray(values, dtype=np.float64)),
    )


def _log_plots(rec: rr.RecordingStream, prefix: str, trace: RunTrace) -> None:
    """Send every time series of ``trace`` under ``prefix/plots``.

    Legend names carry a unit only in the motor views (volts and amps share a plot); the
    other views have one unit, given in the view's title.
    """
    time_col = time_column(np.asarray(trace.time_s, dtype=np.float64))
    for j, axis in enumerate(AXES):
        for leaf, attr in RATE_SERIES.items():
            values = np.asarray(getattr(trace, attr))[:, j]
            _send_scalars(rec, f"{prefix}/plots/rate/{axis}/{leaf}", time_col, values, leaf, None)
    for j, axis in enumerate(AXES):
        values = np.asarray(trace.los_error_urad)[:, j]
        _send_scalars(rec, f"{prefix}/plots/los_error/{axis}", time_col, values, axis, None)
    for j, axis in enumerate(AXES):
        for leaf, attr in MOTOR_SERIES.items():
            unit = "V" if leaf == "voltage" else "A"
            values = np.asarray(getattr(trace, attr))[:, j]
            _send_scalars(rec, f"{prefix}/plots/motor/{axis}/{leaf}", time_col, values, leaf, unit)
    for j, axis in enumerate(BASE_AXES):
        values = np.asarray(trace.base_rate_dps)[:, j]
        label = _BASE_AXIS_NAMES.get(axis, axis)
        _send_scalars(rec, f"{prefix}/plots/base_rate/{axis}", time_col, values, axis, None, label)


def _log_info(rec: rr.RecordingStream, prefix: str, key: str, trace: RunTrace) -> None:
    """Log the run's name and metadata as a static markdown document."""
    meta = json.dumps(trace.meta, indent=2, sort_keys=True, default=str)
    text = f"# {key}\n\nname: `{trace.name}`\n\n```json\n{meta}\n```\n"
    rec.log(f"{prefix}/info", rr.TextDocument(text, media_type="text/markdown"), static=True)


def write_recording(
    path: Path,
    traces: Mapping[str, RunTrace],
    *,
    application_id: str = "losim",
    recording_id: str | None = None,
    max_points_3d: int = 2000,
) -> Path:
    """Write one or several run traces to a single ``.rrd`` file, atomically.

    Parameters
    ----------
    path : Path
        Destination file (conventionally ``*.rrd``); its folder must exist.  An existing file
        is replaced only once the new one is complete.
    traces : Mapping[str, RunTrace]
        Traces to store, each under the entity prefix :func:`entity_prefix` of its key.  A
        single run is a mapping of one.
    application_id : str, default "losim"
        Rerun application id (the viewer groups recordings and blueprints by it).
    recording_id : str or None, default None
        Rerun recording id; ``None`` draws a random one.
    max_points_3d : int, default 2000
        Maximum number of pose samples per trace for the 3D scene (evenly spaced, first and
        last tick kept).  The plots always hold every tick.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        If ``traces`` is empty, a key is empty, ``max_points_3d < 2`` or a trace's arrays do
        not have the documented shapes.

    Notes
    -----
    Data is sent as columns (``rr.send_columns``) through a dedicated
    :class:`rerun.RecordingStream` saving to a temporary file next to ``path``; the stream is
    flushed and disconnected (which writes the footer and closes the file), the file is synced
    to disk, then renamed onto ``path``.  On any error the temporary file is removed and
    ``path`` is left as it was.
    """
    path = Path(path)
    if not traces:
        raise ValueError("traces must hold at least one RunTrace")
    if max_points_3d < 2:
        raise ValueError(f"max_points_3d must be >= 2, got {max_points_3d}")
    keys = list(traces)
    prefixes = [entity_prefix(k) for k in keys]
    if len(set(prefixes)) != len(prefixes):
        raise ValueError(f"trace keys map to duplicate entity prefixes: {keys}")
    for key in keys:
        _check_trace(key, traces[key])

    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    try:
        eyes = {k: eye_for(traces[k]) for k in keys}
        rec.save(tmp, default_blueprint=blueprint_for(keys, eyes))
        for key, prefix in zip(keys, prefixes, strict=True):
            trace = traces[key]
            _log_plots(rec, prefix, trace)
            log_scene(rec, prefix, trace, max_points_3d)
            _log_info(rec, prefix, key, trace)
        rec.flush()
        rec.disconnect()
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            rec.disconnect()
        finally:
            tmp.unlink(missing_ok=True)
        raise
    return path


def read_recording_summary(path: Path) -> dict[str, int]:
    """Count what each entity of a recording holds.

    Parameters
    ----------
    path : Path
        A ``.rrd`` file, e.g. written by :func:`write_recording`.

    Returns
    -------
    dict[str, int]
        Entity path -> number of time-stamped rows logged to it (summed over the chunks of the
        first recording store), or, for an entity that holds static data only, its number of
        static rows.  So a scalar series written by :func:`write_recording` counts one row per
        tick (its static line style is not counted), a decimated pose one row per kept sample
        and a static body 1.  Sorted by path; rerun's internal entities (``/__properties``
        ...) are left out.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    """
    from rerun.chunk import RrdReader

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"recording not found: {path}")
    temporal: dict[str, int] = defaultdict(int)
    static: dict[str, int] = defaultdict(int)
    for chunk in RrdReader(path).stream().to_chunks():
        entity = str(chunk.entity_path)
        if entity.startswith("/__"):
            continue
        target = static if chunk.is_static else temporal
        target[entity] += int(chunk.num_rows)
    counts = {e: temporal.get(e) or static[e] for e in set(temporal) | set(static)}
    return dict(sorted(counts.items()))
