"""A block of the loop, with its two faces, and the registry of optional blocks.

Every element of the rate loop (gyro signal path, denoiser, PI, amplifier, plant, and any
block added later) is a :class:`Block`: named input and output *signals*, and

* a **linear face**, :meth:`Block.linear`: a discrete python-control ``StateSpace`` per
  axis at the control period, its inputs and outputs labelled with the signal names, so
  that the loop model is one ``control.interconnect`` by name
  (``controllers.linear_loop``);
* a **compiled face**, :attr:`Block.kernel` (a :class:`KernelFace`): the numba step
  function that the tick kernel calls for each run and axis, with its named parameter
  slots (values per axis) and named state slots.  The kernel's parameter, state and record
  layout is generated from the faces (``sim.core.kernel``); there is no positional
  constant to keep in step by hand.  A block without a compiled face (a pure-Python
  denoiser) is stepped from Python between two compiled segments.

Signals are per axis scalars.  A block that outputs a signal that already exists (a
command prefilter outputs ``r``) redefines it for every block after it, in the linear
model as in the kernel.  A signal named ``<name>_prev`` is ``<name>`` of the previous
tick (the kernel keeps it in a state slot; the linear model inserts a unit delay).

Step-function convention (compiled face): ``step(P, S, r, a, p0, s0, *arrays, *inputs)``
returns the block's outputs (a scalar, or a tuple in the order of ``outputs``); ``P[a,
p0 + i]`` is parameter slot ``i`` of axis ``a``, ``S[r, a, s0 + j]`` state slot ``j`` of
run ``r``.  It must be ``numba.njit(inline="always")``, importable at module level.
A block with ``checks_finite`` returns one more value, False when its output is not
finite (the run is then ended as diverged).
"""

from __future__ import annotations

import copyreg
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import control
import numpy as np

__all__ = ["Block", "KernelFace", "OptionalBlock", "OPTIONAL_BLOCK_MEMBERS", "gain_ss"]


def _state_space(a, b, c, d, dt, inputs, outputs, states, name) -> control.StateSpace:
    return control.ss(a, b, c, d, dt, inputs=inputs, outputs=outputs, states=states, name=name)


def _reduce_state_space(sys: control.StateSpace):
    """Pickle a python-control ``StateSpace`` by its matrices and labels: its own pickling
    fails (0.10: the update and output functions are lambdas), and the linear faces travel
    inside ``sim.core.resolve.Resolved`` to worker processes."""
    return _state_space, (
        sys.A,
        sys.B,
        sys.C,
        sys.D,
        sys.dt,
        list(sys.input_labels),
        list(sys.output_labels),
        list(sys.state_labels),
        sys.name,
    )


copyreg.pickle(control.StateSpace, _reduce_state_space)


@dataclass(frozen=True)
class KernelFace:
    """The compiled face of a block: which numba function, and its named slots.

    Attributes
    ----------
    module, function
        Where the step function lives (``module:function``), for the generated kernel.
    params
        Names of the per-axis parameter slots.
    values
        ``(n_axes, len(params))`` parameter rows, from the same numbers as the linear face.
    states
        Names of the per-axis state slots.
    arrays
        Extra read-only arrays passed to the step function after ``s0`` (e.g. the
        state-space matrices of an LTI denoiser), as ``(name, array)``.
    checks_finite
        The step function returns an extra ``ok`` flag.
    inputs
        The signals the step function takes, when they differ from the block's linear
        inputs (the gyro path reads the sensor components; the linear face sees the
        sensed rate); None = the block's inputs.
    """

    module: str
    function: str
    params: tuple[str, ...] = ()
    values: np.ndarray = field(default_factory=lambda: np.zeros((2, 0)))
    states: tuple[str, ...] = ()
    arrays: tuple[tuple[str, np.ndarray], ...] = ()
    checks_finite: bool = False
    inputs: tuple[str, ...] | None = None

    def slot(self, name: str) -> int:
        """Index of a parameter slot within the block."""
        return self.params.index(name)


@dataclass(frozen=True)
class Block:
    """One element of the loop: signals in and out, a linear face and a compiled face.

    Attributes
    ----------
    name
        Instance name, unique in a loop (``gyro``, ``denoiser``, ``pi``, ``amplifier``...).
    inputs, outputs
        Signal names (per axis).
    linear_faces
        One discrete ``StateSpace`` per axis (inputs/outputs labelled with the signal
        names), or ``None`` for a block that has no linear model (a non-LTI denoiser).
    kernel
        The compiled face, or ``None``: then the runner steps a fresh instance of the
        block's object (``meta["denoiser"]``'s kind, via ``Resolved.new_denoiser``) from
        Python, one sample for every run and axis, arrays ``(n_runs, n_axes)``.
    """

    name: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    linear_faces: tuple[control.StateSpace, ...] | None
    kernel: KernelFace | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def linear(self, axis: int) -> control.StateSpace:
        """The linear face of ``axis`` (raises if the block has none)."""
        if self.linear_faces is None:
            raise ValueError(f"block '{self.name}' has no linear model")
        return self.linear_faces[axis]


def gain_ss(k: float, dt: float, inp: str, out: str, name: str) -> control.StateSpace:
    """A static gain ``out = k inp`` as a labelled discrete state-space system."""
    return control.ss(
        np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[k]], dt, inputs=[inp], outputs=[out], name=name
    )


class OptionalBlock(Protocol):
    """What an optional block class has (a scenario switches it on under ``blocks.<name>``).

    Registered in ``controllers.blocks.registry.BLOCKS`` (built-ins), or through the entry
    point group ``losim.blocks`` (plug-ins: ``name = package.module:Class``), the same
    :class:`filters.plugins.Registry` mechanism as the denoisers'.

    Attributes
    ----------
    name
        The key under ``blocks:``.
    Params
        A pydantic model that validates the section.
    after
        Where it sits in the tick order: ``command`` = on the rate command, before the PI.
    description
        One line for the docs.
    """

    name: ClassVar[str]
    Params: ClassVar[type]
    after: ClassVar[str]
    description: ClassVar[str]

    @classmethod
    def build(cls, params: Any, scenario: Any) -> Block:  # pragma: no cover - protocol
        """The :class:`Block` for validated ``params`` in ``scenario``."""


#: Members an optional block class must have (checked for plug-ins).
OPTIONAL_BLOCK_MEMBERS = ("name", "Params", "after", "description", "build")
