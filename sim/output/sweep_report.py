"""Summary table and best-denoiser heat map of a sweep (only the points of its configuration).

Both take the results of :func:`sim.studies.sweep.run_sweep`: one per point, with ``cell``
(the index of each grid key's value), ``denoiser`` and ``axes`` (per axis, each metric's
``mean`` and ``ci95`` over the seeds that did not diverge).
"""

from __future__ import annotations

import io
import itertools
import json
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from rich.table import Table  # noqa: E402

from sim.core.atomic import atomic_write_bytes  # noqa: E402
from sim.core.status import DIVERGED, UNSTABLE_STATUS  # noqa: E402
from sim.core.trace import AXES  # noqa: E402
from sim.studies.sweep import SweepConfig  # noqa: E402

__all__ = ["summary_table", "best_heatmap"]


def _short(v: Any) -> str:
    """A grid value for a table: a mapping (e.g. a whole gyro.noise) as its numbers."""
    if isinstance(v, dict):
        return ",".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v.values() if x != "ieee")
    return json.dumps(v) if isinstance(v, list) else str(v)


def _value(r: dict, axis: str, metric: str) -> float:
    try:
        return float(r["axes"][axis][metric]["mean"])
    except (KeyError, TypeError, ValueError):
        return float("nan")


def _best(vals: dict[str, float]) -> str | None:
    finite = {d: v for d, v in vals.items() if np.isfinite(v)}
    return min(finite, key=finite.__getitem__) if finite else None


def summary_table(cfg: SweepConfig, results: list[dict], metric: str = "jitter_rms_urad") -> Table:
    """Per grid cell and axis: each denoiser's mean metric; the best one named (a point with
    diverged seeds is marked ``*``: its mean is over the others)."""
    n = math.prod(len(v) for v in cfg.grid.values()) * len(cfg.denoisers)
    t = Table(title=f"sweep {cfg.name}: {metric} (mean over {cfg.seeds} seeds)")
    for k in cfg.grid:
        t.add_column(k.split(".")[-1])
    t.add_column("axis")
    for d in cfg.denoisers:
        t.add_column(d, justify="right")
    t.add_column("best")
    cells: dict[tuple, dict[str, str]] = {}
    vals: dict[tuple, dict[str, float]] = {}
    for r in results:
        for axis in AXES:
            v = _value(r, axis, metric)
            vals.setdefault((tuple(r["cell"]), axis), {})[r["denoiser"]] = v
            mark = {DIVERGED: "*", UNSTABLE_STATUS: "!"}.get(r.get("status"), "")
            cells.setdefault((tuple(r["cell"]), axis), {})[r["denoiser"]] = f"{v:.4g}{mark}"
    keys = list(cfg.grid)
    for (cell, axis), txt in sorted(cells.items()):
        names = [_short(cfg.grid[k][i]) for k, i in zip(keys, cell, strict=True)]
        t.add_row(*names, axis, *[txt.get(d, "-") for d in cfg.denoisers], _best(vals[(cell, axis)]) or "-")
    notes = [f"{len(results)} of {n} points stored"]
    if any(r.get("status") == DIVERGED for r in results):
        notes.append("* some seeds diverged (mean over the others)")
    if any(r.get("status") == UNSTABLE_STATUS for r in results):
        notes.append("! an unstable linear loop (controller.allow_unstable): not a working loop's figures")
    t.caption = "; ".join(notes)
    return t


def best_heatmap(cfg: SweepConfig, results: list[dict], path: Path, metric: str = "jitter_rms_urad") -> None:
    """PNG: the best denoiser (lowest mean ``metric``, elevation axis) at each grid point,
    over the first two grid keys (further keys: one panel per value combination); written
    to a temporary file and renamed into place."""
    keys = list(cfg.grid)
    kx, ky = keys[0], keys[1] if len(keys) > 1 else None
    xs = cfg.grid[kx]
    ys = cfg.grid[ky] if ky else [None]
    rest = keys[2:]
    combos = list(itertools.product(*(range(len(cfg.grid[k])) for k in rest))) or [()]
    fig, axs = plt.subplots(1, len(combos), figsize=(5 * len(combos) + 1, 4), squeeze=False)
    names = cfg.denoisers
    vals: dict[tuple, dict[str, float]] = {}
    for r in results:
        vals.setdefault(tuple(r["cell"]), {})[r["denoiser"]] = _value(r, "elevation", metric)
    for ci, combo in enumerate(combos):
        grid = np.full((len(ys), len(xs)), np.nan)
        txt = [["" for _ in xs] for _ in ys]
        for iy in range(len(ys)):
            for ix in range(len(xs)):
                cell = (ix, *((iy,) if ky else ()), *combo)
                v = vals.get(cell, {})
                best = _best(v)
                if best is not None:
                    grid[iy, ix] = names.index(best) % 10
                    txt[iy][ix] = f"{best}\n{v[best]:.3g}"
        ax = axs[0, ci]
        ax.imshow(grid, cmap="tab10", vmin=0, vmax=9, origin="lower", aspect="auto")
        for iy in range(len(ys)):
            for ix in range(len(xs)):
                ax.text(ix, iy, txt[iy][ix], ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(xs)), [_short(x) for x in xs])
        ax.set_xlabel(kx)
        if ky:
            ax.set_yticks(range(len(ys)), [_short(y) for y in ys])
            ax.set_ylabel(ky)
        else:
            ax.set_yticks([])
        label = ", ".join(f"{k}={_short(cfg.grid[k][i])}" for k, i in zip(rest, combo, strict=True))
        ax.set_title(("best denoiser, elevation " + metric) + (f"\n{label}" if label else ""), fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())  # the sweep folder is added to, not swapped: file by file
