"""Predicted LOS metrics from the linear loop: the seed's eq. 4-13 done right.

The seed (§2) writes the output variance as ``integral |G(j w)|^2 phi(w) dw`` with a
continuous ``G`` and white noise.  Here every piece is the sampled one that the simulator
runs (``controllers.linear_loop.loop_system``): the input spectra are those of the
sequences the loop sees at its ticks, the transfer functions are the exact ZOH/latency
closed loop at the ticks, and every metric of ``sim.core.metrics`` is a linear functional of
the LOS angle whose expected square is ``integral S(f) W(f) df`` with the metric's own
weighting ``W``.

By role:

* ``controllers.predict_spectra``: the spectra of the inputs (the gyro error at the ticks,
  :func:`~controllers.predict_spectra.gyro_noise_psd`; the base motion,
  :func:`~controllers.predict_spectra.base_psd`) and the frequency grid;
* ``controllers.predict_weights``: the metric weightings (jitter, exposure, random walk,
  drift, the start-up calibration) and :class:`~controllers.predict_weights.MetricSetup`;
* ``controllers.predict_eval``: one axis's frequency responses and metric integrals, and
  the describing function of the Coulomb friction;
* this module: the results (:class:`Prediction`), :func:`predict` and
  :func:`predict_built`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from controllers.isolation import base_couplings
from controllers.linear_loop import BaseCouplingData, loop_system
from controllers.predict_eval import (
    AxisEval,
    axis_inputs,
    axis_total,
    friction_residual_psd,
    rel_rate_rms,
    rel_rate_rms_quick,
    trap,
)
from controllers.predict_spectra import base_psd, freq_grid, gyro_noise_psd
from controllers.predict_weights import MetricSetup
from models.disturbance import DisturbanceConfig
from models.gyro import GyroConfig, resolve_gyro

__all__ = [
    "METRICS",
    "SOURCES",
    "AxisPrediction",
    "Prediction",
    "predict",
    "predict_built",
]

#: Sources of the jitter budget, in table order.
SOURCES = (
    "gyro_white",
    "gyro_ar",
    "bias_instability",
    "rate_random_walk",
    "quantization",
    "base_rate",
    "base_sines",
    "linear_vibration",
    "friction",
)
#: Metrics predicted, in ``sim.core.metrics`` units; ``drift_rms_urad_per_s`` is the RMS over
#: seeds of ``drift_urad_per_s`` (whose mean is zero).
METRICS = (
    "jitter_rms_urad",
    "exposure_jitter_rms_urad",
    "los_random_walk_urad_rts",
    "drift_rms_urad_per_s",
    "rate_error_rms_dps",
    "rate_error_var_dps2",
    "gyro_noise_var_dps2",
    "rate_noise_ratio",
)


@dataclass
class AxisPrediction:
    """Prediction for one axis.

    ``metrics``: the totals (``sim.core.metrics`` names and units, :data:`METRICS`).
    ``budget``: per source, the *variance* contributions of the jitter, exposure jitter,
    random walk and rate error (µrad², µrad²/s, (deg/s)²); the totals are their sums.
    ``cum_f_hz``, ``cum_jitter_urad2``, ``cum_exposure_urad2``: cumulative weighted PSD of
    the LOS error (all sources), ending at the squared totals.
    """

    metrics: dict[str, float]
    budget: dict[str, dict[str, float]]
    cum_f_hz: np.ndarray
    cum_jitter_urad2: np.ndarray
    cum_exposure_urad2: np.ndarray
    coulomb_equiv_viscous: float = 0.0
    rel_rate_rms_dps: float = float("nan")
    notes: list[str] = field(default_factory=list)


@dataclass
class Prediction:
    """Predictions of both axes, or why the model does not apply (``applies`` false)."""

    applies: bool
    reasons: list[str]
    axes: dict[str, AxisPrediction]
    approximate: list[str] = field(default_factory=list)


def _inapplicable(cfg_denoiser_lti: bool, scn, loops: dict | None = None) -> list[str]:
    why = []
    if not cfg_denoiser_lti:
        why.append(f"denoiser '{scn.denoiser.name}' is not LTI")
    if scn.command.steps or scn.command.sines:
        why.append("a rate command is given (the prediction is for stabilisation, command 0)")
    if scn.disturbance.base_rate.profile_csv is not None:
        why.append("a base-rate CSV profile is not a stationary spectrum")
    if scn.gimbal.model_file:
        why.append("a user MJCF model is not described by the scenario's plant data")
    return why


def predict_built(built, *, grid: np.ndarray | None = None, with_friction: bool = True) -> Prediction:
    """Predictions for a built scenario (``sim.core.resolve.Resolved``)."""
    from filters.base import LTIDenoiser

    scn = built.scenario
    lti = isinstance(built.new_denoiser(), LTIDenoiser)
    why = _inapplicable(lti, scn, built.loops)
    if why:
        return Prediction(False, why, {})
    setup = MetricSetup(
        scn.control_hz,
        scn.physics_hz,
        scn.metrics.warmup_s,
        scn.metrics.window_s,
        scn.metrics.exposure_s,
        scn.duration_s,
    )
    couplings = base_couplings(scn.gimbal, built.motors, scn.physics_hz)
    return predict(built.loops, couplings, built.gyro, scn.disturbance, setup, grid=grid, with_friction=with_friction)


def predict(
    loops: dict,
    couplings: dict[str, BaseCouplingData],
    gyro: GyroConfig,
    dist: DisturbanceConfig,
    setup: MetricSetup,
    *,
    grid: np.ndarray | None = None,
    with_friction: bool = True,
) -> Prediction:
    """Predict every metric of ``sim.core.metrics`` (but the peak) for each axis.

    Parameters
    ----------
    loops
        ``{axis: AxisLoop}`` (``sim.core.resolve.Resolved.loops``), with an LTI denoiser or none.
    couplings
        ``controllers.isolation.base_couplings``.
    gyro, dist
        The resolved gyro section and the scenario's disturbance section.
    setup
        Rates, metric windows and run length.
    grid
        Frequency grid (default :func:`freq_grid`).
    with_friction
        Linearise the Coulomb friction of the plant data (else ignore it).
    """
    cfg = resolve_gyro(gyro)
    f = freq_grid(setup.control_hz) if grid is None else np.asarray(grid, float)
    gyro_s = gyro_noise_psd(cfg, setup.physics_hz, setup.control_hz, f)
    base = base_psd(dist, setup.control_hz, f)
    fo = float(cfg.output_hz or setup.control_hz)
    n_cal = max(1, round(cfg.startup_calibration_s * fo)) if cfg.startup_calibration_s > 0 else 0
    calibrated = n_cal > 0
    src = axis_inputs(f, gyro_s, base)
    approx = []
    if "quantization" in gyro_s:
        approx.append("quantisation taken as additive white noise of variance q^2/12")
    has_rrw = "rate_random_walk" in gyro_s
    axes_out: dict[str, AxisPrediction] = {}
    for axis, loop in loops.items():
        cp = couplings[axis]
        notes: list[str] = []
        plant0 = replace(loop.plant, coulomb_nm=0.0)
        ev = AxisEval(loop_system(loop, cp, plant0), f, setup, n_cal, fo)
        per, slope, cum_j, cum_e = axis_total(ev, src, base.lines, calibrated)
        b_eq = 0.0
        sig = rel_rate_rms(ev, src, base.lines)
        fcn = loop.plant.coulomb_nm
        if with_friction and fcn > 0:
            # fixed point sigma -> b_eq -> sigma on a coarse grid (the relative rate is
            # mostly the base rate itself, so it converges in a few steps)
            fq = f[::8]
            src_q = {k: [(ch, s_[::8]) for ch, s_ in v] for k, v in src.items()}
            for _ in range(12):
                b_new = fcn * math.sqrt(2 / math.pi) / max(sig, 1e-12)
                plant_l = replace(plant0, viscous_nms_per_rad=loop.plant.viscous_nms_per_rad + b_new)
                sig = rel_rate_rms_quick(loop_system(loop, cp, plant_l), fq, src_q, base.lines)
                conv = abs(b_new - b_eq) <= 1e-3 * b_new
                b_eq = b_new
                if conv:
                    break
            plant_l = replace(plant0, viscous_nms_per_rad=loop.plant.viscous_nms_per_rad + b_eq)
            ev_l = AxisEval(loop_system(loop, cp, plant_l), f, setup, n_cal, fo)
            per_l, slope, cum_j, cum_e = axis_total(ev_l, src, base.lines, calibrated)
            s_res = friction_residual_psd(loop, cp, plant_l, src, setup.control_hz, fcn, f)
            res = ev_l.variances([("tau", s_res)], False)
            cum_j = cum_j + res.pop("_cum_j")
            cum_e = cum_e + res.pop("_cum_e")
            fr = {k: res[k] + sum(per_l[s][k] - per[s][k] for s in per) for k in res}
            per = {**per, "friction": fr}
            # the other sources keep their friction-free shares; friction carries the change
            notes.append(
                f"Coulomb friction {fcn:g} N·m linearised: equivalent viscous {b_eq:.4g} N·m·s/rad "
                f"(relative rate RMS {math.degrees(sig):.3g} deg/s) plus its residual torque"
            )
            ev = ev_l
        tot = {k: sum(v[k] for v in per.values()) for k in ("jit", "exp", "rw", "rate_ms", "rate_var", "drift2")}
        rand_drift2 = tot["drift2"] - per.get("base_sines", {}).get("drift2", 0.0)
        drift_rms = math.sqrt(max(rand_drift2, 0.0) + slope**2)
        sig2 = sum(trap(s * (1 - np.abs(ev.a_mean) ** 2), f) for s in gyro_s.values())
        metrics = {
            "jitter_rms_urad": 1e6 * math.sqrt(tot["jit"]),
            "exposure_jitter_rms_urad": 1e6 * math.sqrt(tot["exp"]),
            "los_random_walk_urad_rts": 1e6 * math.sqrt(tot["rw"]),
            "drift_rms_urad_per_s": 1e6 * drift_rms,
            "rate_error_rms_dps": math.degrees(math.sqrt(tot["rate_ms"])),
            "rate_error_var_dps2": math.degrees(1.0) ** 2 * tot["rate_var"],
            "gyro_noise_var_dps2": math.degrees(1.0) ** 2 * sig2,
        }
        metrics["rate_noise_ratio"] = (
            metrics["rate_error_var_dps2"] / metrics["gyro_noise_var_dps2"] if sig2 > 0 else float("nan")
        )
        if has_rrw:
            for k in (
                "drift_rms_urad_per_s",
                "rate_error_rms_dps",
                "rate_error_var_dps2",
                "gyro_noise_var_dps2",
                "rate_noise_ratio",
            ):
                metrics[k] = float("nan")
            notes.append("rate random walk: the rate error and drift grow with the run (not predicted)")
        budget = {
            name: {
                "jitter_urad2": 1e12 * v["jit"],
                "exposure_jitter_urad2": 1e12 * v["exp"],
                "los_random_walk_urad2_per_s": 1e12 * v["rw"],
                "rate_error_dps2": math.degrees(1.0) ** 2 * v["rate_ms"],
            }
            for name, v in per.items()
        }
        axes_out[axis] = AxisPrediction(
            metrics=metrics,
            budget=budget,
            cum_f_hz=f,
            cum_jitter_urad2=1e12 * _cumtrap(cum_j, f),
            cum_exposure_urad2=1e12 * _cumtrap(cum_e, f),
            coulomb_equiv_viscous=b_eq,
            rel_rate_rms_dps=math.degrees(sig),
            notes=notes,
        )
    if any(lp.plant.coulomb_nm > 0 for lp in loops.values()) and with_friction:
        approx.append("Coulomb friction linearised (random-input describing function); stick-slip not modelled")
    return Prediction(True, [], axes_out, approx)


def _cumtrap(y: np.ndarray, f: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(f))
    return out
