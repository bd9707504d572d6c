"""``losim compare``: configurations in the loop on the same seeds, with paired statistics.

A configuration is a list of ``KEY=VALUE`` overrides (``--set`` values; a configs file,
:func:`load_configs`, or one per denoiser for ``--denoisers``, :func:`denoiser_configs`).
Every configuration runs on the same N seeds (common random numbers: the gyro noise and
the base motion of seed ``s`` are identical for all, ``models.rng``), as one batch each.
The PI gains are designed once (for the reference; for ``--denoisers``, for the scenario
as it is) and pinned on the Resolved (``sim.core.resolve.pin_gains``) in every
configuration but one that overrides a key of :data:`DESIGN_KEYS`, which designs its own;
each configuration's phase margin and bandwidth come from the linear model of its loop.

Per axis and metric: mean with its 95 % t-interval over the seeds, and the paired
difference to ``none`` (the first denoiser when ``none`` is absent) with its interval.
Drift, whose sign is random, is reported as its RMS over the seeds.  The tables and the
files (``compare.csv``, ``summary.json``, PNGs, recording) are ``sim.output.compare_report``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from filters.base import LTIDenoiser
from filters.spec import parse_denoiser_spec
from models.base.errors import ScenarioError
from sim.core.limits import check_run
from sim.core.resolve import Resolved, resolve, resolve_pinned
from sim.core.results import run_metrics
from sim.core.runner import SimResult, simulate
from sim.core.scenario import Scenario, load_scenario
from sim.core.scenario_checks import check_record_index
from sim.core.trace import AXES
from sim.output.recording_stream import forget_on_collect, temp_recording
from sim.studies.compare_configs import COMMON_KEYS, MAX_CONFIGS, check_count, denoiser_configs, load_configs
from sim.studies.stats import mean_ci

__all__ = [
    "CompareResult",
    "run_compare",
    "run_configs",
    "load_configs",
    "check_count",
    "designs_gains",
    "METRICS",
    "DESIGN_KEYS",
    "MAX_CONFIGS",
    "COMMON_KEYS",
]

#: Metrics with mean and CI (and paired difference); drift is summarised by its RMS.
METRICS = (
    "jitter_rms_urad",
    "los_random_walk_urad_rts",
    "peak_urad",
    "exposure_jitter_rms_urad",
    "rate_error_rms_dps",
)


#: A configuration that overrides a key under one of these designs its own gains; any
#: other configuration runs with the gains designed for the reference, pinned.
DESIGN_KEYS = ("controller", "gyro", "motor", "gimbal", "control_hz", "blocks")


def designs_gains(overrides: list[str]) -> bool:
    """Whether ``overrides`` (``KEY=VALUE``) touch a key the gain design depends on."""
    return any(o.split("=", 1)[0].strip().split(".")[0] in DESIGN_KEYS for o in overrides)


@dataclass
class ConfigRun:
    """One configuration's batch: its build, result (streamed: metrics, LOS-error PSD, no
    arrays), per-seed metrics, loop figures, its overrides and whether its gains were
    designed or pinned to the reference's."""

    name: str
    built: Resolved
    result: SimResult
    metrics: list[dict]
    loop: dict[str, dict] = field(default_factory=dict)
    overrides: list[str] = field(default_factory=list)
    gains: str = "pinned"


@dataclass
class CompareResult:
    """All configurations of a comparison and the summary statistics."""

    scenario: Scenario
    seeds: list[int]
    runs: dict[str, ConfigRun]
    reference: str
    summary: dict
    #: The recording of ``output.record_seed_index`` of every configuration side by side (a
    #: temporary file, deleted with this object; None: not recorded).
    recording: Path | None = None

    def values(self, den: str, axis: str, metric: str) -> np.ndarray:
        """Per-seed values of one metric (NaN for a diverged seed)."""
        return np.array([m["axes"][axis].get(metric, np.nan) for m in self.runs[den].metrics], float)


def _loop_figures(run: Resolved, seeds: list[int]) -> dict[str, dict]:
    """Phase margin, gain margin, bandwidth and crossover per axis: from the linear model
    with the denoiser's transfer function (LTI denoisers), or with its describing function
    identified by sine sweeps in the simulator (``sim.studies.identify``, non-LTI ones)."""
    out = {}
    den = run.new_denoiser()
    ident = None
    if not isinstance(den, LTIDenoiser):
        from sim.studies.identify import identify_denoiser

        ident = identify_denoiser(run, seeds[:2])
    for axis in AXES:
        rep = run.reports[axis]
        if ident is None:
            fig = {
                "phase_margin_deg": rep.phase_margin_deg,
                "gain_margin_db": rep.gain_margin_db,
                "bandwidth_hz": rep.bandwidth_hz,
                "crossover_hz": rep.crossover_hz,
                "source": "linear model",
            }
        else:
            fig = {k: ident[axis][k] for k in ("phase_margin_deg", "gain_margin_db", "bandwidth_hz", "crossover_hz")}
            fig["source"] = "identified by sine sweeps in the simulator"
        fig["latency_s"] = float(getattr(den, "latency_s", 0.0))
        out[axis] = fig
    return out


def run_compare(
    path: Path,
    denoisers: list[str],
    n_seeds: int,
    sets: list[str] | None = None,
    progress=None,
    full_record: bool = True,
    executor: str = "local",
    address: str | None = None,
    per_task: int | None = None,
) -> CompareResult:
    """The ``--denoisers`` shorthand: one configuration per denoiser, the reference ``none``
    (the first when absent), every one with the gains designed for the scenario as it is
    (its own denoiser), pinned."""
    configs = denoiser_configs(denoisers)
    ref = "none" if "none" in configs else next(iter(configs))
    return run_configs(
        path,
        configs,
        n_seeds,
        sets,
        progress,
        full_record,
        reference=ref,
        design_from=[],
        executor=executor,
        address=address,
        per_task=per_task,
    )


def run_configs(
    path: Path,
    configs: dict[str, list[str]],
    n_seeds: int,
    sets: list[str] | None = None,
    progress=None,
    full_record: bool = True,
    *,
    reference: str | None = None,
    design_from: list[str] | None = None,
    configs_file: Path | None = None,
    executor: str = "local",
    address: str | None = None,
    per_task: int | None = None,
) -> CompareResult:
    """Run every configuration (``--set`` overrides on top of ``sets``) on the same
    ``n_seeds`` seeds and summarise.

    The gains are designed once, for the scenario with the overrides ``design_from``
    (default: the reference's, which is the first configuration unless ``reference``), and
    pinned (``sim.core.resolve.pin_gains``) in every configuration but one that overrides a
    key of :data:`DESIGN_KEYS`, which is designed anew.  Everything is resolved before the
    first run; an error in a configuration names ``configs_file`` (when given) and it.
    ``progress(name, k, n)`` is called while each batch runs.

    ``executor``: ``local`` runs each configuration as one batch in this process; ``ray``
    spreads the seeds over a Ray cluster (``address``, or a local one) in batches
    (:mod:`sim.studies.compare_batches`; ``per_task`` seeds per task, default from the
    cluster's CPUs), with the same numbers.
    """
    sets = list(sets or [])
    if executor == "ray":
        from sim.studies.executors import check_address, require_ray

        if address is not None:
            check_address(address, path)  # (before Ray's import: seconds)
        require_ray(path, local=address is None)
    scn0 = load_scenario(path, sets)
    check_record_index(scn0, n_seeds, path)
    ref = reference if reference is not None else next(iter(configs))
    design_from = configs[ref] if design_from is None else design_from

    def named(name: str, fn, own: bool = False):
        """``fn()``; its refusal names the configuration (in the configs file; with
        ``--denoisers``, in the scenario when it is the configuration's ``own`` doing)."""
        try:
            return fn()
        except ScenarioError as exc:
            if configs_file is None and not own:
                raise
            where = configs_file if configs_file is not None else exc.file
            raise ScenarioError(where, f"{name}: {exc.key}" if exc.key else name, exc.message) from None

    scns = {name: named(name, lambda over=over: load_scenario(path, sets + over)) for name, over in configs.items()}
    design_scn = named(ref, lambda: load_scenario(path, sets + design_from))
    pinned = {n for n, o in configs.items() if o != design_from and not designs_gains(o)}
    _refuse_duplicates(scns, design_scn, pinned, path, configs_file)
    # refuse what cannot fit before any design (the design-free resolution has what the
    # estimate needs), and again once resolved
    check_run(named(ref, lambda: resolve(design_scn, path, design=False)), n_seeds * len(configs), full_record)
    base = named(ref, lambda: resolve(load_scenario(path, sets + design_from), path))
    seeds = [scn0.seed + i for i in range(n_seeds)]
    builds: dict[str, tuple[Resolved, str]] = {}
    for name, over in configs.items():
        if over == design_from:  # the design's own scenario
            builds[name] = (base, "designed")
            continue
        scn = scns[name]
        if designs_gains(over):
            builds[name] = (named(name, lambda scn=scn: resolve(scn, path), own=True), "designed")
        else:
            builds[name] = (named(name, lambda scn=scn: resolve_pinned(scn, path, base), own=True), "pinned")
    # the batches stream (metrics and PSD only): refuse up front what one group cannot fit
    check_run(base, n_seeds, False)
    runs: dict[str, ConfigRun] = {}
    rec_i = scn0.output.record_seed_index if full_record and scn0.output.recording else None
    writer = temp_recording(scn0, len(builds)) if rec_i is not None else None
    try:
        if executor == "ray":
            from sim.studies.compare_batches import simulate_batched
            from sim.studies.executors import RayTasks

            with RayTasks(address, path) as ex:
                done = simulate_batched(ex, {k: b for k, (b, _) in builds.items()}, seeds, progress, per_task)
        for name, (built, how) in builds.items():
            n_ticks = built.scenario.n_ticks
            if executor == "ray":
                res = done[name]
                if writer is not None:  # the recorded seed again, here (a seed's run is the same in any batch)
                    simulate(built, [seeds[rec_i]], keep=False, record=(0, writer.sink(name, n_ticks)))
            else:
                cb = (lambda k, n, _n=name: progress(_n, k, n)) if progress else None
                rec = (rec_i, writer.sink(name, n_ticks)) if writer is not None else None
                res = simulate(built, seeds, keep=False, psd=True, record=rec, progress=cb)
            loop = _loop_figures(built, seeds)
            runs[name] = ConfigRun(name, built, res, run_metrics(res), loop, list(configs[name]), how)
        recording = writer.close() if writer is not None else None
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    cr = CompareResult(scn0, seeds, runs, ref, {}, recording)
    forget_on_collect(cr, recording)
    cr.summary = summarise(cr)
    return cr


def _refuse_duplicates(
    scns: dict[str, Scenario], design: Scenario, pinned: set[str], path: Path, configs_file: Path | None
) -> None:
    """Two configurations that are the same simulation are refused: the same validated
    scenario (presets merged, denoiser parameters completed: ``sim.studies.sweep_identity``)
    with gains designed for the same scenario (its own, or ``design``'s for those ``pinned``)."""
    from sim.studies.sweep_identity import identity_id, point_identity

    def ident(scn: Scenario) -> str:
        return identity_id(point_identity(scn, path, 1, {}))

    gains_of = ident(design)
    seen: dict[str, str] = {}
    for name, scn in scns.items():
        own = ident(scn)
        key = own + (gains_of if name in pinned else own)
        if (first := seen.setdefault(key, name)) != name:
            where = configs_file if configs_file is not None else path
            opt = name if configs_file is not None else "--denoisers"
            raise ScenarioError(
                where,
                opt,
                f"the configuration {name} is the same simulation as {first}: the same scenario once validated "
                "(presets merged, parameters completed from their defaults) with gains designed for the same scenario",
            )


def summarise(cr: CompareResult) -> dict:
    """Means, CIs, paired differences to the reference, drift RMS, loop figures and warnings
    (``sim.core.loop_checks``), the confidence of the predictions."""
    from sim.core.loop_checks import loop_warnings

    out: dict = {"scenario": cr.scenario.name, "seeds": cr.seeds, "reference": cr.reference, "configs": {}}
    for den, run in cr.runs.items():
        d: dict = {
            "overrides": run.overrides,
            "denoiser": run.built.scenario.denoiser.name,
            "gains": run.gains,
            "pi": {a: {"kp": lp.kp, "ki": lp.ki} for a, lp in run.built.loops.items()},
            "status": {m["seed"]: m["status"] for m in run.metrics},
            "loop_warnings": loop_warnings(run.built.loops, run.built.reports),
            "axes": {},
        }
        for axis in AXES:
            ax: dict = {}
            for met in METRICS:
                v = cr.values(den, axis, met)
                r = cr.values(cr.reference, axis, met)
                ok = np.isfinite(v)
                mean, half = mean_ci(v[ok]) if ok.sum() else (np.nan, np.nan)
                diff = v - r
                okd = np.isfinite(diff)
                dm, dh = mean_ci(diff[okd]) if okd.sum() else (np.nan, np.nan)
                ax[met] = {
                    "mean": float(mean),
                    "ci95": float(half),
                    "diff_to_ref": float(dm),
                    "diff_ci95": float(dh),
                    "n": int(ok.sum()),
                }
                pred = run.metrics[0]["axes"][axis].get("predicted", {}).get(met) if run.metrics else None
                if pred is not None:
                    from sim.studies.analyze import prediction_flags

                    pf = prediction_flags(v, float(pred))
                    ax[met]["predicted"] = pf["predicted"]
                    ax[met]["predicted_rel_diff"] = pf["rel_diff"]
                    ax[met]["prediction_flag"] = pf["flag"]
            dr = cr.values(den, axis, "drift_urad_per_s")
            drf = dr[np.isfinite(dr)]
            ax["drift_rms_urad_per_s"] = float(math.sqrt(np.mean(drf**2))) if drf.size else float("nan")
            dd = dr - cr.values(cr.reference, axis, "drift_urad_per_s")
            ddf = dd[np.isfinite(dd)]
            m, h = mean_ci(ddf) if ddf.size else (np.nan, np.nan)
            ax["drift_diff_to_ref"] = {"mean": float(m), "ci95": float(h)}
            ax["loop"] = run.loop[axis]
            low = run.metrics[0].get("predicted_confidence", {}).get(axis) if run.metrics else None
            if low:
                ax["predicted_confidence"] = low
            d["axes"][axis] = ax
        out["configs"][den] = d
    return out


def check_denoisers(denoisers: list[str], file: Path) -> None:
    """Refuse a malformed spec, an unknown denoiser name (one line, with the known ones) or a
    broken plug-in before any run."""
    from filters.registry import denoiser_class

    for spec in denoisers:
        try:
            denoiser_class(parse_denoiser_spec(spec)[0])
        except ValueError as exc:  # SpecError, DenoiserSpecError
            raise ScenarioError(file, "--denoisers", str(exc)) from None
