"""Gyro error model: scenario schema, presets, the additive noise record, the signal path.

The gyro measures two axes, in this order everywhere (arrays ``(..., 2)``):

* index 0, ``"azimuth"``: the payload z axis (cross-elevation rate);
* index 1, ``"elevation"``: the payload y axis.

What the controller measures at control tick ``k`` (time ``k / control_hz``) is::

    y[k] = apply_output(u[m(k)] + gyro_error(...)[k], sig)

* ``u = LP(M @ omega)``: ``omega`` is the payload-frame inertial rate ``[x, y, z]`` from
  MuJoCo's gyro sensor, ``M`` is :attr:`GyroSignal.matrix` (scale factor, misalignment),
  ``LP`` the gyro's low-pass (:attr:`GyroSignal.lp_coeffs`, at the control rate);
* ``m(k)`` is the gyro sample the tick sees: the latest taken at or before
  ``k / control_hz - latency_s`` on the ``output_hz`` grid (:func:`gyro_error`, Notes);
* :func:`gyro_error` supplies, up front for the whole run, everything random plus the
  bias, already filtered, sampled, delayed and calibrated in the same way.

Units: SI inside (rad/s); the YAML speaks the datasheet's units with the unit in the key,
converted here, once.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from pydantic import Field, ValidationError, field_validator, model_validator
from scipy import signal

from models import noise
from models.base.errors import ScenarioError
from models.base.schema import NonNeg, Pos, StrictModel
from models.rng import stream

__all__ = [
    "AXES",
    "PRESET_DIR",
    "IEEENoise",
    "ARNoise",
    "GyroConfig",
    "GyroSignal",
    "resolve_gyro",
    "list_presets",
    "gyro_error",
    "gyro_signal",
    "apply_output",
    "ar_psd",
    "allan_white",
    "derived_arw_deg_rth",
]

#: Names of the two measured axes, in array order.
AXES: tuple[str, str] = ("azimuth", "elevation")
#: Folder of the gyro presets (``<name>.yaml``, :class:`GyroConfig` schema).
PRESET_DIR: Path = Path(__file__).parent / "presets" / "gyros"

_DEG = math.pi / 180.0
_DPH = _DEG / 3600.0  # deg/h -> rad/s
_RRW = _DEG / 3600.0 / 60.0  # deg/h/sqrt(h) -> rad/s/sqrt(s)  (sqrt(h) = 60 sqrt(s))
_TOL = 1e-9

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
    250 Hz zero-rate record): both are generated at ``sample_hz`` and held (zero-order hold)
    to the physics rate, as a sensor that updates at ``sample_hz``.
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
            "is held between its samples)."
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
        description=("Natural frequency of the gyro's second-order low-pass, Hz; None = no filter."),
    )
    bandwidth_damping: Pos = Field(0.7071, description="Damping ratio of the low-pass (0.7071 = Butterworth).")
    scale_factor_error_ppm: tuple[float, float] = Field(
        (0.0, 0.0),
        description="Scale factor error of (azimuth, elevation), ppm: gain 1 + ppm*1e-6.",
    )
    misalignment_mrad: tuple[float, float] = Field(
        (0.0, 0.0),
        description=(
            "Misalignment of (azimuth, elevation), mrad. The azimuth sensitive axis is the "
            "payload z axis tilted toward +x by angle m0: (sin m0, 0, cos m0); the elevation "
            "sensitive axis is the payload y axis tilted toward +x by m1: (sin m1, cos m1, 0)."
        ),
    )
    bias_dps: tuple[float, float] = Field((0.0, 0.0), description="Constant bias of (azimuth, elevation), deg/s.")
    startup_calibration_s: NonNeg = Field(
        0.0,
        description=(
            "Length of a still period before t = 0 whose mean gyro output is subtracted from "
            "the output (bias calibration at start-up), s; 0 = none."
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
            "noise only. None = white at the physics rate."
        ),
    )
    quantization_dps: NonNeg = Field(0.0, description="Output quantum (one LSB), deg/s; 0 = no quantisation.")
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
    loc = ".".join(str(x) for x in err["loc"])
    return ScenarioError(file, f"gyro.{loc}" if loc else "gyro", err["msg"])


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
    if not re.fullmatch(r"[A-Za-z0-9_\-]+", name) or not path.is_file():
        known = ", ".join(list_presets())
        raise ScenarioError(file, "gyro.preset", f"unknown preset '{name}'; known: {known}")
    data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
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


# ----------------------------------------------------------------------- signal path


@dataclass(frozen=True)
class GyroSignal:
    """The deterministic part of the gyro, applied to the true rate inside the loop.

    Attributes
    ----------
    matrix
        ``(2, 3)``: true payload-frame rate ``[x, y, z]`` -> measured ``[azimuth (z),
        elevation (y)]``, each row the sensitive axis (misalignment) times
        ``1 + scale factor error``.
    lp_coeffs
        ``(b0, b1, b2, a1, a2)`` of the bandwidth low-pass discretised at the control rate
        (first-order hold, exact for a true rate linear between ticks):
        ``y[k] = b0 u[k] + b1 u[k-1] + b2 u[k-2] - a1 y[k-1] - a2 y[k-2]``; the same
        continuous filter as the noise path.  None = no filter.
    quantum_rad_s
        Output quantum, rad/s (0 = none).
    range_rad_s
        Output saturation, rad/s.
    latency_s
        Transport latency, s (see :func:`gyro_error` for the sampling semantics).
    output_hz
        Gyro output sample rate, Hz (the control rate when the config leaves it unset).
    """

    matrix: np.ndarray
    lp_coeffs: np.ndarray | None
    quantum_rad_s: float
    range_rad_s: float
    latency_s: float
    output_hz: float | None = None


def gyro_signal(cfg: GyroConfig, control_hz: float) -> GyroSignal:
    """Build the deterministic signal path of ``cfg`` for a loop running at ``control_hz``.

    Parameters
    ----------
    cfg
        The gyro section (resolved here if it names a preset).
    control_hz
        Control rate, Hz: the rate the loop filters the true rate at.

    Returns
    -------
    GyroSignal
        Matrix, low-pass coefficients (first-order-hold discretisation of the same
        continuous filter as the noise path), quantum, range, latency, output rate.
    """
    cfg = resolve_gyro(cfg)
    m0, m1 = (v * 1e-3 for v in cfg.misalignment_mrad)
    g0, g1 = (1.0 + v * 1e-6 for v in cfg.scale_factor_error_ppm)
    matrix = np.array([[g0 * math.sin(m0), 0.0, g0 * math.cos(m0)], [g1 * math.sin(m1), g1 * math.cos(m1), 0.0]])
    lp = None
    if cfg.bandwidth_hz is not None:
        b, a = noise.lowpass2(cfg.bandwidth_hz, cfg.bandwidth_damping, control_hz, "foh")
        lp = np.array([b[0], b[1], b[2], a[1], a[2]])
    return GyroSignal(
        matrix=matrix,
        lp_coeffs=lp,
        quantum_rad_s=cfg.quantization_dps * _DEG,
        range_rad_s=cfg.range_dps * _DEG,
        latency_s=cfg.latency_s,
        output_hz=float(cfg.output_hz or control_hz),
    )


def apply_output(y: np.ndarray, sig: GyroSignal) -> np.ndarray:
    """Quantise to the nearest quantum (``np.round``: halves to even), then saturate.

    The reference for the compiled loop kernel.

    Parameters
    ----------
    y
        Measured rate (true-rate path + :func:`gyro_error`), rad/s, any shape.
    sig
        The gyro's :class:`GyroSignal`.

    Returns
    -------
    numpy.ndarray
        ``clip(round(y / q) * q, -range, range)`` (no rounding when ``q == 0``).
    """
    y = np.asarray(y, dtype=float)
    if sig.quantum_rad_s > 0.0:
        y = np.round(y / sig.quantum_rad_s) * sig.quantum_rad_s
    return np.clip(y, -sig.range_rad_s, sig.range_rad_s)


# ---------------------------------------------------------------------- noise record


def _ratio(num: float, den: float, what: str) -> int:
    r = num / den
    n = round(r)
    if n < 1 or abs(r - n) > _TOL * max(1.0, r):
        raise ValueError(f"{what}: {num:g} / {den:g} = {r:g} is not a whole number")
    return int(n)


def _integer_multiple(a: float, b: float, what: str) -> None:
    big, small = max(a, b), min(a, b)
    _ratio(big, small, what)


#: Rate (at most) at which the bias-instability bank is generated, Hz.
FLICKER_RATE_HZ = 1000.0


def _flicker_hold(physics_hz: float) -> int:
    """Physics steps per flicker sample: the largest integer divisor of ``physics_hz``
    giving a rate of at least :data:`FLICKER_RATE_HZ` (1 when the physics is slower)."""
    for hold in range(max(1, int(physics_hz // FLICKER_RATE_HZ)), 0, -1):
        if abs(physics_hz / hold - round(physics_hz / hold)) < 1e-9:
            return hold
    return 1


def _physics_noise(cfg: GyroConfig, seed: int, axis: str, n_neg: int, n_pos: int, physics_hz: float) -> np.ndarray:
    """Sum of the random components at the physics rate, rad/s, samples -n_neg..n_pos-1."""
    out = np.zeros(n_neg + n_pos)
    nz = cfg.noise
    dt = 1.0 / physics_hz

    def s(part: str, suffix: str = "") -> np.random.Generator:
        return stream(seed, f"gyro.{part}.{axis}{suffix}")

    if isinstance(nz, IEEENoise):
        nd = nz.noise_density_dps_rthz * _DEG
        if nd > 0.0:
            if cfg.white_hold_s is None:
                out += noise.white(
                    s("white"),
                    s("white", ".before"),
                    n_neg,
                    n_pos,
                    nd * math.sqrt(physics_hz / 2.0),
                )
            else:
                hold = _ratio(cfg.white_hold_s, dt, "white_hold_s / physics step")
                out += noise.held(
                    s("white"),
                    s("white", ".before"),
                    n_neg,
                    n_pos,
                    nd / math.sqrt(2.0 * cfg.white_hold_s),
                    hold,
                )
        b = nz.bias_instability_dph * _DPH
        if b > 0.0:
            # The flicker bank's corners stop at 10 Hz: it is generated at (about) 1 kHz and
            # held to the physics rate, which changes its PSD only near 500 Hz and above,
            # where the bank is 1e-4 of its 1 Hz level and white noise dominates any gyro
            # (the physics-rate bank cost ~1 us per physics step, more than the loop itself).
            hold = _flicker_hold(physics_hz)
            nb_neg, nb_pos = noise.blocks(n_neg, n_pos, hold)
            x = noise.flicker(
                b,
                dt * hold,
                s("bias_instability", ".init"),
                s("bias_instability"),
                s("bias_instability", ".before"),
                nb_neg,
                nb_pos,
            )
            out += noise.zoh(x, nb_neg, hold, n_neg, n_pos)
        k = nz.rate_random_walk_dph_rth * _RRW
        if k > 0.0:
            out += noise.random_walk(
                s("rate_random_walk"),
                s("rate_random_walk", ".before"),
                n_neg,
                n_pos,
                k * math.sqrt(dt),
            )
    elif isinstance(nz, ARNoise):
        hold = _ratio(physics_hz, nz.sample_hz, "physics_hz / noise.sample_hz")
        nb_neg, nb_pos = noise.blocks(n_neg, n_pos, hold)
        if nz.driving_std_dps > 0.0:
            x = noise.ar_process(
                nz.coefficients,
                nz.driving_std_dps * _DEG,
                s("ar", ".init"),
                s("ar"),
                s("ar", ".before"),
                nb_neg,
                nb_pos,
            )
            out += noise.zoh(x, nb_neg, hold, n_neg, n_pos)
        if nz.white_floor_std_dps > 0.0:
            out += noise.held(
                s("ar_floor"),
                s("ar_floor", ".before"),
                n_neg,
                n_pos,
                nz.white_floor_std_dps * _DEG,
                hold,
            )
    return out


def gyro_error(
    cfg: GyroConfig,
    seeds: Sequence[int],
    n_ticks: int,
    physics_hz: float,
    control_hz: float,
) -> np.ndarray:
    """Additive gyro error (bias + all noise) seen by the controller, rad/s.

    Parameters
    ----------
    cfg
        The gyro section (resolved here if it names a preset).
    seeds
        One seed per run.  Run ``i`` draws only from the streams of ``seeds[i]``
        (``"gyro.<component>.<axis>[.init|.before]"``), so a batch equals its runs computed
        one by one, bit for bit.
    n_ticks
        Number of control ticks; tick ``k`` is at ``t = k / control_hz``.
    physics_hz, control_hz
        Physics (internal) rate and control rate, Hz; ``control_hz`` divides ``physics_hz``.

    Returns
    -------
    numpy.ndarray
        ``(n_ticks, n_runs, 2)`` float64: element ``[k, i, a]`` is what the controller of
        run ``i`` sees on axis ``a`` (0 azimuth, 1 elevation) at tick ``k``, on top of the
        (scaled, misaligned, low-passed, delayed, sampled) true rate of
        :func:`gyro_signal`.  Quantisation and saturation act on the sum, in the loop
        (:func:`apply_output`).

    Raises
    ------
    ValueError
        ``output_hz`` not dividing ``physics_hz``; ``output_hz`` and ``control_hz`` not
        integer multiples one of the other; ``white_hold_s`` not a whole number of physics
        steps; ``noise.sample_hz`` not dividing ``physics_hz``.

    Notes
    -----
    Sampling semantics, in order:

    1. Noise is generated at the physics rate on a grid anchored at ``t = 0`` (sample ``j``
       holds over ``[j, j + 1) / physics_hz``), including the history before ``t = 0`` that
       latency, start-up calibration and the low-pass warm-up need.  Components:

       * white rate noise of one-sided density ND: per-sample standard deviation
         ``ND * sqrt(physics_hz / 2)``, because a white sequence at ``fs`` has two-sided
         PSD ``sigma^2 / fs`` and that must be ``ND^2 / 2``.  It is the standard deviation
         one observes only when nothing band-limits the noise below ``fs / 2``.  With
         ``white_hold_s = h``: values of variance ``ND^2 / (2 h)`` held for ``h``
         (Simulink's band-limited white noise block with noise power ``ND^2 / 2``);
       * bias instability B (IEEE Std 952): a bank of first-order Gauss-Markov processes,
         two corners per decade from 1e-6 Hz to 10 Hz (:func:`models.noise.flicker`),
         Allan floor ``0.664 B`` for 0.3 s <= tau <= 1e4 s; costs about 25 ns per physics
         sample per corner (15 corners);
       * rate random walk K (IEEE Std 952): integrated white noise, zero at ``t = 0``,
         Allan deviation ``K sqrt(tau / 3)``;
       * or the AR(p) intrinsic noise of seed eq. 14 plus its white measurement floor
         (seed section 3), generated at ``noise.sample_hz`` and zero-order held to the
         physics rate (a sensor updating at ``sample_hz``).

    2. The sum passes through the second-order low-pass ``bandwidth_hz`` (zero-order-hold
       discretisation at the physics rate, exact for held samples; ``scipy.signal.lfilter``).
    3. Gyro sample ``m`` is the filtered value at ``t = m / output_hz``; the constant bias
       is added to it.
    4. Start-up calibration: the mean of the ``round(startup_calibration_s * output_hz)``
       samples just before ``t = 0`` (``m = -n_cal ... -1``; a still period, zero true
       rate; before quantisation) is subtracted from every sample.
    5. The controller at tick ``k`` sees sample
       ``m = floor((k / control_hz - latency_s) * output_hz)``: the latest one taken at or
       before ``k / control_hz - latency_s``.  The true-rate path must use the same ``m``.

    The noise at a given instant depends neither on ``n_ticks`` nor on latency or
    calibration length: samples before ``t = 0`` are drawn backward in time from separate
    ``".before"`` streams, starting from the state at ``t = 0`` (stationary processes are
    time-reversible).  The only exception is the low-pass start-up, which begins 40 time
    constants early, so its remnant is below 1e-17 relative.
    """
    cfg = resolve_gyro(cfg)
    fp, fc = float(physics_hz), float(control_hz)
    fo = float(cfg.output_hz or fc)
    _ratio(fp, fc, "physics_hz / control_hz")
    dec = _ratio(fp, fo, "physics_hz / output_hz")
    _integer_multiple(fo, fc, "output_hz and control_hz must be integer multiples")
    n_runs = len(seeds)
    out = np.zeros((n_ticks, n_runs, 2))
    if n_ticks == 0 or n_runs == 0:
        return out

    m_tick = np.floor(np.arange(n_ticks) * (fo / fc) - cfg.latency_s * fo + _TOL).astype(np.int64)
    n_cal = 0
    if cfg.startup_calibration_s > 0.0:
        n_cal = max(1, round(cfg.startup_calibration_s * fo))
    m_lo = min(int(m_tick[0]), -n_cal)
    m_hi = max(int(m_tick[-1]), -1) if n_cal else int(m_tick[-1])  # the calibration needs m = -1

    lp = None
    n_warm = 0
    if cfg.bandwidth_hz is not None:
        b, a = noise.lowpass2(cfg.bandwidth_hz, cfg.bandwidth_damping, fp, "zoh")
        lp = (b, a)
        wn, z = 2.0 * math.pi * cfg.bandwidth_hz, cfg.bandwidth_damping
        decay = wn * (z - math.sqrt(z * z - 1.0)) if z > 1.0 else wn * z
        n_warm = math.ceil(40.0 / decay * fp)
    j_lo, j_hi = m_lo * dec - n_warm, m_hi * dec
    n_neg, n_pos = max(-j_lo, 0), max(j_hi + 1, 0)
    j_samples = np.arange(m_lo, m_hi + 1) * dec + n_neg
    bias = np.asarray(cfg.bias_dps) * _DEG

    for r, seed in enumerate(seeds):
        for ax, axis in enumerate(AXES):
            e = _physics_noise(cfg, int(seed), axis, n_neg, n_pos, fp)
            if lp is not None:
                e = signal.lfilter(lp[0], lp[1], e)
            g = e[j_samples] + bias[ax]
            if n_cal:
                g -= g[-n_cal - m_lo : -m_lo].mean()
            out[:, r, ax] = g[m_tick - m_lo]
    return out
