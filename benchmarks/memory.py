"""Peak memory of ``losim run`` and ``losim compare`` against the simulated time and the seeds.

    PYTHONPATH=. .venv/bin/python benchmarks/memory.py               # the repo's cases (~10 min)
    PYTHONPATH=. .venv/bin/python benchmarks/memory.py --case run:3600
    PYTHONPATH=. .venv/bin/python benchmarks/memory.py --case compare:1000x60

Each case is one fresh ``losim`` process (``python -m sim.cli``) on the quickstart, its peak
resident memory read from the kernel when it exits (``os.wait4``'s ``ru_maxrss``, the high
water mark of the process's RSS), with its wall time.  A case is ``run:SECONDS`` (one seed,
recording on, as ``losim run``) or ``compare:SEEDSxSECONDS`` (``losim compare --denoisers
none,lowpass``: two configurations on the same seeds, recording on; a comparison needs at
least two since issue 9, so "one denoiser" is ``none`` beside its reference ``lowpass``).
The goals (docs/architecture.md, "Streaming"):

* peak RSS of a 300 s run within 10 % of a 10 s run, and a 1 h run under 1 GB;
* ``compare`` flat in seeds (the default cases go to 200 seeds x 20 s), and 1,000 seeds x
  60 s under 4 GB.

This is a measurement, not a test: on a shared machine the wall times move with the load
(printed with each line); the peak RSS does not.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "quickstart.yaml"
DEFAULT = ["run:10", "run:60", "run:300", "compare:25x20", "compare:50x20", "compare:100x20", "compare:200x20"]


def command(case: str, out: Path) -> list[str]:
    """The ``losim`` command line of a case (see the module docstring)."""
    kind, _, arg = case.partition(":")
    cli = [sys.executable, "-m", "sim.cli"]
    if kind == "run":
        return [*cli, "run", str(SCENARIO), "--set", f"duration_s={float(arg):g}", "--out", str(out)]
    if kind == "compare":
        seeds, _, dur = arg.partition("x")
        return [
            *cli,
            "compare",
            str(SCENARIO),
            "--denoisers",
            "none,lowpass",
            "--seeds",
            str(int(seeds)),
            "--set",
            f"duration_s={float(dur):g}",
            "--out",
            str(out),
        ]
    raise SystemExit(f"unknown case {case!r}: run:SECONDS or compare:SEEDSxSECONDS")


def measure(case: str) -> tuple[float, float, int, int]:
    """``(peak RSS MiB, wall s, exit code, recording bytes)`` of one case, in a fresh process."""
    with tempfile.TemporaryDirectory(prefix="losim-mem-") as tmp:
        out = Path(tmp) / "out"
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        t0 = time.perf_counter()
        proc = subprocess.Popen(command(case, out), cwd=tmp, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        err = proc.stderr.read().decode(errors="replace").strip() if proc.stderr else ""
        if proc.returncode not in (0, 1):
            print(f"{case}: exit {proc.returncode}: {err[-400:]}", file=sys.stderr)
        rrd = out / "recording.rrd"
        size = rrd.stat().st_size if rrd.is_file() else 0
        return usage.ru_maxrss / 1024.0, wall, proc.returncode, size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", action="append", help="run:SECONDS or compare:SEEDSxSECONDS (repeatable)")
    a = ap.parse_args()
    rows = []
    for case in a.case or DEFAULT:
        rss, wall, rc, size = measure(case)
        load = " ".join(f"{x:.2f}" for x in os.getloadavg())
        rows.append((case, rss))
        print(
            f"{case:>18}: peak RSS {rss:8.1f} MiB, wall {wall:7.1f} s, exit {rc}, "
            f"recording {size / 2**20:.1f} MiB (load {load})",
            flush=True,
        )
    runs = {c: r for c, r in rows if c.startswith("run:")}
    if "run:10" in runs and "run:300" in runs:
        print(f"run 300 s / run 10 s peak RSS: {runs['run:300'] / runs['run:10']:.3f} (goal <= 1.10)")


if __name__ == "__main__":
    main()
