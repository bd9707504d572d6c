"""Process lifecycle: children that die with their parent, and the fault-injection hook.

Every process losim starts (the rerun server of ``losim view``, the worker processes of a
sweep, the watchdog of a local Ray cluster) asks the kernel to kill it when its parent dies
(``prctl(PR_SET_PDEATHSIG, SIGKILL)``, Linux), so a ``SIGKILL`` of the ``losim`` command
leaves no process behind. On other systems these calls do nothing.

The fault hook :func:`fault_point` lets the fault-injection tests stop a command with
``SIGKILL`` at a named moment (for instance between the completed temporary output folder
and its swap into place): ``LOSIM_FAULT=name[,name…]`` in the environment kills the
process when it reaches one of the named points. Without the variable it costs one
dictionary lookup.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from typing import Any

__all__ = ["die_with_parent", "popen_kwargs", "fault_point", "FAULT_ENV"]

FAULT_ENV = "LOSIM_FAULT"
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int | None = None) -> None:
    """Ask the kernel to ``SIGKILL`` this process when its parent exits (Linux ``prctl``).

    Call it first thing in a child: as ``preexec_fn`` of :class:`subprocess.Popen` (see
    :func:`popen_kwargs`) or in the initializer of a multiprocessing pool. If the parent has
    already gone (``parent_pid`` given and no longer the parent), the child exits at once.

    Parameters
    ----------
    parent_pid : int, optional
        The pid of the intended parent, read in the parent before the child started.
    """
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - no prctl: nothing we can do
        return
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)  # the parent died before prctl took effect


def popen_kwargs() -> dict[str, Any]:
    """Keyword arguments for :class:`subprocess.Popen` so the child dies with this process."""
    if not sys.platform.startswith("linux"):
        return {}
    parent = os.getpid()
    return {"preexec_fn": lambda: die_with_parent(parent)}


def fault_point(name: str) -> None:
    """``SIGKILL`` this process here if ``name`` is listed in ``$LOSIM_FAULT`` (tests only)."""
    spec = os.environ.get(FAULT_ENV)
    if spec and name in spec.split(","):
        os.kill(os.getpid(), signal.SIGKILL)
