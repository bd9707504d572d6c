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

Before anything is written the whole sweep is checked: the file and its counts
(:mod:`sim.studies.sweep_file`), every point's scenario (schema, presets, files, denoiser,
the design's cheap checks; :mod:`sim.studies.sweep_plan`, about 1 ms a point, stopping at
the first bad one), the memory of the longest point; then, in the workers, the points
still to run are resolved, gain design included, once per distinct loop (points that
differ only in :data:`RUN_ONLY` keys share it) and their base motion checked once per
distinct motion; the resolved points are what the workers then simulate.  A sweep refused
at any of these steps exits with one line and leaves no output folder and no store.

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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from models.base.errors import ScenarioError
from sim.core.lifecycle import fault_point
from sim.core.limits import OUTPUT_BYTES, SWEEP_POINT_BYTES, check_free_space, check_run
from sim.core.outdir import check_out_dir, enclosing_output, ensure_output_dir, existing_ancestor
from sim.core.outpath import path_problem, probe_writable
from sim.core.status import DIVERGED, FINISHED, overall_status
from sim.core.trace import AXES
from sim.studies.executors import LocalPool, RayTasks, check_address, check_memory, require_ray
from sim.studies.sweep_file import MAX_POINTS, SweepConfig, load_sweep
from sim.studies.sweep_identity import canonical_json, code_fingerprint, identity_id, point_identity, summary
from sim.studies.sweep_plan import Point, plan, sweep_error
from sim.studies.sweep_store import DEFAULT_STORE, Store, check_store, probe_lock, read_store

__all__ = [
    "SweepConfig",
    "Point",
    "MAX_POINTS",
    "load_sweep",
    "plan",
    "prepare_point",
    "run_point",
    "run_sweep",
    "read_store",
]

ROW_METRICS = (
    "jitter_rms_urad",
    "exposure_jitter_rms_urad",
    "los_random_walk_urad_rts",
    "peak_urad",
    "drift_urad_per_s",
    "rate_error_rms_dps",
)
#: The scenario keys that do not enter :func:`sim.core.resolve.resolve` (the run's length,
#: seed, motion, command, metrics and outputs): points that differ only in them share one
#: resolution, gain design included.
RUN_ONLY = ("name", "description", "duration_s", "seed", "disturbance", "command", "metrics", "output")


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


def prepare_point(job: Job, design: bool = True, motion: bool = True) -> Any:
    """Resolve one point (gain design included; ``design``) and check its base motion
    (``motion``); return the :class:`sim.core.resolve.Resolved` (None without ``design``),
    or the :class:`ScenarioError` that refuses it."""
    from models.base_motion import BaseMotionStream
    from sim.core.resolve import resolve

    try:
        scn, _ = _check_identity(job)
        built = resolve(scn, job.scenario) if design else None
        if motion:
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
    ok = [m for m in mets if m["status"] in FINISHED]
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
        "status": overall_status([m["status"] for m in mets]),
        "n_seeds": job.n_seeds,
        "n_ok": len(ok),
        "diverged": [
            {k: m[k] for k in ("seed", "time_s", "reason") if k in m} for m in mets if m["status"] == DIVERGED
        ],
        "axes": axes,
        "denoiser": job.denoiser,
        "overrides": list(job.overrides),
        "identity": summary(ident),
    }


def _check_writable(sweep: Path, out: Path, store: Path) -> None:
    """Refuse up front a store that cannot be written (tried with a probe, as the output
    folder by check_out_dir), or that lies in a folder another command wrote (which that
    command replaces whole, store and all)."""
    p = existing_ancestor(store.parent)
    if not p.is_dir():
        raise ScenarioError(sweep, "store", f"{p} is not a folder")
    if (why := path_problem(store.parent) or probe_writable(p)) is not None:
        raise ScenarioError(sweep, "store", f"cannot be written: {why}")
    enc = enclosing_output(store)
    if enc is not None and enc[1].command != "sweep":
        raise ScenarioError(
            sweep, "store", f"{store} is inside {enc[0]}, written by {enc[1].describe()}, which replaces it whole"
        )
    if store.exists() and not os.access(store, os.R_OK | os.W_OK):
        raise ScenarioError(sweep, "store", f"cannot read and write {store}")


def _groups(pts: list[Point]) -> tuple[dict[str, str], dict[str, str]]:
    """Per point id, the key of its resolution (the scenario but :data:`RUN_ONLY`, and its
    MJCF; the whole scenario when a plug-in block is in the loop, which may read any key)
    and of its base motion (the disturbance, its CSV, the ticks and the control rate)."""
    rkeys, mkeys = {}, {}
    for p in pts:
        scn, files = p.identity["scenario"], p.identity["files"]
        plugin_block = any(k.startswith("blocks.") for k in p.identity["code"]["plugins"])
        part = scn if plugin_block else {k: v for k, v in scn.items() if k not in RUN_ONLY}
        rkeys[p.point_id] = canonical_json([part, files.get("gimbal.model_file")])
        csv = files.get("disturbance.base_rate.profile_csv.file")
        mkeys[p.point_id] = canonical_json([scn["disturbance"], csv, p.scenario.n_ticks, scn["control_hz"]])
    return rkeys, mkeys


def _check_point_memory(path: Path, cfg: SweepConfig, scenario: Path, pt: Point, built: Any) -> int:
    """Refuse a point whose seeds do not fit in the machine's memory (one point runs its
    seeds as one streamed batch: what grows is the random base motion of a group of seeds,
    with the run's length), naming the key of the estimate; return the estimate, bytes."""
    try:
        return check_run(built, cfg.seeds, False).variable  # WORKER_MB holds the process and a short run
    except ScenarioError as exc:
        raise sweep_error(exc, path, scenario, cfg, pt) from None


def _early_memory(path: Path, cfg: SweepConfig, scenario: Path, pts: list[Point], n_workers: int, local: bool) -> None:
    """The memory checks before any worker starts, on the longest point resolved without
    its design (what the estimate needs is there, in milliseconds)."""
    from sim.core.resolve import resolve

    if not pts:
        return
    big = max(pts, key=lambda p: (p.scenario.n_ticks * p.scenario.n_sub, -p.index))
    try:
        built = resolve(big.scenario, scenario, design=False)
    except ScenarioError as exc:
        raise sweep_error(exc, path, scenario, cfg, big) from None
    need = _check_point_memory(path, cfg, scenario, big, built)
    if local:
        check_memory(n_workers, path, need)


Progress = Callable[[str, int, int], None]


def run_sweep(
    path: Path,
    out: Path,
    executor: str = "local",
    address: str | None = None,
    workers: int = 2,
    progress: Progress | None = None,
    fresh: bool = False,
) -> tuple[SweepConfig, list[dict]]:
    """Run (or resume) the sweep; return its config and the results of its points.

    Each result is the point's stored record with, from this sweep file, ``cell`` (the
    index of each grid key's value), ``denoiser`` and ``overrides``; in point order, only
    the points of this configuration.  ``progress(stage, k, n)`` is called as the points
    are checked (``checked``), resolved (``resolved``, one per distinct loop) and run
    (``done``).
    """
    path = Path(path)
    if executor == "ray":  # before anything slow: an address that does not answer, Ray missing
        if address is not None:
            check_address(address, path)  # (before Ray's import: seconds)
        require_ray(path, local=address is None)
    code = code_fingerprint()
    tick = (lambda stage: lambda k, n: progress(stage, k, n)) if progress else (lambda stage: None)
    cfg, scenario, pts = plan(path, code, tick("checked"))
    store_path = Path(os.path.realpath(path.parent / cfg.store)) if cfg.store else Path(out) / DEFAULT_STORE
    check_store(store_path, path)
    _check_writable(path, Path(out), store_path)
    check_out_dir(out, [path], command="sweep", name=cfg.name, keep=True)  # not this sweep's: refused before any work
    probe_lock(store_path)
    stored = {} if fresh else read_store(store_path)
    todo = [p for p in pts if p.point_id not in stored]
    check_free_space(
        OUTPUT_BYTES["sweep"] + len(todo) * SWEEP_POINT_BYTES,
        store_path.parent,
        path,
        "--out",
        "the store",
        "free some space or choose another --out",
    )
    jobs = {p.point_id: Job(str(scenario), p.sets, cfg.seeds, p.point_id, code, p.denoiser, p.overrides) for p in todo}
    rkeys, mkeys = _groups(todo)
    first_r: dict[str, Point] = {}
    first_m: dict[str, Point] = {}
    for p in todo:
        first_r.setdefault(rkeys[p.point_id], p)
        first_m.setdefault(mkeys[p.point_id], p)
    prep = [p for p in todo if first_r[rkeys[p.point_id]] is p or first_m[mkeys[p.point_id]] is p]
    n_workers = max(1, min(workers, len(todo)))
    _early_memory(path, cfg, scenario, todo, n_workers, executor == "local")
    ex = LocalPool(n_workers) if executor == "local" else RayTasks(address, path)
    with ex if todo else nullcontext():
        resolved: dict[str, Any] = {}
        refusals: dict[int, ScenarioError] = {}
        if todo:
            args = [(jobs[p.point_id], first_r[rkeys[p.point_id]] is p, first_m[mkeys[p.point_id]] is p) for p in prep]
            for k, (i, res) in enumerate(ex.imap(prepare_point, args)):
                if isinstance(res, ScenarioError):
                    refusals[prep[i].index] = sweep_error(res, path, scenario, cfg, prep[i])
                elif res is not None:
                    resolved[rkeys[prep[i].point_id]] = res
                tick("resolved")(k + 1, len(prep))
        if refusals:
            raise refusals[min(refusals)]
        built = {p.point_id: resolved[rkeys[p.point_id]].replace(scenario=p.scenario) for p in todo}
        longest: dict[str, Point] = {}
        for p in todo:  # the estimate grows with the ticks; the rest is the resolution's
            q = longest.setdefault(rkeys[p.point_id], p)
            if p.scenario.n_ticks > q.scenario.n_ticks:
                longest[rkeys[p.point_id]] = p
        need = max(
            (_check_point_memory(path, cfg, scenario, p, built[p.point_id]) for p in longest.values()), default=0
        )
        if executor == "local" and todo:  # every worker runs a point at once
            check_memory(n_workers, path, need)
        fault_point("sweep:validated")
        ensure_output_dir(out, [path], name=cfg.name)  # created and marked as this sweep's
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
                        raise sweep_error(rec, path, scenario, cfg, todo[i])
                    st.append(rec)
                    records[rec["point_id"]] = rec
                    fault_point("sweep:point-written")
                    n_done += 1
                    tick("done")(n_done, len(pts))
    results = []
    for p in pts:
        rec = records.get(p.point_id)
        if rec is not None:
            results.append({**rec, "cell": p.cell, "denoiser": p.denoiser, "overrides": list(p.overrides)})
    return cfg, results
