"""``losim analyze``'s output: the tables it prints and the files it writes.

The analysis itself is ``sim.studies.analyze``; the PNGs are ``sim.output.analyze_plots``.
Into ``DIR``: ``analyze.json`` (:func:`result_dict`), ``isolation.csv``, ``budget.csv``,
``cumulative_psd.csv`` and the PNGs (:func:`write_outputs`).  The CLI entry point is
:func:`analyze_main`; bad input raises :class:`models.base.errors.ScenarioError`.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from models.base.errors import ScenarioError
from sim.core.trace import AXES

if TYPE_CHECKING:  # imported where used: the linear model (python-control, scipy) and the plots
    # cost seconds, and an analysis refused for its scenario or its output folder needs neither
    from sim.studies.analyze import AnalyzeResult

__all__ = ["result_dict", "write_outputs", "print_tables", "analyze_main"]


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
        low = _low_confidence(res, axis)
        if low:
            doc["prediction"]["axes"][axis]["confidence"] = {"level": "low", "reasons": low}
    doc["loop_warnings"] = _warnings(res)
    return doc


def _warnings(res) -> list[str]:
    """The loop warnings (``sim.core.loop_checks.loop_warnings``) of the analysed loop."""
    from sim.core.loop_checks import loop_warnings

    if not res.loops:
        return []
    return [w for ws in loop_warnings(res.loops, res.reports).values() for w in ws]


def _low_confidence(res, axis: str) -> list[str]:
    """Why the axis' predictions are of low confidence (``sim.core.loop_checks``)."""
    from sim.core.loop_checks import low_confidence_reasons

    if axis not in res.loops or axis not in res.prediction.axes:
        return []
    ap = res.prediction.axes[axis]
    return low_confidence_reasons(res.loops[axis], res.reports[axis], ap.coulomb_equiv_viscous)


def write_outputs(res: AnalyzeResult, out: Path) -> None:
    """``analyze.json``, ``isolation.csv``, ``budget.csv``, ``cumulative_psd.csv`` (the
    cumulative weighted PSD of the LOS error: jitter and exposure jitter, µrad², all
    sources) and the PNGs into ``out``."""
    from controllers.predict import SOURCES
    from sim.core.results import write_json
    from sim.output.analyze_plots import plot_bode, plot_budget, plot_isolation, plot_sensitivity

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

    from controllers.isolation import PRIMARY_BASE_AXIS
    from controllers.predict import SOURCES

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
    for a in AXES:
        if low := _low_confidence(res, a):
            console.print(f"[yellow]low confidence ({a}): {'; '.join(low)}[/yellow]")
    for w in _warnings(res):
        console.print(f"[bold red]WARNING[/]: {w}")


def analyze_main(scenario: Path, sets: list[str], out: Path | None) -> int:
    """``losim analyze SCENARIO [--set ...] [--out DIR]``: print, and write DIR atomically
    (default ``out/<name>-analyze``, :func:`sim.core.outdir.default_out`).

    Returns 0.  Raises :class:`models.base.errors.ScenarioError` for bad input (the CLI prints its
    one line and exits 2); nothing is written then.
    """
    from rich.console import Console

    from filters.config import DenoiserSpecError
    from sim.core.atomic import atomic_dir
    from sim.core.inputs import scenario_inputs
    from sim.core.limits import check_disk
    from sim.core.outdir import resolve_out
    from sim.core.scenario import load_scenario

    scenario = Path(scenario)
    scn = load_scenario(scenario, list(sets))
    # before any work: the folder, the files it must not hold, the disk space
    out = resolve_out(out, scenario_inputs(scenario, sets, scn), lambda: scn.name, "-analyze", command="analyze")
    check_disk(scn, Path(out), scenario, 0, "analyze")
    from sim.studies.analyze import analyze

    try:
        res = analyze(scenario, list(sets))
    except DenoiserSpecError as exc:
        raise ScenarioError(scenario, exc.key, str(exc)) from None
    with atomic_dir(Path(out), "analyze") as tmp:
        write_outputs(res, tmp)
    console = Console()
    print_tables(res, console)
    console.print(
        f"wrote {out}/analyze.json, isolation.csv, budget.csv, bode.png, sensitivity.png, isolation.png"
        + (", cumulative_psd.csv, budget.png" if res.prediction.applies else "")
    )
    return 0
