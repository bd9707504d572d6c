"""Nonsense that validates field by field is refused at the command line as bad input: exit
code 2, one line ``losim: FILE: KEY: MESSAGE``, nothing written (``sim.core.scenario_checks``,
``sim.tools.gyro_record_checks``, the denoiser spec's brackets and quotes).

The invocations run in ``tests.e2e.test_cli``'s warm process server (one import, a fork per
invocation of the installed ``losim`` script), as that module's bad-input cases do.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from tests.e2e.test_cli import _SCRIPT, MINIMAL, _served

STEP = "command.steps=[{axis: azimuth, start_s: 1, amplitude_dps: 1.0e11}]"
SINE = "command.sines=[{axis: elevation, amplitude_dps: 1, frequency_hz: 700}]"

#: (id, argv after the command's own file argument, commands, the file named, key, pattern)
SCENARIO_CASES = [
    ("no-complete-window", ["--set", "duration_s=1.5005"], "duration_s", r"the metrics need at least 1002"),
    ("window-under-a-tick", ["--set", "metrics.window_s=0.0004"], "metrics.window_s", r"0 control tick"),
    ("exposure-under-a-tick", ["--set", "metrics.exposure_s=0.0001"], "metrics.exposure_s", r"at least 0\.002 s"),
    ("command-step-1e300", ["--set", STEP], "command.steps.0.amplitude_dps", r"reaches 1e\+11 deg/s"),
    ("command-sine-above-nyquist", ["--set", SINE], "command.sines.0.frequency_hz", r"not below half the control"),
    (
        "base-sine-above-nyquist",
        ["--set", "disturbance.base_rate.sines.0.frequency_hz=600"],
        "disturbance.base_rate.sines.0.frequency_hz",
        r"600 Hz is not below half the control rate \(500 Hz\)",
    ),
    ("gyro-bandwidth", ["--set", "gyro.bandwidth_hz=1000"], "gyro.bandwidth_hz", r"half the physics rate"),
]
PAIRS = [(c, cmd) for c in SCENARIO_CASES for cmd in ("run", "validate")]


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> dict:
    """Every invocation: ``{id: (process, the folder it ran in, the file it names)}``."""
    if not _SCRIPT.is_file() or not hasattr(os, "fork"):
        pytest.skip("needs the installed losim script and fork()")
    jobs, keys = [], []
    for (cid, args, _key, _pat), cmd in PAIRS:
        cwd = tmp_path_factory.mktemp(f"{cid}-{cmd}")
        argv = [cmd, str(MINIMAL), *args] + (["--out", str(cwd / "out")] if cmd == "run" else [])
        jobs.append({"argv": argv, "cwd": str(cwd)})
        keys.append((f"{cid}-{cmd}", cwd, MINIMAL))
    # fit-gyro on the time ramp, and a compare whose --denoisers list is unbalanced
    cwd = tmp_path_factory.mktemp("fit-gyro-time")
    rec = cwd / "rec.csv"
    rng = np.random.default_rng(1)
    rows = [f"{k / 100.0!r},{0.1 + 0.05 * rng.standard_normal()!r}" for k in range(2000)]
    rec.write_text("t_s,gx_dps\n" + "\n".join(rows) + "\n")
    jobs.append(
        {"argv": ["fit-gyro", str(rec), "--column", "t_s", "--sample-hz", "100", "--out", "fit"], "cwd": str(cwd)}
    )
    keys.append(("fit-gyro-time", cwd, rec))
    cwd = tmp_path_factory.mktemp("compare-bracket")
    spec = "none,wavelet-causal:thresholds_dps=[0.1,0.05"
    jobs.append({"argv": ["compare", str(MINIMAL), "--denoisers", spec, "--out", "cmp"], "cwd": str(cwd)})
    keys.append(("compare-bracket", cwd, MINIMAL))
    procs = _served(jobs, tmp_path_factory.mktemp("served"))
    return {k: (p, cwd, f) for (k, cwd, f), p in zip(keys, procs, strict=True)}


def _one_line_exit_2(proc, cwd: Path, before: list[str]) -> str:
    assert "Traceback" not in proc.stdout + proc.stderr
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert sorted(p.name for p in cwd.iterdir()) == before  # no output folder, no hidden leftovers
    return lines[0]


@pytest.mark.parametrize(("case", "cmd"), PAIRS, ids=[f"{c[0]}-{cmd}" for c, cmd in PAIRS])
def test_scenario_nonsense_is_one_line_exit_2(results, case, cmd: str) -> None:
    cid, _args, key, pattern = case
    proc, cwd, named = results[f"{cid}-{cmd}"]
    line = _one_line_exit_2(proc, cwd, [])
    assert line.startswith(f"losim: {named}: {key}: "), line
    assert re.search(pattern, line), line


def test_fit_gyro_refuses_the_time_column(results) -> None:
    proc, cwd, rec = results["fit-gyro-time"]
    line = _one_line_exit_2(proc, cwd, ["rec.csv"])
    assert line == f"losim: {rec}: --column: 't_s' is the time column, not a rate; give the column of the gyro's rate"


def test_compare_refuses_an_unclosed_bracket(results) -> None:
    proc, cwd, named = results["compare-bracket"]
    line = _one_line_exit_2(proc, cwd, [])
    assert line.startswith("losim: compare: --denoisers: "), line
    assert "unclosed bracket '['" in line
