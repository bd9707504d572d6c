"""``losim compare``: denoisers in the loop on the same seeds, with paired statistics.

Every denoiser runs on the same N seeds (common random numbers: the gyro noise and the
base motion of seed ``s`` are identical for all denoisers, ``models.rng``), as one batch
per denoiser.  The PI gains are the scenario's (designed once, for the scenario's own
denoiser) and pinned for every denoiser, so that a difference in LOS error is the
denoiser's alone; each denoiser's phase margin and bandwidth come from the linear model
with its transfer function in the loop.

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
from filters.spec import parse_denoiser_spec, spec_overrides
from models.base.errors import ScenarioError
from sim.core.resolve import Resolved, resolve
from sim.core.results import run_metrics
from sim.core.runner import SimResult, simulate
from sim.core.scenario import Scenario, load_scenario
from sim.core.trace import AXES
from sim.studies.stats import mean_ci

__all__ = ["CompareResult", "run_compare", "METRICS", "pinned_gains"]

#: Metrics with mean and CI (and paired difference); drift is summarised by its RMS.
METRICS = (
    "jitter_rms_urad",
    "los_random_walk_urad_rts",
    "peak_urad",
    "exposure_jitter_rms_urad",
    "rate_error_rms_dps",
)


def pinned_gains(built: Resolved) -> list[str]:
    """``--set`` overrides that pin the PI gains of ``built`` (design once, apply to all)."""
    g = ", ".join(f"{a}: {{kp: {lp.kp!r}, ki: {lp.ki!r}}}" for a, lp in built.loops.items())
    return ["controller.closed_loop=null", f"controller.gains={{{g}}}"]


@dataclass
class DenoiserRun:
    """One denoiser's batch: its build, raw result, per-seed metrics and loop figures."""

    name: str
    built: Resolved
    result: SimResult
    metrics: list[dict]
    loop: dict[str, dict] = field(default_factory=dict)


@dataclass
class CompareResult:
    """All denoisers of a comparison and the summary statistics."""

    scenario: Scenario
    seeds: list[int]
    runs: dict[str, DenoiserRun]
    reference: str
    summary: dict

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
) -> CompareResult:
    """Run every denoiser on the same ``n_seeds`` seeds and summarise.

    ``progress(name, k, n)`` is called while each batch runs.
    """
    sets = list(sets or [])
    scn0 = load_scenario(path, sets)
    base = resolve(scn0, path)
    pins = pinned_gains(base)
    seeds = [scn0.seed + i for i in range(n_seeds)]
    runs: dict[str, DenoiserRun] = {}
    for spec in denoisers:
        name, params = parse_denoiser_spec(spec)
        psets = spec_overrides(params)
        key = spec
        scn = load_scenario(path, sets + pins + [f"denoiser.name={name}", "denoiser.params={}"] + psets)
        built = resolve(scn, path)
        cb = (lambda k, n, _n=key: progress(_n, k, n)) if progress else None
        res = simulate(built, seeds, full_record=full_record, progress=cb)
        runs[key] = DenoiserRun(key, built, res, run_metrics(res), _loop_figures(built, seeds))
    ref = "none" if "none" in runs else next(iter(runs))
    cr = CompareResult(scn0, seeds, runs, ref, {})
    cr.summary = summarise(cr)
    return cr


def summarise(cr: CompareResult) -> dict:
    """Means, CIs, paired differences to the reference, drift RMS, loop figures."""
    out: dict = {"scenario": cr.scenario.name, "seeds": cr.seeds, "reference": cr.reference, "denoisers": {}}
    for den, run in cr.runs.items():
        d: dict = {"status": {m["seed"]: m["status"] for m in run.metrics}, "axes": {}}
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
            d["axes"][axis] = ax
        out["denoisers"][den] = d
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
