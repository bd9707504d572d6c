"""The gimbal axis names and the vehicle axis names (ground floor: imports nothing of losim).

``AXES`` = (azimuth, elevation): the LOS and rate quantities are resolved in the payload
frame under these names (azimuth = cross-elevation), see ``docs/conventions.md``.
"""

from __future__ import annotations

__all__ = ["AXES", "BASE_AXES"]

AXES: tuple[str, str] = ("azimuth", "elevation")
BASE_AXES: tuple[str, str, str] = ("x", "y", "z")
