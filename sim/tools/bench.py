"""``losim bench``: the loop's cost against a bare ``mj_step`` loop of the same model.

Both are timed in one process, one after the other, best of ``repeats``; the closed loop is
the whole :func:`sim.core.runner.simulate` call (noise generation, base motion, the per-tick
kernel, the batch stepping; recording off), the bare loop is
``for _ in range(n): mujoco.mj_step(m, d)`` over the same model and number of steps
(``single_cost_ratio``: it guards the work per step, whatever the physics rate).  Beside
it, the wall time per simulated second against a bare ``mj_step`` loop of the same model at
4 kHz physics (``vs_bare_4khz``, issue 10: what a lower physics rate buys, timed in the same
call).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported by the timing itself: a refused scenario costs no MuJoCo import
    import mujoco

__all__ = ["run_bench", "measure_single", "prepare_bench", "SINGLE", "COSTS"]


def _bare(model: mujoco.MjModel, n_steps: int) -> float:
    import mujoco

    d = mujoco.MjData(model)
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(n_steps):
        step(model, d)
    return time.perf_counter() - t0


def _with_denoiser(scenario: Path, base: list[str], spec: str, refs: dict | None = None):
    """The scenario with ``base`` and denoiser ``spec`` (``name:key=value``), with the PI
    gains designed for the scenario as it is pinned, so that a run with another denoiser
    times the same loop plus the filter (the filter's lag may make the closed-loop spec
    itself infeasible).  ``refs`` caches the designed reference by scenario and ``base``."""
    from filters.spec import parse_denoiser_spec, spec_overrides
    from sim.core.resolve import resolve, resolve_pinned
    from sim.core.scenario import load_scenario

    name, params = parse_denoiser_spec(spec)
    psets = spec_overrides(params)
    key = (str(scenario), tuple(base))
    ref = None if refs is None else refs.get(key)
    if ref is None:
        ref = resolve(load_scenario(scenario, base), scenario)
        if refs is not None:
            refs[key] = ref
    return resolve_pinned(load_scenario(scenario, base + [f"denoiser.name={name}"] + psets), scenario, ref)


#: The denoisers of the single-run measurement and of the per-sample costs.
SINGLE = ("none", "lowpass")
COSTS = (
    "lowpass",
    "notch:frequency_hz=150:width_hz=30",
    "kalman-ar2:from_gyro=true",
    "kalman-ar2:from_gyro=true:steady_state=false",
    "kalman-colored:from_plant=true",
    "wavelet-causal",
)


def prepare_bench(
    scenario: Path,
    duration_s: float,
    batch_scenario: Path,
    batch_duration_s: float,
    batch_specs: list[str],
    batch_runs: int,
    costs: bool,
) -> dict[str, dict[str, Any]]:
    """Every loop ``losim bench`` times, resolved (and its memory checked) before any
    timing, so that a bad option or scenario is refused at once: ``single`` (``scenario``
    with :data:`SINGLE`), ``batch`` (``batch_scenario`` with ``batch_specs``, when
    ``batch_runs`` > 0) and ``costs`` (``batch_scenario`` with :data:`COSTS`), each a dict by
    denoiser spec.  An error caused by an option names it (``bench: --batch-duration-s: ...``).
    """
    from filters.registry import DenoiserSpecError, make_denoiser
    from filters.spec import parse_denoiser_spec, spec_overrides
    from models.base.errors import ScenarioError
    from sim.core.limits import check_run
    from sim.core.resolve import check_light, resolve
    from sim.core.scenario import load_scenario

    rec = "output.recording=false"
    one = (f"duration_s={duration_s}", "--duration-s", None, 1)
    many = (f"duration_s={batch_duration_s}", "--batch-duration-s", "--batch-denoisers", batch_runs)
    jobs = [("single", scenario, d, *one) for d in SINGLE]
    jobs += [("batch", batch_scenario, d, *many) for d in (batch_specs if batch_runs > 0 else [])]
    jobs += [("costs", batch_scenario, d, "", None, None, 64) for d in (COSTS if costs else ())]

    def named(exc: ScenarioError, file: Path, spec: str, dur: str, dur_opt: str | None, den_opt: str | None, n: int):
        if dur_opt and exc.key == "duration_s":
            if n > 1 and "memory" in exc.message:
                what = f"{n} runs of {dur_opt} {dur.split('=', 1)[1]}"
                return ScenarioError("bench", "--batch-runs", f"{what}: {exc.message} ({file})")
            return ScenarioError("bench", dur_opt, f"{exc.message} ({file})")
        if den_opt and exc.key.startswith("denoiser"):
            return ScenarioError("bench", den_opt, f"'{spec}': {exc.key}: {exc.message} ({file})")
        return exc

    def base(dur: str) -> list[str]:
        return [dur, rec] if dur else [rec]

    def load(file: Path, spec: str, dur: str):
        name, params = parse_denoiser_spec(spec)
        return load_scenario(file, base(dur) + [f"denoiser.name={name}", *spec_overrides(params)])

    for _, file, spec, dur, dur_opt, den_opt, n in jobs:  # the checks that import nothing heavy first
        try:
            check_light(load(file, spec, dur), file, design=False)
        except ScenarioError as exc:
            raise named(exc, file, spec, dur, dur_opt, den_opt, n) from None
    for _, file, spec, dur, dur_opt, den_opt, n in jobs:  # the schema, the filter, the memory: milliseconds
        try:
            scn = load(file, spec, dur)
            if not any(scn.denoiser.params.get(k) for k in ("from_gyro", "from_plant")):
                try:
                    make_denoiser(scn.denoiser, scn.control_hz)
                except DenoiserSpecError as exc:
                    raise ScenarioError(file, exc.key, str(exc)) from None
                check_run(resolve(scn, file, design=False), n, False)
        except ScenarioError as exc:
            raise named(exc, file, spec, dur, dur_opt, den_opt, n) from None
    refs: dict = {}
    out: dict[str, dict[str, Any]] = {"single": {}, "batch": {}, "costs": {}}
    for part, file, spec, dur, dur_opt, den_opt, n in jobs:  # then the designs
        try:
            built = _with_denoiser(file, base(dur), spec, refs)
            check_run(built, n, False)
        except ScenarioError as exc:
            raise named(exc, file, spec, dur, dur_opt, den_opt, n) from None
        out[part][spec] = built
    return out


def measure_single(scenario: Path, denoiser: str, duration_s: float, repeats: int, built: Any = None) -> dict:
    """Wall times of one run of ``scenario`` with ``denoiser`` and of the bare loop
    (``built``: that loop resolved already, :func:`prepare_bench`)."""
    from sim.core.runner import simulate

    if built is None:
        built = _with_denoiser(scenario, [f"duration_s={duration_s}", "output.recording=false"], denoiser)
    scn = built.scenario
    simulate(built, [scn.seed], keep=False)  # compile / warm caches (streamed, as losim run)
    n_steps = scn.n_ticks * scn.n_sub
    ref = built.replace(xml=_at_4khz(built))  # the same model at 4 kHz physics
    n_4k = round(scn.n_ticks / scn.control_hz * 4000.0)
    loop, bare, bare4 = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(built, [scn.seed], keep=False)
        loop.append(time.perf_counter() - t0)
        bare.append(_bare(built.model, n_steps))
        bare4.append(_bare(ref.model, n_4k))
    lo, ba, b4 = min(loop), min(bare), min(bare4)
    sim_s = scn.n_ticks / scn.control_hz
    return {
        "denoiser": denoiser,
        "physics_hz": float(scn.physics_hz),
        "n_steps": n_steps,
        "loop_s": lo,
        "bare_s": ba,
        "loop_us_per_step": lo / n_steps * 1e6,
        "bare_us_per_step": ba / n_steps * 1e6,
        "single_cost_ratio": lo / ba,
        "wall_per_sim_s": lo / sim_s,
        "bare_4khz_per_sim_s": b4 / sim_s,
        "vs_bare_4khz": lo / b4,
    }


def _at_4khz(built) -> str:
    """The scenario's MJCF at 4 kHz physics (the timestep and the winding's per-step
    coefficients follow the rate), for the reference bare loop."""
    from sim.core.resolve import resolve

    scn = built.scenario.model_copy(update={"physics_hz": 4000.0})
    return resolve(scn, built.file, design=False).xml


def run_bench(scenario: Path, duration_s: float, repeats: int, builds: dict | None = None) -> list[dict]:
    """Print the single-run cost ratio with ``none`` and ``lowpass`` (``builds``: by
    denoiser, from :func:`prepare_bench`)."""
    out = []
    for den in SINGLE:
        r = measure_single(scenario, den, duration_s, repeats, (builds or {}).get(den))
        out.append(r)
        print(
            f"{den:8s} steps={r['n_steps']} loop={r['loop_s']:.3f}s ({r['loop_us_per_step']:.2f} us/step) "
            f"bare mj_step={r['bare_s']:.3f}s ({r['bare_us_per_step']:.2f} us/step) "
            f"single_cost_ratio={r['single_cost_ratio']:.3f} | physics {r['physics_hz']:g} Hz: "
            f"{1e3 * r['wall_per_sim_s']:.2f} ms per simulated s, bare mj_step at 4 kHz "
            f"{1e3 * r['bare_4khz_per_sim_s']:.2f} ms: vs_bare_4khz={r['vs_bare_4khz']:.3f}"
        )
    return out


def measure_batch(
    scenario: Path,
    denoiser: str,
    duration_s: float,
    n_runs: int = 64,
    nthread: int = 2,
    repeats: int = 2,
    built: Any = None,
) -> dict:
    """Throughput of an ``n_runs``-seed batch (gimbal-steps per second) against a bare
    single ``mj_step`` loop of the same model, measured in the same call."""
    from sim.core.runner import simulate

    if built is None:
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


def run_batch_bench(
    scenario: Path, duration_s: float, denoisers: list[str], n_runs: int = 64, builds: dict | None = None
) -> list[dict]:
    """Print ``batch_throughput_ratio`` for each denoiser."""
    out = []
    for den in denoisers:
        r = measure_batch(scenario, den, duration_s, n_runs, built=(builds or {}).get(den))
        out.append(r)
        print(
            f"{den:15s} batch of {n_runs}: {r['batch_gimbal_steps_per_s']:.4g} gimbal-steps/s, "
            f"bare mj_step {r['bare_steps_per_s']:.4g} steps/s, "
            f"batch_throughput_ratio={r['batch_throughput_ratio']:.3f}"
        )
    return out


def denoiser_costs(scenario: Path, denoisers: list[str], n_ticks: int = 4000, builds: dict | None = None) -> list[dict]:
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
        built = (builds or {}).get(spec) or _with_denoiser(scenario, ["output.recording=false"], spec)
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
