"""The lowest physics rate per shipped scenario (issue 10, item 3): every metric's mean over
the seeds within a tolerance of a reference run at a high physics rate.

    PYTHONPATH=. nice -n 10 .venv/bin/python benchmarks/physics_rate.py \\
        --seeds 16 --rates 1000,2000,4000,8000 --reference 16000 --tol 0.01 [--scenarios quickstart,...]

For each scenario (``scenarios/*.yaml``, as shipped, its own ``duration_s`` capped by
``--duration``; ``physics_hz`` set by ``--rates``) the same seeds run at every rate and at the
reference.  The gyro error is the identical sequence at every physics rate (it is generated
on the gyro output grid, docs/conventions.md §3), so the comparison is paired.  Each metric
(``sim.core.metrics.axis_metrics``, both axes) is averaged over the seeds -- the drift by its
RMS over the seeds, as its mean is ~0 -- and compared with the reference's.  A rate passes
when every metric and axis is within ``--tol``; the chosen rate is the lowest rate from which
every higher rate passes too.  Prints one line per rate (the worst metric named) and a
markdown table (``--markdown FILE`` writes it), with the machine's load.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def measure(path: Path, physics_hz: int, seeds: list[int], duration_s: float) -> tuple[dict[str, np.ndarray], float]:
    """``{metric: (2,) over the axes}``: mean over the seeds (drift: RMS), and the wall time."""
    from sim.core.metrics import axis_metrics, los_error_rad
    from sim.core.resolve import resolve
    from sim.core.runner import simulate
    from sim.core.scenario import load_scenario

    scn = load_scenario(path, [f"physics_hz={physics_hz}", f"duration_s={duration_s}", "output.recording=false"])
    built = resolve(scn, path)
    t0 = time.perf_counter()
    res = simulate(built, seeds)
    wall = time.perf_counter() - t0
    if not (res.status < 0).all():
        raise RuntimeError(f"{path.stem} at {physics_hz} Hz: runs diverged: {res.reasons}")
    n, mt = res.n_done, scn.metrics
    los = los_error_rad(res.quat[:n], res.cmd[:n], scn.control_hz)
    met = axis_metrics(
        los,
        res.signal("w_true")[:n],
        res.cmd[:n],
        res.gyro_err[:n],
        scn.control_hz,
        mt.warmup_s,
        mt.window_s,
        mt.exposure_s,
    )
    out = {k: (np.sqrt(np.mean(v**2, axis=0)) if k.startswith("drift") else np.mean(v, axis=0)) for k, v in met.items()}
    return out, wall


def study(path: Path, rates: list[int], ref_hz: int, seeds: list[int], duration_s: float, tol: float) -> dict:
    """The rows of one scenario: per rate the worst relative error, its metric, the wall time."""
    from sim.core.scenario import load_scenario

    dur = min(duration_s, load_scenario(path).duration_s)
    ref, ref_wall = measure(path, ref_hz, seeds, dur)
    rows = []
    for hz in rates:
        got, wall = measure(path, hz, seeds, dur)
        rel = {k: got[k] / ref[k] - 1.0 for k in ref if np.all(ref[k] != 0)}
        worst = max(rel, key=lambda k: np.max(np.abs(rel[k])))
        rows.append(
            {"physics_hz": hz, "worst": float(np.max(np.abs(rel[worst]))), "metric": worst, "wall_s": wall, "rel": rel}
        )
        print(
            f"{path.stem:18s} {hz:6d} Hz: worst {100 * rows[-1]['worst']:7.3f} % ({worst}, az/el "
            f"{100 * rel[worst][0]:+.3f}/{100 * rel[worst][1]:+.3f} %), wall {wall:.1f} s, "
            f"load {os.getloadavg()[0]:.1f}",
            flush=True,
        )
    ok = [r["worst"] <= tol for r in rows]
    chosen = ref_hz
    for i in range(len(rows) - 1, -1, -1):  # the lowest rate from which every higher one passes
        if not ok[i]:
            break
        chosen = rows[i]["physics_hz"]
    return {"scenario": path.stem, "duration_s": dur, "ref_wall_s": ref_wall, "rows": rows, "chosen_hz": chosen}


def markdown(results: list[dict], rates: list[int], ref_hz: int, n_seeds: int, tol: float) -> str:
    head = "| scenario | " + " | ".join(f"{r} Hz" for r in rates) + " | chosen |"
    lines = [
        f"Worst |relative difference| over every metric and both axes of the mean over {n_seeds} seeds "
        f"(drift: RMS over the seeds) against {ref_hz} Hz physics, the same gyro-error sequence; "
        f"tolerance {100 * tol:g} %.",
        "",
        head,
        "|" + "---|" * (len(rates) + 2),
    ]
    for res in results:
        cells = [f"{100 * r['worst']:.2f} % ({r['metric'].split('_')[0]})" for r in res["rows"]]
        lines.append(
            f"| {res['scenario']} ({res['duration_s']:g} s) | " + " | ".join(cells) + f" | {res['chosen_hz']} Hz |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default="", help="comma-separated stems (default: every scenarios/*.yaml)")
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--rates", default="1000,2000,4000,8000")
    ap.add_argument("--reference", type=int, default=16000)
    ap.add_argument("--duration", type=float, default=20.0, help="cap on each scenario's duration_s, s")
    ap.add_argument("--tol", type=float, default=0.01)
    ap.add_argument("--markdown", type=Path, default=None)
    a = ap.parse_args()
    stems = [s for s in a.scenarios.split(",") if s] or sorted(p.stem for p in (ROOT / "scenarios").glob("*.yaml"))
    rates = [int(r) for r in a.rates.split(",")]
    seeds = list(range(1, a.seeds + 1))
    print(f"load before: {os.getloadavg()}", flush=True)
    results = [study(ROOT / "scenarios" / f"{s}.yaml", rates, a.reference, seeds, a.duration, a.tol) for s in stems]
    table = markdown(results, rates, a.reference, a.seeds, a.tol)
    print(table)
    print(f"load after: {os.getloadavg()}")
    if a.markdown:
        a.markdown.write_text(table)


if __name__ == "__main__":
    main()
