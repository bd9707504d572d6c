"""The tables of ``losim run``: one column per run and axis, or a summary over many seeds.

:func:`metrics_table` prints every run; with more runs than fit the console
(:func:`fits`, at most :data:`MAX_SEED_COLUMNS` seeds) :func:`summary_table` prints, per
metric and axis, the mean ± the Student-t 95 % half-width over the runs that finished, and
the number of runs that diverged.  Both carry the loop warnings
(``sim.core.loop_checks.loop_warnings``) in a ``loop`` row, and mark a linear-model figure
of low confidence ``(lin? ...)``; :func:`footnotes` gives the lines printed under them.
"""

from __future__ import annotations

import math

import numpy as np
from rich.table import Table

from sim.core.status import FINISHED, OK, UNSTABLE_STATUS
from sim.core.trace import AXES
from sim.studies.stats import mean_ci

__all__ = ["COLS", "MAX_SEED_COLUMNS", "metrics_table", "summary_table", "fits", "run_table", "footnotes"]

COLS = (
    ("jitter_rms_urad", "jitter RMS µrad"),
    ("exposure_jitter_rms_urad", "exposure jitter µrad"),
    ("peak_urad", "peak µrad"),
    ("drift_urad_per_s", "drift µrad/s"),
    ("los_random_walk_urad_rts", "LOS RW µrad/√s"),
    ("rate_error_rms_dps", "rate err RMS °/s"),
    ("gyro_noise_var_dps2", "σ² (°/s)²"),
    ("rate_noise_ratio", "ε_V²/σ²"),
)
#: More seeds than this get the summary table whatever the console width.
MAX_SEED_COLUMNS = 4
_LABEL_W = max(len(label) for _, label in COLS) + 3
_CELL_W = 26  # "166 (lin? 167.5)" and a seed header, with the borders


def fits(n_runs: int, width: int) -> bool:
    """Whether one column per run and axis fits a console ``width`` characters wide."""
    return n_runs <= 1 or (n_runs <= MAX_SEED_COLUMNS and _LABEL_W + 2 * n_runs * _CELL_W <= width)


def _low(run: dict, axis: str) -> bool:
    return axis in run.get("predicted_confidence", {})


def _loop_cell(warnings: dict[str, list[str]] | None, axis: str) -> str:
    ws = (warnings or {}).get(axis, [])
    if not ws:
        return "ok"
    if any("UNSTABLE" in w for w in ws):
        return "[bold red]UNSTABLE[/]"
    if any("NO gain crossover" in w for w in ws):
        return "[bold red]open loop ![/]"
    if any("nearly unstable" in w for w in ws):
        return "[bold red]near-unstable ![/]"
    return "[bold red]warning ![/]"


def figure(x: float | None, spec: str = ".3g") -> str:
    """A loop figure for a table or a line: ``—`` where there is none (no gain crossover: no
    phase margin nor bandwidth; an unstable loop: no bandwidth), else ``x`` formatted."""
    return f"{x:{spec}}" if x is not None and math.isfinite(x) else "—"


def loop_line(r) -> str:
    """``bandwidth 55 Hz, peak 3.51 dB, PM 43.1°, GM 14.7 dB`` of a ``LoopReport``."""
    return (
        f"bandwidth {figure(r.bandwidth_hz)} Hz, peak {figure(r.resonance_peak_db, '.2f')} dB, "
        f"PM {figure(r.phase_margin_deg, '.1f')}°, GM {figure(r.gain_margin_db, '.1f')} dB"
    )


def _status_cell(r: dict) -> str:
    if r["status"] == OK:
        return "ok"
    if r["status"] == UNSTABLE_STATUS:
        return "[bold red]UNSTABLE (linear)[/]"
    return f"[red]diverged at {r['time_s']:.3f} s[/red]"


def _pred_text(m: dict, key: str, low: bool) -> str:
    pred = m.get("predicted", {})
    tag = "lin?" if low else "lin"
    if key in pred:
        return f" ({tag} {pred[key]:.4g})"
    if key == "drift_urad_per_s" and "drift_rms_urad_per_s" in pred:
        # drift has a random sign: the model predicts its RMS over seeds
        return f" ({tag} RMS {pred['drift_rms_urad_per_s']:.4g})"
    return ""


def metrics_table(name: str, runs: list[dict], warnings: dict[str, list[str]] | None = None) -> Table:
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
        cell = _status_cell(r)
        status += [cell] * len(AXES)
    t.add_row("status", *status)
    if warnings is not None:
        t.add_row("loop", *[_loop_cell(warnings, axis) for _ in runs for axis in AXES])
    for key, label in COLS:
        cells = []
        for r in runs:
            for axis in AXES:
                m = r["axes"][axis]
                v = m.get(key)
                cells.append(("—" if v is None else f"{v:.4g}") + _pred_text(m, key, _low(r, axis)))
        t.add_row(label, *cells)
    return t


def summary_table(name: str, runs: list[dict], warnings: dict[str, list[str]] | None = None) -> Table:
    """Per metric and axis, mean ± 95 % CI half-width over the runs that finished (and the
    linear-model figure of the first of them), with the number of runs diverged."""
    ok = [r for r in runs if r["status"] in FINISHED]
    t = Table(title=f"losim · {name} · {len(runs)} seeds: mean ± 95 % CI over the {len(ok)} that finished")
    t.add_column("metric")
    for axis in AXES:
        t.add_column(axis, justify="right")
    div = len(runs) - len(ok)
    n_uns = sum(r["status"] == UNSTABLE_STATUS for r in ok)
    cell = f"{len(ok) - n_uns} ok" + (f", [red]{div} diverged[/red]" if div else ", 0 diverged")
    cell += f", [bold red]{n_uns} UNSTABLE (linear)[/]" if n_uns else ""
    t.add_row("status", *[cell] * len(AXES))
    if warnings is not None:
        t.add_row("loop", *[_loop_cell(warnings, axis) for axis in AXES])
    for key, label in COLS:
        cells = []
        for axis in AXES:
            vals = [r["axes"][axis].get(key) for r in ok]
            vals = np.array([v for v in vals if v is not None and math.isfinite(v)], float)
            if vals.size == 0:
                cells.append("—")
                continue
            m, h = mean_ci(vals)
            s = f"{float(m):.4g} ± {float(h):.2g}" if vals.size > 1 else f"{float(m):.4g}"
            first = ok[0]
            cells.append(s + _pred_text(first["axes"][axis], key, _low(first, axis)))
        t.add_row(label, *cells)
    return t


def run_table(name: str, runs: list[dict], width: int, warnings: dict[str, list[str]] | None = None) -> Table:
    """:func:`metrics_table` when it fits ``width`` (:func:`fits`), else :func:`summary_table`."""
    if fits(len(runs), width):
        return metrics_table(name, runs, warnings)
    return summary_table(name, runs, warnings)


def footnotes(runs: list[dict], warnings: dict[str, list[str]] | None = None) -> list[str]:
    """The lines under the table: the loop warnings (loud) and why a ``(lin? ...)`` figure is
    of low confidence."""
    out = [f"[bold red]WARNING[/]: {w}" for ws in (warnings or {}).values() for w in ws]
    seen: dict[str, list[str]] = {}
    for r in runs:
        for axis, c in r.get("predicted_confidence", {}).items():
            seen.setdefault(axis, c["reasons"])
    for axis, reasons in seen.items():
        out.append(f"(lin? …) {axis}: low confidence: " + "; ".join(reasons))
    why = next((r["prediction_unavailable"] for r in runs if r.get("prediction_unavailable")), None)
    if why:
        out.append(f"[bold red]prediction unavailable[/]: {why} (the run's own metrics are kept)")
    return out
