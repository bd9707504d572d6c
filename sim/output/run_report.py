"""``losim run``: run a scenario, print its table, write metrics.json and recording.rrd.

A thin layer over :mod:`sim.api` (resolve, simulate, write); this module only prints.
"""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.table import Table

from sim import api
from sim.core.limits import check_batch, check_disk
from sim.core.trace import AXES
from sim.output.progress import RunProgress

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
    """Load, build and simulate; return ``(built, result, metrics list)`` (``sim.api``)."""
    run = api.simulate(api.resolve(path, sets), n_seeds, full_record=full_record)
    return run.resolved, run.result, run.metrics_list()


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


#: ``losim run`` simulates with the full record (the recording's sensor columns).
RUN_FULL_RECORD = True


def check_run_command(resolved, n_seeds: int = 1) -> None:
    """What refuses ``losim run`` of ``resolved`` with ``n_seeds`` before it simulates
    (:func:`sim.core.limits.check_batch`); ``losim validate`` checks the same for one seed."""
    check_batch(resolved, n_seeds, RUN_FULL_RECORD)


def run_and_write(path: Path, sets: list[str], out: Path | None, n_seeds: int = 1) -> int:
    """Run ``path`` and write its outputs atomically; return the exit code (0 ok, 1 diverged)."""
    from sim.core.outdir import resolve_out
    from sim.core.scenario import load_scenario

    out = resolve_out(out, [path], lambda: load_scenario(path, sets).name)  # before the design and run
    resolved = api.resolve(path, sets)
    check_run_command(resolved, n_seeds)  # the simulation checks it too, but before the disk
    check_disk(resolved, Path(out))  # before the run, not after it
    with RunProgress("run", resolved.scenario.control_hz) as progress:
        run = api.simulate(resolved, n_seeds, full_record=RUN_FULL_RECORD, progress=progress)
    scn = run.scenario
    api.write(run, out)
    console = Console()
    console.print(metrics_table(scn.name, run.metrics_list()))
    for r in run.metrics:
        if not r.ok:
            console.print(f"[red]seed {r.seed} diverged[/red] at t = {r.time_s:.4f} s: {r.reason}")
    for a in AXES:
        r = run.resolved.reports[a]
        console.print(
            f"{a}: kp={r.kp:.4g} ki={r.ki:.4g}  bandwidth {r.bandwidth_hz:.3g} Hz, "
            f"peak {r.resonance_peak_db:.2f} dB, PM {r.phase_margin_deg:.1f}°, GM {r.gain_margin_db:.1f} dB"
        )
    console.print(f"wrote {out}/metrics.json" + (f" and {out}/recording.rrd" if scn.output.recording else ""))
    return 0 if run.ok else 1
