"""The command line's contract, end to end, through ``losim`` processes.

Bad input (``losim run`` and ``losim validate``): exit code 2, ONE line on stderr naming the
file, the dotted key (where there is one) and what is allowed, no traceback, and no output
folder (nor the hidden temporary folder of ``sim.core.atomic.atomic_dir``) left behind.  A loop
that diverges: exit code 1 and ``metrics.json`` with ``status: diverged``, its time and
reason.  ``--set`` overrides reach the resolved parameters written to ``metrics.json``.

Every fresh ``losim`` process spends about 2.5 s of CPU importing python-control, SciPy,
MuJoCo and numba before it reads its scenario: the ~35 bad-input invocations would cost
~90 s on our 2 cores.  So they run in a warm process server (:data:`_SERVER`): ONE python
process does the imports, then forks a child per invocation that executes the installed
``.venv/bin/losim`` script itself (``runpy``) with that argv, cwd and environment, its
stdout/stderr on files and its exit status the child's.  A few cases also run as plain
``.venv/bin/losim`` subprocesses, and must give byte-identical output: that keeps the
server honest.  The divergence and ``--set`` runs are plain subprocesses.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.paths import DATA as TEST_DATA

DATA = TEST_DATA / "scenarios"
MINIMAL = DATA / "minimal.yaml"
_SCRIPT = Path(sys.executable).with_name("losim")
LOSIM = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-c", "from sim.cli import app; app()"]


@dataclass(frozen=True)
class Case:
    """One bad input: the scenario, its ``--set`` items, the key and an 'allowed' pattern."""

    id: str
    file: Path
    sets: tuple[str, ...]
    key: str | None  # dotted key named on the line; None: the whole file is at fault
    allowed: str  # regex for the part of the line that says what is allowed
    commands: tuple[str, ...] = ("run", "validate")
    out_under_a_file: bool = False  # --out PARENT/a_file/out: the line names the --out path


CASES = [
    Case("unknown-key-top", MINIMAL, ("colour=blue",), "colour", r"unknown key; allowed here: .*duration_s"),
    Case(
        "unknown-key-nested",
        MINIMAL,
        ("gyro.noise.noise_density=0.01",),
        "gyro.noise.noise_density",
        r"unknown key; allowed here: .*noise_density_dps_rthz",
    ),
    Case(
        "unknown-key-dict-value",
        MINIMAL,
        ("gimbal.friction.azimuth.stiction_nm=0.1",),
        "gimbal.friction.azimuth.stiction_nm",
        r"unknown key; allowed here: coulomb_nm, viscous_nms_per_rad",
        ("validate",),
    ),
    Case(
        "unknown-key-list-element",
        MINIMAL,
        ("disturbance.base_rate.sines.1.amp=1",),
        "disturbance.base_rate.sines.1.amp",
        r"unknown key; allowed here: amplitude_dps, axis, frequency_hz, phase_deg",
        ("validate",),
    ),
    Case("wrong-type", MINIMAL, ("duration_s=ten",), "duration_s", r"valid number"),
    Case("negative", MINIMAL, ("gimbal.payload_mass_kg=-3",), "gimbal.payload_mass_kg", r"greater than 0"),
    # strict YAML: .nan and .inf are strings, which a number refuses
    Case("nan", MINIMAL, ("duration_s=.nan",), "duration_s", r"valid number \(got '\.nan'\); numbers are decimal"),
    Case(
        "inf",
        MINIMAL,
        ("gyro.noise.noise_density_dps_rthz=.inf",),
        "gyro.noise.noise_density_dps_rthz",
        r"valid number \(got '\.inf'\)",
    ),
    Case("overflow", MINIMAL, ("duration_s=1e400",), "duration_s", r"'1e400' is beyond the range of a float"),
    Case("rates-not-multiple", MINIMAL, ("control_hz=1500",), "control_hz", r"integer multiple of control_hz"),
    Case(
        "gyro-output-rate-from-preset",
        MINIMAL,
        ("gyro={preset: mpu6050}", "physics_hz=1500", "control_hz=500"),
        "gyro.output_hz",
        r"1000 from preset mpu6050\) must divide physics_hz",
        ("validate",),
    ),
    Case(
        "ar-noise-rate",
        MINIMAL,
        ("gyro.noise={model: ar, coefficients: [0.5], driving_std_dps: 0.1, sample_hz: 300}",),
        "gyro.noise.sample_hz",
        r"must divide physics_hz \(2000\)",
    ),
    Case(
        "white-hold-not-whole-steps",
        MINIMAL,
        ("gyro.white_hold_s=0.0003",),
        "gyro.white_hold_s",
        r"whole number of physics steps",
        ("validate",),
    ),
    Case(
        "missing-model-file",
        MINIMAL,
        ("gimbal.model_file=no_such_gimbal.xml",),
        "gimbal.model_file",
        r"no such MJCF file: .*no_such_gimbal\.xml",
    ),
    Case("malformed-yaml", DATA / "malformed.yaml", (), None, r"malformed YAML at line \d+"),
    Case("python-tag", DATA / "python_tag.yaml", (), "name", r"YAML tag not allowed \(only plain data"),
    Case(
        "python-tag-in-set",
        MINIMAL,
        ('name=!!python/object/apply:os.system ["echo hi"]',),
        "name",
        r"--set value: YAML tag not allowed .*!!python/object/apply:os\.system \(at column 1\)$",
        ("validate",),
    ),
    Case("not-a-mapping", DATA / "not_a_mapping.yaml", (), None, r"must be a YAML mapping", ("validate",)),
    # strict YAML (models/base/yamlio.py): bounded, no duplicate keys, no YAML 1.1 coercions
    Case("billion-laughs", DATA / "billion_laughs.yaml", (), "l4.7", r"more than 100,000 values once its aliases"),
    Case("duplicate-key", DATA / "duplicate_key.yaml", (), "gyro.preset", r"duplicate key \(lines 5 and 7;"),
    Case(
        "duplicate-key-in-set",
        MINIMAL,
        ("gyro={preset: adis16405, preset: mpu6050}",),
        "gyro.preset",
        r"--set value: duplicate key \(columns 2 and 21;",
        ("validate",),
    ),
    Case("set-hex", MINIMAL, ("duration_s=0x10",), "duration_s", r"valid number \(got '0x10'\); numbers are decimal"),
    Case("set-sexagesimal", MINIMAL, ("duration_s=1:30",), "duration_s", r"valid number \(got '1:30'\)", ("validate",)),
    Case(
        "set-yes-bool",
        MINIMAL,
        ("output.recording=yes",),
        "output.recording",
        r"valid boolean \(got 'yes'\); booleans are true or false",
        ("validate",),
    ),
    Case(
        "denoiser-param-yes",
        MINIMAL,
        ("denoiser.name=lowpass", "denoiser.params.cutoff_hz=yes"),
        "denoiser.params.cutoff_hz",
        r"valid number \(got 'yes'\)",
    ),
    Case("unknown-denoiser", MINIMAL, ("denoiser.name=wiener9",), "denoiser.name", r"known: .*lowpass.*none"),
    Case(
        "bad-denoiser-param",
        MINIMAL,
        ("denoiser.name=lowpass", "denoiser.params.cutoff_hz=-5"),
        "denoiser.params.cutoff_hz",
        r"greater than 0",
        ("validate",),
    ),
    Case("unknown-gyro-preset", MINIMAL, ("gyro.preset=no_such_gyro",), "gyro.preset", r"known: .*adis16405"),
    Case(
        "unknown-motor-preset",
        MINIMAL,
        ("motor.azimuth.preset=no_such_motor",),
        "motor.azimuth.preset",
        r"known presets: .*pittman_14204s004",
    ),
    Case(
        "controller-too-fast",
        MINIMAL,
        ("controller.closed_loop.natural_hz=150",),
        "controller.closed_loop.natural_hz",
        r"needs control_hz >= 1500",
    ),
    Case("set-without-equals", MINIMAL, ("duration_s",), "duration_s", r"--set takes KEY=VALUE"),
    Case("missing-scenario-file", DATA / "no_such_scenario.yaml", (), None, r"no such scenario file"),
    Case("out-under-a-file", MINIMAL, (), None, r"--out: .*a_file is a file, not a folder", ("run",), True),
]
PAIRS = [(c, cmd) for c in CASES for cmd in c.commands]


def _env(home: Path) -> dict[str, str]:
    env = dict(os.environ)
    # rerun writes analytics to the home folder on first use (docs/conventions.md §10)
    env.update(XDG_CONFIG_HOME=str(home / "config"), XDG_DATA_HOME=str(home / "data"), COLUMNS="200")
    return env


def _losim(args: list[str], cwd: Path, home: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        LOSIM + args, cwd=cwd, env=_env(home), capture_output=True, text=True, timeout=timeout, check=False
    )


def _out(case: Case, parent: Path) -> Path:
    return parent / "a_file" / "out" if case.out_under_a_file else parent / "out"


def _argv(case: Case, cmd: str, out: Path) -> list[str]:
    args = [cmd, str(case.file)]
    for s in case.sets:
        args += ["--set", s]
    if cmd == "run":
        args += ["--out", str(out)]
    return args


@pytest.fixture(scope="module")
def home(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("home")


#: The warm process server: reads a JSON list of jobs on stdin, runs each in a forked child
#: that executes the losim script, prints the exit codes as JSON.
_SERVER = r"""
import json, os, runpy, sys, traceback
import sim.cli, sim.output.run_report, sim.core.results, sim.core.runner, sim.core.scenario  # the expensive imports
from tests.paths import DATA as TEST_DATA
script, jobs = sys.argv[1], json.load(sys.stdin)
codes = []
for job in jobs:
    sys.stdout.flush(); sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            os.chdir(job["cwd"])
            for fd, name in ((1, "stdout"), (2, "stderr")):
                os.dup2(os.open(job[name], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644), fd)
            sys.argv = [script] + job["argv"]
            try:
                runpy.run_path(script, run_name="__main__")
                code = 0
            except SystemExit as exc:  # what the interpreter does with it
                if exc.code is None or isinstance(exc.code, int):
                    code = exc.code or 0
                else:
                    print(exc.code, file=sys.stderr)
            except BaseException:
                sys.excepthook(*sys.exc_info())
        except BaseException:
            traceback.print_exc()
        finally:
            sys.stdout.flush(); sys.stderr.flush()
            os._exit(code)
    codes.append(os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
print(json.dumps(codes))
"""
#: Cases also run as plain ``.venv/bin/losim`` processes (one per kind of failure path).
REAL = [("unknown-key-nested", "run"), ("malformed-yaml", "validate"), ("missing-scenario-file", "run")]


def _served(jobs: list[dict], home: Path) -> list[subprocess.CompletedProcess]:
    """Run ``jobs`` (argv, cwd) through :data:`_SERVER`; return them as completed processes."""
    for i, job in enumerate(jobs):
        job["stdout"] = str(home / f"job{i}.out")
        job["stderr"] = str(home / f"job{i}.err")
    env = _env(home) | {"OPENBLAS_NUM_THREADS": "1"}  # no BLAS threads across fork()
    server = subprocess.run(
        [sys.executable, "-c", _SERVER, LOSIM[0] if _SCRIPT.is_file() else "-"],
        input=json.dumps(jobs),
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert server.returncode == 0, server.stderr
    codes = json.loads(server.stdout)
    return [
        subprocess.CompletedProcess(job["argv"], code, Path(job["stdout"]).read_text(), Path(job["stderr"]).read_text())
        for job, code in zip(jobs, codes, strict=True)
    ]


@pytest.fixture(scope="module")
def bad_results(tmp_path_factory, home) -> dict:
    """Every bad-input invocation: ``{(id, cmd): (process, --out parent)}``."""
    if not _SCRIPT.is_file() or not hasattr(os, "fork"):
        pytest.skip("needs the installed losim script and fork()")
    parents = {(c.id, cmd): tmp_path_factory.mktemp(f"{c.id}-{cmd}") for c, cmd in PAIRS}
    for c, cmd in PAIRS:
        if c.out_under_a_file:
            (parents[c.id, cmd] / "a_file").write_text("not a folder\n")
    jobs = [{"argv": _argv(c, cmd, _out(c, parents[c.id, cmd])), "cwd": str(parents[c.id, cmd])} for c, cmd in PAIRS]
    procs = _served(jobs, tmp_path_factory.mktemp("served"))
    return {(c.id, cmd): (proc, parents[c.id, cmd]) for (c, cmd), proc in zip(PAIRS, procs, strict=True)}


@pytest.mark.parametrize(("case_id", "cmd"), REAL, ids=[f"{c}-{cmd}" for c, cmd in REAL])
def test_real_process_matches_served(bad_results, tmp_path, home, case_id: str, cmd: str) -> None:
    """A plain ``.venv/bin/losim`` process says exactly what the served one said."""
    case = next(c for c in CASES if c.id == case_id)
    served, served_parent = bad_results[(case_id, cmd)]
    real = _losim(_argv(case, cmd, tmp_path / "out"), cwd=tmp_path, home=home)
    assert (real.returncode, real.stdout, real.stderr) == (served.returncode, served.stdout, served.stderr)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("case", "cmd"), PAIRS, ids=[f"{c.id}-{cmd}" for c, cmd in PAIRS])
def test_bad_input_is_one_line_exit_2(bad_results, case: Case, cmd: str) -> None:
    proc, parent = bad_results[(case.id, cmd)]
    assert "Traceback" not in proc.stdout + proc.stderr
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    line = lines[0]
    # FILE: KEY: MESSAGE (or FILE: MESSAGE when the whole file is at fault)
    named = _out(case, parent) if case.out_under_a_file else case.file
    where = f"{named}: {case.key}: " if case.key else f"{named}: "
    assert line.startswith(f"losim: {where}"), line
    assert re.search(case.allowed, line), line
    # no output folder, no hidden temporary folder: the parent is as it was
    assert sorted(p.name for p in parent.iterdir()) == (["a_file"] if case.out_under_a_file else [])


def test_oversize_and_deeply_nested_files_are_refused_in_one_line(tmp_path, home) -> None:
    """A file over 1 MB, and 10,000 nested lists: one line, exit 2, no output folder."""
    files = {
        "big.yaml": (
            "name: big\nduration_s: 2.5\ndescription: " + "x" * 1_000_000 + "\n",
            r"larger than 1,000,000 bytes",
        ),
        "deep.yaml": ("name: deep\nduration_s: " + "[" * 10_000 + "]" * 10_000 + "\n", r"nest"),
    }
    jobs = []
    for name, (text, _) in files.items():
        (tmp_path / name).write_text(text)
        for cmd in ("run", "validate"):
            argv = [cmd, str(tmp_path / name)] + (["--out", str(tmp_path / f"out-{name}")] if cmd == "run" else [])
            jobs.append({"argv": argv, "cwd": str(tmp_path)})
    if not _SCRIPT.is_file() or not hasattr(os, "fork"):
        pytest.skip("needs the installed losim script and fork()")
    procs = _served(jobs, home)
    for job, proc in zip(jobs, procs, strict=True):
        name = Path(job["argv"][1]).name
        assert proc.returncode == 2 and proc.stdout == "", proc.stderr
        assert len(proc.stderr.splitlines()) == 1 and len(proc.stderr) < 300, proc.stderr[:500]
        assert proc.stderr.startswith(f"losim: {tmp_path / name}: ") and re.search(files[name][1], proc.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(files)


def test_yaml_tag_builds_nothing(bad_results) -> None:
    """The tag's command (``echo hi``) never ran: its output would be on stdout."""
    for cmd in ("run", "validate"):
        proc, _ = bad_results[("python-tag", cmd)]
        assert "hi" not in proc.stdout.split()


def _gains(kp: float) -> str:
    """Gains on both axes; an unstable loop is allowed to run (else it is refused up front)."""
    gains = f"gains: {{azimuth: {{kp: {kp}, ki: 0}}, elevation: {{kp: {kp}, ki: 0}}}}"
    return f"controller={{{gains}, allow_unstable: true}}"


def test_diverging_loop_exit_1_with_status(tmp_path, home) -> None:
    """kp = 1e4 (phase margin about -90 deg) with a 100 kV supply: the payload rate runs away
    within milliseconds and the run stops as diverged, its metrics still written (at 10 kV
    the supply clamp bounds some seeds' runaway to a limit cycle below the divergence rate)."""
    out = tmp_path / "out"
    proc = _losim(
        [
            "run",
            str(MINIMAL),
            "--out",
            str(out),
            "--set",
            "motor.amplifier.supply_v=1e5",
            "--set",
            "controller.closed_loop=null",
            "--set",
            _gains(1e4),
        ],
        cwd=tmp_path,
        home=home,
    )
    assert "Traceback" not in proc.stdout + proc.stderr
    assert proc.returncode == 1, proc.stdout + proc.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["status"] == "diverged"
    duration = doc["parameters"]["duration_s"]
    assert isinstance(doc["time_s"], float) and 0 < doc["time_s"] < duration
    assert doc["time_s"] < 0.5  # it really blew up, not a slow drift near the end
    assert isinstance(doc["reason"], str) and doc["reason"]
    assert "diverged" in proc.stdout
    # the output folder replaced the temporary one: nothing hidden is left beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_set_overrides_reach_resolved_parameters(tmp_path, home) -> None:
    """A nested key, a list element and a tuple element, as the written parameters show."""
    out = tmp_path / "out"
    proc = _losim(
        [
            "run",
            str(MINIMAL),
            "--out",
            str(out),
            "--set",
            "gimbal.friction.elevation.coulomb_nm=0.03",
            "--set",
            "disturbance.base_rate.sines.1.amplitude_dps=4.5",
            "--set",
            "gimbal.imbalance_m.2=0.0007",
            "--set",
            "output.recording=false",
        ],
        cwd=tmp_path,
        home=home,
    )
    assert "Traceback" not in proc.stdout + proc.stderr
    assert proc.returncode == 0, proc.stdout + proc.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["status"] == "ok"
    par = doc["parameters"]
    assert par["gimbal"]["friction"]["elevation"]["coulomb_nm"] == 0.03
    assert par["gimbal"]["friction"]["azimuth"]["coulomb_nm"] == 0.01  # untouched sibling
    sines = par["disturbance"]["base_rate"]["sines"]
    assert [s["amplitude_dps"] for s in sines] == [2.0, 4.5]
    assert sines[1]["axis"] == "pitch"  # the rest of the element is kept
    assert par["gimbal"]["imbalance_m"] == [0.001, 0.0, 0.0007]
    assert not (out / "recording.rrd").exists()
    for axis in ("azimuth", "elevation"):
        assert math.isfinite(doc["axes"][axis]["jitter_rms_urad"])
