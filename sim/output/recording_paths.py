"""Entity layout of a losim rerun recording: the entity paths, the series, the timeline.

Holds :data:`TIMELINE`, :data:`RATE_SERIES`, :data:`MOTOR_SERIES`, :func:`entity_prefix`,
:func:`entity_paths` and :func:`time_column`, shared by the writer
(:mod:`sim.output.recording`), the 3D scene (:mod:`sim.output.recording_scene`) and the
viewer layout (:mod:`sim.output.recording_blueprint`).

Layout
------
Every trace of the mapping given to :func:`sim.output.recording.write_recording` lives under
its own entity prefix ``/{key}`` (the key escaped with :func:`rerun.escape_entity_path_part`),
so that several runs (for instance one per denoiser) sit side by side in one file.  Under
each prefix:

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

import numpy as np
import rerun as rr

from sim.core.trace import AXES, BASE_AXES

__all__ = [
    "MOTOR_SERIES",
    "RATE_SERIES",
    "TIMELINE",
    "entity_paths",
    "entity_prefix",
    "time_column",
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

#: Motor series plotted per axis: entity leaf name -> RunTrace attribute.
MOTOR_SERIES: dict[str, str] = {"voltage": "motor_voltage_v", "current": "motor_current_a"}


def entity_prefix(key: str) -> str:
    """Return the entity path prefix of the trace stored under ``key``.

    Parameters
    ----------
    key : str
        Key of the trace in the mapping given to :func:`sim.output.recording.write_recording`.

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
        Key of the trace in the mapping given to :func:`sim.output.recording.write_recording`.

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
        for leaf in MOTOR_SERIES:
            out[f"{p}/plots/motor/{axis}/{leaf}"] = "scalar"
    for axis in BASE_AXES:
        out[f"{p}/plots/base_rate/{axis}"] = "scalar"
    for body in ("base", "yoke", "payload"):
        out[f"{p}/world/{body}"] = "transform"
    return out


def time_column(time_s: np.ndarray) -> rr.TimeColumn:
    """The ``"time"`` index column, rounded to whole nanoseconds.

    Rerun stores durations as int64 nanoseconds and truncates float seconds, which would put
    tick ``k / 1000`` at ``k`` ms minus 1 ns for some ``k``: round here instead.
    """
    ns = np.round(np.asarray(time_s, dtype=np.float64) * 1e9).astype(np.int64)
    return rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))
