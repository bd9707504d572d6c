"""Cross-field sanity checks of a scenario: what validates field by field but cannot mean anything.

:func:`check_scenario` runs from :class:`sim.core.scenario.Scenario`'s model validator,
after the rate checks, on the gyro section merged with its preset.  Each check refuses
one kind of silent nonsense with a :class:`sim.core.scenario.KeyedValueError` naming the
key, the value, the limit and why (the CLI prints it as one line, exit code 2):

* **metrics** (counted in whole control ticks, ``round(seconds * control_hz)``,
  :func:`models.base.ticks.window_ticks`): a jitter window of at least
  :data:`MIN_WINDOW_TICKS` ticks (a least-squares line through fewer points leaves no
  residual: a jitter of exactly 0), an exposure of at least :data:`MIN_EXPOSURE_TICKS`
  (the mean over one tick is the sample itself: an exposure jitter of exactly 0) and no
  longer than the window, and a run whose part after the warm-up holds one window plus
  :data:`RW_EXTRA_TICKS` (the LOS random walk's variance at lag ``window_s`` needs two
  differences), so every metric of ``sim.core.metrics`` is computed from real data;
* **frequencies**: each is > 0 (the schema) and at most the Nyquist frequency of the rate
  that samples it: command sines, base-rate and vibration sines (below it) and every row of
  a PSD table (at most it) at the control rate (they are commands of the control ticks);
  the gyro's bandwidth at the physics rate (the plant's motion it measures is resolved only
  below that; its noise is generated on the gyro output grid,
  ``models.gyro_signal.gyro_error``); a structural
  mode below ``physics_hz / pi`` (its stiffness is integrated explicitly: beyond that the
  integration is unstable); a denoiser's or an optional block's ``cutoff_hz`` and
  ``frequency_hz`` at the control rate (the filters refuse it too).  And each acts within
  the run: a sine, a PSD band, a gyro bandwidth, a cutoff or notch that completes fewer
  than :data:`MIN_CYCLES` cycles in ``duration_s`` has no effect within it and is refused
  (with the input that does what was meant: a command step for a constant rate, the
  profile CSV for a slow base rate);
* **the rate command**: each step and sine starts within the run (else it never acts), and
  its peak on each axis stays within the gyro's range and ``metrics.divergence_rate_dps``
  (beyond either the loop cannot follow it, or following it is the divergence criterion);
  the base rate's sines plus 3 sigma of its random part stay within
  ``metrics.divergence_rate_dps`` too;
* **the gyro**: a quantum below the full scale, a bias inside it, a scale factor gain in
  ``(0, 2)``, a misalignment below 90 degrees, a start-up calibration of at least one
  gyro sample;
* **durations against the run**: a white-noise hold (``gyro.white_hold_s``) shorter than
  the run (one held value for all of it is a constant bias, not noise), and a gyro latency
  shorter than the run (else the controller sees no sample taken during it: the loop is
  open).  A start-up calibration may be longer than the run (it is a still period before
  ``t = 0``): it is bounded by :data:`sim.core.limits.MAX_TICKS` and by the memory its
  history takes (``sim.core.limits``); a step or sine must start within the run (above).

:func:`check_record_index` is the one check that needs the batch (``run``/``compare``
``--seeds``): the recorded run must be one of it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from models.base.ticks import window_ticks

if TYPE_CHECKING:
    from models.gyro import GyroConfig
    from sim.core.scenario import Scenario

__all__ = [
    "MIN_WINDOW_TICKS",
    "MIN_EXPOSURE_TICKS",
    "RW_EXTRA_TICKS",
    "MIN_CYCLES",
    "check_scenario",
    "check_record_index",
    "min_duration_s",
]

#: Shortest jitter window, control ticks: a line through 2 points leaves no residual.
MIN_WINDOW_TICKS: int = 3
#: Shortest exposure, control ticks: the mean over 1 tick is the sample itself.
MIN_EXPOSURE_TICKS: int = 2
#: Ticks beyond one window that the LOS random walk needs (2 differences at lag window_s).
RW_EXTRA_TICKS: int = 2
#: Fewest cycles a periodic input (a sine, a PSD band's top, a filter corner) completes in
#: ``duration_s``: below it, it cannot act within the run (a sine of 1e-300 Hz is a constant 0).
MIN_CYCLES: float = 1e-6

#: What to use instead of a periodic input too slow to act, by where it is.
_SLOW_HINT = {
    "command": "for a constant rate command use a step (command.steps)",
    "base rate": "for a constant or slowly varying base rate use a rate history (disturbance.base_rate.profile_csv)",
    "base velocity": "a linear vibration has no constant form (a constant acceleration is not a vibration); remove it",
}


def _refuse(key: str, message: str) -> NoReturn:
    from sim.core.scenario import KeyedValueError  # the scenario module imports this one

    raise KeyedValueError(key, message)


def _preset(scn: Scenario, key: str) -> str:
    from sim.core.scenario import _from_preset

    return _from_preset(scn.gyro, key)


def _s(x: float) -> str:
    """A number for a message: up to ten significant digits, no trailing zeros."""
    return f"{x:.10g}"


def _n(k: int) -> str:
    """A count for a message: exact up to 10^12, else four significant digits (``%g``), so a
    huge tick count stays one short word (it was a 301-digit integer)."""
    return str(k) if abs(k) < 10**12 else f"{float(k):.4g}"


def check_scenario(scn: Scenario, gyro: GyroConfig) -> None:
    """Refuse the first nonsense of ``scn`` (module docstring); ``gyro`` is its merged gyro."""
    _check_ticks(scn, gyro)  # first: every later check counts ticks
    _check_metrics(scn)
    _check_periodic(scn, gyro)
    _check_command(scn, gyro)
    _check_base_rate(scn)
    _check_gyro(scn, gyro)
    _check_durations(scn, gyro)


def _check_durations(scn: Scenario, gyro: GyroConfig) -> None:
    """The gyro's durations that cannot exceed the run and mean anything (module docstring)."""
    dur = scn.duration_s
    hold = gyro.white_hold_s
    if hold is not None and hold >= dur:
        _refuse(
            "gyro.white_hold_s",
            f"{_s(hold)} s{_preset(scn, 'white_hold_s')} is not shorter than the run (duration_s {_s(dur)} s): "
            "one held value would cover the whole run, a constant bias rather than white noise (for a bias, "
            "use gyro.bias_dps); a hold must be shorter than duration_s",
        )
    from sim.core.limits import MAX_LATENCY_TICKS

    lat = gyro.latency_s
    # (a latency beyond its own cap in ticks is refused by that cap, the more basic limit)
    if lat >= dur and lat * float(scn.control_hz) <= MAX_LATENCY_TICKS + 1e-9:
        _refuse(
            "gyro.latency_s",
            f"{_s(lat)} s{_preset(scn, 'latency_s')} is not shorter than the run (duration_s {_s(dur)} s): the "
            "controller would see no gyro sample taken during the run, so the loop would never close",
        )


def _check_ticks(scn: Scenario, gyro: GyroConfig) -> None:
    """The run and the start-up calibration hold at most :data:`sim.core.limits.MAX_TICKS`
    control ticks (``duration_s: 1e308`` is not a number of ticks)."""
    from sim.core.limits import MAX_TICKS

    fc = float(scn.control_hz)
    for key, seconds in (("duration_s", scn.duration_s), ("gyro.startup_calibration_s", gyro.startup_calibration_s)):
        ticks = float(seconds or 0.0) * fc
        if not ticks <= MAX_TICKS:
            _refuse(
                key,
                f"{seconds:g} s is {f'{ticks:.3g}' if math.isfinite(ticks) else 'infinitely many'} ticks at "
                f"control_hz {fc:g}; at most {MAX_TICKS:.4g} ticks "
                f"({MAX_TICKS / fc:.4g} s) are allowed (docs/errors.md, Limits)",
            )


def check_record_index(scn: Scenario, n_runs: int, file: str | Path | None) -> None:
    """Refuse ``output.record_seed_index`` outside a batch of ``n_runs`` runs when the
    scenario writes a recording (the run recorded would not be the one asked for)."""
    from models.base.errors import ScenarioError

    i = scn.output.record_seed_index
    if scn.output.recording and i >= n_runs:
        runs = "run 0" if n_runs == 1 else f"runs 0 to {n_runs - 1}"
        raise ScenarioError(
            file, "output.record_seed_index", f"{i} is not a run of the batch: {n_runs} seed(s) are {runs}"
        )


# ------------------------------------------------------------------------------ metrics
def min_duration_s(scn: Scenario) -> float:
    """The shortest ``duration_s`` whose metrics are all computed (module docstring), s."""
    fc, mt = scn.control_hz, scn.metrics
    return (window_ticks(mt.warmup_s, fc) + window_ticks(mt.window_s, fc) + RW_EXTRA_TICKS) / fc


def _check_metrics(scn: Scenario) -> None:
    mt, fc = scn.metrics, scn.control_hz
    tick = 1.0 / fc
    m = window_ticks(mt.window_s, fc)
    if m < MIN_WINDOW_TICKS:
        _refuse(
            "metrics.window_s",
            f"{_s(mt.window_s)} s is {_n(m)} control tick(s) (1/control_hz = {_s(tick)} s); the jitter removes each "
            f"window's own least-squares line, which needs at least {MIN_WINDOW_TICKS} ticks: at least "
            f"{_s(MIN_WINDOW_TICKS * tick)} s",
        )
    me = window_ticks(mt.exposure_s, fc)
    if me < MIN_EXPOSURE_TICKS:
        _refuse(
            "metrics.exposure_s",
            f"{_s(mt.exposure_s)} s is {_n(me)} control tick(s) (1/control_hz = {_s(tick)} s); the exposure jitter "
            f"removes the mean over one exposure, which over fewer than {MIN_EXPOSURE_TICKS} ticks leaves "
            f"nothing: at least {_s(MIN_EXPOSURE_TICKS * tick)} s",
        )
    if me > m:
        _refuse(
            "metrics.exposure_s",
            f"{_s(mt.exposure_s)} s is longer than metrics.window_s ({_s(mt.window_s)} s): the exposure jitter is "
            "the smear within one exposure, the part of the jitter window's motion a camera sees; an exposure "
            "longer than the window would count the drift the window removes",
        )
    k0 = window_ticks(mt.warmup_s, fc)
    n = scn.n_ticks
    need = m + RW_EXTRA_TICKS
    if n - k0 < need:
        _refuse(
            "duration_s",
            f"{_s(scn.duration_s)} s is {_n(n)} control ticks; after metrics.warmup_s ({_n(k0)} ticks) "
            f"{_n(max(n - k0, 0))} remain, and the metrics need at least {_n(need)}: one metrics.window_s of "
            f"{_n(m)} ticks for the jitter and {RW_EXTRA_TICKS} more for the LOS random walk at lag window_s; "
            f"duration_s must be at least {_s(min_duration_s(scn))} s",
        )


# ------------------------------------------------------------------- periodic inputs
def _check_periodic(scn: Scenario, gyro: GyroConfig) -> None:
    nyq = scn.control_hz / 2.0
    sines = [(f"command.sines.{i}", s.frequency_hz, "the command") for i, s in enumerate(scn.command.sines)]
    d = scn.disturbance
    sines += [
        (f"disturbance.base_rate.sines.{i}", s.frequency_hz, "the base rate") for i, s in enumerate(d.base_rate.sines)
    ]
    sines += [
        (f"disturbance.linear_vibration.sines.{i}", s.frequency_hz, "the base velocity")
        for i, s in enumerate(d.linear_vibration.sines)
    ]
    for key, f, what in sines:
        if f >= nyq:
            _refuse(
                f"{key}.frequency_hz",
                f"{_s(f)} Hz is not below half the control rate ({_s(nyq)} Hz): {what} is evaluated at the control "
                "ticks, where a sine at or above that frequency is an alias of a lower one",
            )
        _check_acts(scn, f"{key}.frequency_hz", f, f"a sine of {what}", _SLOW_HINT[what.removeprefix("the ")])
    tables = [(f"disturbance.base_rate.random.{i}", c, "base rate") for i, c in enumerate(d.base_rate.random)]
    vib = d.linear_vibration.random
    tables += [(f"disturbance.linear_vibration.random.{i}", c, "base velocity") for i, c in enumerate(vib)]
    for key, c, what in tables:
        if c.psd[0][0] >= nyq:
            _refuse(
                f"{key}.psd",
                f"the table starts at {_s(c.psd[0][0])} Hz, not below half the control rate ({_s(nyq)} Hz): "
                "nothing of it can be commanded",
            )
        over = [i for i, (f, _p) in enumerate(c.psd) if f > nyq]
        if over:
            _refuse(
                f"{key}.psd.{over[0]}",
                f"{_s(c.psd[over[0]][0])} Hz is above half the control rate ({_s(nyq)} Hz): the {what} is a command "
                "of the control ticks, so the band above that is never generated; end the table at or below "
                f"{_s(nyq)} Hz",
            )
        _check_acts(scn, f"{key}.psd", c.psd[-1][0], f"a PSD band of the {what} (its top row)", _SLOW_HINT[what])
    fp = scn.physics_hz
    if gyro.bandwidth_hz is not None and gyro.bandwidth_hz >= fp / 2.0:
        _refuse(
            "gyro.bandwidth_hz",
            f"{_s(gyro.bandwidth_hz)} Hz{_preset(scn, 'bandwidth_hz')} is not below half the physics rate "
            f"({_s(fp / 2.0)} Hz): the plant's motion the gyro measures is resolved only below that; raise "
            "physics_hz above twice the bandwidth",
        )
    if gyro.bandwidth_hz is not None:
        _check_acts(
            scn,
            "gyro.bandwidth_hz",
            gyro.bandwidth_hz,
            f"the gyro's bandwidth{_preset(scn, 'bandwidth_hz')}",
            "the gyro would pass nothing of the rate (the feedback is cut); give a real sensor's bandwidth, or none",
        )
    _check_filter_frequencies(scn, nyq)
    sm = scn.gimbal.structural_mode
    if sm is not None and sm.frequency_hz >= fp / math.pi:
        _refuse(
            "gimbal.structural_mode.frequency_hz",
            f"{_s(sm.frequency_hz)} Hz is not below physics_hz / pi ({fp / math.pi:.6g} Hz): the mode's stiffness "
            "is integrated explicitly at the physics step, which is unstable for 2 pi f / physics_hz >= 2; "
            "raise physics_hz",
        )


#: Parameters of a denoiser or an optional block that are a frequency of the loop's signal
#: (a corner, a notch centre): sampled at the control rate.
FREQUENCY_PARAMS = ("cutoff_hz", "frequency_hz")


def _check_acts(scn: Scenario, key: str, f: float, what: str, hint: str) -> None:
    """Refuse a frequency ``f`` that completes fewer than :data:`MIN_CYCLES` cycles in the run."""
    cycles = f * scn.duration_s
    if cycles < MIN_CYCLES:
        _refuse(
            key,
            f"{_s(f)} Hz completes {cycles:.3g} cycles in duration_s ({_s(scn.duration_s)} s), fewer than "
            f"{MIN_CYCLES:g}: {what} cannot act within the run; {hint}",
        )


def _check_filter_frequencies(scn: Scenario, nyq: float) -> None:
    """A denoiser's and an optional block's corner or notch frequency (:data:`FREQUENCY_PARAMS`,
    as given in the scenario): > 0, below the control rate's Nyquist frequency, and acting
    within the run."""
    given = [(f"denoiser.params.{k}", f"the denoiser's {k}", v) for k, v in scn.denoiser.params.items()]
    for name, params in (scn.blocks or {}).items():
        given += [(f"blocks.{name}.{k}", f"block {name}'s {k}", v) for k, v in (params or {}).items()]
    for key, what, v in given:
        if key.rsplit(".", 1)[-1] not in FREQUENCY_PARAMS or isinstance(v, bool) or not isinstance(v, int | float):
            continue  # the filter's own schema refuses a value that is not a number
        if not v > 0:
            continue  # the filter's own schema refuses it (a frequency is > 0), in its words
        if v >= nyq:
            _refuse(
                key,
                f"{_s(v)} Hz is not below half the control rate ({_s(nyq)} Hz), the rate the filter runs at: a "
                "frequency at or above it is an alias of a lower one",
            )
        hint = (
            "a notch that slow removes nothing within the run; remove it"
            if key.endswith("frequency_hz")
            else "a corner that slow passes nothing of its input within the run (it cuts the loop's feedback or "
            "command); raise it, or remove the filter"
        )
        _check_acts(scn, key, float(v), what, hint)


# ---------------------------------------------------------------------- rate command
def _check_base_rate(scn: Scenario) -> None:
    from models.disturbance import ANG_AXES
    from models.disturbance_psd import psd_integral

    br, lim = scn.disturbance.base_rate, scn.metrics.divergence_rate_dps
    nyq = scn.control_hz / 2.0
    for axis in ANG_AXES:
        sines = [
            (s.amplitude_dps, f"disturbance.base_rate.sines.{i}.amplitude_dps")
            for i, s in enumerate(br.sines)
            if s.axis == axis
        ]
        rnd = [
            (3.0 * math.sqrt(psd_integral(c, 0.0, nyq)), f"disturbance.base_rate.random.{i}.psd")
            for i, c in enumerate(br.random)
            if c.axis == axis
        ]
        comps = sines + rnd
        peak = sum(a for a, _k in comps)
        if comps and not peak <= lim:
            _refuse(
                max(comps)[1],
                f"the base rate about {axis} reaches {peak:.6g} deg/s (sine amplitudes plus 3 sigma of the random "
                f"part), beyond metrics.divergence_rate_dps ({_s(lim)} deg/s), the largest rate this scenario "
                "treats as physical",
            )


def _check_command(scn: Scenario, gyro: GyroConfig) -> None:
    cmd = scn.command
    last = (scn.n_ticks - 1) / scn.control_hz
    parts = [(f"command.steps.{i}", s) for i, s in enumerate(cmd.steps)]
    parts += [(f"command.sines.{i}", s) for i, s in enumerate(cmd.sines)]
    for key, s in parts:
        if s.start_s > last:
            _refuse(
                f"{key}.start_s",
                f"{_s(s.start_s)} s is after the last tick of the run ({_s(last)} s, duration_s "
                f"{_s(scn.duration_s)} s): it would never act",
            )
    limits = [
        (gyro.range_dps, f"gyro.range_dps ({_s(gyro.range_dps)} deg/s{_preset(scn, 'range_dps')}): the gyro "
         "saturates there, so the loop cannot follow it"),
        (scn.metrics.divergence_rate_dps, f"metrics.divergence_rate_dps ({_s(scn.metrics.divergence_rate_dps)} "
         "deg/s): a payload that follows it is declared diverged"),
    ]  # fmt: skip
    for axis in ("azimuth", "elevation"):
        steps = sorted(
            (s.start_s, s.amplitude_dps, k) for k, s in parts if s.axis == axis and k.startswith("command.steps")
        )
        sines = [(s.amplitude_dps, k) for k, s in parts if s.axis == axis and k.startswith("command.sines")]
        level, peak = 0.0, 0.0
        for _t, a, _k in steps:
            level += a
            peak = max(peak, abs(level))
        peak += sum(a for a, _k in sines)
        comps = [(abs(a), k) for _t, a, k in steps] + sines
        if not comps:
            continue
        key = max(comps)[1]
        for limit, why in limits:
            if peak > limit:
                _refuse(
                    f"{key}.amplitude_dps",
                    f"the rate command on {axis} reaches {peak:.6g} deg/s (steps, plus sine amplitudes), beyond {why}",
                )


# ------------------------------------------------------------------------------- gyro
def _check_gyro(scn: Scenario, gyro: GyroConfig) -> None:
    rng = gyro.range_dps
    if gyro.quantization_dps >= rng:
        _refuse(
            "gyro.quantization_dps",
            f"{_s(gyro.quantization_dps)} deg/s{_preset(scn, 'quantization_dps')} is not below the full scale "
            f"gyro.range_dps ({_s(rng)} deg/s): one LSB would span the whole range",
        )
    for i, b in enumerate(gyro.bias_dps):
        if abs(b) >= rng:
            _refuse(
                f"gyro.bias_dps.{i}",
                f"{_s(b)} deg/s{_preset(scn, 'bias_dps')} is not inside the full scale gyro.range_dps "
                f"(+-{_s(rng)} deg/s): the output would sit at its limit",
            )
    for i, p in enumerate(gyro.scale_factor_error_ppm):
        if abs(p) >= 1e6:
            _refuse(
                f"gyro.scale_factor_error_ppm.{i}",
                f"{_s(p)} ppm{_preset(scn, 'scale_factor_error_ppm')} makes the gain 1 + ppm*1e-6 = "
                f"{1 + p * 1e-6:.6g}; it must stay in (0, 2), |ppm| < 1e6 (a gain <= 0 turns the feedback around)",
            )
    lim = 500.0 * math.pi
    for i, m in enumerate(gyro.misalignment_mrad):
        if abs(m) >= lim:
            _refuse(
                f"gyro.misalignment_mrad.{i}",
                f"{_s(m)} mrad{_preset(scn, 'misalignment_mrad')} is not below 90 degrees ({lim:.6g} mrad): the "
                "sensitive axis would not point along its gimbal axis",
            )
    cal = gyro.startup_calibration_s
    fo = gyro.output_hz or scn.control_hz
    if 0.0 < cal and window_ticks(cal, fo) < 1:
        _refuse(
            "gyro.startup_calibration_s",
            f"{_s(cal)} s{_preset(scn, 'startup_calibration_s')} is shorter than one gyro sample "
            f"(1/output_hz = {_s(1.0 / fo)} s): the calibration averages whole samples; give 0 for none",
        )
