"""``losim run``: run a scenario, print its table, write metrics.json and recording.rrd."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

from rich.console import Console
from rich.table import Table

from models.base.errors import ScenarioError
from sim.core.results import atomic_dir, run_metrics, write_json
from sim.core.trace import AXES

__all__ = ["run_and_write", "metrics_table", "run_scenario"]

_COLS = (
    ("jitter_rms_urad", "jitter RMS µrad"),
    ("exposure_jitter_rms_urad", "exposure jitter µrad"),
    ("peak_urad", "peak µrad"),
    ("drift_urad_per_s", "drift µrad/s"),
    ("los_random_walk_urad_rts", "LOS RW µrad/√s"),
    ("rate_error_rms_dps", "rate err RMS °/s"),
    ("gyro_noise_var_dps2", "σ² (°/s)²"),
    ("rate_noise_ratio", "ε_V²/σ²"),
)


def run_scenario(path: Path, sets: list[str], n_seeds: int = 1, full_record: bool = True):
    """Load, build and simulate; return ``(built, result, metrics list)``."""
    from sim.core.resolve import resolve
    from sim.core.runner import simulate
    from sim.core.scenario import load_scenario

    scn = load_scenario(path, sets)
    built = resolve(scn, path)
    seeds = [scn.seed + i for i in range(n_seeds)]
    res = simulate(built, seeds, full_record=full_record)
    return built, res, run_metrics(res)


def metrics_table(name: str, runs: list[dict]) -> Table:
    """A rich table of the per-axis metrics of every run (linear-model predictions beside them).

    One row per metric and one column per run and axis, so that a single run fits an
    80-column terminal (a column per metric did not: every cell was cut to "…").
    """
    t = Table(title=f"losim · {name}", show_lines=False)
    t.add_column("metric")
    for r in runs:
        for axis in AXES:
            t.add_column(f"{axis} (seed {r['seed']})" if len(runs) > 1 else axis, justify="right")
    status = []
    for r in runs:
        # the reason is too long for a cell: run_and_write prints it under the table
        cell = "ok" if r["status"] == "ok" else f"[red]diverged at {r['time_s']:.3f} s[/red]"
        status += [cell] * len(AXES)
    t.add_row("status", *status)
    for key, label in _COLS:
        cells = []
        for r in runs:
            for axis in AXES:
                m = r["axes"][axis]
                v = m.get(key)
                s = "—" if v is None else f"{v:.4g}"
                pred = m.get("predicted", {})
                if key in pred:
                    s += f" (lin {pred[key]:.4g})"
                elif key == "drift_urad_per_s" and "drift_rms_urad_per_s" in pred:
                    # drift has a random sign: the model predicts its RMS over seeds
                    s += f" (lin RMS {pred['drift_rms_urad_per_s']:.4g})"
                cells.append(s)
        t.add_row(label, *cells)
    return t


def _parameters(built) -> dict:
    scn = built.scenario
    d = scn.model_dump(mode="json")
    d["gyro"] = built.gyro.model_dump(mode="json")
    d["derived"] = {
        "loops": {a: built.reports[a].as_dict() for a in AXES},
        "motor_k_nm_per_a": {a: built.motors[a].k for a in AXES},
        "inertia_kgm2": {a: built.loops[a].plant.inertia_kgm2 for a in AXES},
    }
    return d


def _check_out(out: Path) -> None:
    """Refuse an output folder that cannot be created, without creating anything."""
    p = out.absolute()
    if p.exists() and not p.is_dir():
        raise ScenarioError(out, "", "--out names a file; it must be a folder (it is replaced as a whole)")
    anc = p.parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise ScenarioError(out, "", f"--out: {anc} is a file, not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ScenarioError(out, "", f"--out: no permission to write in {anc}")


def run_and_write(path: Path, sets: list[str], out: Path | None, n_seeds: int = 1) -> int:
    """Run ``path`` and write its outputs atomically; return the exit code (0 ok, 1 diverged)."""
    from sim.output.recording import write_recording

    if out is not None:
        _check_out(Path(out))  # before the simulation, not after it
    built, res, runs = run_scenario(path, sets, n_seeds, full_record=True)
    scn = built.scenario
    out = Path(out) if out is not None else Path("out") / scn.name
    _check_out(out)
    console = Console()
    with atomic_dir(out) as tmp:
        doc = {
            "scenario": scn.name,
            "seed": scn.seed,
            "status": "ok" if all(r["status"] == "ok" for r in runs) else "diverged",
            "runs": runs if n_seeds > 1 else None,
            **({k: v for k, v in runs[0].items() if k != "seed"} if n_seeds == 1 else {}),
            "parameters": _parameters(built),
        }
        if n_seeds == 1:
            doc.pop("runs")
        write_json(tmp / "metrics.json", doc)
        if scn.output.recording:
            i = min(scn.output.record_seed_index, len(res.seeds) - 1)
            # a diverged run is recorded up to (not including) the tick it diverged at:
            # that tick and the ones after it hold non-finite or blank (zero) rows
            n_rec = res.n_done if res.status[i] < 0 else min(res.n_done, int(res.status[i]))
            if n_rec > 1:
                write_recording(tmp / "recording.rrd", {scn.denoiser.name: replace(res, n_done=n_rec).trace(i)})
    console.print(metrics_table(scn.name, runs))
    for r in runs:
        if r["status"] != "ok":
            console.print(f"[red]seed {r['seed']} diverged[/red] at t = {r['time_s']:.4f} s: {r['reason']}")
    rep = built.reports
    for a in AXES:
        r = rep[a]
        console.print(
            f"{a}: kp={r.kp:.4g} ki={r.ki:.4g}  bandwidth {r.bandwidth_hz:.3g} Hz, "
            f"peak {r.resonance_peak_db:.2f} dB, PM {r.phase_margin_deg:.1f}°, GM {r.gain_margin_db:.1f} dB"
        )
    console.print(f"wrote {out}/metrics.json" + (f" and {out}/recording.rrd" if scn.output.recording else ""))
    return 0 if doc["status"] == "ok" else 1


__all__ += ["ScenarioError"]
