"""Library chatter kept off the user's terminal: MuJoCo's warning text and Python warnings.

:func:`quiet_mujoco` is the one place that silences MuJoCo's warning handler (which prints
to stdout and appends to ``MUJOCO_LOG.TXT`` in the working folder); the simulation ends a
run on an instability through the batch's counters instead (``sim.core.runner``), and the
command line reports what matters itself.  :func:`quiet_python_warnings` ignores Python
warnings in this process and in the processes it starts (``PYTHONWARNINGS``, read by a
sweep's spawned workers) unless the user asked for them with ``-W`` or ``PYTHONWARNINGS``.
:func:`quiet_rerun` turns the rerun SDK's log off (``RUST_LOG=off``, read when ``rerun`` is
first imported) unless the user set ``RUST_LOG``: a recording that cannot be written (a full
disk) raises an exception that the command reports in one line, and rerun's own ``ERROR``
and ``WARN`` lines about it would only repeat it on stderr.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["quiet_mujoco", "quiet_python_warnings", "quiet_rerun"]


def _drop(_msg: str) -> None:
    """A MuJoCo warning's text, not shown (see :func:`quiet_mujoco`)."""


@contextmanager
def quiet_mujoco() -> Iterator[None]:
    """MuJoCo's warning text dropped while the block runs; the previous handler restored."""
    import mujoco

    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_drop)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(old)


@contextmanager
def quiet_python_warnings() -> Iterator[None]:
    """Python warnings ignored while the block runs, here and in the child processes it
    starts, unless ``-W`` or ``PYTHONWARNINGS`` asked for them."""
    if sys.warnoptions or "PYTHONWARNINGS" in os.environ:
        yield
        return
    os.environ["PYTHONWARNINGS"] = "ignore"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        os.environ.pop("PYTHONWARNINGS", None)


@contextmanager
def quiet_rerun() -> Iterator[None]:
    """The rerun SDK's log off while the block runs (``RUST_LOG=off`` for this process and
    the processes it starts), unless ``RUST_LOG`` is set."""
    if "RUST_LOG" in os.environ:
        yield
        return
    os.environ["RUST_LOG"] = "off"
    try:
        yield
    finally:
        os.environ.pop("RUST_LOG", None)
