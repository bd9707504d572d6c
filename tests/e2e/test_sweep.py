"""Sweeps: the point identity, the store (whole records, torn lines ignored, one sweep at a
time), invalid sweeps refused before anything is written, and the Ray executor on a local
Ray cluster that the test starts and stops.  The kills and resumes are in
``test_sweep_faults.py``."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import yaml

from models.base.errors import ScenarioError
from sim.studies.executors import check_memory
from sim.studies.sweep import plan
from sim.studies.sweep_store import Store, check_store, decode, encode, read_store
from tests.paths import ROOT

LOSIM = str(Path(sys.executable).with_name("losim"))
SETS = ["duration_s=1.5", "disturbance={}", "metrics.warmup_s=0.5", "metrics.window_s=0.5"]


def _env(tmp: Path) -> dict:
    env = dict(os.environ)
    env.update(XDG_CONFIG_HOME=str(tmp / "cfg"), XDG_DATA_HOME=str(tmp / "data"), RAY_AUTH_MODE="disabled")
    return env


def _sweep_file(tmp: Path, grid: dict, denoisers: list[str] | None = None, **extra) -> Path:
    doc = {
        "scenario": str(ROOT / "scenarios" / "quickstart.yaml"),
        "name": "t",
        "set": list(SETS),
        "grid": grid,
        "denoisers": denoisers or ["none"],
        "seeds": 2,
        **extra,
    }
    p = tmp / "sweep.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def _ids(sweep: Path) -> list[str]:
    return [p.point_id for p in plan(sweep)[2]]


# ----------------------------------------------------------------------------- identity
def test_identity_follows_everything_that_determines_the_result(tmp_path: Path) -> None:
    scn = tmp_path / "scn.yaml"
    text = (ROOT / "scenarios" / "quickstart.yaml").read_text()
    scn.write_text(text)
    grid = {"controller.closed_loop.natural_hz": [15, 25]}
    sw = _sweep_file(tmp_path, grid, ["none", "lowpass"], scenario="scn.yaml")
    base = _ids(sw)
    assert len(set(base)) == 4
    # the same values written differently: the same points
    scn.write_text("# a comment\n" + text.replace("seed: 7", "seed: 7  # the first seed"))
    assert _ids(sw) == base
    _sweep_file(tmp_path, grid, ["none", "lowpass:cutoff_hz=150:order=2"], scenario="scn.yaml")
    assert _ids(sw) == base
    # anything that changes the result: other points
    scn.write_text(text.replace("elevation_deg: 20", "elevation_deg: 21"))
    changed = _ids(sw)
    assert not set(changed) & set(base)
    scn.write_text(text)
    for extra in ({"seeds": 3}, {"set": [*SETS, "duration_s=1.6"]}, {"set": [*SETS, "seed=8"]}):
        _sweep_file(tmp_path, grid, ["none", "lowpass"], scenario="scn.yaml", **extra)
        assert not set(_ids(sw)) & set(base), extra


def test_identity_follows_the_content_of_the_files_the_scenario_loads(tmp_path: Path) -> None:
    csv = tmp_path / "profile.csv"
    csv.write_text("time_s,yaw_dps\n0,0\n10,1\n")
    mjcf = tmp_path / "model.xml"
    mjcf.write_text("<mujoco/>\n")
    prof = "{file: profile.csv, columns: {yaw: yaw_dps}}"
    sets = [*SETS, f"disturbance.base_rate.profile_csv={prof}", "gimbal.model_file=model.xml"]
    shutil.copy(ROOT / "scenarios" / "quickstart.yaml", tmp_path / "scn.yaml")
    sw = _sweep_file(tmp_path, {"controller.closed_loop.natural_hz": [15]}, scenario="scn.yaml", set=sets)
    base = _ids(sw)
    csv.write_text("time_s,yaw_dps\n0,0\n10,2\n")
    after_csv = _ids(sw)
    mjcf.write_text("<mujoco model='other'/>\n")
    after_mjcf = _ids(sw)
    assert len({*base, *after_csv, *after_mjcf}) == 3


# ----------------------------------------------------------------------------- the store
def _rec(pid: str, x: float = 1.0) -> dict:
    return {"point_id": pid, "axes": {"elevation": {"jitter_rms_urad": {"mean": x, "ci95": float("nan")}}}}


def test_store_keeps_whole_records_and_ignores_torn_and_garbage_lines(tmp_path: Path) -> None:
    store = tmp_path / "points.jsonl"
    good = encode(_rec("a", 0.1 + 0.2))
    assert decode(good)["axes"]["elevation"]["jitter_rms_urad"]["mean"] == 0.1 + 0.2  # exact float
    tampered = good.replace(b"0.30000000000000004", b"0.30000000000000005")
    store.write_bytes(good + b"not json\n" + tampered + b"\n\n" + encode(_rec("a", 9.0)) + encode(_rec("b"))[:40])
    assert list(read_store(store)) == ["a"]  # the tampered, the duplicate and the torn line do not count
    assert read_store(store)["a"]["axes"]["elevation"]["jitter_rms_urad"]["mean"] == 0.1 + 0.2
    with Store(store) as st:
        st.append(_rec("b"))  # after a torn last line: on a line of its own
        assert set(st.records()[0]) == {"a", "b"}
    assert set(read_store(store)) == {"a", "b"}


def test_store_is_used_by_one_sweep_at_a_time_and_refuses_a_foreign_file(tmp_path: Path) -> None:
    store = tmp_path / "points.jsonl"
    with Store(store), pytest.raises(ScenarioError, match="in use by another losim sweep"), Store(store):
        pass
    csv = tmp_path / "points.csv"
    csv.write_text("point_id,denoiser\nabc,none\n")
    with pytest.raises(ScenarioError, match="is not a losim sweep store"):
        check_store(csv)
    check_store(store)  # an empty store is a store


def test_fresh_rewrite_is_atomic_under_sigkill(tmp_path: Path) -> None:
    store = tmp_path / "points.jsonl"
    store.write_bytes(encode(_rec("a")) + encode(_rec("b")) + b"garbage\n")
    before = store.read_bytes()
    code = "from sim.studies.sweep_store import Store\nwith Store(__import__('pathlib').Path(%r)) as s: s.forget({'a'})"
    env = {**os.environ, "LOSIM_FAULT": "sweep:fresh-written", "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", code % str(store)], env=env, capture_output=True, timeout=120)
    assert p.returncode == -signal.SIGKILL, p.stderr
    assert store.read_bytes() == before  # killed before the swap: the old store, whole
    assert [f.name for f in tmp_path.iterdir() if f.name.startswith(".points.jsonl.fresh-")]
    with Store(store) as st:  # the next holder of the lock removes the leftover
        assert st.forget({"a"}) == 1
    assert set(read_store(store)) == {"b"} and not [f for f in tmp_path.iterdir() if f.name.startswith(".")]
    assert b"garbage" not in store.read_bytes()


# ----------------------------------------------------------------------------- refusals
def _sweep_cli(args: list[str]):
    from typer.testing import CliRunner

    from sim.cli import app

    return CliRunner().invoke(app, ["sweep", *args])


NZ = "controller.closed_loop.natural_hz"


@pytest.mark.parametrize(
    ("grid", "denoisers", "extra", "where"),
    [
        ({NZ + "z": [15]}, None, {}, f"grid.{NZ}z: value 15: unknown key"),
        ({NZ: [15, -3]}, None, {}, f"grid.{NZ}: value -3: Input should be greater than 0"),
        ({NZ: [15, 20, 15]}, None, {}, f"grid.{NZ}.2: the value 15 is given twice"),
        ({NZ: [15, 15.0]}, None, {}, f"grid.{NZ}: the values 15 and 15.0 give the same scenario"),
        ({NZ: [15]}, ["none", "lowpass", "none"], {}, "denoisers.2: 'none' is given twice"),
        ({NZ: [15]}, ["lowpass", "lowpass:cutoff_hz=150"], {}, "denoisers.1: 'lowpass:cutoff_hz=150' gives the same"),
        ({NZ: [15]}, ["nope"], {}, "denoisers.0: 'nope': denoiser.name: unknown denoiser 'nope'"),
        ({NZ: [15]}, ["lowpass:cutoff_hz=900"], {}, "'lowpass:cutoff_hz=900': denoiser.params.cutoff_hz: 900 Hz"),
        ({"gyro.noise": [{"model": "ieee"}], "gyro.noise.bias_instability_dps": [0.1]}, None, {}, "overlaps"),
        ({NZ: [15]}, None, {"set": [*SETS, "gyro.nokey=1"]}, "set.4: gyro.nokey=1: unknown key"),
        ({NZ: [15]}, None, {"name": "../x"}, "name: must be 1-100 letters"),
        ({NZ: [15]}, None, {"name": ""}, "name: must be 1-100 letters"),
        ({NZ: [15]}, None, {"scenario": "nope.yaml"}, "scenario: no such scenario file"),
        ({"seed": list(range(200)), "duration_s": [2 + i for i in range(60)]}, None, {}, "more than the limit"),
        ({"gyro.preset": ["adis16405", "nope"]}, None, {}, "grid.gyro.preset: value nope: unknown preset 'nope'"),
        ({NZ: [15]}, None, {"seeds": 0}, "seeds: must be 1 to 10000 (got 0)"),
        ({}, None, {}, "grid: needs at least one key"),
    ],
)
def test_invalid_sweep_exits_2_and_leaves_nothing(tmp_path: Path, grid, denoisers, extra, where) -> None:
    sw = _sweep_file(tmp_path, grid, denoisers, **extra)
    out = tmp_path / "out"
    r = _sweep_cli([str(sw), "--out", str(out)])
    assert r.exit_code == 2, r.output
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1 and line.startswith(f"losim: {sw}: "), line
    assert where in line, line
    assert not out.exists()


def test_a_foreign_store_is_refused_untouched(tmp_path: Path) -> None:
    csv = tmp_path / "points.csv"
    csv.write_text("point_id,denoiser\nabc,none\n")
    sw = _sweep_file(tmp_path, {NZ: [15]}, store="points.csv")
    r = _sweep_cli([str(sw), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2 and "store: " in r.stderr and "is not a losim sweep store" in r.stderr, r.output
    assert csv.read_text() == "point_id,denoiser\nabc,none\n" and not (tmp_path / "out").exists()


def test_an_output_folder_that_cannot_be_written_is_refused_first(tmp_path: Path) -> None:
    sw = _sweep_file(tmp_path, {NZ: [15]})
    (tmp_path / "file").write_text("x")
    r = _sweep_cli([str(sw), "--out", str(tmp_path / "file" / "out")])
    dest, anc = tmp_path / "file" / "out", tmp_path / "file"
    msg = f"losim: {dest}: --out: cannot be written: {anc} is a file, not a folder"
    assert r.exit_code == 2 and r.stderr.strip() == msg
    assert (tmp_path / "file").read_text() == "x"


def test_more_workers_than_the_memory_holds_are_refused() -> None:
    with pytest.raises(ScenarioError, match="--workers: 1000000 workers need about"):
        check_memory(10**6)
    check_memory(1)


def test_the_workers_memory_check_counts_every_worker_running_its_point() -> None:
    """Each worker's point may fit alone (80 % of the machine) and yet not all at once."""
    gib = 2**30
    check_memory(1, None, point_bytes=3 * gib, available=8 * gib)  # 3.4 GB of 6.4 allowed
    with pytest.raises(ScenarioError, match=r"2 workers need about 6\.8 GB .*use at most 1"):
        check_memory(2, None, point_bytes=3 * gib, available=8 * gib)


@pytest.mark.slow
def test_a_point_refused_by_the_design_is_found_before_anything_is_written(tmp_path: Path) -> None:
    """The gain design and the base motion run in the workers before the store exists."""
    sines = "disturbance.base_rate.sines=[{axis: yaw, amplitude_dps: 1, frequency_hz: 600}]"
    for grid, extra, where in [
        ({NZ: [15, 150]}, {}, f"grid.{NZ}: value 150: 150 Hz needs control_hz >= 1500"),
        ({NZ: [15]}, {"set": [*SETS, sines]}, "set.4: " + sines + ": 600 Hz is not below half the control rate"),
    ]:
        sw = _sweep_file(tmp_path, grid, **extra)
        out = tmp_path / "out"
        r = subprocess.run(
            [LOSIM, "sweep", str(sw), "--out", str(out)], env=_env(tmp_path), capture_output=True, text=True
        )
        assert r.returncode == 2, r.stderr
        assert r.stderr.strip() == f"losim: {sw}: {where}" or where in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()


# ----------------------------------------------------------------------------- Ray
@pytest.mark.slow
def test_ray_sweep_end_to_end(tmp_path: Path) -> None:
    ray_bin = str(Path(sys.executable).with_name("ray"))
    tmpdir = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))  # short: AF_UNIX path limits
    port = 26379 + os.getpid() % 1000
    env = _env(tmp_path)
    # the head in a session of its own, so the clean-up ends this cluster only (`ray stop
    # --force` would kill every Ray process on the machine, a parallel test's included)
    head = subprocess.Popen(
        [
            ray_bin,
            "start",
            "--head",
            f"--port={port}",
            f"--temp-dir={tmpdir}",
            "--num-cpus=2",
            "--include-dashboard=false",
            "--disable-usage-stats",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        _, err = head.communicate(timeout=180)
        assert head.returncode == 0, err
        sw = _sweep_file(tmp_path, {NZ: [15, 25]}, ["none", "lowpass:cutoff_hz=300"])
        args = ["--executor", "ray", "--address", f"127.0.0.1:{port}", "--out", str(tmp_path / "o")]
        p = subprocess.run([LOSIM, "sweep", str(sw), *args], env=env, capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stdout + p.stderr
        recs = read_store(tmp_path / "o" / "points.jsonl")
        assert set(recs) == set(_ids(sw)) and all(r["n_ok"] == 2 for r in recs.values())
    finally:
        from sim.core.raycluster import _kill_session

        _kill_session(head.pid)  # every process of the head's session
        shutil.rmtree(tmpdir, ignore_errors=True)


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("seeds: 2\nseeds: 3\n", "sweep.yaml: seeds: duplicate key (lines 3 and 4;"),
        ("seeds: 0x10\n", "sweep.yaml: seeds: Input should be a valid integer"),
        ("extra: &a [lol, lol]\nmore: [*a, *a, *a]\nset: !!python/name:os.system\n", "sweep.yaml: set: YAML tag"),
    ],
)
def test_a_sweep_file_is_read_strictly(tmp_path: Path, text: str, where: str) -> None:
    """Duplicate keys, YAML 1.1 numbers and tags: exit 2 and one line, before any point runs."""
    from typer.testing import CliRunner

    from sim.cli import app

    f = tmp_path / "sweep.yaml"
    f.write_text(f"scenario: {ROOT / 'scenarios' / 'quickstart.yaml'}\ngrid: {{duration_s: [3]}}\n" + text)
    r = CliRunner().invoke(app, ["sweep", str(f), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2, r.output
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1 and line.startswith(f"losim: {tmp_path}/") and where in line, line
    assert not (tmp_path / "points.csv").exists()


def test_a_sweep_with_a_diverged_point_exits_1_and_keeps_the_point(tmp_path: Path) -> None:
    """Exit code 1 as for a diverged run (docs/errors.md); the point is stored, diverged."""
    sw = _sweep_file(tmp_path, {"metrics.divergence_rate_dps": [1000, 1e-3]}, set=[*SETS, "command={}"])
    out = tmp_path / "o"
    r = _sweep_cli([str(sw), "--out", str(out), "--workers", "1"])
    assert r.exit_code == 1, r.output
    assert "1 of 2 points diverged" in r.stdout
    recs = [decode(line) for line in (out / "points.jsonl").read_bytes().splitlines() if line.strip()]
    assert sorted(rec["status"] for rec in recs) == ["diverged", "ok"]
