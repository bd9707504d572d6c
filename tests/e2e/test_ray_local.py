"""A local Ray cluster that losim starts (``sim.core.raycluster``) ends with losim: after a
clean ``stop_ray()`` and after a SIGKILL of the driver, no Ray process of it is left and its
temporary folder is gone.  (Without the watchdog, Ray 2.61's agents outlive a killed driver.)"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.paths import ROOT

pytest.importorskip("ray")
pytestmark = pytest.mark.skipif(not os.path.isdir("/proc"), reason="scans /proc")

DRIVER = """
import sys
import ray
from sim.core.raycluster import start_ray, stop_ray

assert start_ray(num_cpus=1)
print(ray.get(ray.remote(lambda x: 2 * x).remote(21)), flush=True)
if sys.argv[1] == "stop":
    stop_ray()
    print("stopped", flush=True)
else:
    sys.stdin.read()  # wait to be killed
"""


def _cluster_procs(temp_prefix: str = "/tmp/losim-ray-") -> dict[int, int]:
    """pid -> session of every live process of a losim local cluster (its watchdog's
    session), found by the watchdog's command line."""
    sessions, procs = set(), {}
    for e in os.listdir("/proc"):
        if not e.isdigit():
            continue
        try:
            with open(f"/proc/{e}/stat", "rb") as fh:
                f = fh.read().rsplit(b")", 1)[1].split()
            with open(f"/proc/{e}/cmdline", "rb") as fh:
                cmd = fh.read()
        except OSError:
            continue
        if f[0] == b"Z":
            continue
        procs[int(e)] = int(f[3])
        if b"sim.core.raycluster" in cmd and temp_prefix.encode() in cmd:
            sessions.add(int(f[3]))
    return {pid: sid for pid, sid in procs.items() if sid in sessions}


def _driver(mode: str, tmp: Path) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), XDG_CONFIG_HOME=str(tmp / "c"), XDG_DATA_HOME=str(tmp / "d"))
    env["RAY_AUTH_MODE"] = "disabled"
    return subprocess.Popen(
        [sys.executable, "-c", DRIVER, mode],
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        start_new_session=True,
    )


def _gone(bound_s: float, before: set[int]) -> dict[int, int]:
    end = time.monotonic() + bound_s
    while (left := {p: s for p, s in _cluster_procs().items() if p not in before}) and time.monotonic() < end:
        time.sleep(0.2)
    return left


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["stop", "kill"])
def test_local_cluster_ends_with_the_driver(mode: str, tmp_path: Path) -> None:
    before = set(_cluster_procs())  # another test's cluster, if any, is not ours
    temps = set(Path("/tmp").glob("losim-ray-*"))
    p = _driver(mode, tmp_path)
    try:
        assert p.stdout is not None
        assert p.stdout.readline().strip() == "42"
        ours = {pid for pid in _cluster_procs() if pid not in before}
        assert mode == "stop" or len(ours) >= 3, "the cluster's processes should be visible"
        if mode == "stop":
            assert p.stdout.readline().strip() == "stopped"
        else:
            os.kill(p.pid, signal.SIGKILL)  # the driver only
        p.wait(timeout=120)
        left = _gone(60, before)
        assert not left, f"Ray processes left after the driver ended ({mode}): {left}"
        assert set(Path("/tmp").glob("losim-ray-*")) <= temps, "the cluster's temporary folder is left"
    finally:
        if p.poll() is None:
            p.kill()
        for pid in {q for q in _cluster_procs() if q not in before}:
            os.kill(pid, signal.SIGKILL)
