"""``losim bench``: the loop's cost against a bare ``mj_step`` loop of the same model.

Both are timed in one process, one after the other, best of ``repeats``; the closed loop is
the whole :func:`sim.core.runner.simulate` call (noise generation, base motion, the per-tick
kernel, the batch stepping; recording off), the bare loop is
``for _ in range(n): mujoco.mj_step(m, d)`` over the same model and number of steps.
"""

from __future__ import annotations

import time
from pathlib import Path

import mujoco

__all__ = ["run_bench", "measure_single"]


def _bare(model: mujoco.MjModel, n_steps: int) -> float:
    d = mujoco.MjData(model)
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(n_steps):
        step(model, d)
    return time.perf_counter() - t0


def _with_denoiser(scenario: Path, base: list[str], spec: str):
    """The scenario with ``base`` and denoiser ``spec`` (``name:key=value``), with the PI
    gains designed for the scenario as it is pinned, so that a run with another denoiser
    times the same loop plus the filter (the filter's lag may make the closed-loop spec
    itself infeasible)."""
    from filters.spec import parse_denoiser_spec, spec_overrides
    from sim.core.resolve import resolve, resolve_pinned
    from sim.core.scenario import load_scenario

    name, params = parse_denoiser_spec(spec)
    psets = spec_overrides(params)
    ref = resolve(load_scenario(scenario, base), scenario)
    return resolve_pinned(load_scenario(scenario, base + [f"denoiser.name={name}"] + psets), scenario, ref)


def measure_single(scenario: Path, denoiser: str, duration_s: float, repeats: int) -> dict:
    """Wall times of one run of ``scenario`` with ``denoiser`` and of the bare loop."""
    from sim.core.runner import simulate

    built = _with_denoiser(scenario, [f"duration_s={duration_s}", "output.recording=false"], denoiser)
    scn = built.scenario
    simulate(built, [scn.seed], keep=False)  # compile / warm caches (streamed, as losim run)
    n_steps = scn.n_ticks * scn.n_sub
    loop, bare = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(built, [scn.seed], keep=False)
        loop.append(time.perf_counter() - t0)
        bare.append(_bare(built.model, n_steps))
    lo, ba = min(loop), min(bare)
    return {
        "denoiser": denoiser,
        "n_steps": n_steps,
        "loop_s": lo,
        "bare_s": ba,
        "loop_us_per_step": lo / n_steps * 1e6,
        "bare_us_per_step": ba / n_steps * 1e6,
        "single_cost_ratio": lo / ba,
    }


def run_bench(scenario: Path, duration_s: float, repeats: int) -> list[dict]:
    """Print the single-run cost ratio with ``none`` and ``lowpass``."""
    out = []
    for den in ("none", "lowpass"):
        r = measure_single(scenario, den, duration_s, repeats)
        out.append(r)
        print(
            f"{den:8s} steps={r['n_steps']} loop={r['loop_s']:.3f}s ({r['loop_us_per_step']:.2f} us/step) "
            f"bare mj_step={r['bare_s']:.3f}s ({r['bare_us_per_step']:.2f} us/step) "
            f"single_cost_ratio={r['single_cost_ratio']:.3f}"
        )
    return out


def measure_batch(
    scenario: Path, denoiser: str, duration_s: float, n_runs: int = 64, nthread: int = 2, repeats: int = 2
) -> dict:
    """Throughput of an ``n_runs``-seed batch (gimbal-steps per second) against a bare
    single ``mj_step`` loop of the same model, measured in the same call."""
    from sim.core.runner import simulate

    built = _with_denoiser(scenario, [f"duration_s={duration_s}", "output.recording=false"], denoiser)
    scn = built.scenario
    seeds = [scn.seed + i for i in range(n_runs)]
    simulate(built, seeds[:2], nthread=nthread, keep=False)  # compile
    n_steps = scn.n_ticks * scn.n_sub
    t_batch, t_bare = float("inf"), float("inf")
    for _ in range(repeats):  # best of: the machine's other load only ever slows a run
        t0 = time.perf_counter()
        simulate(built, seeds, nthread=nthread, keep=False)
        t_batch = min(t_batch, time.perf_counter() - t0)
        t_bare = min(t_bare, min(_bare(built.model, n_steps) for _ in range(3)))
    thr_batch = n_runs * n_steps / t_batch
    thr_bare = n_steps / t_bare
    return {
        "denoiser": denoiser,
        "n_runs": n_runs,
        "n_steps": n_steps,
        "batch_s": t_batch,
        "bare_s": t_bare,
        "batch_gimbal_steps_per_s": thr_batch,
        "bare_steps_per_s": thr_bare,
        "batch_throughput_ratio": thr_batch / thr_bare,
    }


def run_batch_bench(scenario: Path, duration_s: float, denoisers: list[str], n_runs: int = 64) -> list[dict]:
    """Print ``batch_throughput_ratio`` for each denoiser."""
    out = []
    for den in denoisers:
        r = measure_batch(scenario, den, duration_s, n_runs)
        out.append(r)
        print(
            f"{den:15s} batch of {n_runs}: {r['batch_gimbal_steps_per_s']:.4g} gimbal-steps/s, "
            f"bare mj_step {r['bare_steps_per_s']:.4g} steps/s, "
            f"batch_throughput_ratio={r['batch_throughput_ratio']:.3f}"
        )
    return out


def denoiser_costs(scenario: Path, denoisers: list[str], n_ticks: int = 4000) -> list[dict]:
    """Per-sample, per-axis cost of each denoiser as the loop runs it, for 64 runs and 1 run.

    An LTI denoiser runs inside the compiled tick kernel: its cost is the kernel's time with
    the denoiser minus the kernel's time with ``none`` (no physics stepped; the sensor row is
    a fixed copy).  A non-LTI denoiser's ``step`` is called from Python once per tick for the
    whole batch: its cost is that call's time.  Both divided by ``n_runs * 2`` axes.
    """
    import numpy as np

    from filters.base import LTIDenoiser
    from filters.simple import NoneDenoiser
    from sim.core import kernel
    from sim.core.resolve import SENSOR_OFFSETS

    def kernel_time(built, den, n):
        built = built.with_denoiser(den)
        lay = built.layout
        m = built.model
        sens = np.zeros((n, m.nsensordata))
        sens[:, SENSOR_OFFSETS["payload_quat"]] = 1.0
        ctrl = np.zeros((n, m.nu))
        p = lay.params(1e9)
        s = np.zeros((n, 2, lay.n_state))
        rng = np.random.default_rng(0)
        gerr = rng.standard_normal((n_ticks, n, 2)) * 0.01
        cmd = np.zeros((n_ticks, 2))
        base = np.zeros((n_ticks, n, 6))
        iv = np.zeros(kernel.IV_MOTOR + 8, dtype=np.int64)
        iv[kernel.IV_QUAT] = SENSOR_OFFSETS["payload_quat"]
        iv[kernel.IV_TRUE] = 3
        iv[kernel.IV_NBASE] = 6
        iv[kernel.IV_MOTOR :] = [6, 7, 0, 1, 2, 3, 4, 5]
        rec = np.zeros((n_ticks, n, lay.n_rec_base))
        st = np.full(n, -1, dtype=np.int64)
        sig = np.zeros((n, 2, len(lay.signal)))
        args = (sens, ctrl, p, s, gerr, cmd, base, iv, sig, rec, st, *lay.arrays())
        tick = kernel.compiled(kernel.kernels(lay).tick, 0, *args)
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            for k in range(n_ticks):
                tick(k, *args)
            best = min(best, time.perf_counter() - t0)
        return best / n_ticks

    out = []
    for spec in denoisers:
        built = _with_denoiser(scenario, ["output.recording=false"], spec)
        row = {"denoiser": spec}
        for n in (64, 1):
            den = built.new_denoiser()
            if isinstance(den, LTIDenoiser):
                none = NoneDenoiser(NoneDenoiser.Params(), built.scenario.control_hz)
                dt = kernel_time(built, den, n) - kernel_time(built, none, n)
                row["path"] = "compiled kernel"
            else:
                den.reset(n, 2)
                x = np.random.default_rng(1).standard_normal((n_ticks, n, 2)) * 0.01
                u = np.zeros((n, 2))
                best = float("inf")
                for _ in range(3):
                    den.reset(n, 2)
                    t0 = time.perf_counter()
                    for k in range(n_ticks):
                        den.step(x[k], u)
                    best = min(best, time.perf_counter() - t0)
                dt = best / n_ticks
                row["path"] = "Python step per tick"
            row[f"us_per_sample_axis_{n}"] = max(dt, 0.0) / (n * 2) * 1e6
        out.append(row)
        print(
            f"{spec:28s} {row['path']:22s} 64 runs: {row['us_per_sample_axis_64']:.3f} us/sample/axis, "
            f"1 run: {row['us_per_sample_axis_1']:.3f} us/sample/axis"
        )
    return out
