"""The output side of ``losim compare``: rich tables, a progress bar and the files it writes."""

from __future__ import annotations

import csv
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console
from rich.table import Table

from sim.core.atomic import atomic_dir
from sim.core.status import OK
from sim.core.trace import AXES
from sim.output.run_tables import figure

if TYPE_CHECKING:  # imported where used: the run's modules (MuJoCo, numba, python-control) cost
    # seconds, and a comparison refused for its scenario or its output folder needs none of them
    from sim.studies.compare import CompareResult

__all__ = ["compare_tables", "compare_main", "write_outputs"]

_SHOW = (
    ("jitter_rms_urad", "jitter µrad"),
    ("exposure_jitter_rms_urad", "exposure µrad"),
    ("los_random_walk_urad_rts", "LOS RW µrad/√s"),
    ("peak_urad", "peak µrad"),
    ("rate_error_rms_dps", "rate err °/s"),
)


def _fmt(mean: float, ci: float) -> str:
    return f"{mean:.4g} ± {ci:.2g}"


def compare_tables(cr: CompareResult) -> list[Table]:
    """One table per axis: mean ± 95 % CI, and the paired difference to the reference; each
    configuration marked ``gains: designed`` (for it) or ``gains: pinned`` (the reference's)."""
    out = []
    for axis in AXES:
        t = Table(title=f"{cr.scenario.name} · {axis} · {len(cr.seeds)} seeds · Δ = paired vs {cr.reference}")
        t.add_column("configuration")
        for _, label in _SHOW:
            t.add_column(label, justify="right")
        t.add_column("drift RMS µrad/s", justify="right")
        t.add_column("PM °", justify="right")
        t.add_column("BW Hz", justify="right")
        for den in cr.runs:
            ax = cr.summary["configs"][den]["axes"][axis]
            cells = []
            for key, _ in _SHOW:
                m = ax[key]
                s = _fmt(m["mean"], m["ci95"])
                if "predicted" in m:
                    # the linear model's prediction; flagged (!) when outside the 95 % CI of the
                    # simulated mean and more than 10 % from it
                    bad = m["prediction_flag"]
                    tag = "lin?" if "predicted_confidence" in ax else "lin"  # low confidence: footnote
                    s += f"\n[{'red' if bad else 'dim'}]{tag} {m['predicted']:.4g}{' !' if bad else ''}[/]"
                if den != cr.reference:
                    lo, hi = m["diff_to_ref"] - m["diff_ci95"], m["diff_to_ref"] + m["diff_ci95"]
                    mark = "green" if hi < 0 else ("red" if lo > 0 else "dim")
                    s += f"\n[{mark}]Δ {m['diff_to_ref']:+.3g} ± {m['diff_ci95']:.2g}[/{mark}]"
                cells.append(s)
            lp = ax["loop"]
            cells += [f"{ax['drift_rms_urad_per_s']:.4g}", figure(lp["phase_margin_deg"], ".1f")]
            cells.append(figure(lp["bandwidth_hz"], ".1f"))
            warn = "\n[bold red]! loop: see WARNING[/]" if cr.summary["configs"][den]["loop_warnings"][axis] else ""
            t.add_row(f"{den}\n[dim]gains: {cr.summary['configs'][den]['gains']}[/dim]{warn}", *cells)
        out.append(t)
    return out


def compare_footnotes(cr: CompareResult) -> list[str]:
    """The loop warnings (loud) and why a ``lin?`` figure is of low confidence, per configuration."""
    out = []
    for den, c in cr.summary["configs"].items():
        out += [f"[bold red]WARNING[/] {den}: {w}" for ws in c["loop_warnings"].values() for w in ws]
        for axis in AXES:
            low = c["axes"][axis].get("predicted_confidence")
            if low:
                out.append(f"lin? {den}, {axis}: low confidence: " + "; ".join(low["reasons"]))
    return out


def write_outputs(cr: CompareResult, out: Path) -> None:
    """compare.csv, summary.json, PNGs and the side-by-side rerun recording into ``out``."""
    from sim.output.plots import plot_boxes, plot_psd

    rows = []
    for den, run in cr.runs.items():
        for m in run.metrics:
            for axis in AXES:
                row = {
                    "config": den,
                    "denoiser": run.built.scenario.denoiser.name,
                    "gains": run.gains,
                    "seed": m["seed"],
                    "axis": axis,
                    "status": m["status"],
                }
                row.update({k: v for k, v in m["axes"][axis].items() if k != "predicted"})
                rows.append(row)
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(out / "compare.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    from sim.core.results import write_json

    write_json(out / "summary.json", cr.summary)
    plot_psd(cr, out / "los_psd.png")
    plot_boxes(cr, out / "jitter_box.png")
    if cr.scenario.output.recording and cr.recording is not None:
        from sim.output.recording_stream import place_recording

        place_recording(cr.recording, out / "recording.rrd")  # written while the runs went


def compare_main(
    path: Path,
    denoisers: list[str],
    n_seeds: int,
    sets: list[str],
    out: Path | None,
    configs_file: Path | None = None,
    executor: str = "local",
    address: str | None = None,
    per_task: int | None = None,
) -> int:
    """Run the comparison (of ``configs_file``'s configurations, else of ``denoisers``),
    print the tables, write the outputs atomically; 0, or 1 when a run diverged."""
    from sim.core.inputs import config_inputs, scenario_inputs
    from sim.core.limits import check_disk
    from sim.core.outdir import resolve_out
    from sim.core.scenario import load_scenario
    from sim.studies.compare_configs import check_configs_light, denoiser_configs, load_configs

    configs = load_configs(configs_file) if configs_file is not None else {}  # the file alone first
    scn = load_scenario(path, sets)
    inputs = scenario_inputs(path, sets, scn)
    if configs_file is not None:
        inputs += [("the --configs file", configs_file), *config_inputs(path, sets, configs)]
        n_configs = len(configs)
    else:
        n_configs = len(denoisers)
    # every configuration's light checks (its denoiser's parameters, its files), before the
    # simulation's libraries are imported (sim.studies.compare: seconds)
    check_configs_light(path, sets, configs or denoiser_configs(denoisers), configs_file)
    if configs_file is None:
        from sim.studies.compare import check_denoisers

        check_denoisers(denoisers, path)
    # before any run: the folder, the files it must not hold, the disk space
    out = resolve_out(out, inputs, lambda: scn.name, "-compare", command="compare")
    check_disk(scn, Path(out), path, n_configs, "compare")
    from sim.output.progress import Progress
    from sim.studies.compare import run_compare, run_configs

    console = Console(width=None if sys.stdout.isatty() else 170)
    from sim.core.outpath import disk_full_names

    # the progress on stderr (sim.output.progress), one task per configuration
    with disk_full_names(out), Progress("compare") as prog:

        def cb(name: str, k: int, n: int) -> None:
            prog.update(f"{name} × {n_seeds} seeds", k, n)

        run = {"executor": executor, "address": address, "per_task": per_task}
        if configs_file is not None:
            cr = run_configs(path, configs, n_seeds, sets, progress=cb, configs_file=configs_file, **run)
        else:
            cr = run_compare(path, denoisers, n_seeds, sets, progress=cb, **run)
    with atomic_dir(out, "compare") as tmp:
        write_outputs(cr, tmp)
    for t in compare_tables(cr):
        console.print(t)
    for line in compare_footnotes(cr):
        console.print(line)
    not_ok = [  # diverged, or finished with an unstable linear loop (sim.core.status)
        (d, m["seed"], m["status"], m.get("reason", ""))
        for d, r in cr.runs.items()
        for m in r.metrics
        if m["status"] != OK
    ]
    for d, s, status, why in not_ok:
        console.print(f"[red]{d} seed {s} {status}[/red]: {why}")
    console.print(f"wrote {out}/compare.csv, summary.json, los_psd.png, jitter_box.png, recording.rrd")
    return 1 if not_ok else 0
