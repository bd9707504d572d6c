"""Gyro error model, configuration: the ``gyro`` scenario schema and the preset resolution.

Holds :class:`IEEENoise`, :class:`ARNoise` and :class:`GyroConfig` (the ``gyro`` section of
a scenario and the schema of a preset file), :func:`list_presets` and :func:`resolve_gyro`
(merge a section with ``models/presets/gyros/<name>.yaml``).  What the gyro does with the
true rate, and the additive error record, are in :mod:`models.gyro_signal`.

The gyro measures two axes, in this order everywhere (arrays ``(..., 2)``):

* index 0, ``"azimuth"``: the payload z axis (cross-elevation rate);
* index 1, ``"elevation"``: the payload y axis.

Units: SI inside (rad/s); the YAML speaks the datasheet's units with the unit in the key,
converted where the values are used, once.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, ValidationError, field_validator, model_validator

from models import noise
from models.base.errors import ScenarioError, excerpt
from models.base.schema import NonNeg, Pos, StrictModel, error_key, error_message
from models.base.yamlio import is_file, read_yaml_cached

__all__ = [
    "AXES",
    "PRESET_DIR",
    "IEEENoise",
    "ARNoise",
    "GyroConfig",
    "resolve_gyro",
    "list_presets",
    "ar_psd",
    "allan_white",
    "derived_arw_deg_rth",
    "warmup_samples",
]

#: Names of the two measured axes, in array order.
AXES: tuple[str, str] = ("azimuth", "elevation")
#: Folder of the gyro presets (``<name>.yaml``, :class:`GyroConfig` schema).
PRESET_DIR: Path = Path(__file__).parent / "presets" / "gyros"

ar_psd = noise.ar_psd
allan_white = noise.allan_white
derived_arw_deg_rth = noise.derived_arw_deg_rth


# ---------------------------------------------------------------------------- schema


class IEEENoise(StrictModel):
    """Gyro noise described by its IEEE Std 952 terms (white, flicker, rate random walk)."""

    model: Literal["ieee"] = Field(description="Selects the IEEE Std 952 description.")
    noise_density_dps_rthz: NonNeg = Field(
        0.0,
        description=(
            "One-sided density ND of the white rate noise, deg/s/sqrt(Hz). Allan deviation "
            "ND/sqrt(2 tau); the angle random walk 60*ND/sqrt(2) deg/sqrt(h) is derived, not "
            "an input."
        ),
    )
    bias_instability_dph: NonNeg = Field(
        0.0,
        description=(
            "Bias instability B, deg/h (IEEE Std 952): the flicker floor of the Allan "
            "deviation is 0.664*B. A datasheet's 'in-run bias stability' is usually the Allan "
            "minimum itself, i.e. B = value/0.664."
        ),
    )
    rate_random_walk_dph_rth: NonNeg = Field(
        0.0,
        description=(
            "Rate random walk K, deg/h/sqrt(h) (IEEE Std 952): Allan deviation "
            "K*sqrt(tau/3), read at tau = 3 on the +1/2 slope."
        ),
    )


class ARNoise(StrictModel):
    """Gyro noise as an AR(p) intrinsic process plus a white measurement floor (seed section 3).

    The AR process and its floor describe a record sampled at ``sample_hz`` (the seed's
    250 Hz zero-rate record): both are generated at ``sample_hz`` and held (zero-order hold),
    as a sensor that updates at ``sample_hz``, and read at the gyro output instants.
    """

    model: Literal["ar"] = Field(description="Selects the AR(p) description (seed eq. 14).")
    coefficients: list[float] = Field(
        description=(
            "a_1 ... a_p of seed eq. 14, x(k) = sum_i a_i x(k-i) + w(k), dimensionless; the "
            "process must be stationary (every root of z^p - a_1 z^(p-1) - ... - a_p inside "
            "the unit circle)."
        ),
        min_length=1,
    )
    driving_std_dps: NonNeg = Field(description="Standard deviation of the driving noise w(k) at sample_hz, deg/s.")
    sample_hz: Pos = Field(
        description=(
            "Rate the AR model is defined at, Hz; must divide the physics rate (the process "
            "is held between its samples and read at the gyro output instants)."
        )
    )
    white_floor_std_dps: NonNeg = Field(
        0.0,
        description=(
            "Per-sample standard deviation, at sample_hz, of the white measurement noise on "
            "top of the AR intrinsic noise, deg/s (seed section 3, 'measurement noise')."
        ),
    )

    @field_validator("coefficients")
    @classmethod
    def _stationary(cls, v: list[float]) -> list[float]:
        roots = noise.ar_roots(v)
        worst = float(np.max(np.abs(roots)))
        if not worst < 1.0 - 1e-12:
            raise ValueError(
                f"AR coefficients {v} are not stationary: a root of the characteristic "
                f"polynomial z^p - a1 z^(p-1) - ... - ap has |z| = {worst:.6g} >= 1 "
                "(seed eq. 14 needs every root inside the unit circle)"
            )
        return v


class GyroConfig(StrictModel):
    """The ``gyro`` section of a scenario, and the schema of a preset file."""

    preset: str | None = Field(
        None,
        description=(
            "Name of a preset, models/presets/gyros/<name>.yaml; keys set here override it "
            "(a 'noise' given here replaces the preset's noise as a whole)."
        ),
    )
    source: str | None = Field(None, description="Provenance of the values (datasheet, revision, page/table).")
    output_hz: Pos | None = Field(
        None,
        description=(
            "Gyro output sample rate, Hz; must divide the physics rate, and be an integer "
            "multiple or divisor of the control rate. None = the control rate."
        ),
    )
    latency_s: NonNeg = Field(
        0.0,
        description=(
            "Transport latency, s: the controller at tick k sees the latest gyro sample taken "
            "at or before k/control_hz - latency_s."
        ),
    )
    bandwidth_hz: Pos | None = Field(
        None,
        description=(
            "Natural frequency of the gyro's second-order low-pass, Hz; below physics_hz / 2. The "
            "noise passes it ZOH-discretised at the gyro output rate (it is generated there). "
            "None = no filter."
        ),
    )
    bandwidth_damping: float = Field(
        0.7071,
        ge=0.01,
        le=100.0,
        description="Damping ratio of the low-pass (0.7071 = Butterworth), 0.01 to 100: the noise's "
        "warm-up before t = 0 grows as 1/damping (and as damping above 1).",
    )
    scale_factor_error_ppm: tuple[float, float] = Field(
        (0.0, 0.0),
        description="Scale factor error of (azimuth, elevation), ppm: gain 1 + ppm*1e-6; |ppm| < 1e6.",
    )
    misalignment_mrad: tuple[float, float] = Field(
        (0.0, 0.0),
        description=(
            "Misalignment of (azimuth, elevation), mrad. The azimuth sensitive axis is the "
            "payload z axis tilted toward +x by angle m0: (sin m0, 0, cos m0); the elevation "
            "sensitive axis is the payload y axis tilted toward +x by m1: (sin m1, cos m1, 0). "
            "Below 90 degrees (pi/2 rad)."
        ),
    )
    bias_dps: tuple[float, float] = Field(
        (0.0, 0.0), description="Constant bias of (azimuth, elevation), deg/s; inside +-range_dps."
    )
    startup_calibration_s: NonNeg = Field(
        0.0,
        description=(
            "Length of a still period before t = 0 whose mean gyro output is subtracted from "
            "the output (bias calibration at start-up), s; 0 = none, else at least one gyro sample."
        ),
    )
    noise: IEEENoise | ARNoise | None = Field(
        None,
        discriminator="model",
        description=(
            "The random noise, ONE description: either the IEEE Std 952 terms "
            "(model: ieee) or AR(p) plus a white floor (model: ar), never both (that would "
            "count the same noise twice). None = no noise."
        ),
    )
    white_hold_s: Pos | None = Field(
        None,
        description=(
            "Hold the white noise piecewise constant for this long, s (as Simulink's "
            "band-limited white noise block with noise power ND^2/2); the held value has "
            "variance ND^2/(2*white_hold_s). Must be a whole number of physics steps; IEEE "
            "noise only. None = white at the gyro output: samples of variance ND^2*output_hz/2 "
            "(density ND up to the output's Nyquist frequency, whatever the physics rate)."
        ),
    )
    quantization_dps: NonNeg = Field(
        0.0, description="Output quantum (one LSB), deg/s; 0 = no quantisation; below range_dps."
    )
    range_dps: Pos = Field(300.0, description="Output saturation, +-deg/s.")

    @model_validator(mode="after")
    def _hold_needs_ieee(self) -> GyroConfig:
        # With a preset the noise may come from the preset: checked after the merge.
        if self.preset is None and (msg := _hold_problem(self)):
            raise ValueError(msg)
        return self


def _hold_problem(cfg: GyroConfig) -> str | None:
    if cfg.white_hold_s is not None and not isinstance(cfg.noise, IEEENoise):
        return "white_hold_s holds the IEEE white noise: it needs noise.model 'ieee'"
    return None


# --------------------------------------------------------------------------- presets


def list_presets() -> list[str]:
    """Names of the gyro presets, sorted."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))


def _scenario_error(file: str | Path | None, exc: ValidationError) -> ScenarioError:
    err = exc.errors()[0]
    loc = error_key(err)
    return ScenarioError(file, f"gyro.{loc}" if loc else "gyro", error_message(err))


def resolve_gyro(cfg: GyroConfig, file: str | Path | None = None) -> GyroConfig:
    """Merge a gyro section with its preset.

    If ``cfg.preset`` is set, load ``models/presets/gyros/<preset>.yaml`` and let every key
    the user set explicitly (``cfg.model_fields_set``) override it; a ``noise`` set by the
    user replaces the preset's ``noise`` as a whole.  Idempotent: resolving a resolved
    config returns an equal config.

    Parameters
    ----------
    cfg
        The gyro section as written in the scenario.
    file
        The scenario file, for error messages.

    Returns
    -------
    GyroConfig
        The merged section (``preset`` keeps the name; every other key is final).

    Raises
    ------
    ScenarioError
        Unknown preset (with the list of known ones), or an invalid preset/merge.
    """
    name = cfg.preset
    if name is None:
        return cfg
    path = PRESET_DIR / f"{name}.yaml"
    if not re.fullmatch(r"[A-Za-z0-9_\-]+", name) or not is_file(path):
        known = ", ".join(list_presets())
        raise ScenarioError(file, "gyro.preset", f"unknown preset {excerpt(name)}; known: {known}")
    data = read_yaml_cached(path) or {}
    if not isinstance(data, dict) or "preset" in data:
        raise ScenarioError(path, "", "a gyro preset is a mapping of GyroConfig keys, no 'preset'")
    try:
        GyroConfig.model_validate(data)
    except ValidationError as exc:
        raise _scenario_error(path, exc) from None
    user = cfg.model_dump()
    merged = {**data, **{k: user[k] for k in cfg.model_fields_set if k != "preset"}}
    merged["preset"] = name
    try:
        out = GyroConfig.model_validate(merged)
    except ValidationError as exc:
        raise _scenario_error(file, exc) from None
    if msg := _hold_problem(out):
        raise ScenarioError(file, "gyro.white_hold_s", msg)
    return out


def warmup_samples(bandwidth_hz: float | None, damping: float, output_hz: float) -> int:
    """Output samples of the low-pass warm-up before the first needed sample: 40 time
    constants of its slowest pole (``zeta wn``, or ``wn (zeta - sqrt(zeta^2 - 1))`` when
    overdamped); 0 without a low-pass."""
    if bandwidth_hz is None:
        return 0
    wn, z = 2.0 * math.pi * bandwidth_hz, damping
    decay = wn * (z - math.sqrt(z * z - 1.0)) if z > 1.0 else wn * z
    return math.ceil(40.0 / decay * output_hz)
