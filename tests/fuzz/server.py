"""A warm ``losim`` process server for the fuzz tests: import once, fork one child per case.

A fresh ``losim`` process spends seconds importing python-control, SciPy, MuJoCo and numba
before it reads its input; a fuzz test runs hundreds of inputs.  This server (``python -m
tests.fuzz.server``, started by :class:`tests.fuzz.runner.Losim`) does the imports once,
then reads one JSON job per line on stdin and answers one JSON line on stdout per job.

Each job runs in a forked child that behaves as the ``losim`` console script would: the
entry point named in ``pyproject.toml`` (``[project.scripts] losim``) is called with
``sys.argv`` set, ``SystemExit`` gives the exit code, and an exception that escapes is
printed by ``sys.excepthook`` (as the interpreter does) and exits 1 -- recorded here as
``exception``, with its frames, so that the harness can name where it was raised.

The child is fenced in, so that a bad input cannot hurt the machine or the server:

* its own session (``setsid``): every process it starts can be found (orphans) and killed;
* ``RLIMIT_AS`` (address space) and ``RLIMIT_FSIZE`` (file size) caps;
* ``faulthandler.dump_traceback_later``: at the time bound the Python stack of every
  thread is written (where it hangs) and the child exits; the server SIGKILLs the whole
  session a few seconds later if it is still there;
* stdin is ``/dev/null``; stdout and stderr are files (C-level output, such as MuJoCo's
  warnings, is captured too).
"""

from __future__ import annotations

import faulthandler
import json
import os
import resource
import signal
import sys
import time
import tomllib
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
_PROJECT = ("sim", "models", "controllers", "filters")


def entry_point():
    """The callable of the ``losim`` console script (``module:attr`` in pyproject.toml)."""
    import importlib

    spec = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]["losim"]
    mod, _, attr = spec.partition(":")
    obj = importlib.import_module(mod)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _warm() -> None:
    """Import what the commands import (no simulation: no threads before fork)."""
    import sim.api  # noqa: F401
    import sim.cli  # noqa: F401
    import sim.output.compare_report  # noqa: F401
    import sim.output.run_report  # noqa: F401
    import sim.studies.sweep  # noqa: F401
    import sim.tools.fitgyro  # noqa: F401


def _frames(exc: BaseException) -> list[list]:
    return [[f.filename, f.lineno, f.name] for f in traceback.extract_tb(exc.__traceback__)]


def _child(job: dict, func, files: dict[str, str]) -> None:  # pragma: no cover - runs in the fork
    code = 1
    try:
        os.setsid()
        from sim.core.lifecycle import die_with_parent

        die_with_parent()
        mem = int(job.get("mem_bytes", 0))
        if mem:
            resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        fsize = int(job.get("fsize_bytes", 1 << 30))
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
        os.chdir(job["cwd"])
        os.environ.update(job.get("env", {}))
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        for fd, name in ((1, "stdout"), (2, "stderr")):
            os.dup2(os.open(files[name], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644), fd)
        hang = open(files["hang"], "w")  # noqa: SIM115 - lives until _exit
        faulthandler.dump_traceback_later(float(job["timeout"]), exit=True, file=hang)
        sys.argv = ["losim", *job["argv"]]
        try:
            rv = func()
            code = rv if isinstance(rv, int) else 0
        except SystemExit as exc:
            if exc.code is None or isinstance(exc.code, int):
                code = exc.code or 0
            else:
                print(exc.code, file=sys.stderr)
        except BaseException as exc:  # noqa: BLE001 - the point: it escaped the CLI
            Path(files["exception"]).write_text(
                json.dumps(
                    {
                        "type": f"{type(exc).__module__}.{type(exc).__qualname__}",
                        "message": str(exc)[:2000],
                        "frames": _frames(exc),
                    }
                )
            )
            try:
                sys.excepthook(*sys.exc_info())
            except BaseException:  # noqa: BLE001
                traceback.print_exc()
    except BaseException:  # noqa: BLE001 - the harness itself failed in the child
        traceback.print_exc()
        code = 125
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def _session_members(sid: int) -> list[int]:
    """Pids of the live processes of session ``sid`` (from /proc)."""
    out = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            stat = (p / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rfind(")") + 2 :].split()
        if fields[0] != "Z" and int(fields[3]) == sid:  # state, ppid, pgrp, session
            out.append(int(p.name))
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()[:200]
    except OSError:
        return "?"


def _read(path: str, limit: int = 50_000) -> tuple[str, int]:
    try:
        raw = Path(path).read_bytes()
    except OSError:
        return "", 0
    return raw[:limit].decode(errors="replace"), len(raw)


def run_job(job: dict, func, work: Path, n: int) -> dict:
    """Fork, run ``job`` in the child, wait (bounded), collect what it left."""
    files = {k: str(work / f"job{n}.{k}") for k in ("stdout", "stderr", "hang", "exception")}
    for f in files.values():
        Path(f).unlink(missing_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:
        _child(job, func, files)
    timeout = float(job["timeout"])
    deadline = t0 + timeout + float(job.get("grace", 5.0))
    status, killed = None, False
    while status is None:
        done, st = os.waitpid(pid, os.WNOHANG)
        if done:
            status = st
        elif time.monotonic() > deadline:
            os.killpg(pid, signal.SIGKILL)
            killed = True
            status = os.waitpid(pid, 0)[1]
        else:
            time.sleep(0.01)
    elapsed = time.monotonic() - t0
    orphans = []
    for _ in range(60):  # children must die with their parent: give them 3 s
        orphans = _session_members(pid)
        if not orphans:
            break
        time.sleep(0.05)
    orphan_cmds = [_cmdline(p) for p in orphans]
    if orphans:
        try:
            os.killpg(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        for p in orphans:
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass
    hang, _ = _read(files["hang"])
    exc_text, _ = _read(files["exception"])
    stdout, n_out = _read(files["stdout"])
    stderr, n_err = _read(files["stderr"])
    return {
        "code": os.waitstatus_to_exitcode(status),
        "elapsed": elapsed,
        "timed_out": killed or bool(hang.strip()),
        "hang": hang,
        "exception": json.loads(exc_text) if exc_text else None,
        "orphans": orphan_cmds,
        "stdout": stdout,
        "stderr": stderr,
        "stdout_len": n_out,
        "stderr_len": n_err,
    }


def main() -> None:
    """Serve jobs from stdin until it closes."""
    from sim.core.lifecycle import die_with_parent

    die_with_parent()
    out = os.fdopen(os.dup(1), "w")  # the protocol's channel; stray prints go to stderr
    os.dup2(2, 1)
    _warm()
    func = entry_point()
    work = Path(sys.argv[1])
    work.mkdir(parents=True, exist_ok=True)
    print(json.dumps({"ready": True, "pid": os.getpid()}), file=out, flush=True)
    for n, line in enumerate(sys.stdin):
        if not line.strip():
            continue
        result = run_job(json.loads(line), func, work, n)
        print(json.dumps(result), file=out, flush=True)


if __name__ == "__main__":
    main()
