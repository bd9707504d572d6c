"""``losim analyze``: the linear model of the loop, its predictions, and the simulator's check.

For a scenario this prints and writes (into ``DIR``):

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
  LOS error;
* ``analyze.json``, ``isolation.csv``, ``budget.csv``, ``cumulative_psd.csv``,
  ``bode.png``, ``sensitivity.png``, ``isolation.png``, ``budget.png``.

The CLI entry point is :func:`analyze_main`; bad input raises
:class:`models.base.errors.ScenarioError`.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers.isolation import PRIMARY_BASE_AXIS, base_couplings
from controllers.linear_loop import LoopReport, freq_resp, freq_resp_batch, loop_system
from controllers.predict import SOURCES, Prediction, predict_built
from models.base.errors import ScenarioError
from sim.core.trace import AXES

__all__ = [
    "QUIET",
    "ISOLATION_FREQS_HZ",
    "IdentifiedLoop",
    "AnalyzeResult",
    "identify_loop",
    "measure_isolation",
    "margins_from_response",
    "bandwidth_from_response",
    "analyze",
    "analyze_main",
    "prediction_flags",
]

#: Overrides that leave the loop linear: gyro noise and quantisation off, Coulomb friction
#: off, no base motion, no command (the viscous friction, cable, imbalance, gravity and the
#: structural mode stay).
QUIET = [
    "gyro.noise=null",
    "gyro.white_hold_s=null",
    "gyro.bias_dps=[0,0]",
    "gyro.quantization_dps=0",
    "gyro.startup_calibration_s=0",
    "gimbal.friction.azimuth.coulomb_nm=0",
    "gimbal.friction.elevation.coulomb_nm=0",
    "disturbance={}",
    "command={}",
    "metrics.warmup_s=0",
    "metrics.window_s=0.5",
    "output.recording=false",
]
#: The chosen frequencies of the isolation table, Hz (plus the scenario's base sines).
ISOLATION_FREQS_HZ = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
_BASE_INPUTS = ("b_roll", "b_pitch", "b_yaw")


# ------------------------------------------------------------------ identification


def _grid(f_lo: float, f_hi: float, n: int, df: float) -> np.ndarray:
    """``n`` log-spaced frequencies rounded to multiples of ``df`` (distinct)."""
    f = np.unique(np.round(np.geomspace(f_lo, f_hi, n) / df) * df)
    return f[f > 0]


def _phasors(x: np.ndarray, t: np.ndarray, freqs: np.ndarray) -> np.ndarray:
    """Least-squares phasors (complex amplitude of ``sin``) of ``x`` at ``freqs``, with an offset."""
    cols = [fn(2 * np.pi * f * t) for f in freqs for fn in (np.sin, np.cos)] + [np.ones_like(t), t - t.mean()]
    c = np.linalg.lstsq(np.column_stack(cols), x, rcond=None)[0]
    return np.array([complex(c[2 * i], c[2 * i + 1]) for i in range(len(freqs))])


def _pinned(path: Path, sets: list[str]) -> tuple[list[str], float]:
    """Overrides that pin what the quiet runs must not re-derive: the PI gains and a
    denoiser's parameters taken from the gyro model (``from_gyro``, which needs the
    noise model the quiet runs switch off).  Also returns the control rate."""
    import json

    from sim.core.resolve import resolve
    from sim.core.scenario import load_scenario

    scn = load_scenario(path, sets)
    built = resolve(scn, path)
    g = ", ".join(f"{a}: {{kp: {lp.kp!r}, ki: {lp.ki!r}}}" for a, lp in built.loops.items())
    pins = ["controller.closed_loop=null", f"controller.gains={{{g}}}"]
    if scn.denoiser.params.get("from_gyro"):
        params = built.new_denoiser().params.model_dump(mode="json")
        pins.append(f"denoiser.params={json.dumps(params)}")
    return pins, scn.control_hz


def _sines_yaml(kind: str, pairs: list[tuple[str, float]], amp_dps: float) -> str:
    items = ",".join(f"{{axis: {ax}, amplitude_dps: {amp_dps:g}, frequency_hz: {f!r}}}" for ax, f in pairs)
    return f"{kind}=[{items}]"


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
    from sim.core.resolve import resolve
    from sim.core.runner import simulate
    from sim.core.scenario import load_scenario

    pins, fc = _pinned(path, sets)
    f_all = _grid(0.5, 0.45 * fc, 2 * n_freq, 1.0 / record_s)
    sets_ax = {AXES[0]: f_all[0::2], AXES[1]: f_all[1::2]}
    pairs = [(ax, float(f)) for ax in AXES for f in sets_ax[ax]]
    cmd = _sines_yaml("command.sines", pairs, amp_dps)
    scn = load_scenario(path, sets + pins + QUIET + [cmd, f"duration_s={settle_s + record_s}"])
    built = resolve(scn, path)
    res = simulate(built, [scn.seed])
    k0 = int(round(settle_s * fc))
    t = np.arange(res.cmd.shape[0])[k0:] / fc
    loop_h, cl_h, figs = {}, {}, {}
    for a, axis in enumerate(AXES):
        fr = sets_ax[axis]
        r = _phasors(res.cmd[k0:, a], t, fr)
        yf = _phasors(res.signal("yf")[k0:, 0, a], t, fr)
        y = _phasors(res.signal("w_true")[k0:, 0, a], t, fr)
        loop_h[axis] = yf / (r - yf)
        cl_h[axis] = y / r
        figs[axis] = {**margins_from_response(fr, loop_h[axis]), **bandwidth_from_response(fr, cl_h[axis])}
    return IdentifiedLoop(sets_ax, loop_h, cl_h, figs)


def margins_from_response(f_hz: np.ndarray, loop_h: np.ndarray) -> dict[str, float]:
    """Crossover, phase and gain margins from ``L`` on a frequency grid (interpolated).

    Gain crossover: the first frequency where ``|L|`` falls through 1 (log-log
    interpolation); phase margin ``180 + arg L`` there (phase unwrapped, linear in log f).
    Gain margin: ``-20 log10 |L|`` at the lowest phase crossover of -180 deg above the gain
    crossover.
    """
    lf = np.log10(np.asarray(f_hz, float))
    mag = 20 * np.log10(np.abs(loop_h))
    ph = np.degrees(np.unwrap(np.angle(loop_h)))
    # bring the low-frequency phase to (-270, 90]: a PI's integrator starts near -90
    ph -= 360.0 * np.round((ph[0] + 90.0) / 360.0)
    out = {
        "crossover_hz": math.nan,
        "phase_margin_deg": math.nan,
        "gain_margin_db": math.inf,
        "phase_crossover_hz": math.nan,
    }
    below = np.nonzero((mag[:-1] > 0) & (mag[1:] <= 0))[0]
    if below.size:
        i = int(below[0])
        s = mag[i] / (mag[i] - mag[i + 1])
        lc = lf[i] + s * (lf[i + 1] - lf[i])
        out["crossover_hz"] = float(10**lc)
        out["phase_margin_deg"] = float(180.0 + ph[i] + s * (ph[i + 1] - ph[i]))
    cross = np.nonzero((ph[:-1] > -180) & (ph[1:] <= -180))[0]
    if cross.size:
        i = int(cross[0])
        s = (ph[i] + 180) / (ph[i] - ph[i + 1])
        out["phase_crossover_hz"] = float(10 ** (lf[i] + s * (lf[i + 1] - lf[i])))
        out["gain_margin_db"] = float(-(mag[i] + s * (mag[i + 1] - mag[i])))
    return out


def bandwidth_from_response(f_hz: np.ndarray, cl_h: np.ndarray) -> dict[str, float]:
    """Bandwidth (``|T|`` falls below -3 dB after its peak) and the resonance peak, dB."""
    lf = np.log10(np.asarray(f_hz, float))
    mag = 20 * np.log10(np.abs(cl_h))
    i_pk = int(np.argmax(mag))
    out = {"bandwidth_hz": math.nan, "resonance_peak_db": float(mag[i_pk])}
    lvl = -3.0103
    for i in range(i_pk, len(mag) - 1):
        if mag[i] >= lvl > mag[i + 1]:
            s = (mag[i] - lvl) / (mag[i] - mag[i + 1])
            out["bandwidth_hz"] = float(10 ** (lf[i] + s * (lf[i + 1] - lf[i])))
            break
    return out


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
    from sim.core.resolve import resolve
    from sim.core.runner import simulate
    from sim.core.scenario import load_scenario

    pins, fc = _pinned(path, sets)
    if freqs is None:
        freqs = _grid(0.5, min(200.0, 0.4 * fc), 14, 1.0 / record_s)
    freqs = np.unique(np.round(np.asarray(freqs, float) * record_s) / record_s)
    quiet = [q for q in QUIET if not (coulomb and "coulomb" in q)]
    amp = math.radians(amp_dps)
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {axis: {} for axis in AXES}
    k0 = int(round(settle_s * fc))
    for b in inputs:
        sines = _sines_yaml("disturbance.base_rate.sines", [(b[2:], float(f)) for f in freqs], amp_dps)
        scn = load_scenario(path, sets + pins + quiet + [sines, f"duration_s={settle_s + record_s}"])
        res = simulate(resolve(scn, path), [scn.seed])
        t = np.arange(res.cmd.shape[0])[k0:] / fc
        for a, axis in enumerate(AXES):
            y = _phasors(res.signal("w_true")[k0:, 0, a], t, freqs)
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
    ext_ok = all(getattr(lp, "denoiser_path", None) is None for lp in built.loops.values())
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
        if not ext_ok:
            continue
        ls = loop_system(loop, cps[axis])
        # the same loop with the plant as MuJoCo integrates it at physics_hz
        lsm = loop_system(loop, cps[axis], physics_hz=scn.physics_hz)
        i, j = lsm.index("yf", "r")
        iy, _ = lsm.index("y", "r")
        hm = freq_resp_batch(lsm.sys, f_bode)
        tm = hm[:, i, j]
        simulated[axis] = {
            **margins_from_response(f_bode, tm / (1 - tm)),
            **bandwidth_from_response(f_bode, hm[:, iy, j]),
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
    if not ext_ok:
        notes.append("the denoiser also takes the motor drive: no isolation curve or as-simulated model")
    if simulate_checks:
        ident = identify_loop(path, sets)
        meas = measure_isolation(path, sets)
        notes.append(
            "identified and measured in the simulator with noise, quantisation and Coulomb friction off "
            "(command multisines for L and T; base-rate multisines for the isolation)"
        )
    notes.append(
        "'model' samples the continuous plant exactly (ZOH, latency); 'as simulated' integrates it as MuJoCo "
        f"does at {scn.physics_hz:g} Hz (explicit current, force from the updated current, semi-implicit "
        "mechanics): the simulator's current leads by about half a physics step, which shows above ~50 Hz"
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


# -------------------------------------------------------------------------- output


def _loop_rows(res: AnalyzeResult) -> dict[str, dict[str, dict[str, float]]]:
    out = {}
    for axis in AXES:
        r = res.reports[axis]
        d = {
            "model": {
                "crossover_hz": r.crossover_hz,
                "phase_margin_deg": r.phase_margin_deg,
                "gain_margin_db": r.gain_margin_db,
                "bandwidth_hz": r.bandwidth_hz,
                "resonance_peak_db": r.resonance_peak_db,
            }
        }
        if axis in res.simulated:
            d["model_as_simulated"] = dict(res.simulated[axis])
        if res.identified is not None:
            d["identified"] = dict(res.identified.figures[axis])
        out[axis] = d
    return out


def result_dict(res: AnalyzeResult) -> dict:
    """JSON-ready summary of an analysis."""
    doc: dict = {"scenario": res.scenario, "loop": _loop_rows(res), "notes": list(res.notes)}
    doc["isolation_db"] = {
        "frequencies_hz": res.iso_table_hz,
        "predicted": res.iso_table_db,
    }
    if res.measured is not None:
        pred_at = {}
        for axis in AXES:
            pred_at[axis] = {}
            for b, (fm, hm) in res.measured[axis].items():
                if b not in res.iso_db[axis]:
                    continue
                pdb = np.interp(np.log(fm), np.log(res.iso_f_hz), res.iso_db[axis][b])
                pred_at[axis][b] = {
                    "f_hz": [float(x) for x in fm],
                    "measured_db": [float(x) for x in 20 * np.log10(np.abs(hm))],
                    "predicted_db": [float(x) for x in pdb],
                }
        doc["isolation_db"]["measured"] = pred_at
    p = res.prediction
    doc["prediction"] = {"applies": p.applies, "reasons": p.reasons, "approximate": p.approximate, "axes": {}}
    for axis, ap in p.axes.items():
        doc["prediction"]["axes"][axis] = {
            "metrics": ap.metrics,
            "budget": ap.budget,
            "coulomb_equiv_viscous_nms_per_rad": ap.coulomb_equiv_viscous,
            "relative_rate_rms_dps": ap.rel_rate_rms_dps,
            "notes": ap.notes,
        }
    return doc


def write_outputs(res: AnalyzeResult, out: Path) -> None:
    """``analyze.json``, ``isolation.csv``, ``budget.csv``, ``cumulative_psd.csv`` (the
    cumulative weighted PSD of the LOS error: jitter and exposure jitter, µrad², all
    sources) and the PNGs into ``out``."""
    from sim.core.results import write_json

    write_json(out / "analyze.json", result_dict(res))
    with open(out / "isolation.csv", "w", newline="") as fh:
        cols = [(axis, b) for axis in AXES for b in res.iso_db[axis]]
        w = csv.writer(fh)
        w.writerow(["frequency_hz"] + [f"{axis}_{b}_db" for axis, b in cols])
        for k, f in enumerate(res.iso_f_hz):
            w.writerow([f"{f:.6g}"] + [f"{res.iso_db[axis][b][k]:.6g}" for axis, b in cols])
    with open(out / "budget.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        keys = ("jitter_urad2", "exposure_jitter_urad2", "los_random_walk_urad2_per_s", "rate_error_dps2")
        w.writerow(["axis", "source", *keys, "jitter_share"])
        for axis, ap in res.prediction.axes.items():
            tot = sum(v["jitter_urad2"] for v in ap.budget.values())
            for src in SOURCES:
                if src in ap.budget:
                    v = ap.budget[src]
                    w.writerow([axis, src, *(f"{v[k]:.6g}" for k in keys), f"{v['jitter_urad2'] / tot:.4f}"])
    if res.prediction.applies:
        with open(out / "cumulative_psd.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["frequency_hz"] + [f"{a}_{k}" for a in AXES for k in ("jitter_urad2", "exposure_urad2")])
            ap0 = res.prediction.axes[AXES[0]]
            for k in range(0, ap0.cum_f_hz.size, 10):
                row = [f"{ap0.cum_f_hz[k]:.6g}"]
                for a in AXES:
                    ap = res.prediction.axes[a]
                    row += [f"{ap.cum_jitter_urad2[k]:.6g}", f"{ap.cum_exposure_urad2[k]:.6g}"]
                w.writerow(row)
    plot_bode(res, out / "bode.png")
    plot_sensitivity(res, out / "sensitivity.png")
    plot_isolation(res, out / "isolation.png")
    if res.prediction.applies:
        plot_budget(res, out / "budget.png")


def print_tables(res: AnalyzeResult, console) -> None:
    """Rich tables: loop figures, isolation, predictions and the jitter budget."""
    from rich.table import Table

    t = Table(
        title=f"losim analyze · {res.scenario} · loop: model (continuous plant) | model as simulated "
        "(MuJoCo's integrator) | identified in the simulator"
    )
    t.add_column("figure")
    for axis in AXES:
        t.add_column(axis, justify="right")
    rows = _loop_rows(res)
    for key, label, fmt in (
        ("crossover_hz", "crossover Hz", "{:.3f}"),
        ("phase_margin_deg", "phase margin °", "{:.2f}"),
        ("gain_margin_db", "gain margin dB", "{:.2f}"),
        ("bandwidth_hz", "bandwidth Hz", "{:.3f}"),
        ("resonance_peak_db", "resonance peak dB", "{:.2f}"),
    ):
        cells = []
        for axis in AXES:
            s = fmt.format(rows[axis]["model"][key])
            for k2 in ("model_as_simulated", "identified"):
                if k2 in rows[axis]:
                    s += " | " + fmt.format(rows[axis][k2][key])
            cells.append(s)
        t.add_row(label, *cells)
    console.print(t)
    t = Table(title="predicted isolation, base rate -> LOS rate, dB, at chosen frequencies")
    t.add_column("f Hz", justify="right")
    cols = [(axis, b) for axis in AXES for b in (PRIMARY_BASE_AXIS[axis][1], "b_roll") if b in res.iso_db[axis]]
    cols = list(dict.fromkeys(cols))
    for axis, b in cols:
        t.add_column(f"{axis} ← {b[2:]}", justify="right")
    for k, f in enumerate(res.iso_table_hz):
        t.add_row(f"{f:g}", *(f"{res.iso_table_db[axis][b][k]:.1f}" for axis, b in cols))
    console.print(t)
    if res.measured is not None:
        t = Table(title="measured isolation (simulator) vs predicted, dB")
        t.add_column("axis ← base")
        t.add_column("f Hz")
        t.add_column("measured")
        t.add_column("predicted")
        for axis, b in cols:
            fm, hm = res.measured[axis][b]
            pdb = np.interp(np.log(fm), np.log(res.iso_f_hz), res.iso_db[axis][b])
            for f, h, p in zip(fm, hm, pdb, strict=True):
                t.add_row(f"{axis} ← {b[2:]}", f"{f:g}", f"{20 * math.log10(abs(h)):.2f}", f"{p:.2f}")
        console.print(t)
    p = res.prediction
    if not p.applies:
        console.print(f"[yellow]no metric prediction: {'; '.join(p.reasons)}[/yellow]")
        return
    t = Table(title="predicted LOS metrics (linear model, seed eq. 4-13 done on the sampled loop)")
    t.add_column("metric")
    for axis in AXES:
        t.add_column(axis, justify="right")
    for key in p.axes[AXES[0]].metrics:
        t.add_row(key, *(f"{p.axes[a].metrics[key]:.4g}" for a in AXES))
    console.print(t)
    t = Table(title="jitter budget: variance share of the jitter RMS (exposure jitter share)")
    t.add_column("source")
    for axis in AXES:
        t.add_column(axis, justify="right")
    for src in SOURCES:
        if not any(src in p.axes[a].budget for a in AXES):
            continue
        cells = []
        for a in AXES:
            b = p.axes[a].budget
            if src not in b:
                cells.append("—")
                continue
            tj = sum(v["jitter_urad2"] for v in b.values())
            te = sum(v["exposure_jitter_urad2"] for v in b.values())
            cells.append(
                f"{100 * b[src]['jitter_urad2'] / tj:.1f} % ({100 * b[src]['exposure_jitter_urad2'] / te:.1f} %)"
            )
        t.add_row(src, *cells)
    console.print(t)
    for msg in p.approximate + [n for a in AXES for n in p.axes[a].notes]:
        console.print(f"note: {msg}")


def analyze_main(scenario: Path, sets: list[str], out: Path) -> int:
    """``losim analyze SCENARIO [--set ...] --out DIR``: print, and write DIR atomically.

    Returns 0.  Raises :class:`models.base.errors.ScenarioError` for bad input (the CLI prints its
    one line and exits 2); nothing is written then.
    """
    from rich.console import Console

    from filters.registry import DenoiserSpecError
    from sim.core.results import atomic_dir

    scenario = Path(scenario)
    try:
        res = analyze(scenario, list(sets))
    except DenoiserSpecError as exc:
        raise ScenarioError(scenario, exc.key, str(exc)) from None
    with atomic_dir(Path(out)) as tmp:
        write_outputs(res, tmp)
    console = Console()
    print_tables(res, console)
    console.print(
        f"wrote {out}/analyze.json, isolation.csv, budget.csv, bode.png, sensitivity.png, isolation.png"
        + (", cumulative_psd.csv, budget.png" if res.prediction.applies else "")
    )
    return 0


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


# --------------------------------------------------------------------------- plots


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_bode(res: AnalyzeResult, path: Path) -> None:
    """Open loop ``L`` (magnitude, phase) and closed loop ``T``: model lines, identified dots."""
    plt = _plt()
    fig, axs = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    f = res.bode_f_hz
    for c, axis in enumerate(AXES):
        b = res.bode[axis]
        r = res.reports[axis]
        ax0, ax1, ax2 = axs[0, c], axs[1, c], axs[2, c]
        ax0.semilogx(f, 20 * np.log10(np.abs(b["L"])), label="L model")
        if "L_simulated" in b:
            ax0.semilogx(f, 20 * np.log10(np.abs(b["L_simulated"])), ":", label="L as simulated (MuJoCo integrator)")
        ph = np.degrees(np.unwrap(np.angle(b["L"])))
        ph -= 360.0 * np.round((ph[0] + 90.0) / 360.0)
        ax1.semilogx(f, ph, label="arg L model")
        if "L_simulated" in b:
            phs = np.degrees(np.unwrap(np.angle(b["L_simulated"])))
            phs -= 360.0 * np.round((phs[0] + 90.0) / 360.0)
            ax1.semilogx(f, phs, ":", label="as simulated")
        ax2.semilogx(f, 20 * np.log10(np.abs(b["T"])), label="T model (command → rate)")
        if res.identified is not None:
            fi = res.identified.f_hz[axis]
            li = res.identified.loop[axis]
            ax0.semilogx(fi, 20 * np.log10(np.abs(li)), ".", label="L identified (sim)")
            phi = np.degrees(np.unwrap(np.angle(li)))
            phi -= 360.0 * np.round((phi[0] + 90.0) / 360.0)
            ax1.semilogx(fi, phi, ".", label="identified (sim)")
            ax2.semilogx(fi, 20 * np.log10(np.abs(res.identified.closed[axis])), ".", label="T identified (sim)")
        ax0.axhline(0, color="k", lw=0.5)
        ax1.axhline(-180, color="k", lw=0.5)
        ax2.axhline(-3.01, color="k", lw=0.5, ls=":")
        ax0.axvline(r.crossover_hz, color="g", lw=0.7, ls="--")
        ax0.set_title(f"{axis}: PM {r.phase_margin_deg:.1f}°, GM {r.gain_margin_db:.1f} dB, fc {r.crossover_hz:.2f} Hz")
        ax2.set_title(f"bandwidth {r.bandwidth_hz:.2f} Hz, peak {r.resonance_peak_db:.2f} dB", fontsize=9)
        ax0.set_ylabel("|L| dB")
        ax1.set_ylabel("arg L deg")
        ax2.set_ylabel("|T| dB")
        ax2.set_xlabel("frequency Hz")
        ax1.set_ylim(-400, 0)
        ax2.set_ylim(-40, 15)
        for a in (ax0, ax1, ax2):
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize=7)
    fig.suptitle(f"{res.scenario}: loop frequency response")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sensitivity(res: AnalyzeResult, path: Path) -> None:
    """Sensitivity ``|S|``, complementary ``|T|`` and the noise transfer (gyro error → rate)."""
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    f = res.bode_f_hz
    for c, axis in enumerate(AXES):
        b = res.bode[axis]
        a = axs[c]
        a.semilogx(f, 20 * np.log10(np.abs(b["S"])), label="|S| = |1/(1+L)|")
        a.semilogx(f, 20 * np.log10(np.abs(b["T"])), label="|T| command → rate")
        a.semilogx(f, 20 * np.log10(np.abs(b["N"])), "--", label="|N| gyro error → rate")
        a.axhline(0, color="k", lw=0.5)
        a.set_title(axis)
        a.set_xlabel("frequency Hz")
        a.set_ylim(-60, 15)
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    axs[0].set_ylabel("dB")
    fig.suptitle(f"{res.scenario}: sensitivity")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_isolation(res: AnalyzeResult, path: Path) -> None:
    """Predicted isolation curves with the simulator's measured points over them."""
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for c, axis in enumerate(AXES):
        a = axs[c]
        for b, db in res.iso_db[axis].items():
            line = a.semilogx(res.iso_f_hz, db, label=f"{b[2:]} → LOS rate (model)")[0]
            if res.measured is not None and b in res.measured[axis]:
                fm, hm = res.measured[axis][b]
                a.semilogx(
                    fm,
                    20 * np.log10(np.abs(hm)),
                    "o",
                    ms=4,
                    color=line.get_color(),
                    mfc="none",
                    label=f"{b[2:]} measured (sim)",
                )
        a.axvline(res.reports[axis].bandwidth_hz, color="k", lw=0.7, ls=":", label="loop bandwidth")
        a.set_title(f"{axis} (payload-frame LOS rate)")
        a.set_xlabel("frequency Hz")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7)
    axs[0].set_ylabel("isolation dB (LOS rate / base rate)")
    fig.suptitle(f"{res.scenario}: disturbance isolation")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_budget(res: AnalyzeResult, path: Path) -> None:
    """Jitter budget (variance shares per source) and the cumulative PSD of the LOS error."""
    plt = _plt()
    fig, axs = plt.subplots(1, 3, figsize=(14, 4.3))
    p = res.prediction
    srcs = [s for s in SOURCES if any(s in p.axes[a].budget for a in AXES)]
    x = np.arange(len(AXES))
    for j, (key, title) in enumerate(
        (("jitter_urad2", "jitter RMS²"), ("exposure_jitter_urad2", "exposure jitter RMS²"))
    ):
        a = axs[j]
        bottom = np.zeros(len(AXES))
        for s in srcs:
            v = np.array([p.axes[ax].budget.get(s, {}).get(key, 0.0) for ax in AXES])
            a.bar(x, v, bottom=bottom, label=s)
            bottom += v
        a.set_xticks(x, list(AXES))
        a.set_ylabel("µrad²")
        a.set_title(f"{title} by source")
        a.legend(fontsize=7)
    a = axs[2]
    for ax in AXES:
        ap = p.axes[ax]
        a.semilogx(ap.cum_f_hz, np.sqrt(ap.cum_jitter_urad2), label=f"{ax} jitter")
        a.semilogx(ap.cum_f_hz, np.sqrt(ap.cum_exposure_urad2), "--", label=f"{ax} exposure")
    a.set_xlim(1e-3, res.iso_f_hz[-1])
    a.set_xlabel("frequency Hz")
    a.set_ylabel("sqrt(cumulative weighted PSD) µrad")
    a.set_title("cumulative LOS error")
    a.grid(True, which="both", alpha=0.3)
    a.legend(fontsize=7)
    fig.suptitle(f"{res.scenario}: jitter budget")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
