"""Write :class:`~sim.core.trace.RunTrace` objects to a rerun ``.rrd`` recording, and read it back.

Layout
------
Every trace of the mapping given to :func:`write_recording` lives under its own entity prefix
``/{key}`` (the key escaped with :func:`rerun.escape_entity_path_part`), so that several runs
(for instance one per denoiser) sit side by side in one file.  Under each prefix:

- ``plots/rate/{axis}/{true,gyro_raw,denoised,command}``: ``Scalars``, deg/s, a row per tick
- ``plots/los_error/{axis}``: ``Scalars``, µrad
- ``plots/motor/{axis}/{voltage,current}``: ``Scalars``, V and A
- ``plots/base_rate/{x,y,z}``: ``Scalars``, deg/s (vehicle frame)
- ``world``: static ``ViewCoordinates`` (right handed, z up)
- ``world/base``: ``Transform3D``, vehicle pose in the world
- ``world/yoke``: ``Transform3D``, payload position and yoke orientation in the world
- ``world/payload``: ``Transform3D``, payload pose in the world
- ``world/{base,yoke,payload}/body``: static ``Boxes3D`` (placeholder sizes): the payload box
  at the payload origin, the yoke as a U (two arms either side of the payload, a cross bar and
  a mast below it), the vehicle as a slab under the yoke (placed from the payload's position in
  the vehicle frame at the first tick, so the payload never sits inside the vehicle)
- ``world/payload/los``: static ``Arrows3D`` along the payload +x axis (the LOS); as a child
  of the payload transform it follows the payload
- ``info``: static ``TextDocument`` (the trace's name and meta)

``{axis}`` is one of :data:`sim.core.trace.AXES`.  The 3D transforms are flat (each one is the pose
in the world of ``/{key}/world``) and may be decimated to ``max_points_3d`` rows per run; every
plot carries all ``n`` ticks.  All time series are on the timeline ``"time"`` (a duration: the
tick time ``time_s`` rounded to the nanosecond).  A blueprint laying out one column per prefix
is stored with the recording; each 3D view's camera looks at its gimbal from the side and
behind, so the LOS ray and the payload's elevation are seen in profile.
"""

from __future__ import annotations

import json
import os
import uuid
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from sim.core.trace import AXES, BASE_AXES, RunTrace

__all__ = [
    "RATE_SERIES",
    "TIMELINE",
    "blueprint_for",
    "entity_paths",
    "entity_prefix",
    "eye_for",
    "read_recording_summary",
    "write_recording",
]

#: Name of the rerun timeline of every time series (a duration in seconds).
TIMELINE: str = "time"

#: Rate series plotted per axis: entity leaf name -> RunTrace attribute.
RATE_SERIES: dict[str, str] = {
    "true": "rate_true_dps",
    "gyro_raw": "gyro_raw_dps",
    "denoised": "gyro_denoised_dps",
    "command": "command_dps",
}

_MOTOR_SERIES: dict[str, str] = {"voltage": "motor_voltage_v", "current": "motor_current_a"}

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

# Placeholder body geometry (m): the recording shows attitudes, not a CAD model.  Each body's
# boxes are given in its own frame: (centre, half size) pairs.
_PAYLOAD_HALF_SIZE = (0.15, 0.08, 0.08)
_YOKE_BOXES: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, 0.125, -0.06), (0.04, 0.015, 0.10)),  # arm, +y side of the payload
    ((0.0, -0.125, -0.06), (0.04, 0.015, 0.10)),  # arm, -y side
    ((0.0, 0.0, -0.175), (0.04, 0.14, 0.015)),  # cross bar under the payload
    ((0.0, 0.0, -0.22), (0.05, 0.05, 0.03)),  # mast / azimuth turntable
)
_YOKE_DEPTH_M = 0.25  # from the payload origin down to the bottom of the mast
_BASE_HALF_SIZE = (0.4, 0.3, 0.05)
_LOS_LENGTH_M = 1.5
# Camera of the 3D view: looks at a point ahead of the payload along the world x axis, from
# behind and to the side (offset from that point, world frame, z up).
_EYE_TARGET_OFFSET_M = (0.4, 0.0, -0.05)
_EYE_OFFSET_M = (-0.75, -1.45, 0.5)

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


def entity_prefix(key: str) -> str:
    """Return the entity path prefix of the trace stored under ``key``.

    Parameters
    ----------
    key : str
        Key of the trace in the mapping given to :func:`write_recording`.

    Returns
    -------
    str
        ``"/" + key`` with the key escaped as one entity path part (so a key holding
        ``/``, spaces or dots stays a single level).

    Raises
    ------
    ValueError
        If ``key`` is empty.
    """
    if not key:
        raise ValueError("trace key must be a non-empty string")
    return "/" + rr.escape_entity_path_part(key)


def entity_paths(key: str) -> dict[str, str]:
    """List the time-series entities written for one trace, and what they hold.

    Parameters
    ----------
    key : str
        Key of the trace in the mapping given to :func:`write_recording`.

    Returns
    -------
    dict[str, str]
        Entity path -> kind, where kind is ``"scalar"`` (one row per tick) or
        ``"transform"`` (one row per kept 3D sample, at most ``max_points_3d``).  Static
        entities (bodies, LOS arrow, view coordinates, info) are not listed.
    """
    p = entity_prefix(key)
    out: dict[str, str] = {}
    for axis in AXES:
        for leaf in RATE_SERIES:
            out[f"{p}/plots/rate/{axis}/{leaf}"] = "scalar"
    for axis in AXES:
        out[f"{p}/plots/los_error/{axis}"] = "scalar"
    for axis in AXES:
        for leaf in _MOTOR_SERIES:
            out[f"{p}/plots/motor/{axis}/{leaf}"] = "scalar"
    for axis in BASE_AXES:
        out[f"{p}/plots/base_rate/{axis}"] = "scalar"
    for body in ("base", "yoke", "payload"):
        out[f"{p}/world/{body}"] = "transform"
    return out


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


def _xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """Convert (m, 4) scalar-first quaternions to rerun's scalar-last order, normalised."""
    q = np.asarray(quat_wxyz, dtype=np.float64)[:, [1, 2, 3, 0]]
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    if np.any(~np.isfinite(norm)) or np.any(norm == 0.0):
        raise ValueError("quaternions must be finite and non-zero")
    return np.ascontiguousarray(q / norm)


def _decimation_index(n: int, max_points: int) -> np.ndarray:
    """Indices of at most ``max_points`` ticks spread evenly over ``0..n-1`` (ends kept)."""
    if max_points >= n:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0.0, n - 1, max_points)).astype(np.int64))


def _time_column(time_s: np.ndarray) -> rr.TimeColumn:
    """The ``"time"`` index column, rounded to whole nanoseconds.

    Rerun stores durations as int64 nanoseconds and truncates float seconds, which would put
    tick ``k / 1000`` at ``k`` ms minus 1 ns for some ``k``: round here instead.
    """
    ns = np.round(np.asarray(time_s, dtype=np.float64) * 1e9).astype(np.int64)
    return rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))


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
    time_col = _time_column(np.asarray(trace.time_s, dtype=np.float64))
    for j, axis in enumerate(AXES):
        for leaf, attr in RATE_SERIES.items():
            values = np.asarray(getattr(trace, attr))[:, j]
            _send_scalars(rec, f"{prefix}/plots/rate/{axis}/{leaf}", time_col, values, leaf, None)
    for j, axis in enumerate(AXES):
        values = np.asarray(trace.los_error_urad)[:, j]
        _send_scalars(rec, f"{prefix}/plots/los_error/{axis}", time_col, values, axis, None)
    for j, axis in enumerate(AXES):
        for leaf, attr in _MOTOR_SERIES.items():
            unit = "V" if leaf == "voltage" else "A"
            values = np.asarray(getattr(trace, attr))[:, j]
            _send_scalars(rec, f"{prefix}/plots/motor/{axis}/{leaf}", time_col, values, leaf, unit)
    for j, axis in enumerate(BASE_AXES):
        values = np.asarray(trace.base_rate_dps)[:, j]
        label = _BASE_AXIS_NAMES.get(axis, axis)
        _send_scalars(rec, f"{prefix}/plots/base_rate/{axis}", time_col, values, axis, None, label)


def _rotate(quat_wxyz: np.ndarray, v: np.ndarray, inverse: bool = False) -> np.ndarray:
    """Rotate the 3-vector ``v`` by the unit quaternion ``quat_wxyz`` (or by its inverse)."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    q = q / np.linalg.norm(q)
    w, u = q[0], q[1:] * (-1.0 if inverse else 1.0)
    v = np.asarray(v, dtype=np.float64)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def _payload_in_base(trace: RunTrace) -> np.ndarray:
    """Payload origin in the vehicle frame at the first tick (the gimbal's mounting point)."""
    d = np.asarray(trace.payload_pos_m[0], dtype=np.float64) - np.asarray(trace.base_pos_m[0], dtype=np.float64)
    return _rotate(np.asarray(trace.base_quat_wxyz[0]), d, inverse=True)


def eye_for(trace: RunTrace) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Camera of a trace's 3D view: ``(position, look_target)`` in its world frame.

    Looks at a point ahead of the payload's first position (so the payload and most of the
    LOS ray are in view) from behind, to the right of the LOS and above.
    """
    target = np.asarray(trace.payload_pos_m[0], dtype=np.float64) + np.asarray(_EYE_TARGET_OFFSET_M)
    if not np.all(np.isfinite(target)):
        target = np.asarray(_EYE_TARGET_OFFSET_M, dtype=np.float64)
    position = target + np.asarray(_EYE_OFFSET_M)
    return tuple(float(x) for x in position), tuple(float(x) for x in target)  # type: ignore[return-value]


def _log_scene(rec: rr.RecordingStream, prefix: str, trace: RunTrace, max_points_3d: int) -> None:
    """Send the (decimated) body poses and the static geometry under ``prefix/world``."""
    n = len(trace.time_s)
    idx = _decimation_index(n, max_points_3d)
    time_col = _time_column(np.asarray(trace.time_s, dtype=np.float64)[idx])
    world = f"{prefix}/world"
    rec.log(world, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    poses = {
        "base": (trace.base_pos_m, trace.base_quat_wxyz),
        "yoke": (trace.payload_pos_m, trace.yoke_quat_wxyz),
        "payload": (trace.payload_pos_m, trace.payload_quat_wxyz),
    }
    for body, (pos, quat) in poses.items():
        rec.send_columns(
            f"{world}/{body}",
            indexes=[time_col],
            columns=rr.Transform3D.columns(
                translation=np.ascontiguousarray(np.asarray(pos, dtype=np.float64)[idx]),
                quaternion=_xyzw(np.asarray(quat)[idx]),
            ),
        )

    # The vehicle slab sits under the yoke's mast, wherever the gimbal is mounted.
    mount = _payload_in_base(trace)
    if not np.all(np.isfinite(mount)):
        mount = np.zeros(3)
    base_centre = mount - np.array([0.0, 0.0, _YOKE_DEPTH_M + _BASE_HALF_SIZE[2]])
    bodies = {
        "base": ([tuple(base_centre)], [_BASE_HALF_SIZE], (110, 120, 90)),
        "yoke": ([c for c, _ in _YOKE_BOXES], [h for _, h in _YOKE_BOXES], (150, 150, 160)),
        "payload": ([(0.0, 0.0, 0.0)], [_PAYLOAD_HALF_SIZE], (60, 90, 160)),
    }
    for body, (centres, halves, color) in bodies.items():
        rec.log(
            f"{world}/{body}/body",
            rr.Boxes3D(centers=centres, half_sizes=halves, colors=[color], fill_mode="solid"),
            static=True,
        )
    rec.log(
        f"{world}/payload/los",
        rr.Arrows3D(
            vectors=[[_LOS_LENGTH_M, 0.0, 0.0]],
            colors=[(230, 40, 40)],
            radii=[0.01],
            labels=["LOS"],
        ),
        static=True,
    )


def _log_info(rec: rr.RecordingStream, prefix: str, key: str, trace: RunTrace) -> None:
    """Log the run's name and metadata as a static markdown document."""
    meta = json.dumps(trace.meta, indent=2, sort_keys=True, default=str)
    text = f"# {key}\n\nname: `{trace.name}`\n\n```json\n{meta}\n```\n"
    rec.log(f"{prefix}/info", rr.TextDocument(text, media_type="text/markdown"), static=True)


def _column_for(key: str, eye: tuple[Sequence[float], Sequence[float]] | None = None) -> rrb.Vertical:
    """Blueprint column of one trace: rate per axis, LOS error, motor, base rate, 3D view."""
    p = entity_prefix(key)
    link = rrb.TimeAxis(link="LinkToGlobal")
    rate = rrb.Horizontal(
        *(
            rrb.TimeSeriesView(origin=f"{p}/plots/rate/{axis}", name=f"{key}: {axis} rate [deg/s]", axis_x=link)
            for axis in AXES
        )
    )
    los = rrb.TimeSeriesView(origin=f"{p}/plots/los_error", name=f"{key}: LOS error [µrad]", axis_x=link)
    motor = rrb.Horizontal(
        *(
            rrb.TimeSeriesView(origin=f"{p}/plots/motor/{axis}", name=f"{key}: {axis} motor [V, A]", axis_x=link)
            for axis in AXES
        )
    )
    base = rrb.TimeSeriesView(origin=f"{p}/plots/base_rate", name=f"{key}: base rate [deg/s]", axis_x=link)
    eye_controls = None
    if eye is not None:
        position, target = eye
        eye_controls = rrb.EyeControls3D(
            kind="Orbital", position=list(position), look_target=list(target), eye_up=[0.0, 0.0, 1.0]
        )
    scene = rrb.Spatial3DView(origin=f"{p}/world", name=f"{key}: 3D", eye_controls=eye_controls)
    return rrb.Vertical(rate, los, motor, base, scene, row_shares=[3, 2, 2, 2, 4], name=key)


def blueprint_for(
    keys: list[str],
    eyes: Mapping[str, tuple[Sequence[float], Sequence[float]]] | None = None,
) -> rrb.Blueprint:
    """Build the viewer layout for the given trace keys.

    Parameters
    ----------
    keys : list of str
        Keys of the traces, in display order.
    eyes : mapping or None, default None
        Key -> ``(position, look_target)`` of the camera of that key's 3D view, in its world
        frame (see :func:`eye_for`); keys left out get rerun's automatic camera.

    Returns
    -------
    rerun.blueprint.Blueprint
        One column per key (rate per axis, LOS error, motor per axis, base rate, 3D view),
        the columns side by side in a ``Horizontal`` container, all time axes linked.  The
        blueprint panel is shown; the selection panel starts collapsed and the time panel
        shows only its playback bar, to leave the room to the plots.
    """
    eyes = eyes or {}
    return rrb.Blueprint(
        rrb.Horizontal(*(_column_for(k, eyes.get(k)) for k in keys)),
        rrb.BlueprintPanel(state="expanded"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
        auto_views=False,
        collapse_panels=False,
    )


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
            _log_scene(rec, prefix, trace, max_points_3d)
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
