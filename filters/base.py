"""The Denoiser protocol, its conformance check, and the linear time-invariant base class.

A denoiser sits between the gyro and the PI (docs/conventions.md §8).  Arrays are ``(n_runs, n_axes)``
per sample; ``process`` takes ``(n_samples, n_runs, n_axes)``.  A causal denoiser's
``process`` equals stepping it sample by sample.  A denoiser whose ``needs_input`` is true
also receives ``u``, the amplifier output of the previous tick (the known motor drive).

An LTI denoiser is a discrete state-space system per axis, ``x' = A x + B [g, u]``,
``y = C x + D [g, u]``, at the control rate; the loop kernel runs it compiled, and its
transfer function from ``g`` to ``y`` enters the linear model of the loop.  The loop
recognises one by ``isinstance(den, LTIDenoiser)``: an LTI denoiser subclasses
:class:`LTIDenoiser` and sets its matrices; any other denoiser is stepped from Python.

:class:`Denoiser` is the whole contract: every member that the loop (``sim.core``,
``controllers.blocks.denoiser``), the studies (``sim.studies``), the tools (``sim.tools``)
and the registry (``filters.registry.make_denoiser``) use.
:func:`filters.conformance.protocol_problems` checks a class against it (members, their
kinds and signatures), :func:`filters.conformance.instance_problems` an instance; the
registry runs both on every plug-in (``docs/plugins.md``).
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol, runtime_checkable

import control
import numpy as np
from pydantic import BaseModel

from models.base.errors import check_finite

__all__ = ["Denoiser", "GyroDerived", "PlantDerived", "LTIDenoiser", "check_finite"]


@runtime_checkable
class Denoiser(Protocol):
    """What the loop, the studies, the tools and the registry need of a denoiser.

    A ``typing.Protocol``, not an abstract base class: the built-in denoisers are not one
    hierarchy (the LTI ones derive from :class:`LTIDenoiser`; ``wavelet``,
    ``wavelet-causal`` and the time-varying ``kalman-ar2`` are plain classes; the registered
    ``kalman-ar2`` is a factory whose ``__new__`` returns one of its two forms), and a
    plug-in should not have to inherit from anything losim-specific (nor take on its
    metaclass) unless it wants the compiled LTI path.  An ABC's own check would also be too
    weak: it fires only at instantiation and only for abstract methods, not for the class
    attributes (``name``, ``Params``, ...) nor for signatures.  So the contract is stated
    here structurally (a static type checker verifies it), and checked explicitly, class
    and signatures, by :func:`filters.conformance.protocol_problems` when the registry loads a plug-in
    (``isinstance(obj, Denoiser)``, which ``runtime_checkable`` allows, only tests that the
    names exist).

    Class attributes
    ----------------
    name : str
        The registered name (``denoiser.name``; a plug-in's entry-point name).  Reports and
        error messages use it.
    Params : type[pydantic.BaseModel]
        Model of the parameters (``denoiser.params``); a ``models.base.schema.StrictModel``
        refuses unknown keys.  ``make_denoiser`` calls ``Params(**params)`` and reports a
        ``ValidationError`` against ``denoiser.params.<key>``.
    needs_input : bool
        True: :meth:`step` and :meth:`process` also take ``u``, the amplifier output of the
        previous tick (for an :class:`LTIDenoiser`: column 1 of ``B`` and ``D``, which the
        loop model and the kernel both use, ``controllers.blocks.denoiser``).
    offline : bool
        True: non-causal (reads the whole record); refused in the loop, used by
        ``losim denoise`` only.

    Instance attributes
    -------------------
    params : pydantic.BaseModel
        The ``Params`` it was built with (``sim.studies.analyze`` pins them).
    sample_hz : float
        Its sample rate, Hz (the loop's control rate).
    n_axes : int
        Number of axes it was built for.

    Notes
    -----
    Optional capabilities are separate protocols: :class:`GyroDerived`
    (``params.from_gyro: true``) and :class:`PlantDerived` (``params.from_plant: true``);
    :func:`filters.conformance.protocol_problems` checks their signatures when a class has them.
    """

    name: ClassVar[str]
    Params: ClassVar[type[BaseModel]]
    needs_input: ClassVar[bool]
    offline: ClassVar[bool]

    params: BaseModel
    sample_hz: float
    n_axes: int

    def __init__(self, params: Any, sample_hz: float, n_axes: int = 2) -> None:  # pragma: no cover - protocol
        """Build from validated parameters for ``n_axes`` axes at ``sample_hz``.

        Parameters
        ----------
        params : Params
            The validated parameters.
        sample_hz : float
            Sample rate, Hz (the loop's control rate).
        n_axes : int
            Number of axes (2 in the loop, 1 in ``losim denoise``).

        Raises
        ------
        ValueError
            Parameters that are valid one by one but impossible together or at this rate
            (``make_denoiser`` reports the message against ``denoiser.params``).
        """

    @property
    def latency_s(self) -> float:  # pragma: no cover - protocol
        """Group delay at low frequency, s (0 for a filter with no delay); reports and ``losim compare``."""
        ...

    def reset(self, n_runs: int, n_axes: int) -> None:  # pragma: no cover - protocol
        """Clear the state for a batch of ``n_runs`` runs of ``n_axes`` axes.

        Raises
        ------
        ValueError
            ``n_axes`` differs from the one it was built for.
        """

    def step(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:  # pragma: no cover - protocol
        """One causal sample for every run and axis.

        Parameters
        ----------
        x : ndarray, shape (n_runs, n_axes)
            Gyro rate, rad/s.
        u : ndarray, shape (n_runs, n_axes), optional
            Amplifier output of the previous tick (given when ``needs_input``).

        Returns
        -------
        ndarray, shape (n_runs, n_axes)
            The denoised rate, rad/s.  A non-finite sample of one run must not touch the
            others of the batch.

        Raises
        ------
        TypeError
            An offline denoiser (it has no causal step).
        """
        ...

    def process(self, xs: np.ndarray, us: np.ndarray | None = None) -> np.ndarray:  # pragma: no cover - protocol
        """A whole record from a fresh state.

        Parameters
        ----------
        xs : ndarray, shape (n, n_runs, n_axes)
            Gyro rates, rad/s.
        us : ndarray, shape (n, n_runs, n_axes), optional
            Amplifier outputs (``needs_input``).

        Returns
        -------
        ndarray, shape (n, n_runs, n_axes)
            Equal to the :meth:`step` loop for a causal denoiser.

        Raises
        ------
        models.base.errors.DivergenceError
            A non-finite input sample (``check_finite``), naming its first index.
        """
        ...

    def transfer_function(self, axis: int = 0) -> control.TransferFunction | None:  # pragma: no cover - protocol
        """Discrete transfer function from the gyro to the output of ``axis`` (LTI), else None.

        The loop's linear model uses it for an :class:`LTIDenoiser`; ``None`` makes
        ``losim compare`` identify the denoiser by sine sweeps instead.
        """
        ...

    def dc_gain(self, axis: int = 0) -> float:  # pragma: no cover - protocol
        """Steady-state gain from the gyro to the output of ``axis`` (``describe``, ``losim denoise``)."""
        ...

    def describe(self) -> dict[str, Any]:  # pragma: no cover - protocol
        """Facts for reports: at least ``name``, ``latency_s`` and ``dc_gain``."""
        ...


@runtime_checkable
class GyroDerived(Protocol):
    """A denoiser that can take its parameters from the scenario's gyro (``params.from_gyro: true``)."""

    @classmethod
    def params_from_gyro(cls, gyro: Any, sample_hz: float) -> BaseModel:  # pragma: no cover - protocol
        """Parameters from a resolved ``models.gyro.GyroConfig`` at ``sample_hz``.

        Raises
        ------
        ValueError
            The gyro model is not one it can use (reported against ``denoiser.params.from_gyro``).
        """
        ...


@runtime_checkable
class PlantDerived(Protocol):
    """A denoiser that can take its parameters from the gyro and the loop plant (``params.from_plant: true``)."""

    @classmethod
    def params_from_plant(cls, gyro: Any, sample_hz: float, plant: Any) -> BaseModel:  # pragma: no cover
        """Parameters from a resolved gyro and a ``filters.kalman_colored.PlantContext``.

        Raises
        ------
        ValueError
            What it cannot model (reported against ``denoiser.params.from_plant``).
        """
        ...


class LTIDenoiser:
    """Base of the LTI denoisers: subclasses set ``self.A, B, C, D`` per axis.

    Shapes: ``A (n_axes, n, n)``, ``B (n_axes, n, 2)``, ``C (n_axes, n)``, ``D (n_axes, 2)``;
    column 1 of ``B``/``D`` is the known-input channel (zero unless ``needs_input``).

    It implements the whole :class:`Denoiser` protocol but ``name``, ``Params`` and the
    constructor: a subclass sets ``name`` and ``Params``, and its
    ``__init__(self, params, sample_hz, n_axes=2)`` calls
    ``LTIDenoiser.__init__(self, sample_hz, n_axes)``, sets ``self.params = params`` and the
    matrices.  The loop runs it inside the compiled tick kernel (:meth:`state_space`) and puts
    :meth:`transfer_function` in its linear model.
    """

    name: ClassVar[str] = "lti"
    needs_input: ClassVar[bool] = False
    offline: ClassVar[bool] = False
    params: BaseModel

    def __init__(self, sample_hz: float, n_axes: int = 2) -> None:
        """An identity of order 0 (``D = [1, 0]``) for ``n_axes`` axes at ``sample_hz``; a
        subclass's constructor calls it first, then sets its matrices."""
        self.sample_hz = float(sample_hz)
        self.n_axes = n_axes
        self.A = np.zeros((n_axes, 0, 0))
        self.B = np.zeros((n_axes, 0, 2))
        self.C = np.zeros((n_axes, 0))
        self.D = np.tile(np.array([1.0, 0.0]), (n_axes, 1))
        self._x = np.zeros((1, n_axes, 0))

    # -- state-space access for the kernel ------------------------------------------
    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` as contiguous float64 arrays for ``sim.core.kernel.tick``."""
        return tuple(np.ascontiguousarray(m, dtype=float) for m in (self.A, self.B, self.C, self.D))

    @property
    def order(self) -> int:
        """State dimension per axis."""
        return self.A.shape[1]

    @property
    def latency_s(self) -> float:
        """Low-frequency group delay of axis 0: ``-d(phase)/d(omega)`` at 0.1 % of Nyquist."""
        tf = self.transfer_function(0)
        if tf is None:
            return 0.0
        w = np.array([1e-3, 2e-3]) * np.pi * self.sample_hz
        ph = np.unwrap(np.angle(tf(np.exp(1j * w / self.sample_hz))))
        return float(-(ph[1] - ph[0]) / (w[1] - w[0]))

    def dc_gain(self, axis: int = 0) -> float:
        """Steady-state gain from gyro to output."""
        tf = self.transfer_function(axis)
        return float(np.real(tf(1.0))) if tf is not None else 1.0

    def transfer_function(self, axis: int = 0) -> control.TransferFunction:
        """Discrete transfer function from the gyro input to the output."""
        dt = 1.0 / self.sample_hz
        if self.order == 0:
            return control.tf([self.D[axis, 0]], [1.0], dt)
        sys = control.ss(self.A[axis], self.B[axis][:, :1], self.C[axis][None, :], self.D[axis][None, :1], dt)
        return control.ss2tf(sys)

    # -- Denoiser protocol ----------------------------------------------------------
    def reset(self, n_runs: int, n_axes: int) -> None:
        """Zero the state of every run and axis."""
        if n_axes != self.n_axes:
            raise ValueError(f"{self.name}: built for {self.n_axes} axes, got {n_axes}")
        self._x = np.zeros((n_runs, n_axes, self.order))

    def step(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """One sample: ``y = C s + D [x, u]``, ``s <- A s + B [x, u]`` (numpy reference)."""
        x = np.asarray(x, dtype=float)
        u = np.zeros_like(x) if u is None else np.asarray(u, dtype=float)
        inp = np.stack([x, u], axis=-1)  # (runs, axes, 2)
        y = np.einsum("an,ran->ra", self.C, self._x) + np.einsum("ai,rai->ra", self.D, inp)
        self._x = np.einsum("anm,ram->ran", self.A, self._x) + np.einsum("ani,rai->ran", self.B, inp)
        return y

    def process(self, xs: np.ndarray, us: np.ndarray | None = None) -> np.ndarray:
        """A whole record from a zero state, ``(n, runs, axes)``; equals the step loop."""
        xs = np.asarray(xs, dtype=float)
        check_finite(xs)
        self.reset(xs.shape[1], xs.shape[2])
        out = np.empty_like(xs)
        for k in range(xs.shape[0]):
            out[k] = self.step(xs[k], None if us is None else us[k])
        return out

    def describe(self) -> dict[str, Any]:
        """Name, latency and DC gain, for reports."""
        return {"name": self.name, "latency_s": self.latency_s, "dc_gain": self.dc_gain()}
