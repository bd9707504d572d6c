"""Running ``losim`` for the fuzz tests: in a warm forked child, or as a real process.

:class:`Losim` starts :mod:`tests.fuzz.server` once and sends it one job per case (a
``losim`` invocation in the console script's own terms: argv, cwd); :func:`run_process`
runs the installed ``losim`` script as a plain subprocess (the console-script path, for a
few cases).  Both give an :class:`Outcome`, which :func:`tests.fuzz.contract.violations`
judges.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tests.paths import ROOT

_SCRIPT = Path(sys.executable).with_name("losim")
#: The console script (``.venv/bin/losim``), or its equivalent when it is not installed.
LOSIM = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-c", "from sim.cli import app; app()"]
#: Address-space cap of a case (bytes): a bad input must be refused, not allowed to take
#: the machine; ``LOSIM_FUZZ_MEM_GB`` changes it.
MEM_BYTES = int(float(os.environ.get("LOSIM_FUZZ_MEM_GB", "6")) * (1 << 30))


@dataclass
class Outcome:
    """What one ``losim`` invocation did."""

    argv: list[str]
    cwd: str
    code: int  # exit code; -N: killed by signal N
    stdout: str
    stderr: str
    elapsed: float
    timed_out: bool = False
    hang: str = ""  # the Python stacks at the time bound (faulthandler)
    exception: dict | None = None  # an exception that escaped: type, message, frames
    orphans: list[str] = field(default_factory=list)  # processes left running after exit
    in_process: bool = True

    def summary(self) -> str:
        """A short human-readable account (for assertion messages)."""
        err = self.stderr if len(self.stderr) < 1500 else self.stderr[:700] + " [...] " + self.stderr[-700:]
        return (
            f"losim {' '.join(self.argv)}\n  cwd {self.cwd}\n  exit {self.code} after {self.elapsed:.1f} s"
            f"{' (TIMED OUT)' if self.timed_out else ''}\n  stderr: {err!r}"
        )


def _env(home: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("LOSIM_FAULT", None)
    env.update(
        # rerun writes analytics to the home folder on first use (docs/conventions.md §10)
        XDG_CONFIG_HOME=str(home / "config"),
        XDG_DATA_HOME=str(home / "data"),
        COLUMNS="200",
        OPENBLAS_NUM_THREADS="1",  # no BLAS threads across fork()
        PYTHONPATH=os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])]),
    )
    return env


class Losim:
    """The warm server: ``run(argv, cwd, timeout)`` -> :class:`Outcome`."""

    def __init__(self, home: Path) -> None:
        self.home = Path(home)
        self.home.mkdir(parents=True, exist_ok=True)
        self._log = open(self.home / "server.log", "w")  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tests.fuzz.server", str(self.home / "jobs")],
            cwd=ROOT,
            env=_env(self.home),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._log,
            text=True,
            start_new_session=True,
        )
        ready = self.proc.stdout.readline()
        if not ready:
            raise RuntimeError(f"fuzz server did not start: {(self.home / 'server.log').read_text()[-3000:]}")

    def run(self, argv: list[str], cwd: Path, timeout: float, mem_bytes: int = MEM_BYTES) -> Outcome:
        """Run ``losim ARGV`` in ``cwd`` in a fresh fork of the server."""
        job = {"argv": [str(a) for a in argv], "cwd": str(cwd), "timeout": timeout, "mem_bytes": mem_bytes}
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"fuzz server died: {(self.home / 'server.log').read_text()[-3000:]}")
        r = json.loads(line)
        return Outcome(
            argv=job["argv"],
            cwd=str(cwd),
            code=r["code"],
            stdout=r["stdout"],
            stderr=r["stderr"],
            elapsed=r["elapsed"],
            timed_out=r["timed_out"],
            hang=r["hang"],
            exception=r["exception"],
            orphans=r["orphans"],
        )

    def close(self) -> None:
        """Stop the server."""
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._log.close()


def run_process(argv: list[str], cwd: Path, home: Path, timeout: float) -> Outcome:
    """Run the installed ``losim`` script as a plain process (its own session)."""
    from sim.core.lifecycle import popen_kwargs

    t0 = time.monotonic()
    proc = subprocess.Popen(
        LOSIM + [str(a) for a in argv],
        cwd=cwd,
        env=_env(Path(home)),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **popen_kwargs(),
    )
    timed_out = False
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
    elapsed = time.monotonic() - t0
    from tests.fuzz.server import _cmdline, _session_members

    orphans: list[str] = []
    for _ in range(60):
        orphans = [_cmdline(p) for p in _session_members(proc.pid)]
        if not orphans:
            break
        time.sleep(0.05)
    if orphans:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return Outcome(
        argv=[str(a) for a in argv],
        cwd=str(cwd),
        code=proc.returncode,
        stdout=out,
        stderr=err,
        elapsed=elapsed,
        timed_out=timed_out,
        orphans=orphans,
        in_process=False,
    )
