"""``--address`` is probed before Ray is imported (``sim.studies.executors.check_address``):
a dead HOST:PORT, a port that answers but not as Ray, and ``auto`` resolved as Ray resolves
it (``RAY_ADDRESS``, the ``ray_current_cluster`` file of the last ``ray start``)."""

from __future__ import annotations

import socket
import threading
from pathlib import Path

import pytest

from models.base.errors import ScenarioError
from sim.studies.executors import _auto_address, check_address


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_a_dead_address_is_refused_naming_it() -> None:
    port = _closed_port()
    with pytest.raises(ScenarioError, match=rf"no Ray cluster answers at 127\.0\.0\.1:{port} \(Connection refused\)"):
        check_address(f"127.0.0.1:{port}", Path("s.yaml"))


def test_a_port_that_answers_but_not_as_ray_is_refused() -> None:
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    port = srv.getsockname()[1]

    def serve() -> None:
        conn, _ = srv.accept()
        conn.recv(64)
        conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")
        conn.close()

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        with pytest.raises(ScenarioError, match="the port answers, not as Ray"):
            check_address(f"127.0.0.1:{port}", None)
    finally:
        srv.close()


def test_auto_is_resolved_as_ray_resolves_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    port = _closed_port()
    monkeypatch.setenv("RAY_ADDRESS", f"127.0.0.1:{port}")
    assert _auto_address(None) == f"127.0.0.1:{port}"
    with pytest.raises(ScenarioError, match=f"no Ray cluster answers at 127.0.0.1:{port}"):
        check_address("auto", None)
    # no RAY_ADDRESS: the address of the last `ray start`, in Ray's temporary folder
    monkeypatch.delenv("RAY_ADDRESS")
    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path))
    (tmp_path / "ray").mkdir()
    (tmp_path / "ray" / "ray_current_cluster").write_text(f"127.0.0.1:{port}\n")
    assert _auto_address(None) == f"127.0.0.1:{port}"
    with pytest.raises(ScenarioError, match=f"no Ray cluster answers at 127.0.0.1:{port}"):
        check_address("auto", None)
