"""Write :class:`~sim.core.trace.RunTrace` objects to a rerun ``.rrd`` recording, and read it back.

Holds :func:`write_recording` (the time series under ``{prefix}/plots``, the scene of
:mod:`sim.output.recording_scene`, the info document and the blueprint of
:mod:`sim.output.recording_blueprint`) and :func:`read_recording_summary`.  The entity
layout is described in :mod:`sim.output.recording_paths`.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from sim.core.trace import RunTrace
from sim.output.recording_paths import entity_prefix
from sim.output.recording_stream import DEFAULT_MAX_MB, RecordingWriter

__all__ = [
    "read_recording_summary",
    "write_recording",
]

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


def write_recording(
    path: Path,
    traces: Mapping[str, RunTrace],
    *,
    application_id: str = "losim",
    recording_id: str | None = None,
    max_points_3d: int = 2000,
    max_bytes: float = DEFAULT_MAX_MB * 1e6,
    full_rate_ticks: int = 60_000,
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
        last tick kept).
    max_bytes, full_rate_ticks
        The size cap of the file and the ticks recorded at every tick before a long trace
        becomes a min/max envelope (:func:`sim.output.recording_stream.decimation`); the
        plots hold every tick of a trace that fits.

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
    The traces go through :class:`sim.output.recording_stream.RecordingWriter` (as a run's
    chunks do): data is sent as columns (``rr.send_columns``) through a dedicated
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
    with RecordingWriter(
        path,
        max_bytes=max_bytes,
        full_rate_ticks=full_rate_ticks,
        n_traces=len(keys),
        max_points_3d=max_points_3d,
        application_id=application_id,
        recording_id=recording_id,
    ) as w:
        for key in keys:
            trace = traces[key]
            sink = w.sink(key, len(trace.time_s), trace.meta)
            sink.add(trace, 0)
            sink.end()
        w.close()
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
