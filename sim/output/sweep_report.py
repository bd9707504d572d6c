"""Summary table and best-denoiser heat map of a sweep."""

from __future__ import annotations

import io
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from rich.table import Table  # noqa: E402

from sim.core.atomic import atomic_write_bytes  # noqa: E402
from sim.studies.sweep import SweepConfig  # noqa: E402

__all__ = ["summary_table", "best_heatmap"]


def _cell(row: dict) -> tuple[str, ...]:
    return tuple(json.loads(row["overrides"]))


def _values(cell: tuple[str, ...]) -> list[str]:
    """The grid values of a cell (``key=value`` strings), shortened for a table."""
    out = []
    for kv in cell:
        v = kv.split("=", 1)[1]
        try:
            d = json.loads(v)
            if isinstance(d, dict):  # e.g. a whole gyro.noise mapping: show its numbers
                v = ",".join(f"{x:g}" if isinstance(x, float) else str(x) for x in d.values() if x != "ieee")
        except (json.JSONDecodeError, TypeError):
            pass
        out.append(v)
    return out


def summary_table(cfg: SweepConfig, rows: list[dict], metric: str = "jitter_rms_urad") -> Table:
    """Per grid cell and axis: each denoiser's mean metric; the best one named."""
    t = Table(title=f"sweep {cfg.name}: {metric} (mean over {cfg.seeds} seeds)")
    for k in cfg.grid:
        t.add_column(k.split(".")[-1])
    t.add_column("axis")
    for d in cfg.denoisers:
        t.add_column(d, justify="right")
    t.add_column("best")
    cells: dict[tuple, dict[str, float]] = {}
    for r in rows:
        cells.setdefault((_cell(r), r["axis"]), {})[r["denoiser"]] = float(r[f"{metric}_mean"])
    for (cell, axis), vals in sorted(cells.items()):
        best = min(vals, key=lambda d: vals[d] if np.isfinite(vals[d]) else np.inf)
        t.add_row(*_values(cell), axis, *[f"{vals.get(d, np.nan):.4g}" for d in cfg.denoisers], best)
    return t


def best_heatmap(cfg: SweepConfig, rows: list[dict], path: Path, metric: str = "jitter_rms_urad") -> None:
    """PNG: the best denoiser (lowest mean ``metric``, elevation axis) at each grid point,
    over the first two grid keys (further keys: one panel per value combination)."""
    keys = list(cfg.grid)
    kx = keys[0]
    ky = keys[1] if len(keys) > 1 else None
    xs = cfg.grid[kx]
    ys = cfg.grid[ky] if ky else [None]
    rest = keys[2:]
    import itertools

    combos = list(itertools.product(*(cfg.grid[k] for k in rest))) or [()]
    fig, axs = plt.subplots(1, len(combos), figsize=(5 * len(combos) + 1, 4), squeeze=False)
    names = cfg.denoisers
    vals: dict[tuple, dict[str, float]] = {}
    for r in rows:
        if r["axis"] != "elevation":
            continue
        vals.setdefault(_cell(r), {})[r["denoiser"]] = float(r[f"{metric}_mean"])

    def fmt(k, v):
        return f"{k}={json.dumps(v) if isinstance(v, (list, dict)) else v}"

    for ci, combo in enumerate(combos):
        grid = np.full((len(ys), len(xs)), np.nan)
        txt = [["" for _ in xs] for _ in ys]
        for iy, y in enumerate(ys):
            for ix, x in enumerate(xs):
                cell = (
                    [fmt(kx, x)] + ([fmt(ky, y)] if ky else []) + [fmt(k, v) for k, v in zip(rest, combo, strict=True)]
                )
                v = vals.get(tuple(cell), {})
                if v:
                    best = min(v, key=lambda d: v[d] if np.isfinite(v[d]) else np.inf)
                    grid[iy, ix] = names.index(best)
                    txt[iy][ix] = f"{best}\n{v[best]:.3g}"
        ax = axs[0, ci]
        ax.imshow(grid, cmap="tab10", vmin=0, vmax=9, origin="lower", aspect="auto")
        for iy in range(len(ys)):
            for ix in range(len(xs)):
                ax.text(ix, iy, txt[iy][ix], ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(xs)), [str(x) for x in xs])
        ax.set_xlabel(kx)
        if ky:
            ax.set_yticks(range(len(ys)), [str(y) for y in ys])
            ax.set_ylabel(ky)
        else:
            ax.set_yticks([])
        ax.set_title(("best denoiser, elevation " + metric) + (f"\n{combo}" if combo else ""), fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())  # the sweep folder is added to, not swapped: file by file
