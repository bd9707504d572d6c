"""MuJoCo's batch (``mjbatch.h``) through its C API, so that compiled code can step it.

``mujoco.batch.Batch`` wraps the same C functions, but only for Python callers: every
``step`` is a Python call (~2 us with its argument handling, per control tick), and its
``mjBatch*`` is not exposed.  :class:`CBatch` makes the batch with ``mjb_makeBatch`` from
``libmujoco`` by :mod:`ctypes` and hands out what the runner needs: the state rows' views
(``qvel``, ``ctrl``, ``time``), the ``sensordata`` output copied after every call, the
warning counters, the status and errors, and :attr:`step_addr` / :attr:`ptr` -- the address
of ``mjb_step`` and the batch's -- which a numba loop over the ticks calls directly
(``sim.core.kernel``'s generated ``run``, by ``sim.core.kernel.call_step``).  The simulation is the same: the same
C calls on the same state rows, bit for bit (``tests/oracle/test_golden.py``).
"""

from __future__ import annotations

import ctypes
import os

import mujoco
import numpy as np
from mujoco.batch import SimulationError

__all__ = ["CBatch", "SimulationError"]

_LIB = ctypes.CDLL(os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}"))
_P, _I = ctypes.c_void_p, ctypes.c_int


def _fn(name: str, res, *args):
    f = getattr(_LIB, name)
    f.restype, f.argtypes = res, list(args)
    return f


_make = _fn("mjb_makeBatch", _P, _P, _I, _P, ctypes.c_char_p, _I)
_delete = _fn("mjb_deleteBatch", None, _P)
_nstate = _fn("mjb_nstate", _I, _P)
_state = _fn("mjb_state", ctypes.POINTER(ctypes.c_double), _P)
_component = _fn("mjb_stateComponent", ctypes.POINTER(ctypes.c_double), _P, _I, ctypes.POINTER(_I))
_warning = _fn("mjb_warning", ctypes.POINTER(_I), _P)
_status = _fn("mjb_status", ctypes.POINTER(_I), _P)
_error = _fn("mjb_error", ctypes.c_char_p, _P, _I)
_output = _fn("mjb_output", _P, _P, ctypes.c_char_p, ctypes.POINTER(_I), ctypes.POINTER(_I))
_forward = _fn("mjb_forward", _I, _P, _P, _I, _I)
_reset = _fn("mjb_reset", _I, _P, _P, _I, _P, _I)
#: ``mjb_step(batch, ids, nid, nstep, stage)`` as a ctypes function (numba calls it as one).
STEP = _fn("mjb_step", _I, _P, _P, _I, _I, _I)


class CBatch:
    """``nsim`` simulations of a copy of ``model`` on ``nthread`` threads, one ``mjData`` each.

    Parameters
    ----------
    model
        The compiled model (the batch copies it).
    nsim, nthread
        Simulations, and threads including the caller's.
    """

    def __init__(self, model: mujoco.MjModel, nsim: int, nthread: int) -> None:
        cfg = (_I * 2)(int(nthread), 1)  # mjBatchConfig: nthread, persistent
        err = ctypes.create_string_buffer(512)
        ptr = _make(model._address, int(nsim), ctypes.cast(cfg, _P), err, 512)
        if not ptr:
            raise RuntimeError(f"mjb_makeBatch: {err.value.decode(errors='replace')}")
        self.ptr: int = int(ptr)
        self.model = model
        self.nsim = int(nsim)
        self.step_fn = STEP
        ns = _nstate(self.ptr)
        self.state = np.ctypeslib.as_array(_state(self.ptr), shape=(self.nsim, ns))
        nwarn = int(mujoco.mjtWarning.mjNWARNING)
        self.warning = np.ctypeslib.as_array(_warning(self.ptr), shape=(self.nsim, nwarn, 2))
        self.status = np.ctypeslib.as_array(_status(self.ptr), shape=(self.nsim,))

    @property
    def step_addr(self) -> int:
        """The address of :attr:`step_fn` (``mjb_step``, or a replacement with its signature)."""
        return int(ctypes.cast(self.step_fn, ctypes.c_void_p).value)

    def __del__(self) -> None:
        ptr, self.ptr = getattr(self, "ptr", 0), 0
        if ptr:
            _delete(ptr)

    def bind(self, name: str) -> np.ndarray:
        """A live ``(nsim, ...)`` view: of the state rows (``qvel``, ``ctrl``, ``time``) or of an
        output copied after every call (``sensordata``)."""
        comps = {"qvel": mujoco.mjtState.mjSTATE_QVEL, "ctrl": mujoco.mjtState.mjSTATE_CTRL}
        comps["time"] = mujoco.mjtState.mjSTATE_TIME
        if name in comps:
            size = _I()
            first = ctypes.addressof(_component(self.ptr, int(comps[name]), ctypes.byref(size)).contents)
            offset = (first - self.state.ctypes.data) // 8
            view = self.state[:, offset : offset + size.value]
            return view[:, 0] if name == "time" else view
        size, elem = _I(), _I()
        raw = _output(self.ptr, name.encode(), ctypes.byref(size), ctypes.byref(elem))
        if not raw or elem.value != 8:
            raise ValueError(f"cannot bind {name!r}")
        return np.ctypeslib.as_array(ctypes.cast(raw, ctypes.POINTER(ctypes.c_double)), shape=(self.nsim, size.value))

    def reset(self, stage: int) -> None:
        """Reset every simulation to the model's defaults, then compute stages up to ``stage``."""
        self._check(None, _reset(self.ptr, None, 0, None, int(stage)))

    def forward(self, stage: int) -> None:
        """Compute the forward stages up to ``stage`` for every simulation."""
        self._check(None, _forward(self.ptr, None, 0, int(stage)))

    def step(self, ids: np.ndarray | None, nstep: int, stage: int) -> int:
        """``mjb_step`` on ``ids`` (int32, or None for all); the number of failed simulations."""
        if ids is None:
            return STEP(self.ptr, None, self.nsim, int(nstep), int(stage))
        return STEP(self.ptr, ids.ctypes.data, len(ids), int(nstep), int(stage))

    def error(self, sim: int) -> str:
        """The error simulation ``sim`` raised in its last call, or ''."""
        return _error(self.ptr, int(sim)).decode(errors="replace")

    def _check(self, ids: np.ndarray | None, nfail: int) -> None:
        """Raise ``mujoco.batch.SimulationError`` naming the failed simulations, as ``Batch`` does."""
        if not nfail:
            return
        sel = np.arange(self.nsim) if ids is None else ids
        failed = sel[self.status[sel] != 0]
        raise SimulationError(failed, self.error(int(failed[0])), len(sel))
