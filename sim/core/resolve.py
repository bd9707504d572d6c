"""Resolve a scenario once: ``resolve(scenario, file) -> Resolved``.

Everything downstream (simulation, metrics, predictions, compare, analyze, identify,
bench, sweep, recording) takes the :class:`Resolved`: presets merged, paths absolute,
rates and windows in ticks (one rule: :attr:`sim.core.scenario.Scenario.n_ticks`), plants,
motors, the gyro signal path, amplifier limits, the designed (or given) gains, the loop's
blocks (``controllers.blocks``) and their kernel layout, and the denoiser factory.
Variants are :meth:`Resolved.replace` (never YAML strings).  It is frozen and picklable
(the compiled MuJoCo model is rebuilt from the XML after unpickling).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from dataclasses import replace as _replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from models.base.axes import AXES
from models.base.errors import ScenarioError
from models.base.schema import error_key, error_message, insane_number, sane_range_message
from models.gimbal import SENSOR_LAYOUT, MotorParams
from models.gyro import resolve_gyro
from models.motor import resolve_motor
from sim.core.limits import check_latency
from sim.core.loop_checks import refuse_unstable

if TYPE_CHECKING:
    import mujoco

    from controllers.blocks.base import Block
    from controllers.linear_loop import AxisLoop, LoopReport
    from filters.base import Denoiser
    from filters.kalman_colored_plant import PlantContext
    from models.gimbal import AxisPlant
    from models.gyro import GyroConfig
    from models.gyro_signal import GyroSignal
    from sim.core import kernel
    from sim.core.scenario import Scenario

# Importing this module is light (the schema's models): MuJoCo, numba (the blocks, the
# kernel) and python-control and scipy (the linear model, the gyro path, the denoisers) are
# imported by :func:`resolve` after the checks that need none of them, and by the methods
# that use them; a scenario refused by those checks costs no second of imports
# (``tests/unit/test_import_light.py``).

__all__ = [
    "Resolved",
    "resolve",
    "check_spec",
    "check_light",
    "check_plugins",
    "files_signature",
    "ensure_winding",
    "pin_gains",
    "resolve_pinned",
    "SENSOR_OFFSETS",
    "N_SENSOR",
]

SENSOR_OFFSETS: dict[str, int] = {}
_o = 0
for _name, _size in SENSOR_LAYOUT:
    SENSOR_OFFSETS[_name] = _o
    _o += _size
N_SENSOR = _o


@dataclass(frozen=True)
class Resolved:
    """Everything a scenario resolves to before any run (see the module docstring)."""

    scenario: Scenario
    file: Path | None
    xml: str
    motors: dict[str, MotorParams]
    plants: dict[str, AxisPlant]
    loops: dict[str, AxisLoop]
    reports: dict[str, LoopReport]
    gyro: GyroConfig
    signal: GyroSignal
    amp_limits: dict[str, float]
    blocks: tuple[Block, ...] = field(default=())

    @cached_property
    def model(self) -> mujoco.MjModel:
        """The compiled MuJoCo model (from :attr:`xml`); the winding callback installed."""
        import mujoco

        ensure_winding(self.file, self.xml)
        return mujoco.MjModel.from_xml_string(self.xml)

    @cached_property
    def layout(self) -> kernel.Layout:
        """The kernel layout of :attr:`blocks`."""
        from sim.core import kernel

        return kernel.layout(self.blocks)

    def __getstate__(self) -> dict:
        d = dict(self.__dict__)
        d.pop("model", None)
        d.pop("layout", None)
        return d

    def __setstate__(self, d: dict) -> None:
        self.__dict__.update(d)

    def replace(self, **changes) -> Resolved:
        """A variant (``dataclasses.replace``; cached model and layout recomputed)."""
        return _replace(self, **changes)

    @property
    def n_ticks(self) -> int:
        """Control ticks in the run."""
        return self.scenario.n_ticks

    @property
    def plant_context(self) -> PlantContext:
        """What a plant-aware denoiser needs of the loop (``filters.kalman_colored``)."""
        from filters.kalman_colored_plant import PlantContext

        amp = self.scenario.motor.amplifier.mode
        return PlantContext(self.plants, self.motors, amp, float(self.scenario.physics_hz), self.signal)

    def new_denoiser(self) -> Denoiser:
        """A fresh denoiser of the scenario's kind at the control rate."""
        from filters.registry import DenoiserSpecError, make_denoiser

        try:
            return make_denoiser(
                self.scenario.denoiser, self.scenario.control_hz, gyro=self.gyro, plant=self.plant_context
            )
        except DenoiserSpecError as exc:
            raise ScenarioError(self.file, exc.key, str(exc)) from None

    def with_denoiser(self, den: Denoiser) -> Resolved:
        """The same loop with another denoiser instance in the denoiser block (gains kept)."""
        from controllers.blocks.denoiser import denoiser_block

        blk = denoiser_block(den, self.scenario.control_hz)
        blocks = tuple(blk if b.name == "denoiser" else b for b in self.blocks)
        loops = {a: _replace(lp, blocks=blocks) for a, lp in self.loops.items()}
        return self.replace(blocks=blocks, loops=loops)


def _motor_params(scn: Scenario, file: Path | None) -> tuple[dict[str, MotorParams], dict[str, float]]:
    motors, peaks = {}, {}
    for axis in AXES:
        cfg = resolve_motor(getattr(scn.motor, axis), f"motor.{axis}", file)
        motors[axis] = MotorParams(
            resistance_ohm=cfg.resistance_ohm,
            inductance_h=cfg.inductance_h or 0.0,
            torque_constant_nm_per_a=cfg.torque_constant_nm_per_a,
            back_emf_v_s_per_rad=cfg.back_emf_v_s_per_rad,
            rotor_inertia_kgm2=cfg.rotor_inertia_kgm2 or 0.0,
        )
        peaks[axis] = cfg.peak_current_a or math.inf
    return motors, peaks


def ensure_winding(file: str | Path | None, xml: str) -> None:
    """Install the exact winding callback (:func:`models.winding.ensure_installed`) before a
    model with user actuator dynamics (``xml``) is compiled or stepped; its build failure is
    a :class:`ScenarioError` (exit 2)."""
    if 'dyntype="user"' not in xml:
        return
    from models.winding import WindingBuildError, ensure_installed  # (MuJoCo: imported with it)

    try:
        ensure_installed()
    except WindingBuildError as exc:
        raise ScenarioError(file, "motor.amplifier.mode", str(exc)) from None


def resolve(scn: Scenario, file: str | Path | None = None, *, design: bool = True) -> Resolved:
    """Resolve presets, build the MJCF, design (or take) the gains, check the spec.

    ``design=False`` skips the design of a ``controller.closed_loop`` scenario (its PI gets
    zero gains and no report): only for a variant whose gains :func:`pin_gains` sets next
    (:func:`resolve_pinned`), so that a spec the variant could not meet is not refused.
    Raises :class:`ScenarioError` (file and key named) for anything the scenario cannot do.
    """
    file = Path(file) if file is not None else None
    design = design and scn.controller.closed_loop is not None
    gyro, motors, peaks, model_xml = _light(scn, file, design)
    # the checks above need none of these (seconds of imports: MuJoCo, numba, python-control, scipy)

    from controllers.blocks.amplifier import amplifier_block
    from controllers.blocks.denoiser import denoiser_block
    from controllers.blocks.gyro_path import gyro_block
    from controllers.blocks.pi import pi_block
    from controllers.linear_loop import AxisLoop
    from controllers.pi import DesignError, check_design, design_pi
    from filters.kalman_colored_plant import PlantContext
    from filters.registry import DenoiserSpecError, make_denoiser
    from models.gimbal import axis_plants, build_mjcf
    from models.gyro_signal import gyro_signal
    from sim.core.loaded_files import compile_model

    amp = scn.motor.amplifier
    try:
        with np.errstate(all="ignore"):
            signal = gyro_signal(gyro, scn.control_hz)
    except (OverflowError, ValueError, ZeroDivisionError, np.linalg.LinAlgError) as exc:
        key = "gyro.bandwidth_hz" if gyro.bandwidth_hz is not None else "gyro"
        why = exc.args[-1] if exc.args else type(exc).__name__
        raise ScenarioError(file, key, f"the gyro's signal path cannot be built from these numbers ({why})") from None
    if model_xml is not None:
        xml = model_xml
    else:
        cur_lim = amp.current_limit_a or min(peaks.values())
        xml = build_mjcf(
            scn.gimbal,
            motors,
            physics_hz=scn.physics_hz,
            amplifier_mode=amp.mode,
            supply_v=amp.supply_v,
            current_limit_a=cur_lim if amp.mode == "current" else None,
            gyro_latency_s=gyro.latency_s,
        )
    ensure_winding(file, xml)
    model = compile_model(xml, scn, file)
    plants = axis_plants(scn.gimbal, motors)
    try:
        den = make_denoiser(
            scn.denoiser,
            scn.control_hz,
            gyro=gyro,
            plant=PlantContext(plants, motors, amp.mode, scn.physics_hz, signal),
        )
    except DenoiserSpecError as exc:
        raise ScenarioError(file, exc.key, str(exc)) from None
    ctl = scn.controller
    limits = {}
    for axis in AXES:
        if amp.mode == "voltage":
            limits[axis] = amp.supply_v / ctl.k_pwm
        else:  # the same limit the MJCF's ctrlrange clamps at (build_mjcf)
            limits[axis] = (amp.current_limit_a or min(peaks.values())) / ctl.k_pwm
    gain = [ctl.k_pwm * (motors[a].k if amp.mode == "current" else 1.0) for a in AXES]
    egain = [(1.0 / plants[a].sensor_gain) * ctl.k_vs for a in AXES]  # comp K_VS, as the design
    umax = [limits[a] for a in AXES]
    aw = ctl.anti_windup == "clamp"
    if ctl.closed_loop is None:
        kp0 = [ctl.gains[a].kp for a in AXES]
        ki0 = [ctl.gains[a].ki for a in AXES]
    else:
        kp0 = ki0 = [0.0, 0.0]
    optional = _optional_blocks(scn, file)
    front = (gyro_block(signal, scn.control_hz), denoiser_block(den, scn.control_hz))
    back = (amplifier_block(gain, scn.control_hz),)

    def blocks_with(kp: list[float], ki: list[float]) -> tuple[Block, ...]:
        return (*front, *optional, pi_block(egain, kp, ki, umax, aw, scn.control_hz), *back)

    def loop_of(i: int, axis: str, blocks: tuple[Block, ...]) -> AxisLoop:
        return AxisLoop(plants[axis], motors[axis], amp.mode, scn.control_hz, gyro.latency_s, blocks, i)

    blocks = blocks_with(kp0, ki0)
    kp, ki = list(kp0), list(ki0)
    if design:
        spec = ctl.closed_loop
        for i, axis in enumerate(AXES):
            with _linear_model(file, "controller.closed_loop", axis):
                kp[i], ki[i] = design_pi(loop_of(i, axis, blocks), spec)
        blocks = blocks_with(kp, ki)
    loops, reports = {}, {}
    for i, axis in enumerate(AXES):
        loop = loop_of(i, axis, blocks)
        if design:
            try:
                with _linear_model(file, "controller.closed_loop", axis):
                    reports[axis] = check_design(loop, ctl.closed_loop, axis, strict=ctl.strict)
            except DesignError as exc:
                raise ScenarioError(file, "controller.closed_loop", str(exc).split(": ", 1)[1]) from None
        elif ctl.closed_loop is None:
            with _linear_model(file, f"controller.gains.{axis}", axis):
                reports[axis] = loop.report()
        # else: gains to be pinned (design=False), no report of the zero-gain placeholder
        loops[axis] = loop
    if ctl.closed_loop is None:  # given gains (a design that is unstable is refused above)
        refuse_unstable(loops, reports, ctl.allow_unstable, file, "controller.gains")
    out = Resolved(scn, file, xml, motors, plants, loops, reports, gyro, signal, limits, blocks)
    out.__dict__["model"] = model  # compiled once, above
    return out


def check_light(scn: Scenario, file: str | Path | None = None, *, design: bool = True, files: bool = True) -> None:
    """Refuse what :func:`resolve` refuses before it imports the simulation's libraries
    (MuJoCo, numba, python-control, scipy: seconds), in well under a second: the gyro and
    motor presets, the gyro latency's cap, the denoiser's and the optional blocks' names and
    parameters, the files the scenario loads (profile CSV, ``gimbal.model_file``'s text),
    the current limit of a current amplifier, and with ``design`` a ``closed_loop`` spec's
    frequency (:func:`check_spec`).  A command that resolves several scenarios (``compare``)
    runs it on every one first (``files=False``: without reading the loaded files again, for a
    scenario whose files were checked as they are used here: :func:`files_signature`)."""
    file = Path(file) if file is not None else None
    _light(scn, file, design and scn.controller.closed_loop is not None, files)


def files_signature(scn: Scenario) -> str:
    """What the checks of the scenario's loaded files depend on (the profile CSV and its
    use, the model file): two scenarios with one signature need them checked once."""
    import json

    prof = scn.disturbance.base_rate.profile_csv
    return json.dumps(
        [
            None if prof is None else prof.model_dump(mode="json"),
            scn.gimbal.model_file,
            scn.n_ticks,
            scn.control_hz,
            scn.metrics.divergence_rate_dps,
        ],
        default=str,
    )


def _light(
    scn: Scenario, file: Path | None, design: bool, files: bool = True
) -> tuple[GyroConfig, dict[str, MotorParams], dict[str, float], str | None]:
    """:func:`check_light`; the gyro, motors, their peak currents and the model file's text
    (None: the gimbal is generated) for :func:`resolve`."""
    from sim.core.loaded_files import check_profile_csv, read_model_file

    gyro = resolve_gyro(scn.gyro, file)
    check_latency(scn, gyro.latency_s, file)
    motors, peaks = _motor_params(scn, file)
    check_plugins(scn, file, gyro)
    if files:
        check_profile_csv(scn, file)
    xml = read_model_file(scn, file) if scn.gimbal.model_file and files else None
    amp = scn.motor.amplifier
    if (
        not scn.gimbal.model_file
        and amp.mode == "current"
        and not math.isfinite(amp.current_limit_a or min(peaks.values()))
    ):
        raise ScenarioError(
            file, "motor.amplifier.current_limit_a", "required for a current amplifier (no motor peak current known)"
        )
    if design:
        check_spec(scn, gyro, file)
    return gyro, motors, peaks, xml


def check_spec(scn: Scenario, gyro: GyroConfig, file: Path | None) -> None:
    """The checks of :func:`resolve` that need no linear model (microseconds, so that a sweep
    runs them for every point before any design): the gyro latency's cap
    (:func:`sim.core.limits.check_latency`; ``gyro`` merged with its preset) and, for a
    ``controller.closed_loop`` spec, its loop frequency at most a tenth of ``control_hz``."""
    check_latency(scn, gyro.latency_s, file)
    spec = scn.controller.closed_loop
    if spec is not None and spec.natural_hz > scn.control_hz / 10:
        raise ScenarioError(
            file,
            "controller.closed_loop.natural_hz",
            f"{spec.natural_hz:g} Hz needs control_hz >= {10 * spec.natural_hz:g} "
            f"(10x the loop frequency); control_hz is {scn.control_hz:g}",
        )


def pin_gains(resolved: Resolved, gains_from: Resolved) -> Resolved:
    """``resolved`` with the PI gains of ``gains_from`` on every axis (design once, pin for
    all variants): the PI block rebuilt (``controllers.blocks.pi.with_gains``), the loops
    and their reports anew, and the scenario's controller stating the gains it now has
    (``closed_loop: null``, ``gains``), as a scenario with those gains would resolve."""
    from controllers.blocks.pi import with_gains
    from controllers.pi import PIGains

    pi = next(b for b in resolved.blocks if b.name == "pi")
    for i, axis in enumerate(AXES):
        src = gains_from.loops[axis]
        pi = with_gains(pi, i, src.kp, src.ki)
    blocks = tuple(pi if b.name == "pi" else b for b in resolved.blocks)
    loops = {a: _replace(lp, blocks=blocks) for a, lp in resolved.loops.items()}
    reports = {a: lp.report() for a, lp in loops.items()}
    scn = resolved.scenario
    how = " (the gains designed for the reference configuration and pinned here)"
    fix = "design this configuration's own gains (override a controller key in it, e.g. controller.closed_loop)"
    refuse_unstable(loops, reports, scn.controller.allow_unstable, resolved.file, "controller.gains", how, fix)
    gains = {a: PIGains(kp=lp.kp, ki=lp.ki) for a, lp in loops.items()}
    ctl = scn.controller.model_copy(update={"closed_loop": None, "gains": gains})
    scn = scn.model_copy(update={"controller": ctl})
    return resolved.replace(scenario=scn, blocks=blocks, loops=loops, reports=reports)


def resolve_pinned(scn: Scenario, file: str | Path | None, gains_from: Resolved) -> Resolved:
    """Resolve ``scn`` without designing its gains and pin those of ``gains_from``."""
    return pin_gains(resolve(scn, file, design=False), gains_from)


def _optional_blocks(scn: Scenario, file: Path | None) -> tuple[Block, ...]:
    """The optional blocks the scenario switches on (``blocks.<name>``), in the order given."""
    from controllers.blocks.registry import BLOCKS
    from filters.plugins import PluginError, UnknownNameError

    out = []
    for name, params in (scn.blocks or {}).items():
        try:
            cls = BLOCKS[name]
        except (UnknownNameError, PluginError) as exc:
            raise ScenarioError(file, f"blocks.{name}", str(exc)) from None
        bparams = _block_params(cls.Params, name, params, scn, file)
        try:
            out.append(cls.build(bparams, scn))
        except ValueError as exc:
            raise ScenarioError(file, f"blocks.{name}", str(exc)) from None
    return tuple(out)


def _block_params(params_cls: type, name: str, params: dict | None, scn: Scenario, file: Path | None):
    """``params_cls(**params)`` of ``blocks.<name>``: its schema, the sane range of every
    number, and its ``check_rate(control_hz)`` if it has one (:mod:`controllers.blocks.params`)."""
    from pydantic import ValidationError

    try:
        bparams = params_cls(**(params or {}))
    except ValidationError as exc:
        err = exc.errors()[0]
        raise ScenarioError(file, f"blocks.{name}.{error_key(err)}".rstrip("."), error_message(err)) from None
    bad = insane_number(bparams)  # a plug-in's Params that is not a StrictModel: its defaults too
    if bad is not None:
        raise ScenarioError(file, ".".join(k for k in (f"blocks.{name}", bad[0]) if k), sane_range_message(bad[1]))
    check = getattr(bparams, "check_rate", None)
    if callable(check):
        try:
            check(scn.control_hz)
        except ValueError as exc:
            raise ScenarioError(file, f"blocks.{name}", str(exc)) from None
    return bparams


def check_plugins(scn: Scenario, file: Path | None, gyro: GyroConfig | None = None) -> None:
    """Refuse an unknown ``denoiser.name`` or ``blocks.<name>``, or parameters of theirs
    that their schema refuses, before anything is imported for them: the registries know
    the built-ins' names and ``Params`` without importing the classes
    (:meth:`filters.plugins.Registry.params_class`, :mod:`filters.params`,
    :mod:`controllers.blocks.params`)."""
    from controllers.blocks.registry import BLOCKS
    from filters.plugins import PluginError
    from filters.registry import DenoiserSpecError, check_denoiser_params

    try:
        check_denoiser_params(scn.denoiser, scn.control_hz, gyro)
    except DenoiserSpecError as exc:
        raise ScenarioError(file, exc.key, str(exc)) from None
    for name, params in (scn.blocks or {}).items():
        if name not in BLOCKS:
            raise ScenarioError(file, f"blocks.{name}", BLOCKS.unknown_message(name))
        try:
            params_cls = BLOCKS.params_class(name)
        except PluginError as exc:
            raise ScenarioError(file, f"blocks.{name}", str(exc)) from None
        _block_params(params_cls, name, params, scn, file)


@contextmanager
def _linear_model(file: Path | None, key: str, axis: str) -> Iterator[None]:
    """The linear model of an axis whose numbers overflow (gains of 1e300, a plant of
    extreme constants) is refused as the input that made it, not left as a LinAlgError."""
    try:
        with np.errstate(all="ignore"):
            yield
    except (np.linalg.LinAlgError, ValueError, ZeroDivisionError, OverflowError, FloatingPointError) as exc:
        from controllers.pi import DesignError

        if isinstance(exc, (DesignError, ScenarioError)):
            raise
        raise ScenarioError(
            file,
            key,
            f"the linear model of the {axis} loop cannot be evaluated with these numbers "
            f"({type(exc).__name__}: {' '.join(str(exc).split())[:120]}); they overflow float64",
        ) from None
