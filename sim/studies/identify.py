"""Loop figures of a denoiser identified by sine sweeps in the simulator.

A non-LTI denoiser (``wavelet-causal``, the time-varying ``kalman-ar2``) has no transfer
function, so the linear model alone cannot give the phase margin it leaves.  Here the
closed loop of the scenario (its noise and base motion included: a nonlinear denoiser's
behaviour depends on what it sees) is driven by a multisine rate command, and the
denoiser's describing function ``D(f) = Y_f(f) / Y_raw(f)`` is taken from the recorded
gyro and denoised signals (least-squares phasors at each line).  The loop transfer is then
``L = G_fb C D`` with ``G_fb`` and ``C`` from the linear model, the identified ``D``
interpolated (log-frequency, magnitude in dB and unwrapped phase) onto a dense grid; the
margins and the bandwidth follow as for an LTI loop.  For an LTI denoiser the identified
``D`` equals its transfer function (tested), which validates the procedure.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.freq import bandwidth_peak, closed_loop_figures, freq_resp, margins_from_data, phasors, sine_grid
from filters.simple import NoneDenoiser
from sim.core.resolve import Resolved, resolve
from sim.core.runner import simulate
from sim.core.scenario import load_scenario
from sim.core.trace import AXES

__all__ = ["identify_denoiser", "SWEEP_HZ"]

#: Multisine lines (Hz): log-spaced from 1 to 200 Hz, nudged to whole periods of 1 s.
SWEEP_HZ = sine_grid(1.0, 200.0, 16, 1.0)


def identify_denoiser(
    built: Resolved,
    seeds: list[int],
    amp_dps: float = 0.5,
    duration_s: float = 6.0,
    settle_s: float = 1.0,
    freqs: np.ndarray | None = None,
) -> dict[str, dict]:
    """Identify the in-loop denoiser of ``built`` and the loop figures it leaves.

    Returns per axis: ``f_hz``, ``D`` (identified, complex), and the figures of
    ``L = G_fb C D`` and ``T`` (``controllers.freq.margins_from_data`` and
    ``bandwidth_peak`` on a dense grid): ``phase_margin_deg``, ``gain_margin_db``,
    ``crossover_hz``, ``phase_crossover_hz``, ``bandwidth_hz``, ``resonance_peak_db``.
    """
    freqs = SWEEP_HZ if freqs is None else np.asarray(freqs, float)
    freqs = freqs[freqs < built.scenario.control_hz / 2.5]
    scn = built.scenario
    sines = ",".join(
        f"{{axis: {ax}, amplitude_dps: {amp_dps}, frequency_hz: {f:g}, phase_deg: {37.0 * i:g}}}"
        for i, f in enumerate(freqs)
        for ax in AXES
    )
    path = built.file
    sets = [f"command.sines=[{sines}]", "command.steps=[]", f"duration_s={duration_s}", "output.recording=false"]
    # no metrics are taken from this run: intervals that fit any duration_s, whatever the scenario's
    sets += ["metrics.warmup_s=0", "metrics.window_s=0.5", f"metrics.exposure_s={min(scn.metrics.exposure_s, 0.5)!r}"]
    # the loop as built (its gains and blocks kept), run with the multisine command
    base = scn.model_dump(mode="json", exclude_unset=True)
    from sim.core.scenario import apply_overrides, validate

    b2 = built.replace(scenario=validate(apply_overrides(base, sets, path), path))
    res = simulate(b2, seeds)
    k0 = int(settle_s * scn.control_hz)
    n = res.n_done
    t = np.arange(k0, n) / scn.control_hz
    ok = res.status < 0
    out = {}
    dense = np.logspace(math.log10(freqs[0]), math.log10(freqs[-1]), 2000)
    for a, axis in enumerate(AXES):
        raw = phasors(res.signal("g")[k0:n, ok, a], t, freqs).mean(axis=1)
        flt = phasors(res.signal("yf")[k0:n, ok, a], t, freqs).mean(axis=1)
        d = flt / raw
        mag_db = np.interp(np.log(dense), np.log(freqs), 20 * np.log10(np.abs(d)))
        ph = np.interp(np.log(dense), np.log(freqs), np.unwrap(np.angle(d)))
        d_dense = 10 ** (mag_db / 20) * np.exp(1j * ph)
        loop0 = b2.with_denoiser(NoneDenoiser(NoneDenoiser.Params(), scn.control_hz)).loops[axis]
        l_dense = freq_resp(loop0.open_loop(), 2 * np.pi * dense) * d_dense
        fig = margins_from_data(dense, l_dense)
        p_true = loop0.plant_d()[0, 0]
        k = loop0.egain * loop0.amp_gain()
        c = freq_resp(loop0.pi_ss(), 2 * np.pi * dense)
        tcl = freq_resp(p_true, 2 * np.pi * dense) * k * c / (1 + l_dense)
        fig.update(closed_loop_figures(bandwidth_peak(dense, tcl), fig))
        out[axis] = {"f_hz": freqs, "D": d, **fig}
    return out


def identify_scenario(path, sets: list[str], seeds: list[int]) -> dict[str, dict]:
    """Convenience: load, build and identify (used by tests and the compare report)."""
    scn = load_scenario(path, sets)
    return identify_denoiser(resolve(scn, path), seeds)
