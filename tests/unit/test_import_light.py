"""The command line is import-light (issue 9, "within 5 s for anything refused").

A structural check, not a timing: a refusal of the input that the schema (or the command
line, or a stated cap that needs no model) can make must not import the heavy libraries,
which cost seconds before anything is parsed (python-control and scipy.signal about 3 s
of CPU here, numba, MuJoCo, matplotlib, rerun, PyWavelets about 0.3-0.7 s each).

One subprocess imports the CLI and the modules of the commands (which must themselves be
light), then forks one child per case: the child runs ``losim ARGS`` in-process (as the
console script does) and reports its exit code, its stderr and the heavy libraries in
``sys.modules`` when it exits.  Each case must exit 2 with one ``losim: `` line and have
imported none of :data:`HEAVY`.  A case fails when a module of its path imports one of them
at its top (move the import into the function that needs it, after the input is checked)
or when a check moves after the import of the work's modules.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.paths import DATA, ROOT

#: Libraries that no refusal of the input may import (top-level package names).
HEAVY = ("control", "scipy", "matplotlib", "mujoco", "numba", "rerun", "ray", "pywt", "allantools", "filterpy")
MINIMAL = DATA / "scenarios" / "minimal.yaml"

_PROBE = r"""
import io, json, os, sys
HEAVY = set(json.loads(sys.argv[1]))

def heavy():
    return sorted({m.split(".")[0] for m in sys.modules} & HEAVY)

import sim.cli, sim.api, sim.core.scenario, sim.core.resolve  # the dispatch and the library's entry
import sim.output.run_report, sim.output.compare_report, sim.output.analyze_report  # the commands' modules
import sim.tools.fitgyro, sim.tools.bench, sim.studies.sweep
import filters.registry, controllers.blocks.registry  # the registries know their built-ins' names only
import filters.params, controllers.blocks.params  # the built-ins' parameters, apart from their classes
import sim.core.loaded_files, sim.studies.compare_configs, sim.studies.executors  # the files, configs, address
out = {"import": heavy(), "cases": []}
for argv in json.load(sys.stdin):
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        sys.stdout, sys.stderr = io.StringIO(), io.StringIO()
        code = 0
        try:
            sys.argv = ["losim", *argv]
            sim.cli.main()
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException as exc:  # reported, not raised: the parent reads the pipe
            code = f"{type(exc).__name__}: {exc}"
        msg = {"argv": argv, "code": code, "stderr": sys.stderr.getvalue(), "heavy": heavy()}
        os.write(w, json.dumps(msg).encode())
        os._exit(0)
    os.close(w)
    with os.fdopen(r, "rb") as fh:
        data = fh.read()
    os.waitpid(pid, 0)
    out["cases"].append(json.loads(data))
print(json.dumps(out))
"""


def _files(tmp: Path) -> dict[str, Path]:
    """The defective inputs, each one defect away from a valid file."""
    text = MINIMAL.read_text()
    f = {
        "yaml": tmp / "yaml.yaml",
        "schema": tmp / "schema.yaml",
        "dup": tmp / "dup.yaml",
        "sweep_yaml": tmp / "sweep_yaml.yaml",
        "sweep_schema": tmp / "sweep_schema.yaml",
        "csv": tmp / "g.csv",
        "rrd": tmp / "bad.rrd",
        "afile": tmp / "afile",
        "latin1": tmp / "latin1.xml",
        "configs": tmp / "configs.yaml",
        "sweep_den": tmp / "sweep_den.yaml",
        "sweep_blocks": tmp / "sweep_blocks.yaml",
    }
    f["yaml"].write_text(text + "gyro: [\n")
    f["schema"].write_text(text.replace("duration_s: 2.5", 'duration_s: "2.5"'))
    f["dup"].write_text(text + "seed: 4\n")
    f["sweep_yaml"].write_text(f"scenario: {MINIMAL}\nname: s\ngrid: {{seed: [1, 2]\n")
    f["sweep_schema"].write_text(f"scenario: {MINIMAL}\nname: s\ngrid: {{seed: [1, 2]}}\nseeds: yes\n")
    f["csv"].write_text("t_s,gyro_x_dps\n0,0.1\n0.01,0.2\n")
    f["rrd"].write_text("not a recording\n")
    f["afile"].write_text("x\n")
    f["latin1"].write_bytes("<mujoco model='caf\u00e9'/>\n".encode("latin-1"))
    f["configs"].write_text("a: []\nb: [denoiser.name=lowpass, denoiser.params.cutoff_hz=3000]\n")
    f["sweep_den"].write_text(f"scenario: {MINIMAL}\nname: s\ngrid: {{seed: [1, 2]}}\ndenoisers: [lowpass:bogus=1]\n")
    f["sweep_blocks"].write_text(
        f"scenario: {MINIMAL}\nname: s\ngrid: {{seed: [1, 2]}}\nset: ['blocks={{prefilter: {{cutoff_hz: 900}}}}']\n"
    )
    return f


def _cases(f: dict[str, Path]) -> list[list[str]]:
    m = str(MINIMAL)
    rnd = "disturbance.base_rate.random=[{axis: pitch, psd: [[1, 0.05], [10, 0.05]]}]"
    return [
        # usage (typer/click)
        ["run"],
        ["run", m, "--seeds", "0"],
        ["compare", m, "--seeds", "1"],
        ["bench", "--repeats", "0"],
        ["fit-gyro", str(f["csv"]), "--column", "gyro_x_dps", "--sample-hz", "-1"],
        ["view", str(f["rrd"]), "--web", "--web-port", "70000"],
        # YAML, schema, --set, a missing file: every command that reads a scenario
        *([cmd, str(f[k])] for cmd in ("validate", "run", "compare", "analyze") for k in ("yaml", "schema", "dup")),
        ["validate", m, "--set", "duration_s=abc"],
        ["run", m, "--set", "nokey"],
        ["run", m, "--set", "seed=0x10"],
        ["compare", m, "--set", "gyro.noise.model=1:30"],
        ["analyze", m, "--set", "metrics.window_s=yes"],
        ["validate", "nofile.yaml"],
        ["run", "nofile.yaml"],
        ["bench", "--scenario", str(f["yaml"])],
        ["bench", "--scenario", m, "--batch-scenario", str(f["schema"])],
        # caps that need no model; the output folder; the command line's lists
        ["validate", m, "--set", "gyro.latency_s=5"],
        # (a streamed run grows only with its random base-motion records: 1e7 s is 80 GB)
        ["validate", m, "--set", "duration_s=1e7", "--set", rnd],
        ["run", m, "--set", "duration_s=1e7", "--set", rnd],
        ["run", m, "--seeds", "10000", "--set", "duration_s=1e7", "--set", rnd],
        ["run", m, "--set", "output.record_seed_index=3"],
        ["validate", m, "--set", "denoiser.name=bogus"],
        ["run", m, "--set", "blocks.bogus={}"],
        ["run", m, "--out", str(f["afile"])],
        ["analyze", m, "--out", str(f["afile"])],
        ["compare", m, "--denoisers", ",,,"],
        ["denoise", "--denoisers", ",,,"],
        # the denoiser's and the blocks' parameters (their Params apart from their classes),
        # the files the scenario loads: refused before the libraries of the work
        ["validate", m, "--set", "denoiser={name: lowpass, params: {cutoff_hz: 300, bogus: 1}}"],
        ["run", m, "--set", "denoiser={name: notch, params: {frequency_hz: 100}}"],
        ["analyze", m, "--set", "denoiser={name: lowpass, params: {order: 2.5}}"],
        ["validate", m, "--set", "denoiser.name=wavelet"],  # offline: not in the loop
        ["validate", m, "--set", "blocks={prefilter: {}}"],
        ["run", m, "--set", "blocks={prefilter: {cutoff_hz: 900}}"],
        ["validate", m, "--set", "gimbal.model_file=nonexist.xml"],
        ["validate", m, "--set", f"gimbal.model_file={f['latin1']}"],
        ["run", m, "--set", "disturbance.base_rate.profile_csv={file: nope.csv, columns: {roll: roll_dps}}"],
        ["compare", m, "--denoisers", "none,lowpass:cutoff_hz=[1,2]"],
        ["compare", m, "--denoisers", "none,wavelet-causal:thresholds_dps=[0.1,0.05,0.2]:levels=2"],
        ["compare", m, "--denoisers", "none,wavelet"],
        ["compare", m, "--configs", str(f["configs"])],
        ["sweep", str(f["sweep_den"])],
        ["sweep", str(f["sweep_blocks"])],
        ["validate", m, "--set", "denoiser={name: kalman-ar2, params: {from_gyro: true}}"],  # an IEEE gyro
        ["denoise", "--denoisers", "lowpass:bogus=1"],
        ["bench", "--scenario", m, "--batch-scenario", m, "--batch-denoisers", "none,lowpass:cutoff_hz=900"],
        # a Ray address where nothing answers: probed before Ray is imported
        ["compare", m, "--executor", "ray", "--address", "127.0.0.1:1"],
        ["sweep", str(f["sweep_yaml"]), "--executor", "ray", "--address", "127.0.0.1:1"],
        # the other inputs: a sweep file, a gyro record, a recording
        ["sweep", str(f["sweep_yaml"])],
        ["sweep", str(f["sweep_schema"])],
        ["sweep", "nofile.yaml"],
        ["fit-gyro", "nofile.csv", "--column", "gyro_x_dps", "--sample-hz", "100"],
        ["fit-gyro", str(f["csv"]), "--column", "nope", "--sample-hz", "100"],
        ["fit-gyro", str(f["csv"]), "--column", "gyro_x_dps", "--sample-hz", "100"],  # too short
        ["fit-gyro", str(f["csv"]), "--column", "gyro_x_dps", "--sample-hz", "100", "--out", str(f["afile"])],
        ["view", "nofile.rrd"],
        ["view", str(f["rrd"])],
    ]


@pytest.fixture(scope="module")
def probe(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("light")
    cases = _cases(_files(tmp))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "XDG_CONFIG_HOME": str(tmp), "XDG_DATA_HOME": str(tmp)}
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(HEAVY)],
        input=json.dumps(cases),
        capture_output=True,
        text=True,
        cwd=tmp,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    out["tmp"] = tmp
    return out


def test_the_dispatch_and_the_commands_modules_import_light(probe: dict) -> None:
    assert probe["import"] == [], f"importing the CLI and its commands' modules imports {probe['import']}"


def test_a_refusal_of_the_input_imports_no_heavy_library(probe: dict) -> None:
    bad = []
    for c in probe["cases"]:
        lines = c["stderr"].splitlines()
        ok = c["code"] == 2 and len(lines) == 1 and lines[0].startswith("losim: ")
        if not ok or c["heavy"]:
            bad.append(f"losim {' '.join(c['argv'])}: exit {c['code']}, imported {c['heavy']}: {c['stderr'][-300:]!r}")
    assert not bad, "\n".join(bad)
    assert len(probe["cases"]) > 40  # every command is probed
    assert not any(p.name == "out" for p in probe["tmp"].iterdir())  # and none made an output folder


def test_a_dead_ray_address_is_refused_as_such_before_ray(probe: dict) -> None:
    """The address is probed (a TCP connect) before Ray is imported: the refusal is the
    address's, not some later check's."""
    cases = [c for c in probe["cases"] if "--address" in c["argv"]]
    assert len(cases) == 2
    for c in cases:
        assert "--address: no Ray cluster answers at 127.0.0.1:1" in c["stderr"], c


def test_the_probe_sees_a_heavy_import() -> None:
    """The probe's own check can fail: a refusal that needs the linear model (a loop
    frequency no PI can place: the gain design) imports python-control, and the probe
    reports it."""
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(HEAVY)],
        input=json.dumps([["validate", str(MINIMAL), "--set", "controller.closed_loop.natural_hz=95"]]),
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=300,
    )
    case = json.loads(proc.stdout)["cases"][0]
    assert case["code"] == 2 and "controller.closed_loop" in case["stderr"], case
    assert {"control", "scipy"} <= set(case["heavy"])
