"""The scenario's sanity checks (``sim.core.scenario_checks``): values that validate one by
one but cannot mean anything are refused with the key, and the boundary values pass.

The base is ``tests/data/scenarios/minimal.yaml``: 2.5 s, physics 2 kHz, control 1 kHz
(tick 1 ms), warm-up 0.5 s, window 1 s, exposure 0.01 s, the default gyro (range 300 deg/s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from models.base.errors import ScenarioError
from models.gyro import GyroConfig, list_presets, resolve_gyro
from sim.core.metrics import axis_metrics
from sim.core.scenario import load_scenario
from sim.core.scenario_checks import (
    MIN_EXPOSURE_TICKS,
    MIN_WINDOW_TICKS,
    RW_EXTRA_TICKS,
    check_record_index,
    min_duration_s,
)
from tests.paths import DATA, ROOT

MINIMAL = DATA / "scenarios" / "minimal.yaml"


def _step(axis: str, start: float, amp: float) -> str:
    return f"{{axis: {axis}, start_s: {start}, amplitude_dps: {amp}}}"


def _sine(axis: str, amp: float, f: float, start: float = 0.0) -> str:
    return f"{{axis: {axis}, amplitude_dps: {amp}, frequency_hz: {f}, start_s: {start}}}"


REFUSED = [
    # metrics: whole ticks, enough of them for every metric
    (
        "run-ends-before-one-window",
        ["duration_s=1.5005"],
        "duration_s",
        r"1500 control ticks; after metrics\.warmup_s \(500 ticks\) 1000 remain, and the metrics need at "
        r"least 1002.*at least 1\.502 s",
    ),
    ("run-one-tick-short", ["duration_s=1.501"], "duration_s", r"1001 remain, and the metrics need at least 1002"),
    ("warmup-longer-than-run", ["metrics.warmup_s=3"], "duration_s", r"\(3000 ticks\) 0 remain"),
    ("window-longer-than-run", ["metrics.window_s=5"], "duration_s", r"need at least 5002"),
    (
        "window-under-a-tick",
        ["metrics.window_s=0.0004"],
        "metrics.window_s",
        r"0\.0004 s is 0 control tick\(s\) \(1/control_hz = 0\.001 s\).*at least 3 ticks: at least 0\.003 s",
    ),
    ("window-two-ticks", ["metrics.window_s=0.002"], "metrics.window_s", r"is 2 control tick"),
    (
        "exposure-under-a-tick",
        ["metrics.exposure_s=0.0001"],
        "metrics.exposure_s",
        r"is 0 control tick\(s\).*at least 0\.002 s",
    ),
    ("exposure-one-tick", ["metrics.exposure_s=0.001"], "metrics.exposure_s", r"is 1 control tick"),
    (
        "exposure-longer-than-window",
        ["metrics.exposure_s=1.5"],
        "metrics.exposure_s",
        r"longer than metrics\.window_s \(1 s\)",
    ),
    # periodic inputs and the rate they are evaluated at
    (
        "command-sine-above-nyquist",
        [f"command.sines=[{_sine('azimuth', 1, 700)}]"],
        "command.sines.0.frequency_hz",
        r"700 Hz is not below half the control rate \(500 Hz\)",
    ),
    (
        "command-sine-at-nyquist",
        [f"command.sines=[{_sine('elevation', 1, 500)}]"],
        "command.sines.0.frequency_hz",
        r"500 Hz is not below",
    ),
    (
        "base-sine-above-nyquist",
        ["disturbance.base_rate.sines.1.frequency_hz=600"],
        "disturbance.base_rate.sines.1.frequency_hz",
        r"the base rate is evaluated at the control ticks",
    ),
    (
        "vibration-sine-above-nyquist",
        ["disturbance.linear_vibration.sines=[{axis: x, amplitude_mps2: 1, frequency_hz: 900}]"],
        "disturbance.linear_vibration.sines.0.frequency_hz",
        r"900 Hz is not below half",
    ),
    (
        "base-psd-above-nyquist",
        ["disturbance.base_rate.random=[{axis: yaw, psd: [[600, 1], [900, 1]]}]"],
        "disturbance.base_rate.random.0.psd",
        r"starts at 600 Hz",
    ),
    (
        "vibration-psd-above-nyquist",
        ["disturbance.linear_vibration.random=[{axis: z, psd: [[501, 1], [900, 1]]}]"],
        "disturbance.linear_vibration.random.0.psd",
        r"nothing of it can be commanded",
    ),
    (
        "gyro-bandwidth-above-physics-nyquist",
        ["gyro.bandwidth_hz=1000"],
        "gyro.bandwidth_hz",
        r"not below half the physics rate \(1000 Hz\)",
    ),
    (
        "gyro-bandwidth-from-preset",
        ["gyro={preset: adis16405}", "physics_hz=600", "control_hz=300", "gyro.output_hz=300"],
        "gyro.bandwidth_hz",
        r"330 Hz from preset adis16405 is not below half the physics rate \(300 Hz\)",
    ),
    (
        "structural-mode-beyond-explicit-stability",
        ["gimbal.structural_mode={axis: elevation, frequency_hz: 700}"],
        "gimbal.structural_mode.frequency_hz",
        r"not below physics_hz / pi \(636\.62 Hz\)",
    ),
    # the sane range of every number (models.base.schema): beyond it, the key and the range
    (
        "imbalance-beyond-the-sane-range",
        ["gimbal.imbalance_m.0=1.000001e12"],
        "gimbal.imbalance_m.0",
        r"outside the sane",
    ),
    ("control-rate-subnormal", ["control_hz=5e-324"], "control_hz", r"0 or of magnitude 1e-12 to 1e\+12"),
    (
        "phase-below-the-sane-range",
        ["command.sines=[{axis: azimuth, amplitude_dps: 1, frequency_hz: 5, phase_deg: -1e-13}]"],
        "command.sines.0.phase_deg",
        r"outside the sane",
    ),
    (
        "damping-below-its-range",
        ["gyro.bandwidth_hz=100", "gyro.bandwidth_damping=0.009"],
        "gyro.bandwidth_damping",
        r"0\.01",
    ),
    # the rate command
    (
        "command-step-1e12",
        [f"command.steps=[{_step('azimuth', 1, 1e12)}]"],
        "command.steps.0.amplitude_dps",
        r"reaches 1e\+12 deg/s.*gyro\.range_dps \(300 deg/s\)",
    ),
    (
        "command-steps-add-up",
        [f"command.steps=[{_step('elevation', 0.6, 200)}, {_step('elevation', 0.9, 150)}]"],
        "command.steps.0.amplitude_dps",
        r"on elevation reaches 350 deg/s",
    ),
    (
        "command-sine-plus-step",
        [f"command.steps=[{_step('azimuth', 1, -250)}]", f"command.sines=[{_sine('azimuth', 60, 2)}]"],
        "command.steps.0.amplitude_dps",
        r"reaches 310 deg/s",
    ),
    (
        "command-beyond-divergence-rate",
        ["gyro.range_dps=1e4", f"command.steps=[{_step('azimuth', 1, 6000)}]"],
        "command.steps.0.amplitude_dps",
        r"beyond metrics\.divergence_rate_dps \(5000 deg/s\): a payload that follows it is declared diverged",
    ),
    (
        "command-sine-1e12",
        [f"command.sines=[{_sine('azimuth', 1e12, 5)}]"],
        "command.sines.0.amplitude_dps",
        r"reaches 1e\+12",
    ),
    (
        "command-step-after-the-run",
        [f"command.steps=[{_step('azimuth', 2.5, 1)}]"],
        "command.steps.0.start_s",
        r"2\.5 s is after the last tick of the run \(2\.499 s.*never act",
    ),
    (
        "command-sine-after-the-run",
        [f"command.sines=[{_sine('azimuth', 1, 5, 100)}]"],
        "command.sines.0.start_s",
        r"never act",
    ),
    (
        "base-sine-1e12",
        ["disturbance.base_rate.sines.0.amplitude_dps=1e12"],
        "disturbance.base_rate.sines.0.amplitude_dps",
        r"base rate about yaw reaches 1e\+12",
    ),
    (
        "base-psd-1e12",
        ["disturbance.base_rate.random=[{axis: roll, psd: [[1, 1.0e12], [10, 1.0e12]]}]"],
        "disturbance.base_rate.random.0.psd",
        r"3 sigma of the random part",
    ),
    # the gyro
    (
        "quantum-beyond-range",
        ["gyro.quantization_dps=400"],
        "gyro.quantization_dps",
        r"400 deg/s is not below the full scale gyro\.range_dps \(300 deg/s\)",
    ),
    (
        "range-under-preset-quantum",
        ["gyro={preset: adis16405, range_dps: 0.01}"],
        "gyro.quantization_dps",
        r"0\.05 deg/s from preset adis16405 is not below",
    ),
    ("bias-beyond-range", ["gyro.bias_dps=[0, -300]"], "gyro.bias_dps.1", r"-300 deg/s is not inside the full scale"),
    (
        "scale-factor-zero-gain",
        ["gyro.scale_factor_error_ppm=[-1e6, 0]"],
        "gyro.scale_factor_error_ppm.0",
        r"gain 1 \+ ppm\*1e-6 = 0;",
    ),
    ("scale-factor-reversed", ["gyro.scale_factor_error_ppm=[0, -3e6]"], "gyro.scale_factor_error_ppm.1", r"= -2;"),
    (
        "misalignment-90-deg",
        ["gyro.misalignment_mrad=[0, 1571]"],
        "gyro.misalignment_mrad.1",
        r"not below 90 degrees \(1570\.8 mrad\)",
    ),
    (
        "calibration-under-a-sample",
        ["gyro.startup_calibration_s=0.0004"],
        "gyro.startup_calibration_s",
        r"shorter than one gyro sample \(1/output_hz = 0\.001 s\)",
    ),
    # durations that cannot exceed the run (2.5 s) and mean anything
    (
        "white-hold-beyond-the-run",
        ["gyro.white_hold_s=1e12"],
        "gyro.white_hold_s",
        r"1e\+12 s is not shorter than the run \(duration_s 2\.5 s\): one held value.*gyro\.bias_dps",
    ),
    ("white-hold-of-the-whole-run", ["gyro.white_hold_s=2.5"], "gyro.white_hold_s", r"2\.5 s is not shorter"),
    (
        "latency-beyond-the-run",
        ["duration_s=0.03", "metrics.warmup_s=0", "metrics.window_s=0.02", "gyro.latency_s=0.04"],
        "gyro.latency_s",
        r"0\.04 s is not shorter than the run \(duration_s 0\.03 s\): the controller would see no gyro sample",
    ),
    # frequencies: at most the Nyquist frequency of the rate that samples them, and acting
    # within the run (MIN_CYCLES in duration_s, 2.5 s here: 4e-7 Hz is the boundary)
    (
        "base-psd-row-above-nyquist",
        ["disturbance.base_rate.random=[{axis: roll, psd: [[1, 0.01], [10, 0.01], [501, 0.001]]}]"],
        "disturbance.base_rate.random.0.psd.2",
        r"501 Hz is above half the control rate \(500 Hz\).*never generated",
    ),
    (
        "base-psd-band-too-slow",
        ["disturbance.base_rate.random=[{axis: roll, psd: [[1e-12, 0.01], [3e-7, 0.01]]}]"],
        "disturbance.base_rate.random.0.psd",
        r"3e-07 Hz completes 7\.5e-07 cycles in duration_s \(2\.5 s\), fewer than 1e-06.*profile_csv",
    ),
    (
        "base-sine-too-slow",
        ["disturbance.base_rate.sines=[{axis: yaw, amplitude_dps: 1, frequency_hz: 1e-12}]"],
        "disturbance.base_rate.sines.0.frequency_hz",
        r"cannot act within the run.*profile_csv",
    ),
    (
        "command-sine-too-slow",
        [f"command.sines=[{_sine('azimuth', 1, 1e-9)}]"],
        "command.sines.0.frequency_hz",
        r"2\.5e-09 cycles.*use a step \(command\.steps\)",
    ),
    (
        "vibration-sine-too-slow",
        ["disturbance.linear_vibration.sines=[{axis: z, amplitude_mps2: 1, frequency_hz: 1e-9}]"],
        "disturbance.linear_vibration.sines.0.frequency_hz",
        r"cannot act within the run; a linear vibration has no constant form",
    ),
    ("gyro-bandwidth-too-slow", ["gyro.bandwidth_hz=1e-9"], "gyro.bandwidth_hz", r"would pass nothing of the rate"),
    (
        "lowpass-cutoff-too-slow",
        ["denoiser={name: lowpass, params: {cutoff_hz: 1e-9}}"],
        "denoiser.params.cutoff_hz",
        r"corner that slow passes nothing",
    ),
    (
        "lowpass-cutoff-at-nyquist",
        ["denoiser={name: lowpass, params: {cutoff_hz: 500}}"],
        "denoiser.params.cutoff_hz",
        r"500 Hz is not below half the control rate \(500 Hz\)",
    ),
    (
        "notch-too-slow",
        ["denoiser={name: notch, params: {frequency_hz: 1e-9, width_hz: 1e-10}}"],
        "denoiser.params.frequency_hz",
        r"a notch that slow removes nothing",
    ),
    (
        "prefilter-too-slow",
        ["blocks={prefilter: {cutoff_hz: 1e-9}}"],
        "blocks.prefilter.cutoff_hz",
        r"corner that slow",
    ),
]


@pytest.mark.parametrize(("sets", "key", "match"), [c[1:] for c in REFUSED], ids=[c[0] for c in REFUSED])
def test_nonsense_is_refused_naming_the_key(sets: list[str], key: str, match: str) -> None:
    with pytest.raises(ScenarioError, match=match) as err:
        load_scenario(MINIMAL, sets)
    assert err.value.key == key
    assert err.value.file == str(MINIMAL)
    assert "\n" not in err.value.one_line()


ACCEPTED = [
    ("shortest-run", [f"duration_s={1.5 + (RW_EXTRA_TICKS / 1000)}"]),
    (
        "shortest-window",
        [f"metrics.window_s={MIN_WINDOW_TICKS / 1000}", f"metrics.exposure_s={MIN_WINDOW_TICKS / 1000}"],
    ),
    ("shortest-exposure", [f"metrics.exposure_s={MIN_EXPOSURE_TICKS / 1000}"]),
    ("window-rounded-to-whole-ticks", ["metrics.window_s=0.0026", "metrics.exposure_s=0.0015"]),
    ("exposure-equal-to-window", ["metrics.exposure_s=1.0"]),
    ("no-warmup", ["metrics.warmup_s=0", "duration_s=1.002"]),
    ("command-sine-below-nyquist", [f"command.sines=[{_sine('azimuth', 1, 499.9)}]"]),
    (
        "command-at-the-range",
        [f"command.steps=[{_step('azimuth', 1, 200)}]", f"command.sines=[{_sine('azimuth', 100, 3)}]"],
    ),
    (
        "steps-that-cancel",
        [f"command.steps=[{_step('azimuth', 1, 250)}, {_step('azimuth', 1.5, -250)}, {_step('azimuth', 2, 250)}]"],
    ),
    ("step-on-the-last-tick", [f"command.steps=[{_step('azimuth', 2.499, 1)}]"]),
    ("gyro-bandwidth-below-physics-nyquist", ["gyro.bandwidth_hz=999"]),
    ("structural-mode-below-the-bound", ["gimbal.structural_mode={axis: elevation, frequency_hz: 600}"]),
    ("negative-bias-inside-range", ["gyro.bias_dps=[-299.9, 0]"]),
    ("calibration-of-one-sample", ["gyro.startup_calibration_s=0.0006"]),
    ("calibration-longer-than-the-run", ["gyro.startup_calibration_s=10"]),  # a still period before t = 0
    ("white-hold-just-under-the-run", ["gyro.white_hold_s=2.4995"]),
    ("large-scale-factor-error", ["gyro.scale_factor_error_ppm=[-999999, 999999]"]),
    ("base-psd-row-at-nyquist", ["disturbance.base_rate.random=[{axis: roll, psd: [[1, 0.01], [500, 0.01]]}]"]),
    ("slowest-base-sine", ["disturbance.base_rate.sines=[{axis: yaw, amplitude_dps: 1, frequency_hz: 4e-7}]"]),
    ("slowest-lowpass", ["denoiser={name: lowpass, params: {cutoff_hz: 4e-7}}"]),
]


@pytest.mark.parametrize("sets", [c[1] for c in ACCEPTED], ids=[c[0] for c in ACCEPTED])
def test_the_boundary_values_pass(sets: list[str]) -> None:
    load_scenario(MINIMAL, sets)


def test_min_duration_is_the_boundary() -> None:
    scn = load_scenario(MINIMAL, [])
    d = min_duration_s(scn)
    assert d == pytest.approx(1.502)
    load_scenario(MINIMAL, [f"duration_s={d}"])
    with pytest.raises(ScenarioError, match=r"at least 1\.502 s"):
        load_scenario(MINIMAL, [f"duration_s={d - 0.001}"])


def _metrics_of(n: int, m: int, me: int) -> dict[str, np.ndarray]:
    """Metrics of ``n`` ticks of LOS noise at 1 kHz with a window of ``m`` and an exposure of
    ``me`` ticks (no warm-up), as the runner computes them."""
    rng = np.random.default_rng(5)
    los = rng.standard_normal((n, 1, 2)) * 1e-5
    rate = rng.standard_normal((n, 1, 2))
    err = rng.standard_normal((n, 1, 2))
    with np.errstate(all="ignore"):
        return axis_metrics(los, rate, np.zeros((n, 2)), err, 1000.0, 0.0, m / 1000, me / 1000)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's variance of no data
def test_the_minimums_are_where_the_metrics_stop_meaning_anything() -> None:
    """At the minimums every metric is a finite, non-zero figure; one tick less and one of
    them is 0 (to rounding; the LOS noise is ~10 urad) or not a number: the bounds are
    tight, not arbitrary."""
    m, me = MIN_WINDOW_TICKS, MIN_EXPOSURE_TICKS
    ok = _metrics_of(m + RW_EXTRA_TICKS, m, me)
    for k, v in ok.items():
        assert np.all(np.isfinite(v)) and np.all(np.abs(v) > 1e-9), k

    def zero(x: np.ndarray) -> bool:
        return bool(np.all(np.abs(x) < 1e-9))

    assert zero(_metrics_of(m + RW_EXTRA_TICKS, m - 1, me)["jitter_rms_urad"])
    assert zero(_metrics_of(m + RW_EXTRA_TICKS, m, me - 1)["exposure_jitter_rms_urad"])
    assert zero(_metrics_of(m + RW_EXTRA_TICKS - 1, m, me)["los_random_walk_urad_rts"])
    short = _metrics_of(m + RW_EXTRA_TICKS - 2, m, me)["los_random_walk_urad_rts"]
    assert not np.any(np.isfinite(short))


SHIPPED = sorted(p for p in (ROOT / "scenarios").glob("*.yaml")) + [MINIMAL]


@pytest.mark.parametrize("path", SHIPPED, ids=[p.name for p in SHIPPED])
def test_shipped_scenarios_pass(path) -> None:
    load_scenario(path, [])


@pytest.mark.parametrize("preset", list_presets())
def test_every_gyro_preset_passes(preset: str) -> None:
    """Each preset in a loop at its own output rate (physics 4x, control = output)."""
    g = resolve_gyro(GyroConfig(preset=preset))
    fo = g.output_hz or 1000.0
    sets = [f"gyro={{preset: {preset}}}", f"control_hz={fo!r}", f"physics_hz={4 * fo!r}", "metrics.exposure_s=0.05"]
    fs = getattr(g.noise, "sample_hz", None)
    if fs is not None and fs != fo:
        sets[2] = f"physics_hz={4 * math.lcm(int(round(fo)), int(round(g.noise.sample_hz)))}"
    load_scenario(MINIMAL, sets)


def test_recorded_run_outside_the_batch_is_refused_before_running(tmp_path) -> None:
    """``output.record_seed_index`` names a run of the batch (``run --seeds``, ``compare
    --seeds``); outside it the recording would silently show another run."""
    from sim.output.run_report import run_and_write
    from sim.studies.compare import run_compare

    with pytest.raises(ScenarioError, match=r"2 is not a run of the batch: 2 seed\(s\) are runs 0 to 1") as err:
        run_compare(MINIMAL, ["none"], 2, ["output.record_seed_index=2"])
    assert err.value.key == "output.record_seed_index" and err.value.file == str(MINIMAL)
    out = tmp_path / "out"
    with pytest.raises(ScenarioError, match=r"1 is not a run of the batch: 1 seed\(s\) are run 0"):
        run_and_write(MINIMAL, ["output.record_seed_index=1"], out, 1)
    assert not out.exists()
    quiet = load_scenario(MINIMAL, ["output.record_seed_index=5", "output.recording=false"])
    check_record_index(quiet, 1, MINIMAL)  # nothing recorded: the index does not matter
