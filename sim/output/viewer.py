"""Open a ``.rrd`` recording in the rerun viewer, native or in a browser.

The viewer is the ``rerun`` binary shipped in the rerun-sdk wheel (``site-packages/rerun_cli``).
It is started directly, never through the ``rerun`` Python console script: that wrapper runs
the binary as a grandchild and leaves it running when it is itself killed.

The web mode serves the viewer on the loopback interface only::

    rerun FILE --serve-web --bind 127.0.0.1 --web-viewer-port W --port G

in its own process group, which :func:`stop` kills as a whole; the kernel kills it when
``losim`` dies, even by ``SIGKILL`` (``PR_SET_PDEATHSIG``, :func:`sim.core.lifecycle.popen_kwargs`).
A file that is not a readable recording is refused before (:func:`check_recording`).  The address to open is
``http://127.0.0.1:W/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3AG%2Fproxy``.

The recording is given to the binary as an absolute path (:func:`path_arg`), so a file named
``--version`` is a file, never an option.  The native viewer needs a display: without one
(no ``DISPLAY``, ``WAYLAND_DISPLAY`` or ``WAYLAND_SOCKET`` on Linux) :func:`view` refuses at
once (:class:`ViewerError`, suggesting ``--web``).  The binary's own log goes to an anonymous
temporary file, not to the terminal (unless ``RUST_LOG`` asks for it); when the viewer stops
with an error, its ``Error:`` line becomes the one line of :class:`ViewerError`.

Analytics
---------
The rerun binary keeps an analytics configuration in ``$XDG_CONFIG_HOME/rerun`` and a session
log in ``$XDG_DATA_HOME/rerun/analytics``.  Its analytics pipeline stays off when the ``CI``
environment variable is set (and ``FORCE_RERUN_ANALYTICS`` is not): :func:`child_env` sets
``CI=1`` and drops ``FORCE_RERUN_ANALYTICS`` for the child only, which also skips the first-run
banner and the writing of those two folders.  This does not change the user's own setting
(``rerun analytics disable`` does that).  The web viewer running in the browser is not covered:
block its non-loopback requests in the browser if that matters.
"""

from __future__ import annotations

import importlib.util
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any
from urllib.parse import quote

from sim.core.lifecycle import popen_kwargs

__all__ = [
    "ViewerError",
    "check_recording",
    "display_problem",
    "path_arg",
    "check_port",
    "child_env",
    "rerun_binary",
    "start_web_server",
    "stop",
    "view",
    "web_url",
]

_File = int | IO[Any] | None
_RRD_MAGIC = b"RRF2"
_DISPLAY_VARS = ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")


class ViewerError(Exception):
    """The viewer cannot run here (no display) or stopped with an error; the message is one
    line for the command line (``losim: view: PATH: MESSAGE``, exit code 2)."""


def path_arg(path: Path) -> str:
    """``path`` as the viewer's argument: absolute, so that no file name (``--version``,
    ``-h``) is read as an option."""
    return os.path.abspath(path)


@contextmanager
def _rrd_name(path: Path) -> Iterator[Path]:
    """``path``, or for a recording whose name does not end in ``.rrd`` (rerun loads only
    those) a link to it so named in a temporary folder, removed afterwards."""
    if path.suffix == ".rrd":
        yield path
        return
    with tempfile.TemporaryDirectory(prefix="losim-view-") as d:
        link = Path(d) / "recording.rrd"
        link.symlink_to(os.path.abspath(path))
        yield link


def display_problem(env: dict[str, str] | None = None) -> str | None:
    """Why the native viewer cannot open a window here (no display on Linux and the other
    X11/Wayland systems), or None."""
    if os.name != "posix" or sys.platform == "darwin":
        return None
    env = dict(os.environ) if env is None else env
    if any(env.get(k) for k in _DISPLAY_VARS):
        return None
    return "no display for the native viewer (neither DISPLAY nor WAYLAND_DISPLAY is set)"


def _viewer_error(code: int, log: IO[bytes], web: bool) -> ViewerError:
    """The one line for a viewer that stopped by itself with ``code`` != 0: its last
    ``Error:`` line (rerun's source locations dropped), else its last line."""
    log.seek(0, os.SEEK_END)
    log.seek(max(0, log.tell() - 65536))
    lines = [ln.strip() for ln in log.read().decode("utf-8", "replace").splitlines() if ln.strip()]
    lines = [re.sub(r"\x1b\[[0-9;]*m", "", ln) for ln in lines]
    errors = [ln for ln in lines if ln.startswith("Error:")]
    reason = (errors or lines or [""])[-1].removeprefix("Error:").strip()
    reason = re.sub(r"(os error )?at \S+\.rs:\d+:\s*", "", reason)[:200]
    how = f"was killed by signal {-code}" if code < 0 else f"stopped with exit code {code}"
    hint = "" if web else "; --web serves the web viewer on 127.0.0.1 instead"
    return ViewerError(f"the rerun viewer {how}" + (f": {reason}" if reason else "") + hint)


def rerun_binary() -> Path:
    """Locate the ``rerun`` viewer binary shipped in the rerun-sdk wheel.

    Returns
    -------
    Path
        The executable: ``$RERUN_CLI_PATH`` if that is set (the override the wheel's own
        launcher honours), otherwise ``rerun_cli/rerun`` (``rerun.exe`` on Windows, the app
        bundle on macOS when present) next to the installed ``rerun_cli`` package.

    Raises
    ------
    FileNotFoundError
        If the binary is not where it should be.
    """
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        candidates = [Path(override)]
    else:
        spec = importlib.util.find_spec("rerun_cli")
        if spec is None or spec.origin is None:
            raise FileNotFoundError("the rerun_cli package (part of rerun-sdk) is not installed: no rerun viewer")
        base = Path(spec.origin).parent
        suffix = ".exe" if sys.platform.startswith("win") else ""
        candidates = []
        if sys.platform == "darwin":
            candidates.append(base / "Rerun.app" / "Contents" / "MacOS" / "Rerun")
        candidates.append(base / f"rerun{suffix}")
    for candidate in candidates:
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    looked = ", ".join(str(c) for c in candidates)
    raise FileNotFoundError(f"rerun viewer binary not found (looked at {looked})")


def child_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for a rerun viewer child process, with its analytics off.

    Parameters
    ----------
    base : dict or None, default None
        Environment to start from; ``None`` copies :data:`os.environ`.

    Returns
    -------
    dict[str, str]
        A copy of ``base`` with ``CI`` set (kept if already set) and ``FORCE_RERUN_ANALYTICS``
        removed.  ``XDG_CONFIG_HOME`` / ``XDG_DATA_HOME`` are passed through unchanged.
    """
    env = dict(os.environ if base is None else base)
    env.pop("FORCE_RERUN_ANALYTICS", None)
    env.setdefault("CI", "1")
    return env


def web_url(web_port: int, grpc_port: int, host: str = "127.0.0.1") -> str:
    """Address of a web viewer served by :func:`start_web_server`.

    Parameters
    ----------
    web_port : int
        HTTP port of the web viewer.
    grpc_port : int
        Port of the gRPC proxy that serves the recording.
    host : str, default "127.0.0.1"
        Host of both servers.

    Returns
    -------
    str
        ``http://HOST:W/?url=rerun%2Bhttp%3A%2F%2FHOST%3AG%2Fproxy``.
    """
    data = quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")
    return f"http://{host}:{web_port}/?url={data}"


def check_recording(path: Path, read: bool = True) -> int:
    """Refuse a file that is not a readable rerun recording, before any viewer starts.

    The rerun viewer serves a corrupt, truncated, empty or foreign file as an empty viewer
    that waits for data forever; so the file is read through once first
    (``rerun.chunk.RrdReader``, streamed chunk by chunk: constant memory, about 10 ms per
    MB: 0.2 s for the 20 MB of a 60 s run).  A file without rerun's ``RRF2`` header is refused at once.

    ``read=False`` checks only the file and its header (no chunk is read; returns 0).

    Returns
    -------
    int
        The number of data chunks in the file's first recording.

    Raises
    ------
    ScenarioError
        Naming ``path``: missing, a folder, not readable, empty, not a rerun file, corrupt
        (with rerun's reason), or holding no recorded data.
    """
    import warnings

    from models.base.errors import ScenarioError
    from models.base.textfile import not_regular

    path = Path(path)
    if (why := not_regular(path, "recording (.rrd)")) is not None:
        raise ScenarioError(path, "", "no such recording" if why.startswith("no such") else why)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
    except PermissionError:
        raise ScenarioError(path, "", "no permission to read the recording") from None
    except OSError as exc:
        raise ScenarioError(path, "", f"cannot be read: {exc.strerror}") from None
    if not head:
        raise ScenarioError(path, "", "is empty, not a rerun recording")
    if head != _RRD_MAGIC:
        raise ScenarioError(path, "", f"is not a rerun recording (it does not start with {_RRD_MAGIC.decode()})")
    if not read:
        return 0
    from rerun.chunk import RrdReader

    n = 0
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer/manifest": read it whole anyway
            for chunk in RrdReader(path).stream():
                if not str(chunk.entity_path).startswith("/__"):
                    n += 1
    except (RuntimeError, ValueError, OSError) as exc:
        reason = " ".join(str(exc).split())
        reason = reason.split(": ", 1)[1] if reason.startswith("Failed to read RRD file at") else reason
        raise ScenarioError(path, "", f"is corrupt or truncated: {reason[:200]}") from None
    if n == 0:
        raise ScenarioError(path, "", "holds no recorded data")
    return n


def check_port(port: int) -> None:
    """Refuse (``ValueError``) a TCP port outside 1..65535: the one range check of a port
    (``losim view``'s options, ``sweep --address``, :func:`start_web_server`)."""
    if not 1 <= int(port) <= 65535:
        raise ValueError(f"a TCP port is 1..65535, got {port}")


def start_web_server(
    path: Path,
    web_port: int = 9090,
    grpc_port: int = 9876,
    *,
    stdout: _File = None,
    stderr: _File = None,
) -> tuple[subprocess.Popen[bytes], str]:
    """Serve a recording to a web viewer on the loopback interface.

    Parameters
    ----------
    path : Path
        The ``.rrd`` file.
    web_port : int, default 9090
        HTTP port of the web viewer.
    grpc_port : int, default 9876
        Port of the gRPC proxy that streams the recording to the viewer.
    stdout, stderr : file, file descriptor, ``subprocess.DEVNULL`` or None, default None
        Where the server's output goes; ``None`` inherits ours.

    Returns
    -------
    proc : subprocess.Popen
        The server, leader of its own process group (``start_new_session=True``); end it with
        :func:`stop`.  It may still be starting: poll the web port before using it.
    url : str
        Address to open in a browser, see :func:`web_url`.

    Raises
    ------
    FileNotFoundError
        If the rerun binary does not exist.
    ScenarioError
        If ``path`` is not a readable recording (:func:`check_recording`).
    ValueError
        If a port is out of range or both ports are equal.
    """
    check_recording(path, read=False)  # (view() reads it through first)
    for name, port in (("web_port", web_port), ("grpc_port", grpc_port)):
        try:
            check_port(port)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    if int(web_port) == int(grpc_port):
        raise ValueError(f"web_port and grpc_port must differ, both are {web_port}")
    cmd = [
        str(rerun_binary()),
        path_arg(path),
        "--serve-web",
        "--bind",
        "127.0.0.1",
        "--web-viewer-port",
        str(int(web_port)),
        "--port",
        str(int(grpc_port)),
    ]
    proc = subprocess.Popen(
        cmd,
        env=child_env(),
        stdin=subprocess.DEVNULL,
        stdout=stdout,
        stderr=stderr,
        start_new_session=True,
        **popen_kwargs(),  # killed with us, even by SIGKILL
    )
    return proc, web_url(web_port, grpc_port)


def stop(proc: subprocess.Popen[Any] | None, timeout: float = 10.0) -> None:
    """End a viewer started by :func:`start_web_server` (or :func:`view`), with its group.

    Sends SIGTERM to the process group led by ``proc``, waits up to ``timeout`` seconds, then
    sends SIGKILL to whatever is left of the group, and reaps ``proc``.  Safe to call twice or
    on a process that already exited.

    Parameters
    ----------
    proc : subprocess.Popen or None
        The process; ``None`` does nothing.
    timeout : float, default 10.0
        Seconds to wait for a clean exit before killing.
    """
    if proc is None:
        return
    if os.name != "posix":  # no process groups: end the process itself
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        return
    pgid = proc.pid  # start_new_session=True: the child leads its own group
    try:
        os.killpg(pgid, signal.SIGTERM)
    except ProcessLookupError:
        pass
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        pass
    try:  # leftovers of the group, or a leader that ignored SIGTERM
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


class _Terminated(Exception):
    """Raised in the main thread by our SIGTERM handler."""


def _wait_interruptible(proc: subprocess.Popen[Any]) -> int | None:
    """Wait for ``proc``; return its exit code, or None on Ctrl-C / SIGTERM."""

    def on_sigterm(signum: int, frame: object) -> None:
        raise _Terminated

    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, on_sigterm) if in_main else None
    try:
        return proc.wait()
    except (KeyboardInterrupt, _Terminated):
        return None
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def view(
    path: Path,
    web: bool = False,
    web_port: int = 9090,
    grpc_port: int = 9876,
) -> int:
    """Show a recording in the rerun viewer and block until it is closed.

    Parameters
    ----------
    path : Path
        The ``.rrd`` file.
    web : bool, default False
        False: run the native viewer on the file, its gRPC server bound to 127.0.0.1 instead
        of rerun's default 0.0.0.0 (needs a display).  True: serve a web viewer on 127.0.0.1
        (see :func:`start_web_server`), print its address and wait for Ctrl-C or SIGTERM.
    web_port : int, default 9090
        HTTP port of the web viewer (web mode only).
    grpc_port : int, default 9876
        gRPC port that streams the recording (web mode only).

    Returns
    -------
    int
        0: the viewer was closed, or we stopped it on Ctrl-C / SIGTERM.

    Raises
    ------
    FileNotFoundError
        If the rerun binary does not exist.
    ScenarioError
        If ``path`` is not a readable recording (:func:`check_recording`): missing included.
    ViewerError
        The native viewer without a display (:func:`display_problem`), before it starts; a
        viewer that stopped by itself with an error, with its reason.
    """
    path = Path(path)
    check_recording(path, read=False)  # a missing file first, then the display, then the whole file
    if not web and (why := display_problem()) is not None:
        raise ViewerError(f"{why}; --web serves the web viewer on 127.0.0.1 instead")
    check_recording(path)
    # the binary's log goes to a temporary file, read only when it fails; to the terminal
    # when the user asked for it (RUST_LOG set to anything but off)
    shown = os.environ.get("RUST_LOG", "off") != "off"
    with tempfile.TemporaryFile() as log, _rrd_name(path) as path:
        out = None if shown else log
        if web:
            proc, url = start_web_server(path, web_port, grpc_port, stdout=out, stderr=out)
            print(f"rerun web viewer: {url}", flush=True)
            print("press Ctrl-C to stop", file=sys.stderr, flush=True)
        else:
            proc = subprocess.Popen(
                [str(rerun_binary()), path_arg(path), "--bind", "127.0.0.1"],
                env=child_env(),
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=out,
                start_new_session=True,
                **popen_kwargs(),
            )
        try:
            code = _wait_interruptible(proc)
        finally:
            stop(proc)
        if code:
            raise _viewer_error(code, log, web)
    return 0
