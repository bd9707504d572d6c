"""The ``losim`` command line: validate, run, view, bench, compare, sweep, fit-gyro, denoise,
analyze.

Every error in the user's input ends as one line on stderr, ``losim: FILE: KEY: MESSAGE``
(a scenario or input file) or ``losim: COMMAND: OPTION: MESSAGE`` (the command line), and
exit code 2, never a traceback, and no output folder is created.  A run (or sweep point)
whose loop diverges writes its metrics with ``status: diverged`` and exits with code 1.  An
exception no check anticipated is exit code 3, with the trace in a file
(:mod:`sim.cli_contract`).  The contract is ``docs/errors.md``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from models.base.errors import ScenarioError
from sim import cli_options as opts
from sim.cli_checks import _check_executor, _check_scenario, _denoiser_specs, _fail, _usage_fail
from sim.cli_contract import LosimGroup

app = typer.Typer(
    cls=LosimGroup,
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="losim: closed-loop LOS stabilization simulator",
)

SetOpt = Annotated[list[str] | None, typer.Option("--set", help="Override a key: a.b.c=value (YAML value).")]
StrictOpt = Annotated[
    bool,
    typer.Option(
        "--strict",
        help="Refuse a gain design that leaves a slow, lightly damped mode (controller.strict=true) "
        "instead of warning about it.",
    ),
]


def _sets(set_: list[str] | None, strict: bool) -> list[str]:
    """The --set overrides, with controller.strict=true for --strict."""
    return [*(set_ or []), *(["controller.strict=true"] if strict else [])]


def _input_errors() -> tuple[type[Exception], ...]:
    """The exceptions that mean "the user's input is wrong" (exit code 2)."""
    from filters.config import DenoiserSpecError

    return (ScenarioError, DenoiserSpecError)


ExecutorOpt = Annotated[
    str,
    typer.Option("--executor", help="local (this process; a sweep: a process pool) or ray (pip install 'losim[ray]')."),
]
AddressOpt = Annotated[
    str | None, typer.Option("--address", help="Ray cluster address (with --executor ray).", callback=opts.address)
]


def _one_line(exc: Exception, scenario: Path) -> str:
    """``FILE: KEY: MESSAGE`` of an input error (a DenoiserSpecError knows only its key)."""
    if isinstance(exc, ScenarioError):
        return exc.one_line()
    return ScenarioError(scenario, getattr(exc, "key", ""), str(exc)).one_line()


@app.command()
def validate(scenario: Path, set_: SetOpt = None, strict: StrictOpt = False) -> None:
    """Validate SCENARIO (schema, presets, gains design) without running it."""
    from sim import api
    from sim.output.run_report import check_run_command, check_run_command_early
    from sim.output.run_tables import figure

    try:
        check_run_command_early(scenario, _sets(set_, strict), 1)  # what `losim run` will refuse, before the design
        built = api.resolve(scenario, _sets(set_, strict))
        check_run_command(built, 1)
    except _input_errors() as exc:
        _fail(_one_line(exc, scenario))
    import numpy as np

    typer.echo(f"{scenario}: ok ({built.scenario.name}, {built.n_ticks} ticks)")
    for axis, r in built.reports.items():
        poles = ", ".join(
            "z=0 (delay)" if not np.isfinite(p.real) else f"{p.real:.4g}{p.imag:+.4g}j" for p in r.poles_s
        )
        typer.echo(
            f"  {axis}: kp={r.kp:.5g} ki={r.ki:.5g}; closed-loop poles (rad/s): {poles}; bandwidth "
            f"{figure(r.bandwidth_hz)} Hz, resonance peak {figure(r.resonance_peak_db, '.2f')} dB, phase margin "
            f"{figure(r.phase_margin_deg, '.1f')} deg at {figure(r.crossover_hz)} Hz, gain margin "
            f"{figure(r.gain_margin_db, '.1f')} dB"
        )
        for note in r.notes:
            typer.echo(f"    note: {note}")
    from sim.core.loop_checks import loop_warnings, unstable_reason

    for ws in loop_warnings(built.loops, built.reports).values():
        for w in ws:
            typer.echo(f"  WARNING: {w}")
    if unstable_reason(built.loops, built.reports):  # only with controller.allow_unstable: else refused
        typer.echo("  WARNING: run as controller.allow_unstable asks: its status will be unstable_linear (exit 1)")


@app.command()
def run(
    scenario: Path,
    set_: SetOpt = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (default out/<name>).", callback=opts.out_dir)
    ] = None,
    seeds: Annotated[
        int, typer.Option("--seeds", min=1, max=opts.MAX_SEEDS, help="Number of seeds (runs) in the batch.")
    ] = 1,
    strict: StrictOpt = False,
) -> None:
    """Run SCENARIO: print its table, write DIR/metrics.json and DIR/recording.rrd."""
    from sim.output.run_report import run_and_write

    try:
        code = run_and_write(scenario, _sets(set_, strict), out, seeds)
    except _input_errors() as exc:
        _fail(_one_line(exc, scenario))
    raise typer.Exit(code)


@app.command()
def view(
    path: Path,
    web: Annotated[bool, typer.Option("--web", help="Serve the web viewer on 127.0.0.1.")] = False,
    web_port: Annotated[int, typer.Option(help="Web viewer port.", callback=opts.port)] = 9090,
    grpc_port: Annotated[int, typer.Option(help="Data port of the web viewer.", callback=opts.port)] = 9876,
) -> None:
    """Open a recording in the rerun viewer (or serve the web viewer with --web)."""
    from sim.output import viewer

    try:
        viewer.check_recording(path, read=False)  # before the ports (the file is read through last)
    except ScenarioError as exc:
        _fail(exc.one_line())
    if not web and (why := viewer.display_problem()) is not None:
        _usage_fail("view", "--web", f"not given, and {why}; --web serves the web viewer on 127.0.0.1 instead")
    if web:
        if web_port == grpc_port:
            _usage_fail(
                "view", "--web-port and --grpc-port", f"both are {web_port}; the web viewer needs two different ports"
            )
        for opt, port in (("--web-port", web_port), ("--grpc-port", grpc_port)):
            busy = opts.port_busy(port)
            if busy:
                _usage_fail("view", opt, f"127.0.0.1:{port} is not free ({busy}); choose another port")
    try:
        code = viewer.view(path, web=web, web_port=web_port, grpc_port=grpc_port)
    except ScenarioError as exc:  # not a readable recording: refused before any viewer starts
        _fail(exc.one_line())
    except viewer.ViewerError as exc:  # the viewer stopped with an error (its log is not shown)
        _usage_fail("view", "PATH", str(exc))
    raise typer.Exit(code)


@app.command()
def bench(
    scenario: Annotated[Path, typer.Option(help="Scenario to time.")] = Path("scenarios/quickstart.yaml"),
    duration_s: Annotated[
        float, typer.Option(help="Simulated time per measurement, s.", callback=opts.positive_finite)
    ] = 10.0,
    repeats: Annotated[int, typer.Option(min=1, max=opts.MAX_REPEATS, help="Repeats; the best is kept.")] = 3,
    batch_scenario: Annotated[Path, typer.Option(help="Scenario of the batch throughput measurement.")] = Path(
        "scenarios/compare_paper.yaml"
    ),
    batch_denoisers: Annotated[str, typer.Option(help="Denoisers of the batch measurement.")] = (
        "none,lowpass,wavelet-causal,kalman-ar2:from_gyro=true"
    ),
    batch_runs: Annotated[int, typer.Option(min=0, max=opts.MAX_SEEDS, help="Seeds in the batch (0: skip).")] = 64,
    batch_duration_s: Annotated[
        float, typer.Option(help="Simulated time of the batch, s.", callback=opts.positive_finite)
    ] = 4.0,
    denoiser_costs: Annotated[bool, typer.Option(help="Also time each denoiser per sample in the loop.")] = True,
) -> None:
    """Time the closed loop against a bare mj_step loop of the same model and steps."""

    def check_scenarios() -> None:
        _check_scenario(scenario, [])
        if batch_runs > 0 or denoiser_costs:
            _check_scenario(batch_scenario, [])

    if batch_runs > 0:
        specs = _denoiser_specs(batch_denoisers, "bench", "--batch-denoisers", then=check_scenarios)
    else:
        specs = []
        check_scenarios()
    from sim.tools import bench as tb

    try:
        # every loop resolved (every option checked) before the first timing
        builds = tb.prepare_bench(
            scenario, duration_s, batch_scenario, batch_duration_s, specs, batch_runs, denoiser_costs
        )
        tb.run_bench(scenario, duration_s, repeats, builds["single"])
        if batch_runs > 0:
            tb.run_batch_bench(batch_scenario, batch_duration_s, specs, batch_runs, builds["batch"])
        if denoiser_costs:
            tb.denoiser_costs(batch_scenario, list(tb.COSTS), builds=builds["costs"])
    except _input_errors() as exc:
        _fail(_one_line(exc, scenario))


def main() -> None:
    """The console script ``losim`` (and ``python -m sim.cli``): the app with its exit-code
    contract (``sim.cli_contract``, which also keeps the libraries' warnings quiet)."""
    app(prog_name="losim")
    sys.exit(0)


@app.command()
def compare(
    scenario: Path,
    denoisers: Annotated[
        str | None,
        typer.Option(
            "--denoisers",
            help="Comma-separated denoisers (default none,lowpass; not with --configs); "
            "name:param=value:param=value sets parameters, a value is YAML: "
            "lists and mappings as they are (wavelet-causal:thresholds_dps=[0.1,0.05]), a string holding : or , "
            "quoted.",
        ),
    ] = None,
    seeds: Annotated[
        int, typer.Option("--seeds", min=2, max=opts.MAX_SEEDS, help="Seeds per denoiser (common random numbers).")
    ] = 8,
    set_: SetOpt = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (default out/<name>-compare).", callback=opts.out_dir)
    ] = None,
    configs: Annotated[
        Path | None,
        typer.Option(
            "--configs",
            help="YAML file: configuration name -> list of KEY=VALUE overrides; the first is the "
            "reference (instead of --denoisers).",
        ),
    ] = None,
    strict: StrictOpt = False,
    executor: ExecutorOpt = "local",
    address: AddressOpt = None,
    seeds_per_task: Annotated[
        int | None,
        typer.Option(
            "--seeds-per-task", min=1, max=opts.MAX_SEEDS, help="With --executor ray: seeds per task (default: auto)."
        ),
    ] = None,
) -> None:
    """Compare configurations (or denoisers) in the loop on the same seeds: LOS error with CIs, paired differences."""
    _check_executor("compare", executor, address, scenario)
    if seeds_per_task is not None and executor != "ray":
        _usage_fail("compare", "--seeds-per-task", "batches of seeds are tasks of --executor ray")
    if configs is not None and denoisers is not None:
        _usage_fail(
            "compare",
            "--denoisers",
            "not with --configs (each configuration names its own denoiser: denoiser.name=... in its list)",
        )
    sets = _sets(set_, strict)
    try:
        if configs is None:
            specs = _denoiser_specs(
                denoisers or "none,lowpass", "compare", then=lambda: _check_scenario(scenario, sets, True)
            )
        else:
            from sim.studies.compare_configs import load_configs

            specs = []
            load_configs(configs)  # the file alone, before the simulation's libraries are loaded
            _check_scenario(scenario, sets)
        from sim.output.compare_report import compare_main

        code = compare_main(scenario, specs, seeds, sets, out, configs, executor, address, seeds_per_task)
    except ScenarioError as exc:
        _fail(exc.one_line())
    raise typer.Exit(code)


@app.command()
def sweep(
    sweep_file: Path,
    executor: ExecutorOpt = "local",
    address: AddressOpt = None,
    workers: Annotated[int, typer.Option("--workers", min=1, max=opts.MAX_WORKERS, help="Local worker processes.")] = 2,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (default out/<name>).", callback=opts.out_dir)
    ] = None,
    fresh: Annotated[bool, typer.Option("--fresh", help="Rerun every point, even those already stored.")] = False,
) -> None:
    """Run (or resume) a sweep: grid of overrides x denoisers x seeds, results appended."""
    from rich.console import Console

    from sim.core.outdir import resolve_out
    from sim.output.progress import Progress, counted
    from sim.studies.sweep import load_sweep, run_sweep

    _check_executor("sweep", executor, address, sweep_file)
    try:
        cfg = load_sweep(sweep_file)
        dest = resolve_out(out, [sweep_file], lambda: cfg.name, command="sweep", writer_name=cfg.name, keep=True)
        console = Console()
        tasks = {
            "checked": "points checked",
            "resolved": "loops resolved (gain designs, base motions)",
            "done": "sweep",
        }
        # the resolutions are counted as such: points that share their loops share one
        by_task = {tasks["resolved"]: counted("distinct resolutions")}
        with Progress("sweep", counted("points"), done_by_task=by_task) as prog:  # on stderr (sim.output.progress)

            def progress(stage: str, k: int, n: int) -> None:
                prog.update(tasks[stage], k, n)

            cfg, rows = run_sweep(sweep_file, dest, executor, address, workers, progress=progress, fresh=fresh)
    except ScenarioError as exc:
        _fail(exc.one_line())
    from sim.output.sweep_report import best_heatmap, summary_table  # matplotlib: after the work

    console.print(summary_table(cfg, rows))
    best_heatmap(cfg, rows, dest / "best_denoiser.png")
    console.print(f"wrote {dest}/best_denoiser.png")
    from sim.core.status import DIVERGED, UNSTABLE_STATUS

    diverged = [r for r in rows if r["status"] == DIVERGED]
    unstable = [r for r in rows if r["status"] == UNSTABLE_STATUS]
    if diverged:
        console.print(f"[red]{len(diverged)} of {len(rows)} points diverged[/red] (status diverged in the store)")
    if unstable:
        console.print(f"[red]{len(unstable)} of {len(rows)} points ran with an unstable linear loop[/red] (status "
                      "unstable_linear in the store: controller.allow_unstable)")  # fmt: skip
    if diverged or unstable:  # exit 1, as a diverged run: a point of this sweep is not ok
        raise typer.Exit(1)


@app.command("fit-gyro")
def fit_gyro(
    file: Path,
    column: Annotated[str, typer.Option("--column", help="Rate column to fit.", callback=opts.nonempty)],
    sample_hz: Annotated[
        float, typer.Option("--sample-hz", help="Sample rate of the record, Hz.", callback=opts.positive_finite)
    ],
    units: Annotated[str, typer.Option("--units", help="dps (deg/s) or rps (rad/s).")] = "dps",
    out: Annotated[Path, typer.Option("--out", help="Output folder.", callback=opts.out_dir)] = Path("out/fit-gyro"),
) -> None:
    """Characterise a gyro from a static record: PSD, Allan/IEEE 952 terms, AR(p); write presets."""
    from sim.tools.fitgyro import fit_gyro_main

    try:
        code = fit_gyro_main(file, column, sample_hz, units, out)
    except _input_errors() as exc:
        _fail(_one_line(exc, file))
    raise typer.Exit(code)


@app.command()
def denoise(
    files: Annotated[
        list[Path] | None, typer.Argument(help="Gyro recordings; none = the synthetic study only.")
    ] = None,
    column: Annotated[
        str, typer.Option("--column", help="Rate column of the recordings.", callback=opts.nonempty)
    ] = "gyro_x_dps",
    sample_hz: Annotated[
        float, typer.Option("--sample-hz", help="Sample rate of the recordings, Hz.", callback=opts.positive_finite)
    ] = 100.0,
    units: Annotated[str, typer.Option("--units", help="dps or rps.")] = "dps",
    denoisers: Annotated[str, typer.Option("--denoisers", help="Comma-separated denoisers (name:param=value).")] = (
        "kalman-ar2,wavelet,wavelet-causal,kalman-colored"
    ),
    out: Annotated[Path, typer.Option("--out", help="Output folder.", callback=opts.out_dir)] = Path("out/denoise"),
) -> None:
    """Offline study of the denoisers: the seed's Table 1, its 0.5 Hz test, error against truth."""

    def check_out() -> None:  # before the denoisers' and the study's imports (seconds)
        from sim.core.outdir import check_out_dir
        from sim.tools.gyro_record import check_records_memory

        try:
            check_out_dir(out, files or [], command="denoise")
            check_records_memory([Path(f) for f in files or []])  # each a regular file, all within memory
        except ScenarioError as exc:
            _fail(exc.one_line())

    specs = _denoiser_specs(denoisers, "denoise", then=check_out)
    from sim.tools.denoise import denoise_main

    try:
        code = denoise_main(files or [], column, sample_hz, units, specs, out)
    except _input_errors() as exc:
        _fail(_one_line(exc, files[0] if files else Path("denoise")))
    raise typer.Exit(code)


@app.command()
def analyze(
    scenario: Path,
    set_: SetOpt = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (default out/<name>-analyze).", callback=opts.out_dir)
    ] = None,
    strict: StrictOpt = False,
) -> None:
    """Linear-model analysis: margins, isolation, predicted LOS metrics and jitter budget, checked in the simulator."""
    _check_scenario(scenario, _sets(set_, strict), resolvable=True)
    from sim.output.analyze_report import analyze_main

    try:
        code = analyze_main(scenario, _sets(set_, strict), out)
    except _input_errors() as exc:
        _fail(_one_line(exc, scenario))
    raise typer.Exit(code)


if __name__ == "__main__":
    main()
