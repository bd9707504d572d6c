"""The viewer layout stored with a losim rerun recording: one column per run, its 3D camera.

Holds :func:`eye_for` (the camera of a trace's 3D view) and :func:`blueprint_for` (one
column per trace key: rate per axis, LOS error, motor per axis, base rate, 3D view), over
the entity layout of :mod:`sim.output.recording_paths`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun.blueprint as rrb

from sim.core.trace import AXES, RunTrace
from sim.output.recording_paths import entity_prefix

__all__ = ["blueprint_for", "eye_for"]

# Camera of the 3D view: looks at a point ahead of the payload along the world x axis, from
# behind and to the side (offset from that point, world frame, z up).
_EYE_TARGET_OFFSET_M = (0.4, 0.0, -0.05)
_EYE_OFFSET_M = (-0.75, -1.45, 0.5)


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
