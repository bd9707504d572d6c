"""A local Ray cluster that dies with losim.

``ray.init()`` without an address starts a local cluster as children of the calling process;
when that process is killed with ``SIGKILL``, Ray's GCS server and raylet go with it, but
the raylet's agents (``ray::DashboardAgent``, ``ray::RuntimeEnvAgent``, ~80 MB each, Ray
2.61) are orphaned and keep running.  So losim never starts a local cluster in its own
process: :func:`start_ray` starts a small watchdog process (this module run as a script)
in a new session; the watchdog starts the Ray head (``ray start --head``) inside that
session and then waits on a pipe from losim.  When the pipe closes (losim called
:func:`stop_ray`, exited, or was killed by any signal, ``SIGKILL`` included) the watchdog
ends every process of its session (``SIGTERM``, then ``SIGKILL`` after
:data:`GRACE_S`), removes the cluster's temporary folder and exits.

A cluster given by address (``--address``) is only connected to, and disconnected from.

Usage (sweep's Ray executor)::

    started = start_ray(address)      # instead of ray.init(address=address, ...)
    try:
        ...                           # ray.remote / ray.get
    finally:
        if started:
            stop_ray()                # instead of ray.shutdown()
"""

from __future__ import annotations

import atexit
import logging
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["start_ray", "stop_ray", "local_env_defaults", "LOCAL_ENV", "GRACE_S", "START_TIMEOUT_S"]

#: Seconds the watchdog gives Ray's processes to end after SIGTERM before SIGKILL.
GRACE_S = 5.0
#: Seconds losim waits for the local cluster to start.
START_TIMEOUT_S = 180.0

_watchdog: subprocess.Popen[bytes] | None = None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: The environment of a private local cluster: no token written to the home folder, no usage stats.
LOCAL_ENV = {"RAY_AUTH_MODE": "disabled", "RAY_USAGE_STATS_ENABLED": "0"}


def _ray_env() -> dict[str, str]:
    env = dict(os.environ)
    for k, v in LOCAL_ENV.items():
        env.setdefault(k, v)
    return env


def local_env_defaults() -> None:
    """Set :data:`LOCAL_ENV` in this process (where not set) before Ray is first imported:
    Ray reads its authentication mode when it is imported, and a driver whose mode differs
    from its cluster's cannot connect (Ray 2.61 defaults to token authentication)."""
    for k, v in LOCAL_ENV.items():
        os.environ.setdefault(k, v)


def start_ray(address: str | None = None, num_cpus: int | None = None) -> bool:
    """Connect this process to Ray; return True if this call connected it (then call
    :func:`stop_ray` when done), False if it was connected already.

    Parameters
    ----------
    address
        A running cluster (``HOST:PORT``); None starts a private local cluster that is
        stopped by :func:`stop_ray`, at exit, or by its watchdog when this process dies.
    num_cpus
        CPUs of the local cluster (default: all).
    """
    global _watchdog
    if address is None:
        local_env_defaults()  # before the first import of ray
    import ray

    if ray.is_initialized():
        return False
    if address is not None:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
        return True
    temp = tempfile.mkdtemp(prefix="losim-ray-", dir="/tmp" if os.path.isdir("/tmp") else None)  # AF_UNIX limits
    port = _free_port()
    cmd = [sys.executable, "-m", "sim.core.raycluster", str(port), temp, str(num_cpus or os.cpu_count() or 1)]
    env = _ray_env()
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parents[2]), env.get("PYTHONPATH", "")])
    _watchdog = subprocess.Popen(
        cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env, start_new_session=True
    )
    atexit.register(stop_ray)
    assert _watchdog.stdout is not None
    ready, _, _ = select.select([_watchdog.stdout], [], [], START_TIMEOUT_S)
    line = _watchdog.stdout.readline().decode().strip() if ready else "timed out"
    if line != "ready":
        stop_ray()
        raise RuntimeError(f"the local Ray cluster did not start: {line or 'no answer'}")
    local_env_defaults()
    # ERROR: Ray's "Connecting to ..." lines are not losim's output
    ray.init(address=f"127.0.0.1:{port}", include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
    return True


def stop_ray() -> None:
    """Disconnect from Ray and stop the local cluster :func:`start_ray` started, if any
    (waits for its watchdog to have ended every Ray process).  Safe to call twice."""
    global _watchdog
    try:
        import ray

        if ray.is_initialized():
            ray.shutdown()
    finally:
        wd, _watchdog = _watchdog, None
        if wd is not None:
            if wd.stdin is not None:
                wd.stdin.close()  # the watchdog's signal to stop
            try:
                wd.wait(GRACE_S + 30)
            except subprocess.TimeoutExpired:
                wd.kill()
                wd.wait()


# ----------------------------------------------------------------------------- the watchdog


def _session_pids(sid: int) -> list[int]:
    """Every live process of session ``sid`` but this one (Linux ``/proc``)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as fh:
                fields = fh.read().rsplit(b")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != b"Z":  # a zombie is gone already
            out.append(int(entry))
    return out


def _kill_session(sid: int) -> None:
    """End every other process of this session: SIGTERM, then SIGKILL after :data:`GRACE_S`."""
    if not os.path.isdir("/proc"):  # pragma: no cover - not Linux: our process group instead
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        os.killpg(os.getpgrp(), signal.SIGTERM)
        return
    for sig in (signal.SIGTERM, signal.SIGKILL):
        pids = _session_pids(sid)
        for pid in pids:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        end = time.monotonic() + GRACE_S
        while pids and time.monotonic() < end and _session_pids(sid):
            time.sleep(0.1)


def _watch(port: str, temp: str, num_cpus: str) -> int:
    """Start the Ray head in this session, say ``ready``, wait for stdin to close, end the
    session's processes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # only the pipe stops us (or a SIGTERM:)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))  # clean up on the way out
    sid = os.getsid(0)
    ray_cmd = [sys.executable, "-m", "ray.scripts.scripts", "start", "--head", f"--port={port}"]
    ray_cmd += ["--node-ip-address=127.0.0.1", f"--temp-dir={temp}", f"--num-cpus={num_cpus}"]
    ray_cmd += ["--include-dashboard=false", "--disable-usage-stats"]
    log_path = Path(temp) / "head.log"
    try:
        with open(log_path, "wb") as log:
            rc = subprocess.run(ray_cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=log).returncode
        if rc != 0:
            last = [ln for ln in log_path.read_text(errors="replace").splitlines() if ln.strip()][-1:]
            print(f"ray start exited with {rc}: {' '.join(last)[:300]}", flush=True)
        else:
            print("ready", flush=True)
            while sys.stdin.buffer.read(65536):
                pass  # until EOF: losim is done or dead
    finally:
        _kill_session(sid)
        shutil.rmtree(temp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(_watch(*sys.argv[1:4]))
