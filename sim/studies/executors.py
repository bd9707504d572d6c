"""The executors of a sweep and of ``losim compare``: a local process pool whose workers die
with the sweep, or Ray.

``local``: a ``spawn`` :class:`concurrent.futures.ProcessPoolExecutor` whose initializer
asks the kernel to kill each worker when the sweep process dies
(:func:`sim.core.lifecycle.die_with_parent`), so a ``SIGKILL`` of ``losim sweep`` leaves no
worker; an aborted sweep kills its workers rather than wait for their points.  ``ray``:
``ray.remote`` tasks on the cluster at ``address``, or on a local cluster that
:func:`sim.core.raycluster.start_ray` starts under a watchdog and :meth:`RayTasks.__exit__`
stops (a ``SIGKILL`` of the sweep takes that local cluster down too: the watchdog ends it).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from models.base.errors import ScenarioError
from sim.core.lifecycle import die_with_parent

__all__ = ["WORKER_MB", "check_memory", "LocalPool", "RayTasks", "require_ray", "check_address", "NO_RAY"]


#: Memory of one local worker with losim imported and a short point run, MB (measured
#: 280-390 MB; a long run needs more, see the run's own estimate).
WORKER_MB = 400


def check_memory(n_workers: int, sweep: Path | None = None, point_bytes: int = 0, available: int | None = None) -> None:
    """Refuse more local workers than the machine's memory can hold while all of them run.

    ``n_workers`` x (:data:`WORKER_MB` + ``point_bytes``, the largest
    :func:`sim.core.limits.estimate_run_bytes` of a point; 0 before the points are resolved)
    must be at most :data:`sim.core.limits.MEMORY_FRACTION` of ``available`` (default
    :func:`sim.core.limits.available_memory_bytes`).
    """
    from sim.core.limits import MEMORY_FRACTION, available_memory_bytes

    have = available_memory_bytes() if available is None else int(available)
    allowed = MEMORY_FRACTION * have
    each = WORKER_MB * 2**20 + int(point_bytes)
    if n_workers * each > allowed:
        what = f"{WORKER_MB} MB each" + (f" plus {point_bytes / 2**30:.2f} GB for its point" if point_bytes else "")
        raise ScenarioError(
            sweep,
            "--workers",
            f"{n_workers} workers need about {n_workers * each / 2**30:.1f} GB ({what}); "
            f"{have / 2**30:.1f} GB is available and a sweep may plan to use {MEMORY_FRACTION:.0%} of it: "
            f"use at most {max(1, int(allowed // each))}" + (" or shorten the points" if point_bytes else ""),
        )


class LocalPool:
    """A spawn process pool whose workers die with this process."""

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def __enter__(self) -> LocalPool:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        # spawn, not fork: MuJoCo's batch thread pool and numba do not survive a fork
        self.ex = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=mp.get_context("spawn"),
            initializer=die_with_parent,
            initargs=(os.getpid(),),
        )
        return self

    def cpus(self) -> int:
        """Tasks that run at once (the workers)."""
        return self.workers

    def imap(self, fn: Callable, args: list[tuple]) -> Iterator[tuple[int, Any]]:
        from concurrent.futures import as_completed

        futs = {self.ex.submit(fn, *a): i for i, a in enumerate(args)}
        for f in as_completed(futs):
            yield futs[f], f.result()

    def __exit__(self, exc_type, *exc: object) -> None:
        if exc_type is not None:  # aborted: do not wait for the points still running
            for p in list(getattr(self.ex, "_processes", {}).values()):
                p.kill()
        self.ex.shutdown(wait=True, cancel_futures=True)


#: Seconds a ``--address`` may take to accept a TCP connection and answer the gRPC preface
#: (in all: a refusal stays within the 5 s of docs/errors.md; a cluster answers in ms), and
#: then to let Ray connect.
CONNECT_TIMEOUT_S = 3.0
RAY_INIT_TIMEOUT_S = 60.0
#: The HTTP/2 client connection preface and an empty SETTINGS frame.
_H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
#: The one line for a missing Ray.
NO_RAY = "Ray is not installed; install it with: pip install 'losim[ray]'"


def require_ray(file: Path | None, local: bool = True) -> None:
    """Refuse ``--executor ray`` when Ray cannot be imported (one line naming the extra).
    ``local``: a private local cluster will be started (its environment is set first)."""
    if local:
        from sim.core.raycluster import local_env_defaults

        local_env_defaults()  # before the first import of ray
    try:
        import ray  # noqa: F401
    except ImportError:
        raise ScenarioError(file, "--executor", NO_RAY) from None


def _host_port(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of ``HOST:PORT`` or ``ray://HOST:PORT`` (None for ``auto``)."""
    if address == "auto":
        return None
    rest = address.strip().removeprefix("ray://")
    host, _, port = rest.rpartition(":")
    return host.strip("[]"), int(port)


def check_address(address: str, file: Path | None) -> None:
    """Refuse, within :data:`CONNECT_TIMEOUT_S`, an address where nothing accepts a connection
    (``ray.init`` would otherwise retry for minutes)."""
    import socket
    import time

    if address == "auto":
        address = _auto_address(file)
        if address is None:  # not found without Ray here: ray.init looks
            return
    try:
        hp = _host_port(address)
    except ValueError:  # (an RAY_ADDRESS or a file's address that is not HOST:PORT: Ray's to judge)
        return
    if hp is None:
        return
    deadline = time.monotonic() + CONNECT_TIMEOUT_S
    try:
        with socket.create_connection(hp, timeout=CONNECT_TIMEOUT_S) as sock:
            # Ray's GCS and client servers are gRPC: HTTP/2, whose server answers the client
            # preface with a SETTINGS frame (type 4); anything else is not a Ray cluster
            sock.sendall(_H2_PREFACE)
            head = b""
            while len(head) < 9:
                sock.settimeout(max(0.01, deadline - time.monotonic()))  # the whole probe within the timeout
                more = sock.recv(9 - len(head))
                if not more:
                    break
                head += more
    except OSError as exc:
        why = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or type(exc).__name__)
        raise ScenarioError(file, "--address", f"no Ray cluster answers at {address} ({why})") from None
    if len(head) < 9 or head[3] != 4:
        raise ScenarioError(file, "--address", f"no Ray cluster answers at {address} (the port answers, not as Ray)")


def _auto_address(file: Path | None) -> str | None:
    """The address ``--address auto`` resolves to, found as Ray finds it but without Ray
    (``ray._private.services.get_ray_address_from_environment``): ``RAY_ADDRESS``, else the
    ``ray_current_cluster`` file of the last ``ray start`` (in ``$RAY_TMPDIR``, ``$TMPDIR``
    or ``/tmp``, then ``ray/``), else a running Ray process's ``--gcs-address=``.  None when it
    cannot be told here (not Linux: no ``/proc``).

    Raises
    ------
    ScenarioError
        Against ``--address``: none of them is there (Ray would say so only after its
        import, seconds).
    """
    import sys

    env = os.environ.get("RAY_ADDRESS", "")
    if env and env != "auto":
        return env
    if not sys.platform.startswith("linux") or not os.path.isdir("/proc"):
        return None
    tmp = os.environ.get("RAY_TMPDIR") or os.environ.get("TMPDIR") or "/tmp"
    try:
        boot = Path(tmp, "ray", "ray_current_cluster").read_text().strip()
    except (OSError, UnicodeDecodeError):
        boot = ""
    if boot:
        return boot
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            raw = (proc / "cmdline").read_bytes()
        except OSError:
            continue
        for arg in raw.replace(b"\0", b" ").decode(errors="replace").split(" "):
            if arg.startswith("--gcs-address=") and arg.split("=", 1)[1] not in ("", "None"):
                return arg.split("=", 1)[1]
    raise ScenarioError(
        file,
        "--address",
        f"auto finds no running Ray cluster on this machine (RAY_ADDRESS is not set, no {tmp}/ray/"
        "ray_current_cluster from a ray start, no Ray process); start one (ray start --head) or give its HOST:PORT",
    )


def _connect(address: str, file: Path | None) -> None:
    """``ray.init(address)``, bounded by :data:`RAY_INIT_TIMEOUT_S`; a failure is one line."""
    import logging
    import threading

    import ray

    box: dict[str, BaseException | None] = {}

    def init() -> None:
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
            box["exc"] = None
        except BaseException as exc:  # noqa: BLE001 - reported below as one line
            box["exc"] = exc

    t = threading.Thread(target=init, daemon=True)
    t.start()
    t.join(RAY_INIT_TIMEOUT_S)
    if "exc" not in box:
        raise ScenarioError(
            file, "--address", f"the Ray cluster at {address} did not answer within {RAY_INIT_TIMEOUT_S:g} s"
        )
    exc = box["exc"]
    if exc is not None:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:200]
        raise ScenarioError(file, "--address", f"cannot connect to the Ray cluster at {address}: {first}")


class RayTasks:
    """Ray tasks on the cluster at ``address`` (a local cluster, started and stopped here,
    when none is given and Ray is not initialised yet).

    ``file`` names the input in the one-line errors: Ray not installed (``--executor``), an
    address that does not answer (``--address``).  ``num_cpus`` sizes a local cluster.
    """

    def __init__(self, address: str | None, file: Path | None = None, num_cpus: int | None = None) -> None:
        self.address = address
        self.file = file
        self.num_cpus = num_cpus
        self.started = False

    def __enter__(self) -> RayTasks:
        require_ray(self.file, local=self.address is None)
        import ray

        from sim.core.raycluster import start_ray  # a local cluster under a watchdog: it dies with us

        if self.address is not None and not ray.is_initialized():
            check_address(self.address, self.file)
            _connect(self.address, self.file)
            self.started = True
        else:
            self.started = start_ray(None, num_cpus=self.num_cpus)
        return self

    def cpus(self) -> int:
        """CPUs of the cluster (at least 1)."""
        import ray

        return max(1, int(ray.cluster_resources().get("CPU", 1)))

    def imap(self, fn: Callable, args: list[tuple]) -> Iterator[tuple[int, Any]]:
        import ray

        task = ray.remote(fn)
        refs = {task.remote(*a): i for i, a in enumerate(args)}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield refs[done[0]], ray.get(done[0])

    def __exit__(self, *exc: object) -> None:
        if self.started:
            from sim.core.raycluster import stop_ray

            stop_ray()
