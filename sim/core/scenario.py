"""The scenario: schema (pydantic), strict YAML loading, ``--set`` overrides, validation.

A scenario file is read with the strict YAML reader :func:`models.base.yamlio.read_yaml`
(plain data only: at most 1 MB and 100,000 values with aliases expanded, numbers only in
decimal notation, booleans only ``true``/``false``, every other plain scalar a string, no
duplicate keys, no tags), overridden by ``--set a.b.c=value`` pairs (the value read by the
same rules, so ``--set gyro.bias_dps=[0.1,0]`` works and ``--set duration_s=0x10`` sets a
string), then validated by :class:`Scenario`, whose numbers and booleans are strict (a
string is never a number, a boolean never a number): unknown keys, wrong types, negative
or non-finite values, rates that are not integer multiples are refused with a
:class:`models.base.errors.ScenarioError` naming the file and the dotted key.
Units are in key names (docs/conventions.md §1); SI inside.
"""

from __future__ import annotations

import copy
import re
import sys
from pathlib import Path
from typing import Any, Literal, get_args

from pydantic import Field, ValidationError, field_validator, model_validator

from controllers.pi import ControllerConfig
from filters.config import DenoiserConfig
from models.base.errors import ScenarioError
from models.base.names import forbidden_char
from models.base.schema import KeyedValueError, NonNeg, Pos, StrictModel, base_message, input_text
from models.base.textfile import not_regular
from models.base.ticks import run_ticks
from models.base.yamlio import is_file, read_yaml, read_yaml_cached
from models.disturbance import DisturbanceConfig
from models.gimbal import GimbalConfig
from models.gyro import GyroConfig
from models.motor import MotorConfig
from sim.core.overrides import parse_set
from sim.core.scenario_checks import check_scenario

__all__ = [
    "Scenario",
    "KeyedValueError",
    "load_scenario",
    "apply_overrides",
    "apply_values",
    "overridden",
    "complete_partial_noise",
    "validate",
    "parse_set",
    "scenario_variant",
]

Axis = Literal["azimuth", "elevation"]


class AmplifierConfig(StrictModel):
    """The motor amplifier of both axes."""

    mode: Literal["voltage", "current"] = Field(
        "voltage", description="voltage: PWM voltage amplifier; current: current-mode amplifier."
    )
    supply_v: Pos = Field(28.0, description="Supply voltage, V: the voltage saturation.")
    current_limit_a: Pos | None = Field(
        None, description="Current limit of a current-mode amplifier, A (default: the motor's peak)."
    )


class MotorSection(StrictModel):
    """Torque motors (MuJoCo dcmotor) and their amplifier."""

    azimuth: MotorConfig = Field(description="Azimuth motor (preset and/or explicit values).")
    elevation: MotorConfig = Field(description="Elevation motor (preset and/or explicit values).")
    amplifier: AmplifierConfig = Field(default_factory=AmplifierConfig, description="Amplifier.")


class CommandStep(StrictModel):
    """A step of the rate command."""

    axis: Axis = Field(description="Axis commanded (payload frame: azimuth = cross-elevation).")
    start_s: NonNeg = Field(description="Time of the step, s; within the run.")
    amplitude_dps: float = Field(
        description="Step size, deg/s; the command's peak on an axis stays within gyro.range_dps and "
        "metrics.divergence_rate_dps."
    )


class CommandSine(StrictModel):
    """A sinusoidal rate command."""

    axis: Axis = Field(description="Axis commanded.")
    amplitude_dps: NonNeg = Field(description="Amplitude, deg/s.")
    frequency_hz: Pos = Field(description="Frequency, Hz; below control_hz / 2.")
    phase_deg: float = Field(0.0, description="Phase, deg.")
    start_s: NonNeg = Field(0.0, description="Start time, s; within the run.")


class CommandConfig(StrictModel):
    """The inertial rate command (0 = stabilise the LOS where it points at t = 0)."""

    steps: list[CommandStep] = Field(default_factory=list, description="Rate steps.")
    sines: list[CommandSine] = Field(default_factory=list, description="Rate sines.")


class MetricsConfig(StrictModel):
    """How the LOS metrics are computed."""

    warmup_s: NonNeg = Field(
        1.0,
        description="Time discarded at the start, s (whole control ticks); the rest of the run must "
        "hold one window plus 2 ticks.",
    )
    window_s: Pos = Field(
        1.0,
        description="Window of the jitter (each window's own least-squares line removed) "
        "and the lag of the LOS random walk, s; whole control ticks (rounded), at least 3.",
    )
    exposure_s: Pos = Field(
        0.01,
        description="Camera exposure for the exposure jitter, s; whole control ticks (rounded), "
        "at least 2, at most window_s.",
    )
    divergence_rate_dps: Pos = Field(
        5000.0, description="A true payload rate beyond this ends the run as diverged, deg/s."
    )


class OutputConfig(StrictModel):
    """What a run writes."""

    recording: bool = Field(True, description="Write DIR/recording.rrd.")
    record_seed_index: int = Field(
        0, ge=0, description="Which run of a batch is recorded; below the number of seeds (run/compare --seeds)."
    )
    recording_max_mb: Pos = Field(
        100.0,
        description="Size cap of DIR/recording.rrd, MB (10^6 bytes), shared by its runs: a run whose every "
        "tick fits is recorded at every tick; a longer one as a min/max envelope after recording_full_rate_s.",
    )
    recording_full_rate_s: NonNeg = Field(
        60.0,
        description="A run too long for recording_max_mb is recorded at every tick for its first seconds "
        "(at most half its share of the cap), then as the min/max of each block of ticks.",
    )


class Scenario(StrictModel):
    """A closed-loop scenario (top level of the YAML)."""

    name: str = Field(
        description="Scenario name (1-100 characters; no `/`, `\\`, control, format or line-separator characters, "
        "no leading `.`): "
        "it names the default output folder out/<name>."
    )
    description: str = Field("", description="Free text.")
    duration_s: Pos = Field(
        description="Simulated time, s: the run is its whole control ticks, floor(duration_s * control_hz)."
    )
    seed: int = Field(0, ge=0, description="Seed of the first run; run i of a batch uses seed + i.")
    physics_hz: Pos = Field(4000.0, description="Physics rate, Hz (MuJoCo timestep 1/physics_hz).")
    control_hz: Pos = Field(1000.0, description="Control rate, Hz; physics_hz / control_hz integer.")
    gimbal: GimbalConfig = Field(default_factory=GimbalConfig, description="Mechanics.")
    motor: MotorSection = Field(description="Motors and amplifier.")
    gyro: GyroConfig = Field(default_factory=GyroConfig, description="Gyro model.")
    controller: ControllerConfig = Field(description="PI rate controller.")
    denoiser: DenoiserConfig = Field(default_factory=DenoiserConfig, description="Denoiser.")
    disturbance: DisturbanceConfig = Field(default_factory=DisturbanceConfig, description="Vehicle (base) motion.")
    command: CommandConfig = Field(default_factory=CommandConfig, description="Rate command.")
    metrics: MetricsConfig = Field(default_factory=MetricsConfig, description="Metrics.")
    output: OutputConfig = Field(default_factory=OutputConfig, description="Outputs.")
    blocks: dict[str, dict[str, Any]] = Field(
        default_factory=dict,
        description="Optional loop blocks by name (e.g. `prefilter`), each with its own parameters.",
    )

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        bad = forbidden_char(v)
        if not 0 < len(v) <= 100 or not v.strip() or v[0] == "." or any(c in "/\\" for c in v) or bad:
            raise ValueError(
                "must be 1 to 100 characters, not blank, not starting with '.', without '/', '\\', control, "
                "format or line-separator characters (it names the default output folder out/<name>)"
                + (f"; it holds {bad}" if bad else "")
            )
        return v

    @model_validator(mode="after")
    def _rates(self) -> Scenario:
        from sim.core.limits import MAX_SUBSTEPS

        ratio = self.physics_hz / self.control_hz
        # an integer to within the rounding of the division (a few ulps): 4000.0000000001 is not
        if abs(ratio - round(ratio)) > 4.0 * sys.float_info.epsilon * max(1.0, ratio) or round(ratio) < 1:
            raise KeyedValueError(
                "control_hz",
                f"physics_hz ({self.physics_hz:.17g}) must be an integer multiple of control_hz "
                f"({self.control_hz:.17g})",
            )
        if round(ratio) > MAX_SUBSTEPS:
            raise KeyedValueError(
                "physics_hz",
                f"{self.physics_hz:g} Hz is {round(ratio):,} physics steps per control tick; at most "
                f"{MAX_SUBSTEPS} ({MAX_SUBSTEPS * self.control_hz:g} Hz at control_hz {self.control_hz:g}): "
                "every step costs ~3 us, and the shipped scenarios' metrics hold within 1 % from 1-8 kHz "
                "(docs/integration.md); lower physics_hz",
            )
        # the gyro's rates may come from its preset: check the merged section
        gyro = _merged_gyro(self.gyro)
        fp = self.physics_hz

        def whole(x: float) -> bool:
            return round(x) >= 1 and abs(x - round(x)) <= 1e-6 * max(1.0, x)

        if gyro.output_hz is not None:
            g = gyro.output_hz
            if not whole(fp / g) or not (whole(g / self.control_hz) or whole(self.control_hz / g)):
                raise KeyedValueError(
                    "gyro.output_hz",
                    f"gyro.output_hz ({g:g}{_from_preset(self.gyro, 'output_hz')}) must divide physics_hz "
                    f"({fp:g}) and be an integer multiple or divisor of control_hz ({self.control_hz:g})",
                )
        if gyro.latency_s and not whole(gyro.latency_s * fp):
            raise KeyedValueError(
                "gyro.latency_s",
                f"must be a whole number of physics steps (1/physics_hz = {1 / fp:g} s)"
                + _from_preset(self.gyro, "latency_s"),
            )
        if gyro.white_hold_s is not None and not whole(gyro.white_hold_s * fp):
            raise KeyedValueError(
                "gyro.white_hold_s",
                f"must be a whole number of physics steps (1/physics_hz = {1 / fp:g} s)"
                + _from_preset(self.gyro, "white_hold_s"),
            )
        sample_hz = getattr(gyro.noise, "sample_hz", None)
        if sample_hz is not None and not whole(fp / sample_hz):
            raise KeyedValueError(
                "gyro.noise.sample_hz",
                f"{sample_hz:g} Hz{_from_preset(self.gyro, 'noise')} must divide physics_hz ({fp:g})",
            )
        check_scenario(self, gyro)  # metrics windows, Nyquist, command, gyro sanity
        return self

    @property
    def n_sub(self) -> int:
        """Physics steps per control tick."""
        return int(round(self.physics_hz / self.control_hz))

    @property
    def n_ticks(self) -> int:
        """Control ticks in the run."""
        return run_ticks(self.duration_s, self.control_hz)


def _merged_gyro(cfg: GyroConfig) -> GyroConfig:
    """The gyro section merged with its preset; as written if the preset is not usable
    (``sim.core.runner.build`` then reports that with the scenario file)."""
    from models.gyro import resolve_gyro

    try:
        return resolve_gyro(cfg)
    except ScenarioError:
        return cfg


def _from_preset(cfg: GyroConfig, key: str) -> str:
    """`` (from preset X)`` when ``key`` was not set in the scenario but by its preset."""
    return f" from preset {cfg.preset}" if cfg.preset and key not in cfg.model_fields_set else ""


# ----------------------------------------------------------------------------- loading
def apply_overrides(data: dict, sets: list[str], file: str | Path | None = None) -> dict:
    """Return a copy of ``data`` with every ``--set`` applied (dicts created as needed,
    list elements addressed by index)."""
    return apply_values(data, [parse_set(item, file) for item in sets], file)


def apply_values(data: dict, changes: list[tuple[list[str], Any]], file: str | Path | None = None) -> dict:
    """Return a copy of ``data`` with each ``(key path, value)`` set (the values are Python
    objects, not YAML text): what :func:`apply_overrides` does once the ``--set`` text is parsed."""
    out = copy.deepcopy(data)
    for path, value in changes:
        node: Any = out
        for i, part in enumerate(path):
            last = i == len(path) - 1
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise ScenarioError(file, ".".join(path[: i + 1]), f"no list element {part}")
                idx = int(part)
                if last:
                    node[idx] = copy.deepcopy(value)
                else:
                    node = node[idx]
                continue
            if not isinstance(node, dict):
                raise ScenarioError(file, ".".join(path[:i]), "is not a mapping; cannot set a key in it")
            if last:
                node[part] = copy.deepcopy(value)
            else:
                if node.get(part) is None:
                    node[part] = {}
                node = node[part]
    return out


def scenario_variant(scn: Scenario, changes: dict[str, Any], file: str | Path | None = None) -> Scenario:
    """A variant of a validated scenario: dotted keys set to Python values, validated again.

    The keys the scenario set explicitly stay set (so a gyro preset is merged as before:
    only what the scenario or the change sets overrides it); no YAML text is written or read.
    """
    data = scn.model_dump(mode="json", exclude_unset=True)
    return validate(apply_values(data, [(k.split("."), v) for k, v in changes.items()], file), file)


def _loc(err: dict) -> str:
    parts = []
    for p in err["loc"]:
        if isinstance(p, int):
            parts.append(str(p))
        elif isinstance(p, str) and p in {"ieee", "ar", "function-after", "tagged-union", "[key]"}:
            continue
        else:
            parts.append(str(p))
    return ".".join(parts)


def validate(data: Any, file: str | Path | None) -> Scenario:
    """Validate a mapping as a :class:`Scenario`, turning the first error into a
    :class:`ScenarioError` with the key and what is allowed."""
    if not isinstance(data, dict):
        raise ScenarioError(file, "", "a scenario must be a YAML mapping of keys")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        key = _loc(err)
        msg = base_message(err)
        cause = err.get("ctx", {}).get("error")
        if isinstance(cause, KeyedValueError):
            key = ".".join(k for k in (key, cause.key) if k)
            msg = str(cause)
        elif err["type"] == "union_tag_not_found":
            tags = [t for m in _models_at(err["loc"]) for t in _tags(m)]
            msg = f"needs the key {err['ctx']['discriminator']}" + (f": one of {', '.join(tags)}" if tags else "")
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
            try:
                allowed = _allowed_keys(err["loc"][:-1])
            except Exception:  # noqa: BLE001 - best effort hint only
                allowed = []
            if allowed:
                msg += f"; allowed here: {', '.join(allowed)}"
        else:  # the input quoted short (not a whole section's dict: model-level checks)
            msg += input_text(err)
        raise ScenarioError(file, key, msg) from None


def _allowed_keys(loc: tuple) -> list[str]:
    """Field names of the model at ``loc`` (for the 'unknown key' message).

    ``loc`` is pydantic's location of the parent: besides field names it holds list
    indices, dict keys (``gimbal.friction.<axis>``) and union tags (``gyro.noise`` ->
    ``ieee``), which select among the candidate models or leave them as they are.
    """
    cands = _models_at(loc)
    return sorted(cands[0].model_fields) if len(cands) == 1 else []


def _models_at(loc: tuple) -> list[Any]:
    """The candidate models at pydantic location ``loc`` (see :func:`_allowed_keys`)."""
    cands: list[Any] = [Scenario]
    for part in loc:
        if isinstance(part, int):
            continue
        hit = [m for m in cands if part in m.model_fields]
        if hit:
            cands = _all_models(hit[0].model_fields[part].annotation)
            continue
        tagged = [m for m in cands if part in _tags(m)]
        if tagged:
            cands = tagged[:1]
        # else: a dict key; the values are the same candidate models
    return cands


def _all_models(ann: Any) -> list[Any]:
    """Every :class:`StrictModel` inside an annotation (unions, lists, dict values)."""
    if isinstance(ann, type) and issubclass(ann, StrictModel):
        return [ann]
    return [m for a in get_args(ann) for m in _all_models(a)]


def _tags(model: Any) -> tuple:
    """The values of a union member's ``model`` discriminator (``Literal['ieee']``)."""
    fld = model.model_fields.get("model")
    return get_args(fld.annotation) if fld is not None else ()


def load_scenario(path: str | Path, sets: list[str] | None = None) -> Scenario:
    """Load, override and validate a scenario file; raise :class:`ScenarioError`."""
    path = Path(path)
    if (why := not_regular(path, "scenario")) is not None:
        raise ScenarioError(path, "", why)
    data = read_yaml(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ScenarioError(path, "", "a scenario must be a YAML mapping of keys")
    return validate(overridden(data, [parse_set(item, path) for item in sets or []], path), path)


def overridden(data: dict, changes: list[tuple[list[str], Any]], file: str | Path | None = None) -> dict:
    """A copy of a scenario mapping with the parsed overrides (:func:`parse_set`) applied and
    a partial ``gyro.noise`` completed from the preset: what :func:`load_scenario` validates
    (``sim.studies.sweep_plan`` builds a sweep's points with it, reading the file once)."""
    out = apply_values(data, changes, file)
    complete_partial_noise(out)
    return out


def complete_partial_noise(data: dict) -> None:
    """Let ``--set gyro.noise.<term>=...`` adjust a preset's noise description.

    A ``gyro.noise`` mapping without ``model`` (only some terms, e.g. from a ``--set``)
    beside a ``gyro.preset`` is completed with the preset's noise; the terms given win.
    Anything else is left to validation (which refuses a noise without ``model``).
    """
    from models.gyro import PRESET_DIR

    g = data.get("gyro")
    if not isinstance(g, dict) or not isinstance(g.get("noise"), dict) or "model" in g["noise"]:
        return
    name = g.get("preset")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_\-]+", name):
        return
    f = PRESET_DIR / f"{name}.yaml"
    if not is_file(f):
        return
    pre = read_yaml_cached(f)
    pre = pre.get("noise") if isinstance(pre, dict) else None
    if isinstance(pre, dict):
        g["noise"] = {**pre, **g["noise"]}
