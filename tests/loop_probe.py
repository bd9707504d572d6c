"""Shared helpers of the closed-loop oracle tests: drive the MuJoCo loop with small rate
commands and measure what the linear model predicts (step figures, frequency response)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from controllers.freq import freq_resp, phasors
from sim.core.resolve import resolve
from sim.core.runner import simulate
from sim.core.scenario import load_scenario
from sim.core.trace import AXES

QUIET = [  # noise, base motion and nonlinearities off
    "gyro.noise=null",
    "gyro.white_hold_s=null",
    "gyro.bias_dps=[0,0]",
    "gyro.quantization_dps=0",
    "gyro.startup_calibration_s=0",
    "gimbal.friction.azimuth.coulomb_nm=0",
    "gimbal.friction.elevation.coulomb_nm=0",
    "gimbal.imbalance_m=[0,0,0]",
    "gimbal.structural_mode=null",
    "disturbance={}",
    "metrics.warmup_s=0",
    "metrics.window_s=0.5",
]


@dataclass
class StepFigures:
    """Overshoot (fraction of the final value), 10-90 % rise time and the 50 % crossing time
    after the step (s): the last one catches a pure delay, which the first two cannot."""

    overshoot: float
    rise_s: float
    t50_s: float = 0.0


def step_figures(y: np.ndarray, final: float, t: float) -> StepFigures:
    """Overshoot and rise time of ``y`` (sampled every ``t``), ticks interpolated linearly."""
    v = y / final
    i10 = int(np.argmax(v >= 0.1))
    i90 = int(np.argmax(v >= 0.9))

    def cross(i: int, lvl: float) -> float:
        return i - 1 + (lvl - v[i - 1]) / (v[i] - v[i - 1])

    i50 = int(np.argmax(v >= 0.5))
    return StepFigures(float(v.max() - 1.0), (cross(i90, 0.9) - cross(i10, 0.1)) * t, cross(i50, 0.5) * t)


def step_pair(path: str, sets: list[str], amp_dps: float = 0.5, t_step: float = 0.2):
    """MuJoCo and linear step responses of both axes: ``{axis: (sim, lin, built)}``."""
    cmd = (
        f"command.steps=[{{axis: azimuth, start_s: {t_step}, amplitude_dps: {amp_dps}}},"
        f"{{axis: elevation, start_s: {t_step}, amplitude_dps: {amp_dps}}}]"
    )
    scn = load_scenario(path, QUIET + sets + [cmd, "duration_s=1.2"])
    b = resolve(scn, path)
    res = simulate(b, [0])
    t = 1.0 / scn.control_hz
    k0 = int(round(t_step * scn.control_hz))
    out = {}
    for a, axis in enumerate(AXES):
        y = res.signal("w_true")[:, 0, a]
        cl = b.loops[axis].closed_loop()["command"]
        yl = np.asarray(control.forced_response(cl, T=np.arange(len(y)) * t, U=res.cmd[:, a]).outputs)
        fin = math.radians(amp_dps)
        out[axis] = (step_figures(y[k0:], fin, t), step_figures(yl[k0:], fin, t), b)
    return out


def freq_pair(path: str, sets: list[str], freqs: list[float], amp_dps: float = 0.2, settle_s: float = 1.0):
    """Closed-loop command->rate response from a multisine in MuJoCo and from the model.

    Returns ``{axis: (H_sim, H_lin)}`` complex arrays at ``freqs``; the simulated phasors
    are least-squares sine/cosine fits over ``[settle_s, settle_s + 3 s)``.
    """
    sines = ",".join(f"{{axis: {ax}, amplitude_dps: {amp_dps}, frequency_hz: {f}}}" for f in freqs for ax in AXES)
    scn = load_scenario(path, QUIET + sets + [f"command.sines=[{sines}]", f"duration_s={settle_s + 3}"])
    b = resolve(scn, path)
    res = simulate(b, [0])
    t = np.arange(res.cmd.shape[0]) / scn.control_hz
    k0 = int(round(settle_s * scn.control_hz))
    tt = t[k0:]
    out = {}
    for a, axis in enumerate(AXES):
        h_sim = phasors(res.signal("w_true")[k0:, 0, a], tt, freqs, trend=False) / math.radians(amp_dps)
        h_lin = freq_resp(b.loops[axis].closed_loop()["command"], 2 * np.pi * np.asarray(freqs))
        out[axis] = (h_sim, h_lin)
    return out
