"""Per-run metrics as JSON-ready dictionaries, and the JSON writer of the output files.

:func:`settle` decides, once per result, each run's outcome from its trace (a run whose
metrics overflow or are not finite becomes diverged, with its reason) and computes the
metrics; :func:`run_metrics` is ``metrics.json``'s runs (each run's status from
:mod:`sim.core.status`), with the linear model's predictions and their confidence
(:func:`predictions_or_reason`); :func:`write_json` writes a document.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

# Metrics whose predictions controllers.predict supplies (drift_rms_urad_per_s is the RMS over
# seeds of drift_urad_per_s, whose expected value is zero).
from controllers.predict import METRICS as GENERAL_KEYS
from sim.core.loop_checks import linear_model_stable, low_confidence_reasons, unstable_reason
from sim.core.runner import SimResult
from sim.core.status import run_status
from sim.core.trace import AXES

__all__ = ["run_metrics", "settle", "write_json", "predictions", "predictions_with_confidence", "predictions_or_reason"]


def _clean(x):
    """JSON-safe floats (non-finite -> None) rounded to 12 significant digits."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return float(f"{x:.12g}") if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def predictions(res: SimResult) -> dict[str, dict[str, float]]:
    """Linear-model predictions per axis, where the model applies (:func:`predictions_with_confidence`)."""
    return predictions_with_confidence(res)[0]


def predictions_with_confidence(res: SimResult) -> tuple[dict[str, dict[str, float]], dict[str, list[str]]]:
    """Linear-model predictions per axis, where the model applies, and per axis the reasons
    for low confidence in them (``sim.core.loop_checks.low_confidence_reasons``; empty: normal).

    An axis whose linear loop is not asymptotically stable gets no predictions at all (a
    linear model that is not stable predicts nothing).

    Every metric but the peak from the general model (:func:`_general_predictions`,
    ``controllers.predict``), where it applies; and, with precedence for its keys, the
    closed forms of the rate-noise issue: the rate-noise ratio ``eps_V^2 / sigma^2`` and
    the rate error RMS from white gyro noise, when the scenario's gyro noise is white (IEEE terms with
    only the noise density; held or not), there is no gyro bandwidth filter, and no base
    motion or command adds to the rate error.
    """
    out, conf, _why = predictions_or_reason(res)
    return out, conf


def predictions_or_reason(res: SimResult) -> tuple[dict[str, dict[str, float]], dict[str, list[str]], str]:
    """:func:`predictions_with_confidence` and why the predictions are unavailable ("" when
    they are not): a prediction never loses the run's result, so any failure of the linear
    model after the run (a python-control error such as "algebraic loop detected", a
    singular system, an overflow, a non-finite jitter) leaves no predictions and its reason,
    which ``metrics.json`` records as ``prediction_unavailable``."""
    b = res.built
    out: dict[str, dict[str, float]] = {a: {} for a in AXES}
    try:
        with np.errstate(all="ignore"):
            general = _general_predictions(res, out)
            _closed_forms(res, out)
            conf = _confidence(b, general)
    except Exception as exc:  # noqa: BLE001 - any failure: the run's own result is kept
        why = " ".join(str(exc).split())[:200]
        return {a: {} for a in AXES}, {}, f"{type(exc).__name__}: {why}" if why else type(exc).__name__
    bad = [a for a in AXES if "jitter_rms_urad" in out[a] and not math.isfinite(out[a]["jitter_rms_urad"])]
    for axis in AXES:
        if not linear_model_stable(b.loops[axis], b.reports[axis]) or axis in bad:
            out[axis].clear()
            conf[axis] = []
    why = f"the linear model's figures are not finite on {', '.join(bad)} (they overflow float64)" if bad else ""
    return out, conf, why


def _confidence(b, general) -> dict[str, list[str]]:
    eqv = {
        a: (general.axes[a].coulomb_equiv_viscous if general is not None and a in general.axes else 0.0) for a in AXES
    }
    return {a: low_confidence_reasons(b.loops[a], b.reports[a], eqv[a]) for a in AXES}


def _closed_forms(res: SimResult, out: dict[str, dict[str, float]]) -> None:
    """The closed forms of the rate-noise issue (:func:`predictions_with_confidence`), into ``out``."""
    b = res.built
    scn = b.scenario
    g = b.gyro
    noise = g.noise
    white = (
        noise is not None
        and getattr(noise, "model", "") == "ieee"
        and noise.bias_instability_dph == 0
        and noise.rate_random_walk_dph_rth == 0
        and g.bandwidth_hz is None
        and g.quantization_dps == 0
    )
    if not white:
        return
    quiet = not scn.command.steps and not scn.command.sines and _no_base(scn)
    for a in AXES:  # the closed forms below take precedence for the keys they set
        for k in ("rate_noise_ratio", "gyro_noise_var_dps2") + (
            ("rate_error_var_dps2", "rate_error_rms_dps") if quiet else ()
        ):
            out[a].pop(k, None)
    nd = noise.noise_density_dps_rthz
    gyro_hz = g.output_hz or scn.control_hz
    for axis, loop in b.loops.items():
        if g.white_hold_s:
            # Simulink-style held white noise: variance ND^2 / (2 h), held h seconds
            hold = int(round(g.white_hold_s * scn.control_hz))
            var = nd**2 / (2 * g.white_hold_s)
        else:
            # white at the gyro output, density ND up to its Nyquist (variance
            # ND^2 gyro_hz / 2, models.gyro_signal.gyro_error), held for
            # control_hz / gyro_hz ticks when the gyro is slower
            hold = max(1, int(round(scn.control_hz / gyro_hz)))
            var = nd**2 * gyro_hz / 2
        ratio = loop.noise_gain_held(hold) if hold > 1 else loop.noise_gain_white()
        if not math.isfinite(ratio):
            continue  # an unstable loop's (never shown: it predicts nothing), not a figure
        out[axis]["rate_noise_ratio"] = ratio
        out[axis]["gyro_noise_var_dps2"] = var
        if quiet:
            out[axis]["rate_error_var_dps2"] = ratio * var
            out[axis]["rate_error_rms_dps"] = math.sqrt(ratio * var)


def _general_predictions(res: SimResult, out: dict[str, dict[str, float]]):
    """The general linear-model predictions (``controllers.predict``): every metric but the
    peak, from the scenario's gyro noise PSD and base-motion PSD, for an LTI (or no)
    denoiser and no rate command; Coulomb friction linearised.  The run's own length
    (the ticks done) sets the drift and the run-mean removals."""
    from dataclasses import replace

    from controllers.predict import predict_built

    b = res.built
    scn = b.scenario
    n_done = res.n_done or scn.n_ticks
    if n_done / scn.control_hz <= scn.metrics.warmup_s + scn.metrics.window_s:
        return None
    if n_done != scn.n_ticks:
        b = replace(b, scenario=scn.model_copy(update={"duration_s": n_done / scn.control_hz}))
    pred = predict_built(b)  # a failure is predictions_or_reason's to record
    if not pred.applies:
        return None
    for axis, ap in pred.axes.items():
        jit = ap.metrics.get("jitter_rms_urad")
        if jit is not None and not math.isfinite(jit):
            out[axis]["jitter_rms_urad"] = float(jit)  # an overflow: predictions_or_reason says so
            continue
        for k in GENERAL_KEYS:
            v = ap.metrics.get(k)
            if v is not None and math.isfinite(v):
                out[axis][k] = float(v)
    return pred


def _no_base(scn) -> bool:
    d = scn.disturbance
    return not (d.base_rate.sines or d.base_rate.random or d.base_rate.profile_csv) and not (
        d.linear_vibration.sines or d.linear_vibration.random
    )


def settle(res: SimResult) -> dict[str, np.ndarray] | None:
    """The per-axis metric arrays of the runs of ``res`` (``sim.core.metrics.axis_metrics``,
    ``(runs, 2)`` each; ``None`` when the run is too short for the warm-up and a window).

    The runner accumulated them while the runs went (``sim.core.metrics_stream``) and
    settled the runs' outcome there: a run that finished but whose metrics are not finite
    ended diverged (``sim.core.runner``), so ``res.status`` is final and every reader agrees
    (the metrics, the recording, the plots, ``sim.api.Run.status``)."""
    return res.metrics


def run_metrics(res: SimResult, predict: bool = True) -> list[dict]:
    """metrics.json content for every run of ``res`` (status, per-axis metrics; with
    ``predict=False`` without the linear model's predictions, which a sweep does not use).

    The metrics were accumulated while the run went (``SimResult.metrics``,
    ``sim.core.metrics_stream``); a run whose metrics overflowed float64 was ended there
    (``sim.core.runner``)."""
    met = settle(res)
    pred, conf, unavailable = predictions_or_reason(res) if predict else ({axis: {} for axis in AXES}, {}, "")
    out = []
    unstable = unstable_reason(res.built.loops, res.built.reports)  # allowed: controller.allow_unstable
    for i, seed in enumerate(res.seeds):
        status = run_status(res, i, unstable)
        axes = {}
        for a, axis in enumerate(AXES):
            d = {k: float(v[i, a]) for k, v in met.items()} if met is not None and res.status[i] < 0 else {}
            if d and not math.isfinite(d["rate_noise_ratio"]) and d["gyro_noise_var_dps2"] == 0:
                del d["rate_noise_ratio"]  # eps_V^2 / sigma^2 is not defined without gyro noise
            if pred[axis]:
                d["predicted"] = dict(pred[axis])
            axes[axis] = d
        run = {"seed": seed, **status, "axes": axes}
        if unavailable:
            run["prediction_unavailable"] = unavailable
        low = {a: conf[a] for a in AXES if conf.get(a) and pred[a]}
        if low:  # beside the axes: their keys are the metrics (and "predicted")
            run["predicted_confidence"] = {a: {"level": "low", "reasons": r} for a, r in low.items()}
        out.append(run)
    return out


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` as indented JSON (non-finite floats as null)."""
    path.write_text(json.dumps(_clean(data), indent=2, sort_keys=False) + "\n")
