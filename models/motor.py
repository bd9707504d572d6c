"""DC motor parameters of a gimbal axis, and motor presets taken from datasheets.

A scenario's ``motor`` section either names a preset (a YAML file in
``models/presets/motors/``) or gives every parameter itself; keys given explicitly
override the preset's.  All values are SI, per motor as seen at its two terminals
(brushed) or per the equivalent DC motor of a brushless one driven in torque mode:

    V = R i + L di/dt + Ke w,      torque = Kt i,      |i| <= peak_current_a

In SI units a motor's torque constant (N·m/A) and back-EMF constant (V·s/rad) are the
same number (energy conservation); datasheets differ a little by rounding and by the
temperature of the measurement.  Conversions used by the presets:
``1 oz-in = 7.0615518e-3 N·m``, ``1 V/krpm = 1 / 104.71976 V·s/rad``,
``1 oz-in-s^2 = 7.0615518e-3 kg·m^2``, ``R = (Kt / Km)^2`` from the motor constant
``Km = Kt / sqrt(R)``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError

from models.base.errors import ScenarioError, excerpt
from models.base.schema import NonNeg, Pos, StrictModel, error_message
from models.base.yamlio import is_file, read_yaml_cached

__all__ = ["MotorConfig", "REQUIRED_FIELDS", "resolve_motor", "list_motor_presets"]

_PRESET_DIR = Path(__file__).parent / "presets" / "motors"

#: Fields that must be set once the preset and the explicit keys are merged.
REQUIRED_FIELDS: tuple[str, ...] = (
    "resistance_ohm",
    "inductance_h",
    "torque_constant_nm_per_a",
    "back_emf_v_s_per_rad",
    "rotor_inertia_kgm2",
    "peak_current_a",
)


class MotorConfig(StrictModel):
    """The ``motor`` section of a gimbal axis (SI units; see the module docstring)."""

    preset: str | None = Field(None, description="Name of a motor preset (models/presets/motors/NAME.yaml).")
    source: str | None = Field(None, description="Where the values come from (datasheet, revision, page, notes).")
    resistance_ohm: Pos | None = Field(None, description="Terminal (line-to-line) winding resistance R, ohm.")
    inductance_h: NonNeg | None = Field(None, description="Terminal (line-to-line) winding inductance L, H.")
    torque_constant_nm_per_a: Pos | None = Field(None, description="Torque constant (torque sensitivity) Kt, N·m/A.")
    back_emf_v_s_per_rad: Pos | None = Field(
        None, description="Back-EMF constant Ke, V·s/rad (equals Kt in SI for an ideal motor)."
    )
    rotor_inertia_kgm2: NonNeg | None = Field(None, description="Rotor moment of inertia about the axis, kg·m^2.")
    peak_current_a: Pos | None = Field(None, description="Peak (saturation) current, A: the motor current limit.")


def list_motor_presets() -> list[str]:
    """Names of the motor presets shipped in ``models/presets/motors/``, sorted."""
    return sorted(p.stem for p in _PRESET_DIR.glob("*.yaml"))


def _load_preset(name: str, key: str, file: str | Path | None) -> dict[str, Any]:
    if not re.fullmatch(r"[A-Za-z0-9_\-]+", name) or not is_file(_PRESET_DIR / f"{name}.yaml"):
        known = list_motor_presets()
        raise ScenarioError(
            file,
            f"{key}.preset",
            f"unknown motor preset {excerpt(name)}; known presets: {', '.join(known) or '(none)'}",
        )
    path = _PRESET_DIR / f"{name}.yaml"
    data = read_yaml_cached(path)
    if not isinstance(data, dict):
        raise ScenarioError(path, "", "a motor preset must be a mapping of MotorConfig keys")
    if "preset" in data:
        raise ScenarioError(path, "preset", "a preset cannot name another preset")
    try:
        MotorConfig.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise ScenarioError(path, where, error_message(first)) from exc
    return data


def resolve_motor(cfg: MotorConfig, key: str, file: str | Path | None = None) -> MotorConfig:
    """Merge a motor section with its preset and check that every parameter is set.

    The preset's values come first; then every key the user set explicitly
    (``cfg.model_fields_set``, so an explicit ``null`` unsets a preset value) overrides
    them.  When explicit keys override a preset and ``source`` is not set, the preset's
    ``source`` is kept with a note naming the overridden keys.

    Parameters
    ----------
    cfg
        The motor section as written in the scenario.
    key
        Dotted scenario key of the section, e.g. ``"gimbal.azimuth.motor"``.
    file
        The scenario file, for error messages.

    Returns
    -------
    MotorConfig
        A new config with every field of :data:`REQUIRED_FIELDS` set.

    Raises
    ------
    ScenarioError
        Unknown preset (listing the known ones), an unreadable or invalid preset file,
        or a required field that neither the preset nor the scenario gives
        (key ``f"{key}.<field>"``).
    """
    merged: dict[str, Any] = {}
    if cfg.preset is not None:
        merged.update(_load_preset(cfg.preset, key, file))
    explicit = {f: getattr(cfg, f) for f in cfg.model_fields_set if f != "preset"}
    overridden = sorted(f for f in explicit if f in merged and f != "source")
    merged.update(explicit)
    merged["preset"] = cfg.preset
    if cfg.preset is not None and "source" not in explicit and overridden:
        merged["source"] = (
            f"{(merged.get('source') or 'preset ' + cfg.preset).rstrip('. ')}; "
            f"overridden in the scenario: {', '.join(overridden)}"
        )
    for field in REQUIRED_FIELDS:
        if merged.get(field) is None:
            if cfg.preset is not None:
                hint = f"preset {cfg.preset!r} has none, or the scenario unset it"
            else:
                hint = f"set it here or name a preset: {', '.join(list_motor_presets())}"
            raise ScenarioError(file, f"{key}.{field}", f"{field} is required (no preset gives it); {hint}")
    return MotorConfig.model_validate(merged)
