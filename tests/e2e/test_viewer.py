"""Tests of sim.output.viewer: the rerun binary, the loopback web server and its shutdown."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from sim.core.trace import RunTrace
from sim.output.recording import write_recording
from sim.output.viewer import child_env, rerun_binary, start_web_server, stop, view, web_url
from tests.paths import ROOT

REPO = ROOT
STARTUP_TIMEOUT_S = 60.0

pytestmark = pytest.mark.skipif(os.name != "posix", reason="process groups are POSIX")


@pytest.fixture(autouse=True)
def _rerun_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Keep rerun's config/analytics folders out of the real home folder."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg_config"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg_data"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg_cache"))
    monkeypatch.delenv("FORCE_RERUN_ANALYTICS", raising=False)


def _tiny_trace(n: int = 200) -> RunTrace:
    t = np.arange(n) / 1000.0
    two = np.stack([np.sin(t), np.cos(t)], 1)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    zeros3 = np.zeros((n, 3))
    return RunTrace(t, two, two, two, two, two, two, two, zeros3, zeros3, quat, quat, zeros3, quat)


@pytest.fixture()
def rrd(tmp_path: Path) -> Path:
    return write_recording(tmp_path / "run.rrd", {"run": _tiny_trace()})


def _free_ports(k: int) -> list[int]:
    """``k`` distinct free TCP ports on 127.0.0.1 (held open together while chosen)."""
    socks = []
    try:
        for _ in range(k):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def _accepts(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=2.0):
            return True
    except OSError:
        return False


def _http_get(url: str) -> tuple[int, bytes]:
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))  # no proxy
    with opener.open(url, timeout=10.0) as resp:
        return resp.status, resp.read()


def _wait_until_serving(port: int, alive: subprocess.Popen, log: Path) -> tuple[int, bytes]:
    """Poll until the web port accepts TCP and GET / answers; fail if the server died."""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    last: Exception | None = None
    while time.monotonic() < deadline:
        if alive.poll() is not None:
            pytest.fail(f"server exited with {alive.returncode}:\n{_read(log)}")
        if _accepts(port):
            try:
                return _http_get(f"http://127.0.0.1:{port}/")
            except (urllib.error.URLError, OSError) as exc:
                last = exc
        time.sleep(0.2)
    pytest.fail(f"web port {port} not serving after {STARTUP_TIMEOUT_S} s ({last}):\n{_read(log)}")


def _read(path: Path) -> str:
    return path.read_text(errors="replace") if path.exists() else ""


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _wait_closed(port: int) -> bool:
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while time.monotonic() < deadline:
        if not _accepts(port):
            return True
        time.sleep(0.2)
    return False


@pytest.fixture()
def server_log(tmp_path: Path) -> Iterator[Path]:
    yield tmp_path / "server.log"


def test_rerun_binary_is_the_wheel_binary() -> None:
    binary = rerun_binary()
    assert binary.is_file() and os.access(binary, os.X_OK)
    assert binary.parent.name == "rerun_cli"
    out = subprocess.run([str(binary), "--version"], capture_output=True, text=True, env=child_env(), timeout=60)
    assert out.returncode == 0
    assert "0.41" in out.stdout + out.stderr


def test_rerun_binary_override(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RERUN_CLI_PATH", str(tmp_path / "missing-rerun"))
    with pytest.raises(FileNotFoundError, match="missing-rerun"):
        rerun_binary()


def test_child_env_disables_analytics() -> None:
    env = child_env({"PATH": "/bin", "FORCE_RERUN_ANALYTICS": "1"})
    assert env["CI"]
    assert "FORCE_RERUN_ANALYTICS" not in env
    assert env["PATH"] == "/bin"
    assert child_env({"CI": "true"})["CI"] == "true"


def test_web_url() -> None:
    assert web_url(9090, 9876) == ("http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy")


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    missing = tmp_path / "nope.rrd"
    from models.base.errors import ScenarioError

    for call in (lambda: view(missing), lambda: view(missing, web=True), lambda: start_web_server(missing, 1, 2)):
        with pytest.raises(ScenarioError, match="no such recording") as err:
            call()
        assert err.value.file == str(missing)


def test_same_ports_rejected(rrd: Path) -> None:
    (port,) = _free_ports(1)
    with pytest.raises(ValueError):
        start_web_server(rrd, port, port)


def _kill_group(pgid: int) -> None:
    """Safety net so a broken stop() cannot leave a server behind after the test."""
    try:
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def test_web_server_serves_and_stops(rrd: Path, tmp_path: Path, server_log: Path) -> None:
    web_port, grpc_port = _free_ports(2)
    with open(server_log, "wb") as log:
        proc, url = start_web_server(rrd, web_port, grpc_port, stdout=log, stderr=log)
    try:
        try:
            assert url == web_url(web_port, grpc_port)
            assert os.getpgid(proc.pid) == proc.pid  # leader of its own group
            assert os.getpgid(proc.pid) != os.getpgid(0)
            status, body = _wait_until_serving(web_port, proc, server_log)
            assert status == 200
            assert body  # the viewer's index page
            assert _accepts(grpc_port)
        finally:
            stop(proc)
        assert proc.returncode is not None
        assert not _group_alive(proc.pid)
        assert _wait_closed(web_port)
        stop(proc)  # second call is harmless
    finally:
        _kill_group(proc.pid)
        proc.wait()
    # The child ran with analytics off: no analytics session log in our temp data folder.
    analytics = tmp_path / "xdg_data" / "rerun" / "analytics"
    assert not analytics.exists() or not any(analytics.iterdir())


def test_native_view_runs_binary_on_file(rrd: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The binary gets the file, as an absolute path; its failure is one line with its
    reason (its log is not shown)."""
    from sim.output.viewer import ViewerError

    record = tmp_path / "args.txt"
    fake = tmp_path / "fake-rerun"
    fake.write_text(
        f'#!/bin/sh\necho "$CI" "$@" > {record}\necho "INFO noise" >&2\n'
        'echo "Error: winit EventLoopError: os error at /x/src/mod.rs:788: Failed to open connection" >&2\nexit 3\n'
    )
    fake.chmod(0o755)
    monkeypatch.setenv("RERUN_CLI_PATH", str(fake))
    monkeypatch.delenv("RUST_LOG", raising=False)  # its log is captured, not shown
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(
        ViewerError, match=r"^the rerun viewer stopped with exit code 3: winit EventLoopError: Failed to"
    ):
        view(rrd)
    assert record.read_text().split() == ["1", str(rrd), "--bind", "127.0.0.1"]
    tricky = tmp_path / "--version"  # a recording named like an option stays a file
    tricky.write_bytes(rrd.read_bytes())
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ViewerError):
        view(Path("--version"))
    arg = record.read_text().split()[1]
    assert Path(arg).is_absolute() and Path(arg).name == "recording.rrd"  # a link to it, named .rrd
    monkeypatch.delenv("DISPLAY")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_SOCKET", raising=False)
    record.unlink()
    with pytest.raises(ViewerError, match="no display .* --web serves the web viewer"):
        view(rrd)
    assert not record.exists()  # refused before any viewer started


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    if not path.exists():
        return []
    return [int(x) for x in path.read_text().split()]


def test_view_web_stops_on_sigterm(rrd: Path, tmp_path: Path) -> None:
    web_port, grpc_port = _free_ports(2)
    servers: list[int] = []
    log = tmp_path / "view.log"
    code = (
        "import sys; from pathlib import Path; from sim.output.viewer import view; "
        f"sys.exit(view(Path({str(rrd)!r}), web=True, web_port={web_port}, "
        f"grpc_port={grpc_port}))"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    with open(log, "wb") as err:
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=err, env=env, cwd=REPO)
        try:
            assert proc.stdout is not None
            first = proc.stdout.readline().decode()
            assert web_url(web_port, grpc_port) in first
            status, _ = _wait_until_serving(web_port, proc, log)
            assert status == 200
            servers = _children(proc.pid)
            assert servers, "the rerun server should be a child of the view() process"
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(timeout=STARTUP_TIMEOUT_S) == 0, _read(log)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    try:
        for pid in servers:
            assert not _group_alive(pid)
        assert _wait_closed(web_port)
    finally:
        for pid in servers:
            _kill_group(pid)


def test_unreadable_recordings_are_refused_before_any_viewer(
    rrd: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A file rerun would serve as an empty viewer forever is refused; no viewer starts."""
    from models.base.errors import ScenarioError
    from sim.output.viewer import check_recording

    record = tmp_path / "args.txt"
    fake = tmp_path / "fake-rerun"
    fake.write_text(f"#!/bin/sh\necho started > {record}\n")
    fake.chmod(0o755)
    monkeypatch.setenv("RERUN_CLI_PATH", str(fake))
    monkeypatch.setenv("DISPLAY", ":99")
    raw = rrd.read_bytes()
    bad = {
        "empty": (b"", "is empty"),
        "text": (b"name: quickstart\n", "not a rerun recording"),
        "header only": (raw[:16], "corrupt or truncated"),
        "truncated": (raw[: len(raw) // 2], "corrupt or truncated"),
        "garbage": (raw[:100] + bytes(range(256)) * 8 + raw[2148:], "corrupt or truncated"),
    }
    for kind, (data, why) in bad.items():
        f = tmp_path / f"{kind}.rrd"
        f.write_bytes(data)
        for web in (False, True):
            with pytest.raises(ScenarioError, match=why):
                view(f, web=web)
    folder = tmp_path / "a.rrd"
    folder.mkdir()
    with pytest.raises(ScenarioError, match="is a folder, not a recording"):
        view(folder, web=True)
    assert not record.exists(), "a viewer was started"
    assert check_recording(rrd) > 0  # a real one passes
    assert view(rrd) == 0 and record.exists()
