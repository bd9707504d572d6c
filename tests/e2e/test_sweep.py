"""Sweeps: points appended as they finish, resume after SIGKILL, and the Ray executor on a
local Ray cluster that the test starts and stops."""

from __future__ import annotations

import collections
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml

from sim.studies.sweep import load_sweep, points, read_store
from tests.paths import ROOT

ROOT = ROOT
LOSIM = str(Path(sys.executable).with_name("losim"))


def _env(tmp: Path) -> dict:
    env = dict(os.environ)
    env.update(XDG_CONFIG_HOME=str(tmp / "cfg"), XDG_DATA_HOME=str(tmp / "data"), RAY_AUTH_MODE="disabled")
    return env


def _sweep_file(tmp: Path, grid: dict, denoisers: list[str], seeds: int = 2, duration: float = 2.5) -> Path:
    doc = {
        "scenario": str(ROOT / "scenarios" / "quickstart.yaml"),
        "name": "t",
        "set": [f"duration_s={duration}", "disturbance={}"],
        "grid": grid,
        "denoisers": denoisers,
        "seeds": seeds,
        "store": "points.csv",
    }
    p = tmp / "sweep.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def _count(store: Path) -> collections.Counter:
    return collections.Counter(r["point_id"] for r in read_store(store))


@pytest.mark.slow
def test_local_sweep_resumes_after_sigkill(tmp_path: Path) -> None:
    grid = {"controller.closed_loop.natural_hz": [15, 17, 19, 21, 23, 25]}
    sw = _sweep_file(tmp_path, grid, ["none", "lowpass:cutoff_hz=300"], seeds=2, duration=4.0)
    store = tmp_path / "points.csv"
    want = {p.point_id for p in points(load_sweep(sw))}
    assert len(want) == 12
    cmd = [LOSIM, "sweep", str(sw), "--out", str(tmp_path / "out"), "--workers", "2"]
    proc = subprocess.Popen(
        cmd, env=_env(tmp_path), start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    t0 = time.monotonic()
    while len(_count(store)) < 3:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() - t0 < 240, "sweep made no progress"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole group: the CLI and its workers
    proc.wait()
    mid = _count(store)
    assert 3 <= len(mid) < 12, "the kill must land midway"
    done = subprocess.run(cmd, env=_env(tmp_path), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    final = _count(store)
    assert set(final) == want
    assert all(n == 2 for n in final.values()), final  # one row per axis, each point once
    assert (tmp_path / "out" / "best_denoiser.png").stat().st_size > 0


@pytest.mark.slow
def test_ray_sweep_end_to_end(tmp_path: Path) -> None:
    ray_bin = str(Path(sys.executable).with_name("ray"))
    tmpdir = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))  # short: AF_UNIX path limits
    port = 26379 + os.getpid() % 1000
    env = _env(tmp_path)
    start = subprocess.run(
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
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert start.returncode == 0, start.stderr
    try:
        sw = _sweep_file(tmp_path, {"controller.closed_loop.natural_hz": [15, 25]}, ["none", "lowpass:cutoff_hz=300"])
        p = subprocess.run(
            [
                LOSIM,
                "sweep",
                str(sw),
                "--executor",
                "ray",
                "--address",
                f"127.0.0.1:{port}",
                "--out",
                str(tmp_path / "o"),
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert p.returncode == 0, p.stdout + p.stderr
        c = _count(tmp_path / "points.csv")
        assert len(c) == 4 and all(n == 2 for n in c.values())
    finally:
        subprocess.run([ray_bin, "stop", "--force"], env=env, capture_output=True, timeout=120)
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
