"""``losim run``: run a scenario, print its table, write metrics.json and recording.rrd.

A thin layer over :mod:`sim.api` (resolve, simulate, write); this module only prints.
"""

from __future__ import annotations

from pathlib import Path

from rich.console import Console

from sim import api
from sim.core.limits import check_batch, check_disk
from sim.core.loop_checks import loop_warnings
from sim.core.outpath import disk_full_names
from sim.core.status import DIVERGED
from sim.core.trace import AXES
from sim.output.progress import RunProgress
from sim.output.run_tables import footnotes, loop_line, metrics_table, run_table

__all__ = ["run_and_write", "metrics_table", "run_scenario"]


def run_scenario(path: Path, sets: list[str], n_seeds: int = 1, full_record: bool = True):
    """Load, build and simulate as ``losim run`` does (streamed, no arrays kept); return
    ``(built, result, metrics list)`` (``sim.api``)."""
    run = api.simulate(api.resolve(path, sets), n_seeds, full_record=full_record, keep=False)
    return run.resolved, run.result, run.metrics_list()


#: ``losim run`` simulates with the full record (the recorded run's sensor columns, streamed
#: to its recording; ``keep=False``: no arrays are kept).
RUN_FULL_RECORD = True


def check_run_command(resolved, n_seeds: int = 1) -> None:
    """What refuses ``losim run`` of ``resolved`` with ``n_seeds`` before it simulates
    (:func:`sim.core.limits.check_batch`); ``losim validate`` checks the same for one seed."""
    check_batch(resolved, n_seeds, RUN_FULL_RECORD)


def check_run_command_early(path: Path, sets: list[str], n_seeds: int = 1) -> None:
    """:func:`check_run_command` before the scenario is resolved (the same refusal, without
    the design and its imports: :func:`sim.core.limits.check_batch_early`)."""
    from sim.core.limits import check_batch_early

    check_batch_early(api.load(path, sets), Path(path), n_seeds, RUN_FULL_RECORD)


def run_and_write(path: Path, sets: list[str], out: Path | None, n_seeds: int = 1) -> int:
    """Run ``path`` and write its outputs atomically; return the exit code (0 ok, 1 diverged or
    ``unstable_linear``)."""
    from sim.core.inputs import scenario_inputs
    from sim.core.outdir import resolve_out
    from sim.core.scenario import load_scenario

    scn = load_scenario(path, sets)
    # before the design and the run: the folder and the files it must not hold
    out = resolve_out(out, scenario_inputs(path, sets, scn), lambda: scn.name, command="run")
    check_run_command_early(path, sets, n_seeds)
    resolved = api.resolve(path, sets)
    check_run_command(resolved, n_seeds)  # the simulation checks it too, but before the disk
    check_disk(resolved, Path(out))  # before the run, not after it
    with disk_full_names(out), RunProgress("run", resolved.scenario.control_hz) as progress:
        run = api.simulate(resolved, n_seeds, full_record=RUN_FULL_RECORD, progress=progress, keep=False)
    scn = run.scenario
    api.write(run, out)
    console = Console()
    runs = run.metrics_list()
    warnings = loop_warnings(run.resolved.loops, run.resolved.reports)
    console.print(run_table(scn.name, runs, console.width, warnings))
    for line in footnotes(runs, warnings):
        console.print(line)
    for r in run.metrics:
        if r.status == DIVERGED:
            console.print(f"[red]seed {r.seed} diverged[/red] at t = {r.time_s:.4f} s: {r.reason}")
        elif not r.ok:
            console.print(f"[bold red]seed {r.seed}: status {r.status}[/]: {r.reason}")
    for a in AXES:
        r = run.resolved.reports[a]
        console.print(f"{a}: kp={r.kp:.4g} ki={r.ki:.4g}  {loop_line(r)}")
    console.print(f"wrote {out}/metrics.json" + (f" and {out}/recording.rrd" if scn.output.recording else ""))
    return 0 if run.ok else 1
