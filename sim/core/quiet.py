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

import importlib.abc
import importlib.machinery
import importlib.util
import os
import sys
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["quiet_mujoco", "quiet_python_warnings", "quiet_rerun"]


def _drop(_msg: str) -> None:
    """A MuJoCo warning's text, not shown (see :func:`quiet_mujoco`)."""


class _SilenceOnImport(importlib.abc.MetaPathFinder):
    """Finds nothing itself: on the import of ``mujoco`` (once) it leaves the finding to the
    other finders and has the loaded module's warnings dropped (``on_import(module)``)."""

    def __init__(self, on_import: Callable[[Any], None]) -> None:
        self.on_import = on_import

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        if name != "mujoco":
            return None
        self.remove()
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            exec_module, on_import = spec.loader.exec_module, self.on_import

            def exec_then_silence(module: Any) -> None:
                exec_module(module)
                on_import(module)

            spec.loader.exec_module = exec_then_silence  # type: ignore[method-assign]
        return spec

    def remove(self) -> None:
        if self in sys.meta_path:
            sys.meta_path.remove(self)


@contextmanager
def quiet_mujoco() -> Iterator[None]:
    """MuJoCo's warning text dropped while the block runs; the previous handler restored.

    MuJoCo is not imported for this (a command that refuses its input never imports it,
    ``tests/unit/test_import_light.py``): if it is not imported yet, it is silenced when
    the block imports it."""
    state: dict[str, Any] = {}

    def silence(mujoco: Any) -> None:
        state["module"], state["old"] = mujoco, mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(_drop)

    hook = None
    if "mujoco" in sys.modules:
        silence(sys.modules["mujoco"])
    else:
        hook = _SilenceOnImport(silence)
        sys.meta_path.insert(0, hook)
    try:
        yield
    finally:
        if hook is not None:
            hook.remove()
        if "module" in state:
            state["module"].set_mju_user_warning(state["old"])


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
