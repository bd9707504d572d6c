"""``losim sweep SWEEP.yaml``: a grid of ``--set`` overrides x denoisers x seeds.

A sweep file::

    scenario: ../scenarios/quickstart.yaml     # relative to the sweep file
    name: noise_vs_bandwidth                  # letters, digits, . _ -; default out/<name>
    set: [duration_s=5]                       # applied to every point
    grid:                                     # the product of these values
      gyro.noise.noise_density_dps_rthz: [0.02, 0.05]
      controller.closed_loop.natural_hz: [15, 25]
    denoisers: [none, lowpass]
    seeds: 4
    store: points.jsonl                       # default <out>/points.jsonl

A point is one grid cell with one denoiser: the scenario file, its denoiser replaced by
the spec (name and parameters), then ``set``, then the cell's values; it runs its seeds as
one batch.  Its id hashes everything that determines its result
(:mod:`sim.studies.sweep_identity`); its result is one record of the store
(:mod:`sim.studies.sweep_store`), written whole when the point finishes.  A point is done
when the store holds a valid record with its id: a sweep killed at any instant resumes
with every point exactly once, and a changed scenario, preset, file, seed count, duration
or losim version reruns the points it changes (records of other configurations stay in the
store, unused).  ``fresh=True`` (``--fresh``) drops this sweep's records and reruns all.

Before anything is written the whole sweep is checked: the file, every point's scenario
(schema, presets, files, denoiser, blocks), and then, in the workers, each point still to
run is resolved (gain design included) and its base motion checked; the resolved points
are what the workers then simulate.  A sweep refused at any of these steps exits with one
line and leaves no output folder and no store.

Executors (:mod:`sim.studies.executors`): ``local`` (a process pool of this machine; the
workers die with the sweep) or ``ray`` (``ray.remote`` tasks on the cluster at
``--address``, or a local one when none is given, shut down when the sweep ends).
The file format, the identity and the store are described in ``docs/sweeps.md``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field, ValidationError, field_validator

from filters.spec import SpecError, parse_denoiser_spec, spec_overrides
from models.base.errors import ScenarioError
from models.base.schema import StrictModel, error_message, input_text
from models.base.yamlio import dump_value, is_file, read_yaml
from sim.core.lifecycle import fault_point
from sim.core.limits import estimate_run_bytes
from sim.core.outdir import check_out_dir, ensure_output_dir, existing_ancestor
from sim.core.trace import AXES
from sim.studies.executors import LocalPool, RayTasks, check_memory
from sim.studies.sweep_identity import canonical_json, code_fingerprint, identity_id, point_identity, summary
from sim.studies.sweep_store import Store, check_store, probe_lock, read_store

__all__ = ["SweepConfig", "Point", "load_sweep", "plan", "prepare_point", "run_point", "run_sweep", "read_store"]

ROW_METRICS = (
    "jitter_rms_urad",
    "exposure_jitter_rms_urad",
    "los_random_walk_urad_rts",
    "peak_urad",
    "drift_urad_per_s",
    "rate_error_rms_dps",
)
#: Most points a sweep may have (each is checked before the sweep starts, ~0.05 s each).
MAX_POINTS = 10_000
_NAME = r"^[A-Za-z0-9_][A-Za-z0-9._-]{0,99}$"


class SweepConfig(StrictModel):
    """A sweep file."""

    scenario: str = Field(description="Scenario YAML, relative to the sweep file.")
    name: str = Field("sweep", pattern=_NAME, description="Name of the sweep (the default folder out/<name>).")
    set: list[str] = Field(default_factory=list, description="--set overrides for every point.")
    grid: dict[str, list[Any]] = Field(description="Dotted key -> values; the sweep is their product.")
    denoisers: list[str] = Field(default_factory=lambda: ["none"], description="Denoisers per grid cell.")
    seeds: int = Field(4, ge=1, description="Seeds per point (common random numbers across points).")
    store: str | None = Field(None, description="Store of the results (default <out>/points.jsonl).")

    @field_validator("grid")
    @classmethod
    def _keys(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for k in v:
            if not k or any(not p.strip() for p in k.split(".")) or "=" in k:
                raise ValueError(f"'{k}' is not a dotted scenario key (like controller.closed_loop.natural_hz)")
        return v


def load_sweep(path: Path) -> SweepConfig:
    """Read and validate a sweep file (ScenarioError with the key on bad input)."""
    if not is_file(path):
        raise ScenarioError(path, "", "no such sweep file")
    data = read_yaml(path)
    try:
        cfg = SweepConfig.model_validate(data)
    except ValidationError as exc:
        e = exc.errors(include_url=False)[0]
        msg = error_message(e)
        if e["type"] == "string_pattern_mismatch":
            msg = "must be 1-100 letters, digits, '.', '_' or '-' (not starting with '.' or '-')" + input_text(e)
        raise ScenarioError(path, ".".join(str(p) for p in e["loc"]), msg) from None
    if not cfg.grid or any(not v for v in cfg.grid.values()):
        raise ScenarioError(path, "grid", "needs at least one key with a non-empty list of values")
    keys = list(cfg.grid)
    for k in keys:
        for other in keys:
            if other != k and k.startswith(other + "."):
                raise ScenarioError(path, f"grid.{k}", f"overlaps the grid key {other} (set one or the other)")
        seen: dict[str, int] = {}
        for i, v in enumerate(cfg.grid[k]):
            if (j := seen.setdefault(canonical_json(v), i)) != i:
                raise ScenarioError(path, f"grid.{k}.{i}", f"the value {dump_value(v)} is given twice (also at {j})")
    if not cfg.denoisers:
        raise ScenarioError(path, "denoisers", "needs at least one denoiser (none for no denoiser)")
    specs: dict[str, int] = {}
    for i, spec in enumerate(cfg.denoisers):
        try:
            name, params = parse_denoiser_spec(spec)
        except SpecError as exc:
            raise ScenarioError(path, f"denoisers.{i}", str(exc)) from None
        if (j := specs.setdefault(canonical_json([name, params]), i)) != i:
            raise ScenarioError(path, f"denoisers.{i}", f"'{spec}' is given twice (also denoisers.{j})")
    n = math.prod(len(v) for v in cfg.grid.values()) * len(cfg.denoisers)
    if n > MAX_POINTS:
        raise ScenarioError(path, "grid", f"{n} points (grid x denoisers) is more than the limit of {MAX_POINTS}")
    return cfg


@dataclass(frozen=True)
class Point:
    """One grid cell with one denoiser, and its identity."""

    index: int
    cell: tuple[int, ...]  # the index of each grid key's value
    overrides: tuple[str, ...]  # the cell as key=value
    denoiser: str  # the spec as the sweep file writes it
    den_index: int
    sets: tuple[str, ...]  # every override of the scenario file, in order
    point_id: str
    identity: dict = field(compare=False, repr=False)

    @property
    def label(self) -> str:
        """The point in words (its grid values and denoiser)."""
        return ", ".join(self.overrides) + f", denoiser {self.denoiser}"


@dataclass(frozen=True)
class Job:
    """What a worker needs for one point (picklable)."""

    scenario: str
    sets: tuple[str, ...]
    n_seeds: int
    point_id: str
    code: dict
    denoiser: str
    overrides: tuple[str, ...]


def _related(a: str, b: str) -> bool:
    return bool(a) and (a == b or a.startswith(b + ".") or b.startswith(a + "."))


def _sweep_error(exc: ScenarioError, sweep: Path, scenario: Path, cfg: SweepConfig, pt: Point) -> ScenarioError:
    """A point's error, named after the sweep key that caused it where one did."""
    key, msg = exc.key, exc.message
    if Path(exc.file) == scenario:
        for i, k in enumerate(cfg.grid):
            if _related(key, k):
                where = "" if key == k else f"{key}: "
                return ScenarioError(sweep, f"grid.{k}", f"value {pt.overrides[i].split('=', 1)[1]}: {where}{msg}")
        if _related(key, "denoiser"):
            return ScenarioError(sweep, f"denoisers.{pt.den_index}", f"'{pt.denoiser}': {key}: {msg}")
        for i, s in reversed(list(enumerate(cfg.set))):  # the last one that touches it won
            if _related(key, s.split("=", 1)[0].strip()):
                return ScenarioError(sweep, f"set.{i}", f"{s}: {msg}")
    return ScenarioError(exc.file, key, f"{msg} (sweep {sweep}, point {pt.label})")


def _point_sets(cfg: SweepConfig, spec: str, overrides: tuple[str, ...]) -> tuple[str, ...]:
    name, params = parse_denoiser_spec(spec)
    den = [f"denoiser.name={dump_value(name)}", "denoiser.params={}", *spec_overrides(params)]
    return (*den, *cfg.set, *overrides, "output.recording=false")


def plan(path: Path, code: dict | None = None) -> tuple[SweepConfig, Path, list[Point]]:
    """The sweep's config, scenario file and points (grid-major, then denoiser), each
    point's scenario validated and its identity computed.

    Raises
    ------
    ScenarioError
        The sweep file, the scenario or a point is invalid, or two points would be the same.
    """
    import itertools

    from sim.core.scenario import load_scenario

    path = Path(path)
    cfg = load_sweep(path)
    scenario = (path.parent / cfg.scenario).resolve()
    if not scenario.is_file():
        raise ScenarioError(path, "scenario", f"no such scenario file: {scenario}")
    code = code_fingerprint() if code is None else code
    keys = list(cfg.grid)
    digests: dict = {}
    pts: list[Point] = []
    seen: dict[str, Point] = {}
    for cell in itertools.product(*(range(len(cfg.grid[k])) for k in keys)):
        ov = tuple(f"{k}={dump_value(cfg.grid[k][i])}" for k, i in zip(keys, cell, strict=True))
        for j, spec in enumerate(cfg.denoisers):
            sets = _point_sets(cfg, spec, ov)
            pt = Point(len(pts), cell, ov, spec, j, sets, "", {})
            try:
                scn = load_scenario(scenario, list(sets))
                ident = point_identity(scn, scenario, cfg.seeds, code, digests)
                _check_denoiser(scn, scenario)
            except ScenarioError as exc:
                raise _sweep_error(exc, path, scenario, cfg, pt) from None
            pt = Point(pt.index, cell, ov, spec, j, sets, identity_id(ident), ident)
            if (other := seen.setdefault(pt.point_id, pt)) is not pt:
                raise _duplicate(path, keys, other, pt)
            pts.append(pt)
    return cfg, scenario, pts


def _check_denoiser(scn: Any, file: Path) -> None:
    """Build the point's denoiser (cheap) to refuse an unknown name or bad parameters now;
    one that takes its model from the gyro or the plant is checked when resolved."""
    from filters.registry import DenoiserSpecError, make_denoiser

    if any(scn.denoiser.params.get(k) for k in ("from_gyro", "from_plant")):
        return
    try:
        make_denoiser(scn.denoiser, scn.control_hz)
    except DenoiserSpecError as exc:
        raise ScenarioError(file, exc.key, str(exc)) from None


def _duplicate(path: Path, keys: list[str], a: Point, b: Point) -> ScenarioError:
    """Two points with one identity: name the sweep key that makes them so."""
    if a.cell == b.cell:
        return ScenarioError(
            path,
            f"denoisers.{b.den_index}",
            f"'{b.denoiser}' gives the same points as '{a.denoiser}' (denoisers.{a.den_index}): the same "
            "denoiser once its parameters are completed from their defaults (or set/grid override it)",
        )
    diff = [i for i, (x, y) in enumerate(zip(a.cell, b.cell, strict=True)) if x != y]
    if len(diff) == 1 and a.den_index == b.den_index:
        k = keys[diff[0]]
        va, vb = a.overrides[diff[0]].split("=", 1)[1], b.overrides[diff[0]].split("=", 1)[1]
        return ScenarioError(path, f"grid.{k}", f"the values {va} and {vb} give the same scenario once validated")
    return ScenarioError(path, "grid", f"the points ({a.label}) and ({b.label}) are the same simulation")


# ----------------------------------------------------------------------------- workers
def _check_identity(job: Job):
    """The point's scenario, loaded again here; refused if any of its files changed since
    the sweep was planned (the record would carry a wrong identity)."""
    from sim.core.scenario import load_scenario

    scn = load_scenario(job.scenario, list(job.sets))
    ident = point_identity(scn, Path(job.scenario), job.n_seeds, job.code)
    if identity_id(ident) != job.point_id:
        raise ScenarioError(
            job.scenario,
            "",
            "the scenario or a file it loads (preset, MJCF, CSV) changed while the sweep ran; run the sweep again",
        )
    return scn, ident


def prepare_point(job: Job) -> Any:
    """Resolve one point (gain design included) and check its base motion; return the
    :class:`sim.core.resolve.Resolved`, or the :class:`ScenarioError` that refuses it."""
    from models.base_motion import BaseMotionStream
    from sim.core.resolve import resolve

    try:
        scn, _ = _check_identity(job)
        built = resolve(scn, job.scenario)
        BaseMotionStream(  # its checks, without the synthesis
            scn.disturbance,
            [scn.seed],
            scn.n_ticks,
            scn.control_hz,
            Path(job.scenario).parent,
            job.scenario,
            synthesize_random=False,
        )
    except ScenarioError as exc:
        return exc
    return built


def run_point(job: Job, built: Any) -> dict | ScenarioError:
    """Run one resolved point (a batch of seeds); return its record (or the refusal)."""
    from sim.core.results import run_metrics
    from sim.core.runner import simulate
    from sim.studies.stats import mean_ci

    try:
        scn, ident = _check_identity(job)
        mets = run_metrics(simulate(built, [scn.seed + i for i in range(job.n_seeds)], keep=False), predict=False)
    except ScenarioError as exc:
        return exc
    ok = [m for m in mets if m["status"] == "ok"]
    axes: dict[str, dict] = {}
    for axis in AXES:
        axes[axis] = {}
        for met in ROW_METRICS:
            v = np.array([m["axes"][axis].get(met, np.nan) for m in ok], float)
            if not v.size:
                mean = half = math.nan
            elif met == "drift_urad_per_s":  # random sign: its RMS
                mean, half = float(np.sqrt(np.mean(v**2))), math.nan
            else:
                mean, half = (float(x) for x in mean_ci(v))
            axes[axis][met] = {"mean": mean, "ci95": half}
    return {
        "point_id": job.point_id,
        "status": "ok" if len(ok) == len(mets) else "diverged",
        "n_seeds": job.n_seeds,
        "n_ok": len(ok),
        "diverged": [{k: m[k] for k in ("seed", "time_s", "reason") if k in m} for m in mets if m["status"] != "ok"],
        "axes": axes,
        "denoiser": job.denoiser,
        "overrides": list(job.overrides),
        "identity": summary(ident),
    }


def _check_writable(sweep: Path, out: Path, store: Path) -> None:
    """Refuse up front a store that cannot be written (the output folder: check_out_dir)."""
    p = existing_ancestor(store.parent)
    if not p.is_dir():
        raise ScenarioError(sweep, "store", f"{p} is not a folder")
    if not os.access(p, os.W_OK | os.X_OK):
        raise ScenarioError(sweep, "store", f"cannot write in {p}")
    if store.exists() and not os.access(store, os.R_OK | os.W_OK):
        raise ScenarioError(sweep, "store", f"cannot read and write {store}")


def run_sweep(
    path: Path,
    out: Path,
    executor: str = "local",
    address: str | None = None,
    workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
    fresh: bool = False,
) -> tuple[SweepConfig, list[dict]]:
    """Run (or resume) the sweep; return its config and the results of its points.

    Each result is the point's stored record with, from this sweep file, ``cell`` (the
    index of each grid key's value), ``denoiser`` and ``overrides``; in point order, only
    the points of this configuration.
    """
    path = Path(path)
    code = code_fingerprint()
    cfg, scenario, pts = plan(path, code)
    store_path = (path.parent / cfg.store).resolve() if cfg.store else Path(out) / "points.jsonl"
    check_store(store_path, path)
    _check_writable(path, Path(out), store_path)
    check_out_dir(out, [path])  # a folder that is not losim's is refused before any work
    probe_lock(store_path)
    stored = {} if fresh else read_store(store_path)
    todo = [p for p in pts if p.point_id not in stored]
    jobs = {p.point_id: Job(str(scenario), p.sets, cfg.seeds, p.point_id, code, p.denoiser, p.overrides) for p in todo}
    n_workers = max(1, min(workers, len(todo)))
    if executor == "local" and todo:
        check_memory(n_workers, path)
    ex = LocalPool(n_workers) if executor == "local" else RayTasks(address, path)
    with ex if todo else nullcontext():
        built: dict[str, Any] = {}
        refusals: dict[int, ScenarioError] = {}
        if todo:
            for i, res in ex.imap(prepare_point, [(jobs[p.point_id],) for p in todo]):
                if isinstance(res, ScenarioError):
                    refusals[todo[i].index] = _sweep_error(res, path, scenario, cfg, todo[i])
                else:
                    built[todo[i].point_id] = res
        if refusals:
            raise refusals[min(refusals)]
        if executor == "local" and built:  # every worker runs a point at once
            need = max(estimate_run_bytes(b, cfg.seeds, False).total for b in built.values())
            check_memory(n_workers, path, need)
        fault_point("sweep:validated")
        ensure_output_dir(out, [path])  # created and marked as losim's
        with Store(store_path) as st:
            fault_point("sweep:store-opened")
            if fresh:
                st.forget({p.point_id for p in pts})
            records, _ = st.records()
            todo = [p for p in todo if p.point_id not in records]  # another sweep may have run some
            n_done = len(pts) - len(todo)
            if todo:
                for i, rec in ex.imap(run_point, [(jobs[p.point_id], built.pop(p.point_id)) for p in todo]):
                    if isinstance(rec, ScenarioError):
                        raise _sweep_error(rec, path, scenario, cfg, todo[i])
                    st.append(rec)
                    records[rec["point_id"]] = rec
                    fault_point("sweep:point-written")
                    n_done += 1
                    if progress:
                        progress(n_done, len(pts))
    results = []
    for p in pts:
        rec = records.get(p.point_id)
        if rec is not None:
            results.append({**rec, "cell": p.cell, "denoiser": p.denoiser, "overrides": list(p.overrides)})
    return cfg, results
