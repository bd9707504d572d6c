"""``losim analyze``: the linear model of the loop, its predictions, and the simulator's check.

The study (this module) computes, for a scenario:

* the loop figures per axis from the linear model (``controllers.linear_loop``):
  crossover frequency, phase and gain margins, closed-loop bandwidth, resonance peak;
  beside them the same figures from a frequency response *identified in the simulator*
  (command multisines, noise and Coulomb friction off: ``L = y_f / (r - y_f)`` at the
  ticks from the recorded denoised feedback, ``T = y / r``);
* the disturbance isolation, base rate to LOS rate in dB, against frequency
  (``controllers.isolation``), as a curve and at chosen frequencies, with the isolation
  measured in the simulator by base-rate multisines (roll, pitch, yaw on interleaved
  frequency sets);
* the predicted LOS jitter, exposure jitter, LOS random walk, drift and rate error
  (``controllers.predict``), the jitter budget per source, and the cumulative PSD of the
  LOS error.

The loop figures (margins, crossover, bandwidth, peak), the phasor fits and the frequency
lines are ``controllers.freq``'s, for the model and the identified responses alike.
Printing and the files of ``DIR`` (``analyze.json``, ``isolation.csv``, ``budget.csv``,
``cumulative_psd.csv``) are ``sim.output.analyze_report``, whose :func:`analyze_main` is the
CLI entry point; the PNGs are ``sim.output.analyze_plots``.  Bad input raises
:class:`models.base.errors.ScenarioError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from controllers.freq import bandwidth_peak, freq_resp, freq_resp_batch, margins_from_data, phasors, sine_grid
from controllers.isolation import base_couplings
from controllers.linear_loop import LoopReport, loop_system
from controllers.predict import Prediction, predict_built
from sim.core.trace import AXES

if TYPE_CHECKING:
    from sim.core.resolve import Resolved

__all__ = [
    "QUIET",
    "ISOLATION_FREQS_HZ",
    "IdentifiedLoop",
    "AnalyzeResult",
    "identify_loop",
    "measure_isolation",
    "analyze",
    "prediction_flags",
]

#: Overrides that leave the loop linear: gyro noise and quantisation off, Coulomb friction
#: off, no base motion, no command (the viscous friction, cable, imbalance, gravity and the
#: structural mode stay).
QUIET: dict[str, object] = {
    "gyro.noise": None,
    "gyro.white_hold_s": None,
    "gyro.bias_dps": [0, 0],
    "gyro.quantization_dps": 0,
    "gyro.startup_calibration_s": 0,
    "gimbal.friction.azimuth.coulomb_nm": 0,
    "gimbal.friction.elevation.coulomb_nm": 0,
    "disturbance": {},
    "command": {},
    "metrics.warmup_s": 0,
    "metrics.window_s": 0.5,
    "output.recording": False,
}
#: The chosen frequencies of the isolation table, Hz (plus the scenario's base sines).
ISOLATION_FREQS_HZ = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
_BASE_INPUTS = ("b_roll", "b_pitch", "b_yaw")


# ------------------------------------------------------------------ identification


def _pinned(path: Path, sets: list[str]) -> tuple[Resolved, dict[str, object]]:
    """What the quiet runs must not re-derive: the scenario resolved (its PI gains, pinned
    in each quiet variant with ``sim.core.resolve.pin_gains``) and the overrides that pin a
    denoiser's parameters taken from the gyro model (``from_gyro``, which needs the noise
    model the quiet runs switch off)."""
    from sim.core.resolve import resolve
    from sim.core.scenario import load_scenario

    scn = load_scenario(path, sets)
    built = resolve(scn, path)
    pins: dict[str, object] = {}
    if scn.denoiser.params.get("from_gyro"):
        pins["denoiser.params"] = built.new_denoiser().params.model_dump(mode="json")
    return built, pins


def _quiet_exposure(ref: Resolved) -> dict[str, object]:
    """The exposure of the quiet runs: the scenario's, cut to :data:`QUIET`'s window (an
    exposure may not be longer than the jitter window; the quiet runs compute no metrics)."""
    return {"metrics.exposure_s": min(ref.scenario.metrics.exposure_s, float(QUIET["metrics.window_s"]))}


def _sines(pairs: list[tuple[str, float]], amp_dps: float) -> list[dict[str, object]]:
    return [{"axis": ax, "amplitude_dps": amp_dps, "frequency_hz": f} for ax, f in pairs]


@dataclass
class IdentifiedLoop:
    """Open loop ``L`` and closed loop ``T`` (command to LOS rate) identified per axis, at
    the frequencies ``f_hz[axis]``, and the figures read from them."""

    f_hz: dict[str, np.ndarray]
    loop: dict[str, np.ndarray]
    closed: dict[str, np.ndarray]
    figures: dict[str, dict[str, float]]


def identify_loop(
    path: Path, sets: list[str], n_freq: int = 70, amp_dps: float = 0.05, settle_s: float = 4.0, record_s: float = 8.0
) -> IdentifiedLoop:
    """Identify ``L`` and ``T`` of both axes in the simulator with command multisines.

    Both axes are excited at once, on interleaved frequency sets (even and odd points of
    one log grid rounded to ``1 / record_s``), so the sines are orthogonal over the record;
    the phasors are least-squares fits over ``[settle_s, settle_s + record_s)``.  The loop
    is broken at the error: ``L = Y_f / (R - Y_f)`` from the recorded denoised feedback.
    """
    from sim.core.resolve import resolve_pinned
    from sim.core.runner import simulate
    from sim.core.scenario import scenario_variant

    ref, pins = _pinned(path, sets)
    pins |= _quiet_exposure(ref)
    fc = ref.scenario.control_hz
    f_all = sine_grid(0.5, 0.45 * fc, 2 * n_freq, 1.0 / record_s)
    sets_ax = {AXES[0]: f_all[0::2], AXES[1]: f_all[1::2]}
    pairs = [(ax, float(f)) for ax in AXES for f in sets_ax[ax]]
    changes = {**pins, **QUIET, "command.sines": _sines(pairs, amp_dps), "duration_s": settle_s + record_s}
    scn = scenario_variant(ref.scenario, changes, path)
    res = simulate(resolve_pinned(scn, path, ref), [scn.seed])
    k0 = int(round(settle_s * fc))
    t = np.arange(res.cmd.shape[0])[k0:] / fc
    loop_h, cl_h, figs = {}, {}, {}
    for a, axis in enumerate(AXES):
        fr = sets_ax[axis]
        r = phasors(res.cmd[k0:, a], t, fr)
        yf = phasors(res.signal("yf")[k0:, 0, a], t, fr)
        y = phasors(res.signal("w_true")[k0:, 0, a], t, fr)
        loop_h[axis] = yf / (r - yf)
        cl_h[axis] = y / r
        figs[axis] = {**margins_from_data(fr, loop_h[axis]), **bandwidth_peak(fr, cl_h[axis])}
    return IdentifiedLoop(sets_ax, loop_h, cl_h, figs)


def measure_isolation(
    path: Path,
    sets: list[str],
    freqs: np.ndarray | None = None,
    amp_dps: float = 1.0,
    settle_s: float = 4.0,
    record_s: float = 8.0,
    coulomb: bool = False,
    inputs: tuple[str, ...] = _BASE_INPUTS,
) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """Isolation measured in the simulator: ``{axis: {base input: (f_hz, H)}}``.

    One run per base axis (roll, pitch, yaw: simultaneous excitation of two base axes
    intermodulates through the kinematics of the base joints): a multisine of ``amp_dps``
    per component at ``freqs`` (rounded to ``1 / record_s``, so the sines are orthogonal
    over the record), gyro noise off, no command.  ``H`` is the least-squares phasor of the
    LOS rate (the recorded true payload rate on the gyro axis) over that of the commanded
    base rate, over ``[settle_s, settle_s + record_s)``.  Coulomb friction is off unless
    ``coulomb``.
    """
    from sim.core.resolve import resolve_pinned
    from sim.core.runner import simulate
    from sim.core.scenario import scenario_variant

    ref, pins = _pinned(path, sets)
    pins |= _quiet_exposure(ref)
    fc = ref.scenario.control_hz
    if freqs is None:
        freqs = sine_grid(0.5, min(200.0, 0.4 * fc), 14, 1.0 / record_s)
    freqs = np.unique(np.round(np.asarray(freqs, float) * record_s) / record_s)
    quiet = {k: v for k, v in QUIET.items() if not (coulomb and "coulomb" in k)}
    amp = math.radians(amp_dps)
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {axis: {} for axis in AXES}
    k0 = int(round(settle_s * fc))
    for b in inputs:
        sines = _sines([(b[2:], float(f)) for f in freqs], amp_dps)
        changes = {**pins, **quiet, "disturbance.base_rate.sines": sines, "duration_s": settle_s + record_s}
        scn = scenario_variant(ref.scenario, changes, path)
        res = simulate(resolve_pinned(scn, path, ref), [scn.seed])
        t = np.arange(res.cmd.shape[0])[k0:] / fc
        for a, axis in enumerate(AXES):
            y = phasors(res.signal("w_true")[k0:, 0, a], t, freqs)
            # the base rate is amp sin(2 pi f t) at the ticks: its phasor is amp
            out[axis][b] = (freqs, y / amp)
    return out


# ------------------------------------------------------------------------- analyze


@dataclass
class AnalyzeResult:
    """Everything ``losim analyze`` prints and writes."""

    scenario: str
    reports: dict[str, LoopReport]
    identified: IdentifiedLoop | None
    iso_f_hz: np.ndarray
    iso_db: dict[str, dict[str, np.ndarray]]
    iso_table_hz: list[float]
    iso_table_db: dict[str, dict[str, list[float]]]
    measured: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] | None
    prediction: Prediction
    bode_f_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bode: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    loops: dict = field(default_factory=dict)
    simulated: dict[str, dict[str, float]] = field(default_factory=dict)


def analyze(path: Path, sets: list[str], *, simulate_checks: bool = True) -> AnalyzeResult:
    """Run the analysis of ``path`` with ``--set`` overrides ``sets`` (see module docstring)."""
    from sim.core.resolve import resolve
    from sim.core.scenario import load_scenario

    scn = load_scenario(path, sets)
    built = resolve(scn, path)
    fc = scn.control_hz
    cps = base_couplings(scn.gimbal, built.motors, scn.physics_hz)
    f_iso = np.geomspace(0.05, 0.499 * fc, 800)
    table_f = sorted({*ISOLATION_FREQS_HZ, *(float(s.frequency_hz) for s in scn.disturbance.base_rate.sines)})
    table_f = [f for f in table_f if f < fc / 2]
    iso_db: dict[str, dict[str, np.ndarray]] = {}
    iso_tab: dict[str, dict[str, list[float]]] = {}
    bode: dict[str, dict[str, np.ndarray]] = {}
    f_bode = np.geomspace(0.1, 0.499 * fc, 1500)
    simulated: dict[str, dict[str, float]] = {}
    for axis in AXES:
        loop = built.loops[axis]
        cl = loop.closed_loop()
        w = 2 * np.pi * f_bode
        bode[axis] = {
            "L": freq_resp(loop.open_loop(), w),
            "T": freq_resp(cl["command"], w),
            "S": freq_resp(cl["sensitivity"], w),
            "N": freq_resp(cl["noise"], w),
        }
        iso_db[axis], iso_tab[axis] = {}, {}
        ls = loop_system(loop, cps[axis])
        # the same loop with the plant as MuJoCo integrates it at physics_hz
        lsm = loop_system(loop, cps[axis], physics_hz=scn.physics_hz)
        i, j = lsm.index("yf", "r")
        iy, _ = lsm.index("y", "r")
        hm = freq_resp_batch(lsm.sys, f_bode)
        tm = hm[:, i, j]
        simulated[axis] = {
            **margins_from_data(f_bode, tm / (1 - tm)),
            **bandwidth_peak(f_bode, hm[:, iy, j]),
        }
        bode[axis]["L_simulated"] = tm / (1 - tm)
        h = freq_resp_batch(ls.sys, f_iso)
        ht = freq_resp_batch(ls.sys, np.asarray(table_f))
        for b in _BASE_INPUTS:
            i, j = ls.index("y", b)
            if not np.any(np.abs(h[:, i, j]) > 0):
                continue
            iso_db[axis][b] = 20 * np.log10(np.maximum(np.abs(h[:, i, j]), 1e-300))
            iso_tab[axis][b] = [float(x) for x in 20 * np.log10(np.maximum(np.abs(ht[:, i, j]), 1e-300))]
    pred = predict_built(built)
    ident = meas = None
    notes: list[str] = []
    from filters.base import LTIDenoiser

    if not isinstance(built.new_denoiser(), LTIDenoiser):
        notes.append(
            f"denoiser '{scn.denoiser.name}' is not LTI: the model's loop figures leave it out; the identified ones "
            "include it (at the multisine's amplitude)"
        )
    if simulate_checks:
        ident = identify_loop(path, sets)
        meas = measure_isolation(path, sets)
        notes.append(
            "identified and measured in the simulator with noise, quantisation and Coulomb friction off "
            "(command multisines for L and T; base-rate multisines for the isolation)"
        )
    notes.append(
        "'model' samples the continuous plant exactly (ZOH, latency); 'as simulated' integrates it as MuJoCo "
        f"does at {scn.physics_hz:g} Hz (the winding exactly per step, models.winding; semi-implicit "
        "mechanics): the two agree within a few thousandths of a dB below 40 Hz (docs/integration.md)"
    )
    return AnalyzeResult(
        scn.name,
        dict(built.reports),
        ident,
        f_iso,
        iso_db,
        table_f,
        iso_tab,
        meas,
        pred,
        f_bode,
        bode,
        notes,
        dict(built.loops),
        simulated,
    )


# ----------------------------------------------------------------- compare support


def prediction_flags(
    values: np.ndarray, predicted: float, rel_tol: float = 0.10, level: float = 0.95
) -> dict[str, float | bool]:
    """Flag a prediction that lies outside the CI of the simulated mean and ``rel_tol`` from it.

    ``values`` are the per-seed simulated values of one metric.  Returns ``mean``,
    ``ci95`` (half-width), ``predicted``, ``rel_diff`` and ``flag`` (true when
    ``|predicted - mean| > ci`` and ``|predicted - mean| > rel_tol |mean|``), for
    ``losim compare``.
    """
    from sim.studies.stats import mean_ci

    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0 or not math.isfinite(predicted):
        return {"mean": math.nan, "ci95": math.nan, "predicted": predicted, "rel_diff": math.nan, "flag": False}
    m, h = mean_ci(v, level)
    m, h = float(m), float(h)
    d = predicted - m
    rel = d / m if m != 0 else math.inf
    return {
        "mean": m,
        "ci95": h,
        "predicted": predicted,
        "rel_diff": rel,
        "flag": bool(abs(d) > h and abs(rel) > rel_tol),
    }
