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

from controllers.linear_loop import freq_resp
from filters.simple import NoneDenoiser
from sim.core.resolve import Resolved, resolve
from sim.core.runner import simulate
from sim.core.scenario import load_scenario
from sim.core.trace import AXES

__all__ = ["identify_denoiser", "margins_from_loop", "SWEEP_HZ"]

#: Multisine lines (Hz): log-spaced from 1 to 200 Hz, nudged to whole periods of 1 s.
SWEEP_HZ = np.unique(np.round(np.logspace(0, math.log10(200), 16)))


def _phasors(x: np.ndarray, t: np.ndarray, freqs: np.ndarray) -> np.ndarray:
    """Least-squares complex amplitudes (sin reference) of ``x (n, runs)`` at ``freqs``."""
    cols = [fn(2 * np.pi * f * t) for f in freqs for fn in (np.sin, np.cos)] + [np.ones_like(t), t]
    a = np.column_stack(cols)
    c, *_ = np.linalg.lstsq(a, x, rcond=None)
    return c[0 : 2 * len(freqs) : 2] + 1j * c[1 : 2 * len(freqs) : 2]


def margins_from_loop(f_hz: np.ndarray, loop: np.ndarray) -> dict[str, float]:
    """Crossover, phase margin and gain margin of a loop transfer sampled at ``f_hz``."""
    mag = np.abs(loop)
    ph = np.unwrap(np.angle(loop))
    out = {"crossover_hz": math.nan, "phase_margin_deg": math.nan, "gain_margin_db": math.inf}
    i = np.nonzero((mag[:-1] >= 1) & (mag[1:] < 1))[0]
    if i.size:
        j = i[0]
        w = (0 - np.log(mag[j])) / (np.log(mag[j + 1]) - np.log(mag[j]))
        out["crossover_hz"] = float(np.exp(np.log(f_hz[j]) + w * (np.log(f_hz[j + 1]) - np.log(f_hz[j]))))
        phc = ph[j] + w * (ph[j + 1] - ph[j])
        out["phase_margin_deg"] = float(np.degrees(phc) + 180.0 - 360.0 * np.round((np.degrees(phc) + 180) / 360 - 0.5))
    k = np.nonzero(np.diff(np.floor((ph + np.pi) / (2 * np.pi))) != 0)[0]
    if k.size:
        j = k[0]
        out["gain_margin_db"] = float(-20 * np.log10(0.5 * (mag[j] + mag[j + 1])))
    return out


def identify_denoiser(
    built: Resolved,
    seeds: list[int],
    amp_dps: float = 0.5,
    duration_s: float = 6.0,
    settle_s: float = 1.0,
    freqs: np.ndarray | None = None,
) -> dict[str, dict]:
    """Identify the in-loop denoiser of ``built`` and the loop figures it leaves.

    Returns per axis: ``f_hz``, ``D`` (identified, complex), and ``phase_margin_deg``,
    ``gain_margin_db``, ``crossover_hz``, ``bandwidth_hz`` of ``L = G_fb C D``.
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
    # re-load the scenario as built (gains pinned by the caller) with the multisine added
    base = scn.model_dump(mode="json", exclude_unset=True)
    from sim.core.scenario import apply_overrides, validate

    data = apply_overrides(base, sets, path)
    s2 = validate(data, path)
    b2 = resolve(s2, path)
    res = simulate(b2, seeds)
    k0 = int(settle_s * scn.control_hz)
    n = res.n_done
    t = np.arange(k0, n) / scn.control_hz
    ok = res.status < 0
    out = {}
    dense = np.logspace(math.log10(freqs[0]), math.log10(freqs[-1]), 2000)
    for a, axis in enumerate(AXES):
        raw = _phasors(res.signal("g")[k0:n, ok, a], t, freqs).mean(axis=1)
        flt = _phasors(res.signal("yf")[k0:n, ok, a], t, freqs).mean(axis=1)
        d = flt / raw
        mag_db = np.interp(np.log(dense), np.log(freqs), 20 * np.log10(np.abs(d)))
        ph = np.interp(np.log(dense), np.log(freqs), np.unwrap(np.angle(d)))
        d_dense = 10 ** (mag_db / 20) * np.exp(1j * ph)
        loop0 = b2.with_denoiser(NoneDenoiser(NoneDenoiser.Params(), scn.control_hz)).loops[axis]
        l_dense = freq_resp(loop0.open_loop(), 2 * np.pi * dense) * d_dense
        fig = margins_from_loop(dense, l_dense)
        p_true = loop0.plant_d()[0, 0]
        k = loop0.egain * loop0.amp_gain()
        c = freq_resp(loop0.pi_ss(), 2 * np.pi * dense)
        tcl = freq_resp(p_true, 2 * np.pi * dense) * k * c / (1 + l_dense)
        mag = np.abs(tcl)
        i_pk = int(np.argmax(mag))
        below = np.nonzero(mag[i_pk:] < 1 / math.sqrt(2))[0]
        fig["bandwidth_hz"] = float(dense[i_pk + below[0]]) if below.size else math.nan
        out[axis] = {"f_hz": freqs, "D": d, **fig}
    return out


def identify_scenario(path, sets: list[str], seeds: list[int]) -> dict[str, dict]:
    """Convenience: load, build and identify (used by tests and the compare report)."""
    scn = load_scenario(path, sets)
    return identify_denoiser(resolve(scn, path), seeds)
