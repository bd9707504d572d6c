"""Fault injection: ``losim`` killed with SIGKILL at each step of the output commit
(``LOSIM_FAULT``, :func:`sim.core.lifecycle.fault_point`) and at moments drawn from a fixed
seed; two writers of one folder; ``losim view --web`` killed.

Afterwards the output folder is the old complete folder or the new complete one (its file
list exact, ``metrics.json`` parsed, its seed telling old from new), never missing nor
partial; no process of the killed command is left (its session, scanned in ``/proc``); the
next write leaves no hidden entry beside the folder.  The sweep's part is in test_sweep_faults.py.

The independent chains run two at a time (the machine's two cores): the whole file takes
about a minute.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from sim.core.atomic import TMP_TAG
from sim.core.outdir import MARKER
from tests.paths import DATA

LOSIM = str(Path(sys.executable).with_name("losim"))
SCN = DATA / "scenarios" / "minimal.yaml"
# short, and cheap: a (zero) rate command puts the run outside the linear model's predictions
CHEAP = ["--set", "duration_s=1.6", "--set", "command.steps=[{axis: azimuth, start_s: 1.0, amplitude_dps: 0.0}]"]
FAULTS = ("output:tmp-complete", "output:swapped", "output:cleaned")
RUN_FILES = {MARKER, "metrics.json", "recording.rrd"}
COMPARE_FILES = {MARKER, "compare.csv", "summary.json", "los_psd.png", "jitter_box.png", "recording.rrd"}
FIT_FILES = {MARKER} | {f"g_gx_dps{s}" for s in (".yaml", "_ar.yaml", "_fit.json", "_psd.png", "_allan.png")}
BOUND_S = 300  # a hang, not a slow machine


def _env(home: Path, fault: str | None = None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "LOSIM_FAULT"}
    env.update(XDG_CONFIG_HOME=str(home / "cfg"), XDG_DATA_HOME=str(home / "data"), OPENBLAS_NUM_THREADS="1")
    if fault:
        env["LOSIM_FAULT"] = fault
    return env


def _losim(args: list[str], home: Path, fault: str | None = None, kill_after: float | None = None) -> int:
    """Run losim in its own session; SIGKILL it after ``kill_after`` s if given.  Returns its
    exit code (-9 when killed) once it and every process of its session are gone."""
    p = subprocess.Popen(
        [LOSIM, *args], env=_env(home, fault), start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        _, err = p.communicate(timeout=kill_after if kill_after is not None else BOUND_S)
    except subprocess.TimeoutExpired:
        if kill_after is None:
            raise
        p.kill()  # the losim process only: what it started must die by itself
        _, err = p.communicate(timeout=BOUND_S)
    assert b"Traceback" not in err, err.decode()
    _assert_gone(lambda: _session(p.pid), f"processes of the killed losim {args[0]}")
    return p.returncode


def _procs() -> dict[int, tuple[int, bytes]]:
    """pid -> (session id, command line) of every live process (Linux /proc)."""
    out = {}
    for e in os.listdir("/proc"):
        if not e.isdigit():
            continue
        try:
            with open(f"/proc/{e}/stat", "rb") as fh:
                fields = fh.read().rsplit(b")", 1)[1].split()
            with open(f"/proc/{e}/cmdline", "rb") as fh:
                cmd = fh.read()
        except OSError:
            continue
        if fields[0] != b"Z":
            out[int(e)] = (int(fields[3]), cmd)
    return out


def _session(sid: int) -> list[int]:
    return [pid for pid, (s, _) in _procs().items() if s == sid]


def _assert_gone(find, what: str, bound_s: float = 20.0) -> None:
    end = time.monotonic() + bound_s
    while (left := find()) and time.monotonic() < end:
        time.sleep(0.1)
    assert not left, f"{what} still running: {left}"


def _seed_of(folder: Path, files: set[str]) -> int:
    """The folder is complete: exactly ``files``, JSON that parses; return its run's seed."""
    assert set(os.listdir(folder)) == files, sorted(os.listdir(folder))
    for name in files:
        assert (folder / name).stat().st_size > 0 or name == MARKER
    doc = json.loads(
        next(folder / n for n in files if n in ("metrics.json", "summary.json", "g_gx_dps_fit.json")).read_text()
    )
    return int(doc.get("seed", -1)) if isinstance(doc, dict) else -1


def _hidden(parent: Path) -> list[str]:
    return sorted(n for n in os.listdir(parent) if n.startswith("."))


def _run(out: Path, seed: int) -> list[str]:
    return ["run", str(SCN), *CHEAP, "--set", f"seed={seed}", "--out", str(out)]


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> tuple[Path, Path, float]:
    """A complete output folder of seed 1 (the "old" one), written once; the numba cache is
    warm after it.  Also the wall time of that run, to draw the kill moments over."""
    home = tmp_path_factory.mktemp("home")
    out = tmp_path_factory.mktemp("base") / "run"
    t0 = time.monotonic()
    assert _losim(_run(out, 1), home) == 0  # also warms the numba cache
    assert _seed_of(out, RUN_FILES) == 1
    return home, out, time.monotonic() - t0


def _run_chain(base, parent: Path) -> None:
    """Kill ``run`` at each commit step in turn, in one folder; then two writers at once."""
    home, old, _ = base
    out = parent / "run"
    shutil.copytree(old, out)
    for fault, want_seed, hidden in (
        ("output:tmp-complete", 1, 2),  # the complete new folder, hidden, and its lock
        ("output:swapped", 2, 2),  # the old folder, hidden now, and its lock
        ("output:cleaned", 2, 1),  # only the lock file
    ):
        assert _losim(_run(out, 2), home, fault) == -signal.SIGKILL
        assert _seed_of(out, RUN_FILES) == want_seed, fault
        left = _hidden(parent)
        assert len(left) == hidden and all(TMP_TAG in n for n in left), (fault, left)  # earlier ones cleaned
    # two writers of one folder: both succeed, the folder is one of theirs, nothing is left
    procs = [
        subprocess.Popen([LOSIM, *_run(out, s)], env=_env(home), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        for s in (4, 5)
    ]
    for p in procs:
        _, err = p.communicate(timeout=BOUND_S)
        assert p.returncode == 0 and not err, err.decode()
    assert _seed_of(out, RUN_FILES) in (4, 5)
    assert os.listdir(parent) == ["run"]


def _random_kills(base, parent: Path) -> None:
    """Kill ``run`` at moments drawn from a fixed seed over one run's length."""
    home, old, wall = base
    out = parent / "run"
    shutil.copytree(old, out)
    rng = random.Random(1234)
    for _ in range(2):
        code = _losim(_run(out, 2), home, kill_after=rng.uniform(0.3, 1.1) * wall)
        assert code in (0, -signal.SIGKILL)
        assert _seed_of(out, RUN_FILES) in ((1, 2) if code else (2,))
        left = _hidden(parent)
        assert len(left) <= 2 and all(TMP_TAG in n for n in left), left  # at most the last kill's


def _compare_chain(base, parent: Path) -> None:
    home = base[0]
    out = parent / "cmp"
    args = ["compare", str(SCN), "--seeds", "2", "--denoisers", "none,lowpass", *CHEAP, "--out", str(out)]
    assert _losim(args, home, "output:tmp-complete") == -signal.SIGKILL
    assert not out.exists()  # the old state: no folder yet
    for fault in ("output:swapped", "output:cleaned"):
        assert _losim(args, home, fault) == -signal.SIGKILL
        _seed_of(out, COMPARE_FILES)
    left = _hidden(parent)
    assert len(left) == 1 and left[0].endswith(".lock"), left  # the earlier kills' leftovers cleaned


def _fit_chain(base, parent: Path) -> None:
    home = base[0]
    rng = np.random.default_rng(5)
    csv = parent / "g.csv"
    x = 0.05 * rng.standard_normal(4000)
    csv.write_text("t_s,gx_dps\n" + "".join(f"{k / 100:.2f},{v:.6g}\n" for k, v in enumerate(x)))
    out = parent / "fit"
    args = ["fit-gyro", str(csv), "--column", "gx_dps", "--sample-hz", "100", "--out", str(out)]
    assert _losim(args, home, "output:tmp-complete") == -signal.SIGKILL
    assert not out.exists()
    for fault in ("output:swapped", "output:cleaned"):
        assert _losim(args, home, fault) == -signal.SIGKILL
        _seed_of(out, FIT_FILES)
    left = _hidden(parent)
    assert len(left) == 1 and left[0].endswith(".lock"), left


def _view_killed(base, parent: Path) -> None:
    """SIGKILL of ``losim view --web``: its rerun server (its child, in a session of its
    own) dies with it."""
    home, old, _ = base
    rrd = parent / "copy.rrd"
    shutil.copy(old / "recording.rrd", rrd)
    ports = []
    for _ in range(2):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            ports.append(s.getsockname()[1])
    args = [LOSIM, "view", str(rrd), "--web", "--web-port", str(ports[0]), "--grpc-port", str(ports[1])]
    p = subprocess.Popen(args, env=_env(home), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def server() -> list[int]:
        return [pid for pid, (_, cmd) in _procs().items() if b"--serve-web" in cmd and str(rrd).encode() in cmd]

    try:
        end = time.monotonic() + BOUND_S
        while not server():
            assert p.poll() is None and time.monotonic() < end, "the rerun server never started"
            time.sleep(0.1)
        p.kill()
        p.wait(timeout=BOUND_S)
        _assert_gone(server, "the rerun server of the killed losim view")
    finally:
        for pid in server():  # never leave one behind, even when the test fails
            os.kill(pid, signal.SIGKILL)


@pytest.mark.slow
def test_sigkill_never_leaves_a_partial_folder_nor_a_process(base, tmp_path: Path) -> None:
    chains = [_run_chain, _compare_chain, _fit_chain, _random_kills, _view_killed]
    with ThreadPoolExecutor(max_workers=2) as ex:
        futs = []
        for chain in chains:
            parent = tmp_path / chain.__name__.strip("_")
            parent.mkdir()
            futs.append(ex.submit(chain, base, parent))
        for f in futs:
            f.result()
