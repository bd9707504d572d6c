"""Parallel efficiency of ``losim compare --executor ray`` on a local cluster against the same
comparison in one process (one ``mujoco.batch`` per configuration, 2 threads).

    PYTHONPATH=. .venv/bin/python benchmarks/compare_ray.py --seeds 64 --duration 10 \\
        --denoisers none,lowpass --cpus 2 --repeats 2

Per repeat it times the local comparison, then the Ray comparison on a local cluster of
``--cpus`` CPUs (started once, before the first repeat: its start is timed apart), and prints
``efficiency = t_local / t_ray`` (both use the same cores; > 1 means Ray is faster).  The
first Ray repeat includes the workers' start and their kernel compilation.  Each repeat
also checks that the two give the same summary.  The load of the machine (``os.getloadavg``)
is printed with each line: on a shared machine the numbers move with it.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "quickstart.yaml")
    ap.add_argument("--seeds", type=int, default=64)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--denoisers", default="none,lowpass")
    ap.add_argument("--cpus", type=int, default=2, help="CPUs of the local Ray cluster")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--seeds-per-task", type=int, default=None)
    a = ap.parse_args()

    from sim.core.raycluster import start_ray, stop_ray
    from sim.studies.compare import run_compare

    dens = a.denoisers.split(",")
    sets = [f"duration_s={a.duration:g}"]  # as the CLI runs it: full record, the recorded seed's trace

    def load() -> str:
        return "load " + " ".join(f"{x:.2f}" for x in os.getloadavg())

    t0 = time.perf_counter()
    start_ray(num_cpus=a.cpus)
    print(f"ray cluster start: {time.perf_counter() - t0:.1f} s ({load()})", flush=True)
    try:
        for r in range(a.repeats):
            t0 = time.perf_counter()
            loc = run_compare(a.scenario, dens, a.seeds, sets)
            t_local = time.perf_counter() - t0
            t0 = time.perf_counter()
            ray_ = run_compare(a.scenario, dens, a.seeds, sets, executor="ray", per_task=a.seeds_per_task)
            t_ray = time.perf_counter() - t0
            same = json.dumps(loc.summary, sort_keys=True, default=str) == json.dumps(
                ray_.summary, sort_keys=True, default=str
            )
            print(
                f"repeat {r + 1}: {a.seeds} seeds x {a.duration:g} s x {dens}: local {t_local:.1f} s, "
                f"ray {t_ray:.1f} s, efficiency {t_local / t_ray:.2f}, same summary {same} ({load()})",
                flush=True,
            )
    finally:
        stop_ray()


if __name__ == "__main__":
    main()
