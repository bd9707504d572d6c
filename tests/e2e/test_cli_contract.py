"""The exit-code contract of every command (``docs/errors.md``), end to end (issue 9).

Families 3, 6, 7 and 10 of the hardening issue: a stage that would hang or exhaust the
machine is refused up front with its stated limit; command-line usage errors and every
bad value of every option are ONE line and exit 2; an unexpected exception is ONE line
naming the trace file, exit 3; a MuJoCo instability and metrics that overflow end the run
``diverged``, never ``ok``.

Each refusal asserts: exit 2, no traceback, an empty stdout, exactly one stderr line
starting ``losim: `` and naming the file and key (or the command and option), nothing
created in the working folder (the output folder would go there) nor a crash file in
``$TMPDIR``, and a wall time under 5 s (after the imports: the invocations run in a warm
process server, forked per job, as in ``tests/e2e/test_cli.py``).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from tests.paths import DATA, ROOT

MINIMAL = DATA / "scenarios" / "minimal.yaml"
QS = ROOT / "scenarios" / "quickstart.yaml"
REFUSAL_S = 5.0  # the contract's bound for anything refused (a hang guard, generous)

_SERVER = r"""
import json, os, sys, time, runpy
import sim.cli, sim.output.run_report, sim.core.results, sim.core.runner, sim.core.scenario  # the imports
import sim.tools.fitgyro, sim.tools.denoise, sim.output.compare_report, sim.output.analyze_report
jobs = json.load(sys.stdin)
out = []
for job in jobs:
    sys.stdout.flush(); sys.stderr.flush()
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            os.chdir(job["cwd"])
            os.environ.update(job["env"])
            for fd, name in ((1, "stdout"), (2, "stderr")):
                os.dup2(os.open(job[name], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644), fd)
            sys.argv = ["losim"] + job["argv"]
            try:
                sim.cli.main()
                code = 0
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        finally:
            sys.stdout.flush(); sys.stderr.flush()
            os._exit(code)
    code = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
    out.append([code, time.monotonic() - t0])
print(json.dumps(out))
"""


@dataclass(frozen=True)
class Refusal:
    """One refused invocation: argv (``{F}`` is the fixtures folder), the line's start
    (after ``losim: ``) and a pattern of what it must say."""

    id: str
    argv: tuple[str, ...]
    where: str
    says: str


def _s(*sets: str) -> tuple[str, ...]:
    return tuple(x for s in sets for x in ("--set", s))


M = str(MINIMAL)
_GAINS = "controller.gains={azimuth: {kp: 1e300, ki: 1e300}, elevation: {kp: 1e300, ki: 1e300}}"
_RANDOM_BASE = "disturbance.base_rate.random=[{axis: pitch, psd: [[1, 0.05], [10, 0.05]]}]"

REFUSALS = [
    # family 3 and 10: stages bounded, resources stated
    Refusal("duration-1e12-validate", ("validate", M, *_s("duration_s=1e12")), f"{M}: duration_s: ", r"at most"),
    Refusal("duration-1e12-run", ("run", M, *_s("duration_s=1e12"), "--out", "out"), f"{M}: duration_s: ", "ticks"),
    # a streamed run holds nothing per tick but its random base-motion records (8 bytes per
    # tick per component): 1e7 s of one at 1 kHz is 80 GB
    Refusal(
        "duration-1e7-run",
        ("run", M, *_s("duration_s=1e7", _RANDOM_BASE), "--out", "out"),
        f"{M}: duration_s: ",
        r"needs about [\d.e+]+ GiB of memory .*this machine has [\d.]+ GiB available",
    ),
    Refusal(
        "duration-1e7-validate", ("validate", M, *_s("duration_s=1e7", _RANDOM_BASE)), f"{M}: duration_s: ", "memory"
    ),
    Refusal(
        "calibration-1e9",
        ("run", M, *_s("gyro.startup_calibration_s=1e9"), "--out", "out"),
        f"{M}: gyro.startup_calibration_s: ",
        "GiB of memory",
    ),
    Refusal(
        "latency-100",
        ("run", M, *_s("gyro.latency_s=100"), "--out", "out"),
        f"{M}: gyro.latency_s: ",
        r"at most 64 .*cube",
    ),
    Refusal("latency-5-validate", ("validate", M, *_s("gyro.latency_s=5")), f"{M}: gyro.latency_s: ", "at most 64"),
    Refusal("physics-rate", ("validate", M, *_s("physics_hz=1e8")), f"{M}: physics_hz: ", "at most 1000"),
    Refusal("physics-frac", ("validate", M, *_s("physics_hz=4000.0000000001")), f"{M}: control_hz: ", "integer"),
    Refusal(
        "exposure-longer-than-run",
        ("run", M, *_s("metrics.exposure_s=100"), "--out", "out"),
        f"{M}: metrics.exposure_s: ",
        "longer than metrics.window_s",
    ),
    # family 7: what crashed with a traceback
    Refusal(
        "gains-1e300",
        ("run", M, *_s("controller.closed_loop=null", _GAINS), "--out", "out"),
        f"{M}: controller.gains.azimuth.kp: ",
        "outside the sane range",
    ),
    Refusal("gyro-bandwidth-1e300", ("validate", M, *_s("gyro.bandwidth_hz=1e300")), f"{M}: gyro.bandwidth_hz: ", ""),
    Refusal(
        "denoisers-empty",
        ("compare", M, "--denoisers", ",,,", "--seeds", "2", "--out", "out"),
        "compare: --denoisers: ",
        "names no denoiser",
    ),
    Refusal(
        "denoisers-twice",
        ("compare", M, "--denoisers", "none,none", "--seeds", "2", "--out", "out"),
        "compare: --denoisers: ",
        "given twice",
    ),
    Refusal(
        "denoisers-same-after-defaults",
        ("compare", M, "--denoisers", "lowpass,lowpass:cutoff_hz=150", "--seeds", "2", "--out", "out"),
        "compare: --denoisers: ",
        "'lowpass:cutoff_hz=150' is the same denoiser as 'lowpass' once its parameters are completed",
    ),
    Refusal("bench-repeats-0", ("bench", "--repeats", "0"), "bench: --repeats: ", "greater than or equal to 1"),
    Refusal("bench-batch-runs-neg", ("bench", "--batch-runs", "-5"), "bench: --batch-runs: ", "greater than or equal"),
    Refusal("bench-duration-nan", ("bench", "--duration-s", "nan"), "bench: --duration-s: ", "finite number > 0"),
    Refusal("bench-duration-neg", ("bench", "--batch-duration-s", "-1"), "bench: --batch-duration-s: ", "finite"),
    Refusal(
        "view-port-70000", ("view", "{F}/rec.rrd", "--web", "--web-port", "70000"), "view: --web-port: ", "1..65535"
    ),
    Refusal("view-port-0", ("view", "{F}/rec.rrd", "--web", "--grpc-port", "0"), "view: --grpc-port: ", "1..65535"),
    Refusal(
        "view-same-ports",
        ("view", "{F}/rec.rrd", "--web", "--web-port", "9500", "--grpc-port", "9500"),
        "view: --web-port and --grpc-port: ",
        "two different ports",
    ),
    Refusal("view-not-rrd", ("view", "{F}/const.csv"), "{F}/const.csv: ", r"not a rerun recording"),
    Refusal("view-folder", ("view", "{F}"), "{F}: ", "is a folder"),
    Refusal("seeds-0", ("run", M, "--seeds", "0"), "run: --seeds: ", "greater than or equal to 1"),
    Refusal("seeds-huge", ("run", M, "--seeds", "100000000"), "run: --seeds: ", "less than or equal to 10000"),
    Refusal("seeds-not-int", ("run", M, "--seeds", "abc"), "run: --seeds: ", "integer"),
    Refusal("compare-seeds-1", ("compare", M, "--seeds", "1"), "compare: --seeds: ", "greater than or equal to 2"),
    Refusal("workers-0", ("sweep", str(DATA / "sweeps" / "small.yaml"), "--workers", "0"), "sweep: --workers: ", ""),
    Refusal("out-empty", ("run", M, "--out", ""), "run: --out: ", "not the current folder"),
    Refusal(
        "out-parent",
        ("fit-gyro", "{F}/noise.csv", "--column", "c", "--sample-hz", "1", "--out", ".."),
        "fit-gyro: --out: ",
        "current folder or one of its parents",
    ),
    Refusal(
        "address-bad",
        ("sweep", str(DATA / "sweeps" / "small.yaml"), "--executor", "ray", "--address", ""),
        "sweep: --address: ",
        "HOST:PORT",
    ),
    Refusal(
        "bench-denoisers-empty",
        ("bench", "--batch-denoisers", ",,,"),
        "bench: --batch-denoisers: ",
        "names no denoiser",
    ),
    Refusal("missing-argument", ("run",), "run: SCENARIO: ", "missing"),
    Refusal("unknown-option", ("run", M, "--bogus"), "run: --bogus: ", "no such option"),
    Refusal("unknown-command", ("bogus",), "bogus: ", "no such command; the commands are validate, run, view"),
    Refusal(
        "fit-constant",
        ("fit-gyro", "{F}/const.csv", "--column", "gyro_z_dps", "--sample-hz", "100", "--out", "out"),
        "{F}/const.csv: --column: ",
        "constant",
    ),
    Refusal(
        "fit-zero",
        ("fit-gyro", "{F}/zero.csv", "--column", "gyro_z_dps", "--sample-hz", "100", "--out", "out"),
        "{F}/zero.csv: --column: ",
        "constant",
    ),
    Refusal(
        "fit-1e300",
        ("fit-gyro", "{F}/huge.csv", "--column", "gyro_z_dps", "--sample-hz", "100", "--out", "out"),
        "{F}/huge.csv: --column: ",
        "beyond any gyro's range",
    ),
    Refusal(
        "fit-no-rows",
        ("fit-gyro", "{F}/empty.csv", "--column", "gyro_z_dps", "--sample-hz", "100", "--out", "out"),
        "{F}/empty.csv: --column: ",
        "no data rows",
    ),
    Refusal(
        "fit-folder",
        ("fit-gyro", "{F}", "--column", "gyro_z_dps", "--sample-hz", "100", "--out", "out"),
        "{F}: ",
        "folder",
    ),
    Refusal(
        "fit-sample-hz-nan",
        ("fit-gyro", "{F}/const.csv", "--column", "gyro_z_dps", "--sample-hz", "nan"),
        "fit-gyro: --sample-hz: ",
        "finite",
    ),
    Refusal(
        "fit-sample-hz-1e300",
        ("fit-gyro", "{F}/noise.csv", "--column", "gyro_z_dps", "--sample-hz", "1e300", "--out", "out"),
        "fit-gyro: --sample-hz: ",
        r"1e\+300 is outside the sane range",  # every float option is within the number bound
    ),
    Refusal(
        "fit-column-empty",
        ("fit-gyro", "{F}/const.csv", "--column", "", "--sample-hz", "100"),
        "fit-gyro: --column: ",
        "empty",
    ),
    Refusal(
        "denoise-constant",
        ("denoise", "{F}/const.csv", "--column", "gyro_z_dps", "--sample-hz", "100", "--out", "out"),
        "{F}/const.csv: --column: ",
        "constant",
    ),
    Refusal("denoise-sample-hz-neg", ("denoise", "--sample-hz", "-1"), "denoise: --sample-hz: ", "finite"),
    Refusal("scenario-binary", ("validate", "{F}/binary.yaml"), "{F}/binary.yaml: ", ""),
    Refusal("scenario-list", ("validate", "{F}/list.yaml"), "{F}/list.yaml: ", "mapping"),
    Refusal("scenario-scalar", ("run", "{F}/scalar.yaml", "--out", "out"), "{F}/scalar.yaml: ", "mapping"),
    Refusal("scenario-latin1", ("validate", "{F}/latin1.yaml"), "{F}/latin1.yaml: ", ""),
    Refusal("scenario-folder", ("validate", "{F}"), "{F}: ", ""),
    Refusal("scenario-missing", ("analyze", "{F}/nope.yaml", "--out", "out"), "{F}/nope.yaml: ", "no such"),
]


def _fixtures(folder: Path) -> None:
    t = np.arange(2000) / 100.0
    rng = np.random.default_rng(1)

    def csv(name: str, values) -> None:
        rows = "".join(f"{a:.2f},{float(v)!r}\n" for a, v in zip(t, values, strict=True))
        (folder / name).write_text("t_s,gyro_z_dps\n" + rows)

    csv("const.csv", [1.5] * t.size)
    csv("zero.csv", [0.0] * t.size)
    csv("huge.csv", list(1e300 * rng.standard_normal(t.size)))
    csv("noise.csv", list(0.1 * rng.standard_normal(t.size)))
    (folder / "empty.csv").write_text("t_s,gyro_z_dps\n")
    (folder / "binary.yaml").write_bytes(b"\x00\x01\x02\xff\xfe not text")
    (folder / "list.yaml").write_text("- a\n- b\n")
    (folder / "scalar.yaml").write_text("42\n")
    (folder / "latin1.yaml").write_bytes("name: caf\u00e9\n".encode("latin-1"))
    (folder / "rec.rrd").write_bytes(b"RRF2" + bytes(64))


def _env(home: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update(XDG_CONFIG_HOME=str(home / "config"), XDG_DATA_HOME=str(home / "data"), COLUMNS="200")
    env["OPENBLAS_NUM_THREADS"] = "1"  # no BLAS threads across fork()
    env.pop("LOSIM_TEST_CRASH", None)
    return env


def _serve(jobs: list[dict], home: Path) -> list[tuple[int, float, str, str]]:
    """Run ``jobs`` in the warm server; ``(exit code, wall s, stdout, stderr)`` each."""
    for i, job in enumerate(jobs):
        job["stdout"] = str(home / f"job{i}.out")
        job["stderr"] = str(home / f"job{i}.err")
    server = subprocess.run(
        [sys.executable, "-c", _SERVER],
        input=json.dumps(jobs),
        env=_env(home),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert server.returncode == 0, server.stderr[-3000:]
    res = json.loads(server.stdout)
    return [
        (code, wall, Path(j["stdout"]).read_text(), Path(j["stderr"]).read_text())
        for j, (code, wall) in zip(jobs, res, strict=True)
    ]


@pytest.fixture(scope="module")
def home(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("home")


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("fixtures")
    _fixtures(folder)
    return folder


@pytest.fixture(scope="module")
def refused(tmp_path_factory, home, fixtures) -> dict[str, tuple]:
    """Every refusal, run once: ``{id: (code, wall, stdout, stderr, cwd, tmpdir)}``."""
    jobs, dirs = [], []
    for r in REFUSALS:
        cwd = tmp_path_factory.mktemp(f"cwd-{r.id}")
        tmp = tmp_path_factory.mktemp(f"tmp-{r.id}")
        argv = [a.replace("{F}", str(fixtures)) for a in r.argv]
        jobs.append({"argv": argv, "cwd": str(cwd), "env": {"TMPDIR": str(tmp)}})
        dirs.append((cwd, tmp))
    results = _serve(jobs, home)
    return {r.id: (*res, *d) for r, res, d in zip(REFUSALS, results, dirs, strict=True)}


@pytest.mark.parametrize("case", REFUSALS, ids=[r.id for r in REFUSALS])
def test_refused_in_one_line_exit_2(refused, fixtures, case: Refusal) -> None:
    code, wall, out, err, cwd, tmp = refused[case.id]
    assert "Traceback" not in out + err
    assert code == 2, err
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    where = case.where.replace("{F}", str(fixtures))
    assert lines[0].startswith(f"losim: {where}"), lines[0]
    assert re.search(case.says, lines[0]), lines[0]
    assert list(cwd.iterdir()) == [], "an output folder (or a file) was left in the working folder"
    assert list(tmp.iterdir()) == [], "a crash report was written for an input error"
    assert wall < REFUSAL_S, f"refused after {wall:.1f} s"


def test_unexpected_exception_is_one_line_exit_3_with_the_trace_file(tmp_path, home) -> None:
    """The test hook LOSIM_TEST_CRASH raises inside the command: exit 3, one line naming
    the exception and the trace file, which holds the traceback; no output folder."""
    cwd, tmp = tmp_path / "cwd", tmp_path / "tmp"
    cwd.mkdir()
    tmp.mkdir()
    job = {"argv": ["run", M, "--out", "out"], "cwd": str(cwd), "env": {"TMPDIR": str(tmp), "LOSIM_TEST_CRASH": "run"}}
    ((code, _wall, out, err),) = _serve([job], home)
    assert code == 3, err
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    m = re.fullmatch(r"losim: internal error: RuntimeError: .*; the full trace is in (\S+); please report it", lines[0])
    assert m, lines[0]
    trace = Path(m.group(1))
    assert trace.parent == tmp and trace.name.startswith("losim-crash-")
    text = trace.read_text()
    assert "Traceback (most recent call last)" in text and "LOSIM_TEST_CRASH" in text
    assert list(cwd.iterdir()) == []


def _run_diverged(tmp_path: Path, home: Path, *sets: str) -> tuple[int, str, str, dict]:
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    job = {"argv": ["run", M, "--out", "out", *_s(*sets)], "cwd": str(cwd), "env": {}}
    ((code, _wall, out, err),) = _serve([job], home)
    return code, out, err, json.loads((cwd / "out" / "metrics.json").read_text())


def test_mujoco_instability_ends_the_run_diverged(tmp_path, home) -> None:
    """A base-rate PSD of 1e300 made MuJoCo warn and reset (it does not raise), and the run
    was reported ok with a rate error of 0.0.  Inputs are bounded now (every number 0 or
    1e-12..1e12 in magnitude), but the largest linear vibration they allow, with the
    divergence rate raised out of the way, still drives MuJoCo unstable: exit 1, diverged,
    the warning named, an empty stderr (MuJoCo's text kept off it) and no MUJOCO_LOG.TXT in
    the working folder."""
    code, out, err, doc = _run_diverged(
        tmp_path,
        home,
        "metrics.divergence_rate_dps=1e12",
        "gyro.range_dps=1e12",
        "disturbance.linear_vibration.random=[{axis: z, psd: [[5, 1e12], [200, 1e12]]}]",
    )
    assert code == 1, err
    # nothing but the documented progress lines (a line every 10 s once a run takes over 2 s)
    assert all(re.match(r"losim run: \d+% \(", ln) for ln in err.splitlines()), err
    assert doc["status"] == "diverged"
    assert doc["reason"].startswith("MuJoCo: NaN, Inf or huge value"), doc["reason"]
    assert "diverged" in out
    assert sorted(p.name for p in (tmp_path / "cwd").iterdir()) == ["out"]


def test_metrics_that_overflow_are_a_divergence_not_ok(monkeypatch) -> None:
    """A command step of 1e300 deg/s was status ok with null metrics (the loop's signals
    stay finite, their squares overflow).  Such inputs are refused up front now; the guard
    behind it stays: a finished run whose signals are made to overflow in the metrics (here
    run 0's true rate, as the metrics accumulate it) ends diverged with the metrics named,
    and a run that is left alone stays ok."""
    from sim import api
    from sim.core import runner
    from sim.core.metrics_stream import MetricsAccumulator
    from sim.core.results import run_metrics

    class Overflowing(MetricsAccumulator):
        def add(self, k0, los, rate_true, cmd, gyro_err):
            rate_true = rate_true.copy()
            rate_true[:, 0] *= 1e200  # run 0 only: its rate error squares to inf
            super().add(k0, los, rate_true, cmd, gyro_err)

    built = api.resolve(MINIMAL, ["output.recording=false", "duration_s=2.5"])
    monkeypatch.setattr(runner, "MetricsAccumulator", Overflowing)
    res = runner.simulate(built, [1, 2], keep=False)
    out = run_metrics(res, predict=False)
    assert out[0]["status"] == "diverged" and out[0]["reason"].startswith("metrics not finite: "), out[0]
    assert "rate_error_rms_dps" in out[0]["reason"]
    assert out[1]["status"] == "ok" and all(v is not None for v in out[1]["axes"]["azimuth"].values())


def test_help_still_works(home) -> None:
    jobs = [{"argv": argv, "cwd": str(home), "env": {}} for argv in (["--help"], ["run", "--help"])]
    root, run = _serve(jobs, home)
    assert root[0] == 0 and "Usage" in root[2] and "validate" in root[2]
    assert run[0] == 0 and "--seeds" in run[2]


def test_cli_runner_gets_the_same_contract(tmp_path, monkeypatch) -> None:
    """Through typer's CliRunner (in process, ``app`` itself): a usage error is one line,
    exit 2; the crash hook is one line, exit 3."""
    from typer.testing import CliRunner

    from sim.cli import app

    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    r = runner.invoke(app, ["run", M, "--seeds", "0"])
    assert r.exit_code == 2
    assert r.output.strip().splitlines() == ["losim: run: --seeds: Input should be greater than or equal to 1"]
    monkeypatch.setenv("LOSIM_TEST_CRASH", "validate")
    r = runner.invoke(app, ["validate", M])
    assert r.exit_code == 3
    assert re.match(r"losim: internal error: RuntimeError: .*losim-crash-", r.output.strip())
