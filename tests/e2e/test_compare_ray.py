"""``losim compare --executor ray``: the seeds spread over a Ray cluster in batches give the
numbers of the local run exactly (``summary.json``, ``compare.csv``, the recorded seed's
series in the recording); a wrong executor, an address without Ray, an address where no Ray cluster answers
and a missing Ray are one line and exit 2, bounded in time; no Ray process is left."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.paths import ROOT

pytestmark = pytest.mark.slow

SCN = str(ROOT / "scenarios" / "quickstart.yaml")
SETS = ["--set", "duration_s=2.5", "--set", "output.record_seed_index=3"]

#: Runs the local and the Ray comparison in one process, on a local cluster of 2 CPUs; the
#: CLI's RayTasks uses the cluster this process is connected to.
DRIVER = """
import json, sys
from pathlib import Path
import numpy as np
from sim.core.raycluster import start_ray, stop_ray
from sim.cli import app
from sim.studies.compare import run_compare

scn, out = sys.argv[1], Path(sys.argv[2])
sets = ["duration_s=2.5", "output.record_seed_index=3"]
assert start_ray(num_cpus=2)
base = ["compare", scn, "--denoisers", "none,lowpass", "--seeds", "4", "--set", sets[0], "--set", sets[1]]
for name, extra in (("local", []), ("ray", ["--executor", "ray", "--seeds-per-task", "3"])):
    try:
        app(base + ["--out", str(out / name)] + extra, standalone_mode=False)
    except SystemExit as exc:
        assert not exc.code, exc.code
from rerun.chunk import RrdReader
from sim.output.recording_paths import entity_paths

def series(path, entity):
    out = []
    for c in RrdReader(path).stream().to_chunks():
        if str(c.entity_path) == entity and not c.is_static:
            b = c.to_record_batch()
            col = [n for n in b.schema.names if n.endswith(":scalars") or n.endswith("translation")][0]
            out.append((b.column("time").cast("int64").to_pylist(), b.column(col).to_pylist()))
    return out

loc = run_compare(Path(scn), ["none", "lowpass"], 4, sets)
ray_ = run_compare(Path(scn), ["none", "lowpass"], 4, sets, executor="ray", per_task=3)
same = {}
for den in loc.runs:  # the recorded seed's series: every tick of every plot, the 3D poses
    ents = entity_paths(den)
    same[den] = all(series(loc.recording, e) == series(ray_.recording, e) for e in ents)
    same[den] = same[den] and all(series(loc.recording, e) for e in ents)
stop_ray()
print(json.dumps(same), flush=True)
"""


def _env(tmp: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), XDG_CONFIG_HOME=str(tmp / "c"), XDG_DATA_HOME=str(tmp / "d"))
    env["PYTHONWARNINGS"] = "ignore"
    return env


def _losim(args: list[str], tmp: Path, pre: str = "", timeout: float = 120) -> subprocess.CompletedProcess[str]:
    code = f"{pre}\nfrom sim.cli import main\nmain()"
    return subprocess.run(
        [sys.executable, "-c", code, *args], env=_env(tmp), capture_output=True, text=True, timeout=timeout, cwd=tmp
    )


def test_ray_gives_the_numbers_of_the_local_run(tmp_path: Path) -> None:
    """2 configurations x 4 seeds in tasks of 3 and 1 seeds (the recorded seed, index 3, in
    the second): summary.json and compare.csv byte for byte those of the local run, the
    recording written from the recorded seed's trace, equal to the local one; no cluster
    process is left afterwards."""
    pytest.importorskip("ray")
    from tests.e2e.test_ray_local import _cluster_procs, _gone

    before = set(_cluster_procs())
    p = subprocess.run(
        [sys.executable, "-c", DRIVER, SCN, str(tmp_path)],
        env=_env(tmp_path),
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    assert json.loads(p.stdout.strip().splitlines()[-1]) == {"none": True, "lowpass": True}
    for f in ("summary.json", "compare.csv"):
        assert (tmp_path / "ray" / f).read_bytes() == (tmp_path / "local" / f).read_bytes(), f
    assert (tmp_path / "ray" / "recording.rrd").stat().st_size > 100_000
    assert not _gone(60, before), "Ray processes left after the comparison"


def _one_line(p, code: int = 2) -> str:
    """The one stderr line of a finished command (a subprocess or a CliRunner result)."""
    rc = p.returncode if isinstance(p, subprocess.CompletedProcess) else p.exit_code
    assert rc == code, p.stdout[-2000:] + p.stderr[-2000:]
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    return lines[0]


def _invoke(args: list[str]):
    """The CLI in this process."""
    from typer.testing import CliRunner

    from sim.cli import app

    return CliRunner().invoke(app, args)


@pytest.mark.parametrize(
    ("args", "where"),
    [
        (["--executor", "foo"], "losim: compare: --executor: 'foo' is not one of local, ray"),
        (["--address", "127.0.0.1:6379"], "losim: compare: --address: a Ray cluster address needs --executor ray"),
        (["--seeds-per-task", "2"], "losim: compare: --seeds-per-task: batches of seeds are tasks of --executor ray"),
        (["--executor", "ray", "--address", "no-port"], "--address: 'no-port' is not auto, HOST:PORT"),
    ],
)
def test_bad_executor_options_are_one_line(tmp_path: Path, args: list[str], where: str) -> None:
    """Refused before any run: one line, exit 2, no output folder."""
    p = _invoke(["compare", SCN, *SETS, "--out", str(tmp_path / "o"), *args])
    assert where in _one_line(p)
    assert not (tmp_path / "o").exists()


def _silent_server() -> tuple[socket.socket, int]:
    """A TCP port that accepts connections and never answers."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    held: list[socket.socket] = []

    def hold() -> None:
        try:
            while True:
                held.append(srv.accept()[0])
        except OSError:  # the test closed the server
            return

    threading.Thread(target=hold, daemon=True).start()
    return srv, srv.getsockname()[1]


def _http_server() -> tuple[socket.socket, int]:
    """A TCP port that answers as an HTTP/1.1 server."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)

    def serve() -> None:
        try:
            while True:
                c, _ = srv.accept()
                c.recv(1024)
                c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                c.close()
        except OSError:  # the test closed the server
            return

    threading.Thread(target=serve, daemon=True).start()
    return srv, srv.getsockname()[1]


@pytest.mark.parametrize("server", ["closed", "silent", "http"])
def test_an_address_where_no_ray_answers_is_one_line(tmp_path: Path, server: str) -> None:
    """Nothing listening, a port that never answers, a port that answers as HTTP/1: one line
    naming the address, exit 2, within a bounded time (the connect timeout, not Ray's
    minutes of retries), no output folder."""
    pytest.importorskip("ray")
    srv = None
    if server == "closed":
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.close()
    else:
        srv, port = _silent_server() if server == "silent" else _http_server()
    try:
        t0 = time.monotonic()
        args = ["--executor", "ray", "--address", f"127.0.0.1:{port}", "--out", str(tmp_path / "o")]
        p = _invoke(["compare", SCN, *SETS, *args])
        took = time.monotonic() - t0
    finally:
        if srv is not None:
            srv.close()
    line = _one_line(p)
    assert line.startswith(f"losim: {SCN}: --address: no Ray cluster answers at 127.0.0.1:{port}"), line
    assert took < 60, f"took {took:.0f} s"
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", ["compare", "sweep"])
def test_without_ray_the_line_names_the_extra(tmp_path: Path, command: str) -> None:
    """Ray not importable (``sys.modules['ray'] = None``, as if not installed): one line
    telling the user ``pip install 'losim[ray]'``, exit 2, no output folder."""
    target = SCN if command == "compare" else str(ROOT / "tests" / "data" / "sweeps" / "small.yaml")
    extra = SETS if command == "compare" else []
    args = [command, target, *extra, "--executor", "ray", "--out", str(tmp_path / "o")]
    p = _losim(args, tmp_path, pre="import sys; sys.modules['ray'] = None")
    line = _one_line(p)
    assert line == f"losim: {target}: --executor: Ray is not installed; install it with: pip install 'losim[ray]'"
    assert not (tmp_path / "o").exists()


def test_a_sweep_refuses_an_address_without_ray(tmp_path: Path) -> None:
    """``losim sweep --address`` with the local executor was ignored; now one line, exit 2."""
    sw = str(ROOT / "tests" / "data" / "sweeps" / "small.yaml")
    p = _invoke(["sweep", sw, "--address", "127.0.0.1:6379", "--out", str(tmp_path / "o")])
    assert "losim: sweep: --address: a Ray cluster address needs --executor ray" in _one_line(p)
    assert not (tmp_path / "o").exists()
