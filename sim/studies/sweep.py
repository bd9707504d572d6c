"""``losim sweep SWEEP.yaml``: a grid of ``--set`` overrides x denoisers x seeds.

A sweep file::

    scenario: ../scenarios/quickstart.yaml     # relative to the sweep file
    name: noise_vs_bandwidth
    set: [duration_s=5]                       # applied to every point
    grid:                                     # the product of these values
      gyro.noise.noise_density_dps_rthz: [0.02, 0.05]
      controller.closed_loop.natural_hz: [15, 25]
    denoisers: [none, lowpass]
    seeds: 4
    store: points.csv                         # default <out>/points.csv

A point is one grid cell with one denoiser; it runs its seeds as one batch and yields one
row per axis (seed means of every metric).  Rows are appended to the store (CSV) as soon as
their point finishes, each point's rows in one ``write`` + ``fsync``; a point is done when
its rows are in the store, so a sweep killed at any instant (even SIGKILL, even mid-write:
a torn last line is dropped on restart) resumes without losing or repeating a point.

Executors: ``local`` (a process pool on this machine) or ``ray`` (``ray.remote`` tasks on
the cluster at ``--address``, or a local one when none is given).
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import Field, ValidationError

from filters.spec import SpecError, parse_denoiser_spec, spec_overrides
from models.base.errors import ScenarioError
from models.base.schema import StrictModel
from sim.core.trace import AXES

__all__ = ["SweepConfig", "load_sweep", "points", "run_point", "run_sweep", "read_store"]

ROW_METRICS = (
    "jitter_rms_urad",
    "exposure_jitter_rms_urad",
    "los_random_walk_urad_rts",
    "peak_urad",
    "drift_urad_per_s",
    "rate_error_rms_dps",
)
FIELDS = ["point_id", "denoiser", "overrides", "axis", "n_ok", "n_seeds"] + [
    f"{m}_{s}" for m in ROW_METRICS for s in ("mean", "ci95")
]


class SweepConfig(StrictModel):
    """A sweep file."""

    scenario: str = Field(description="Scenario YAML, relative to the sweep file.")
    name: str = Field("sweep", description="Name of the sweep.")
    set: list[str] = Field(default_factory=list, description="--set overrides for every point.")
    grid: dict[str, list[Any]] = Field(description="Dotted key -> values; the sweep is their product.")
    denoisers: list[str] = Field(default_factory=lambda: ["none"], description="Denoisers per grid cell.")
    seeds: int = Field(4, ge=1, description="Seeds per point (common random numbers across points).")
    store: str | None = Field(None, description="CSV store of the results (default <out>/points.csv).")


def load_sweep(path: Path) -> SweepConfig:
    """Read and validate a sweep file (ScenarioError with the key on bad input)."""
    if not path.is_file():
        raise ScenarioError(path, "", "no such sweep file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ScenarioError(path, "", f"malformed YAML: {exc}") from None
    try:
        cfg = SweepConfig.model_validate(data)
    except ValidationError as exc:
        e = exc.errors(include_url=False)[0]
        raise ScenarioError(path, ".".join(str(p) for p in e["loc"]), e["msg"]) from None
    if not cfg.grid or any(not v for v in cfg.grid.values()):
        raise ScenarioError(path, "grid", "needs at least one key with a non-empty list of values")
    for i, spec in enumerate(cfg.denoisers):
        try:
            parse_denoiser_spec(spec)
        except SpecError as exc:
            raise ScenarioError(path, f"denoisers.{i}", str(exc)) from None
    return cfg


@dataclass(frozen=True)
class Point:
    """One grid cell with one denoiser."""

    overrides: tuple[str, ...]
    denoiser: str

    @property
    def point_id(self) -> str:
        """Stable id of the point (hash of its overrides and denoiser)."""
        key = json.dumps([list(self.overrides), self.denoiser])
        return hashlib.sha1(key.encode()).hexdigest()[:12]


def _fmt(v: Any) -> str:
    return json.dumps(v) if isinstance(v, (list, dict)) else str(v)


def points(cfg: SweepConfig) -> list[Point]:
    """Every point of the sweep, grid-major then denoiser."""
    keys = list(cfg.grid)
    out = []
    for combo in itertools.product(*(cfg.grid[k] for k in keys)):
        ov = tuple(f"{k}={_fmt(v)}" for k, v in zip(keys, combo, strict=True))
        for d in cfg.denoisers:
            out.append(Point(ov, d))
    return out


def run_point(scenario: str, fixed: list[str], point: Point, n_seeds: int) -> list[dict]:
    """Run one point (a batch of seeds) and return its rows (one per axis)."""
    from sim.core.resolve import resolve
    from sim.core.results import run_metrics
    from sim.core.runner import simulate
    from sim.core.scenario import load_scenario
    from sim.studies.stats import mean_ci

    name, params = parse_denoiser_spec(point.denoiser)
    sets = fixed + list(point.overrides) + [f"denoiser.name={name}"] + spec_overrides(params)
    sets.append("output.recording=false")
    scn = load_scenario(scenario, sets)
    built = resolve(scn, scenario)
    res = simulate(built, [scn.seed + i for i in range(n_seeds)])
    mets = run_metrics(res)
    rows = []
    for axis in AXES:
        row = {
            "point_id": point.point_id,
            "denoiser": point.denoiser,
            "overrides": json.dumps(list(point.overrides)),
            "axis": axis,
            "n_seeds": n_seeds,
        }
        ok = [m for m in mets if m["status"] == "ok"]
        row["n_ok"] = len(ok)
        for met in ROW_METRICS:
            v = np.array([m["axes"][axis][met] for m in ok], float)
            if met == "drift_urad_per_s":  # random sign: its RMS
                mean, half = (float(np.sqrt(np.mean(v**2))) if v.size else np.nan), np.nan
            else:
                mean, half = mean_ci(v) if v.size else (np.nan, np.nan)
            row[f"{met}_mean"] = float(mean)
            row[f"{met}_ci95"] = float(half)
        rows.append(row)
    return rows


def read_store(path: Path) -> list[dict]:
    """Rows of the store; a torn last line (a kill mid-write) is dropped and the file
    truncated to its last complete line."""
    if not path.exists():
        return []
    raw = path.read_bytes()
    if raw and not raw.endswith(b"\n"):
        raw = raw[: raw.rfind(b"\n") + 1]
        with open(path, "r+b") as fh:
            fh.truncate(len(raw))
    rows = list(csv.DictReader(io.StringIO(raw.decode())))
    return [r for r in rows if r.get(FIELDS[-1]) not in (None, "")]


def _append(path: Path, rows: list[dict]) -> None:
    new = not path.exists() or path.stat().st_size == 0
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS, lineterminator="\n")
    if new:
        w.writeheader()
    w.writerows(rows)
    with open(path, "a") as fh:
        fh.write(buf.getvalue())
        fh.flush()
        os.fsync(fh.fileno())


def _local(todo: list[Point], scenario: str, fixed: list[str], seeds: int, workers: int) -> Iterator[list[dict]]:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn, not fork: MuJoCo's batch thread pool and numba do not survive a fork
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
        futs = [ex.submit(run_point, scenario, fixed, p, seeds) for p in todo]
        for f in as_completed(futs):
            yield f.result()


def _ray(todo: list[Point], scenario: str, fixed: list[str], seeds: int, address: str | None) -> Iterator[list[dict]]:
    import ray

    from sim.core.raycluster import start_ray, stop_ray  # a local cluster dies with us

    started = start_ray(address)
    try:
        task = ray.remote(run_point)
        pending = [task.remote(scenario, fixed, p, seeds) for p in todo]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started:
            stop_ray()


def run_sweep(
    path: Path,
    out: Path,
    executor: str = "local",
    address: str | None = None,
    workers: int = 2,
    progress=None,
) -> tuple[SweepConfig, list[dict]]:
    """Run (or resume) the sweep; return its config and every row of the store."""
    cfg = load_sweep(path)
    scenario = str((path.parent / cfg.scenario).resolve())
    from sim.core.outdir import ensure_output_dir  # checked, created, marked as losim's

    ensure_output_dir(out, [path])
    store = (path.parent / cfg.store).resolve() if cfg.store else out / "points.csv"
    # validate the scenario and one point before spawning anything
    from sim.core.scenario import load_scenario

    load_scenario(scenario, cfg.set)
    pts = points(cfg)
    done = {r["point_id"] for r in read_store(store)}
    todo = [p for p in pts if p.point_id not in done]
    it = (
        _local(todo, scenario, cfg.set, cfg.seeds, workers)
        if executor == "local"
        else _ray(todo, scenario, cfg.set, cfg.seeds, address)
    )
    for k, rows in enumerate(it, start=1):
        _append(store, rows)
        if progress:
            progress(len(done) + k, len(pts))
    return cfg, read_store(store)
