"""The 3D scene of a losim rerun recording: body poses and the placeholder geometry.

Holds :func:`log_scene`, which sends under ``{prefix}/world`` the (decimated) poses of the
base, yoke and payload, their static boxes and the LOS arrow (entity layout:
:mod:`sim.output.recording_paths`), with the body geometry and the helpers it needs.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from sim.core.trace import RunTrace
from sim.output.recording_paths import time_column

__all__ = ["log_scene"]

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


def log_scene(rec: rr.RecordingStream, prefix: str, trace: RunTrace, max_points_3d: int) -> None:
    """Send the (decimated) body poses and the static geometry under ``prefix/world``."""
    n = len(trace.time_s)
    idx = _decimation_index(n, max_points_3d)
    time_col = time_column(np.asarray(trace.time_s, dtype=np.float64)[idx])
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
