"""Fault injection of ``losim sweep``: SIGKILL of the sweep (the parent only, as a user's
``kill -9`` would) at a named fault point and at a moment drawn from a fixed seed, then
resume.  Afterwards every point is stored exactly once, its values are those of an
uninterrupted run, no worker is left running, and a changed scenario file reruns its
points instead of reusing the old ones."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
import yaml

from sim.core.outdir import MARKER
from sim.studies.sweep import plan
from sim.studies.sweep_store import decode
from tests.paths import ROOT

LOSIM = str(Path(sys.executable).with_name("losim"))
MARK = "LOSIM_TEST_SWEEP_MARK"
SEED = 20261215  # the kill moments are drawn from it: the test is deterministic in what it asks


def _env(tmp: Path, mark: str, fault: str | None = None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "LOSIM_FAULT"}
    env.update(XDG_CONFIG_HOME=str(tmp / "cfg"), XDG_DATA_HOME=str(tmp / "data"), PYTHONPATH=str(ROOT))
    env[MARK] = mark
    if fault:
        env["LOSIM_FAULT"] = fault
    return env


def _marked(mark: str) -> list[int]:
    """Pids of live processes that carry ``mark`` in their environment."""
    needle = f"{MARK}={mark}".encode()
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            env = (d / "environ").read_bytes()
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if needle in env.split(b"\0") and state != "Z":
            out.append(int(d.name))
    return out


def _assert_no_orphans(mark: str) -> None:
    t0 = time.monotonic()
    while (left := _marked(mark)) and time.monotonic() - t0 < 30:
        time.sleep(0.1)
    for pid in left:  # clean up before failing
        os.kill(pid, signal.SIGKILL)
    assert not left, f"processes left behind by the killed sweep: {left}"


def _lines(store: Path) -> list[dict]:
    """Every valid record of the store file, duplicates included."""
    return [p for p in (decode(x) for x in store.read_bytes().split(b"\n")) if p is not None]


def _scenario(tmp: Path, elevation_deg: float) -> Path:
    text = (
        (ROOT / "scenarios" / "quickstart.yaml")
        .read_text()
        .replace("elevation_deg: 20", f"elevation_deg: {elevation_deg}")
    )
    p = tmp / "scn.yaml"
    p.write_text(text)
    return p


def _launch(cmd: list[str], env: dict) -> subprocess.Popen:
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


@pytest.mark.slow
def test_sweep_killed_and_resumed_stores_every_point_once(tmp_path: Path) -> None:
    rng = random.Random(SEED)
    _scenario(tmp_path, 25)  # content X first
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(
        yaml.safe_dump(
            {
                "scenario": "scn.yaml",
                "name": "faults",
                "set": ["duration_s=1.5", "disturbance={}", "metrics.warmup_s=0.5", "metrics.window_s=0.5"],
                "grid": {"controller.closed_loop.natural_hz": [15, 25]},
                "denoisers": ["none", "lowpass:cutoff_hz=300"],
                "seeds": 2,
            }
        )
    )
    out = tmp_path / "out"
    store = out / "points.jsonl"
    cmd = [LOSIM, "sweep", str(sweep), "--out", str(out), "--workers", "2"]
    ids_x = {p.point_id for p in plan(sweep)[2]}

    # 1. killed at the fault point right after its first point is stored
    mark = uuid.uuid4().hex
    p = _launch(cmd, _env(tmp_path, mark, "sweep:point-written"))
    _, err = p.communicate(timeout=600)
    assert p.returncode == -signal.SIGKILL, err.decode()
    _assert_no_orphans(mark)
    first = _lines(store)
    assert len(first) == 1 and first[0]["point_id"] in ids_x

    # 2. the scenario file changes: none of its points may reuse the stored one
    _scenario(tmp_path, 20)
    ids = {p.point_id for p in plan(sweep)[2]}
    assert len(ids) == 4 and not ids & ids_x

    # 3. killed at a moment drawn from the seed: once k of its points are stored
    k = rng.choice([1, 2, 3])
    mark = uuid.uuid4().hex
    p = _launch(cmd, _env(tmp_path, mark))
    t0 = time.monotonic()
    while len({r["point_id"] for r in _lines(store)} & ids) < k and p.poll() is None:
        assert time.monotonic() - t0 < 600, "the sweep made no progress"
        time.sleep(0.02)
    if p.poll() is None:
        os.kill(p.pid, signal.SIGKILL)  # the parent only: its workers must follow it
    p.communicate(timeout=60)
    _assert_no_orphans(mark)
    mid = {r["point_id"] for r in _lines(store)} & ids
    assert k <= len(mid) < 4 or p.returncode == 0
    # a kill mid-write: a torn copy of the last record, then garbage
    last = store.read_bytes().rstrip(b"\n").rsplit(b"\n", 1)[-1]
    with open(store, "ab") as fh:
        fh.write(b"garbage that is no record\n" + last[: len(last) // 2])

    # 4. resumed: every point exactly once, the old configuration's record kept
    r = subprocess.run(cmd, env=_env(tmp_path, uuid.uuid4().hex), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "4 of 4 points stored" in r.stdout
    recs = _lines(store)
    resumed = {x["point_id"]: x for x in recs if x["point_id"] in ids}
    assert sorted(x["point_id"] for x in recs) == sorted([first[0]["point_id"], *ids])
    assert all(x["identity"]["seeds"] == [7, 8] and x["n_ok"] == 2 for x in resumed.values())

    # 5. --fresh reruns all of them uninterrupted: the same values, bit for bit
    r = subprocess.run([*cmd, "--fresh"], env=_env(tmp_path, uuid.uuid4().hex), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    recs = _lines(store)
    again = {x["point_id"]: x for x in recs if x["point_id"] in ids}
    assert sorted(x["point_id"] for x in recs) == sorted([first[0]["point_id"], *ids])  # garbage dropped
    for pid, rec in again.items():
        assert json.dumps(rec["axes"], sort_keys=True) == json.dumps(resumed[pid]["axes"], sort_keys=True)
    hidden = [f.name for f in out.iterdir() if f.name.startswith(".") and f.name != MARKER]
    assert not hidden  # no hidden leftovers (the marker is losim's own)
