"""The Denoiser protocol and the linear time-invariant base class.

A denoiser sits between the gyro and the PI (docs/conventions.md §8).  Arrays are ``(n_runs, n_axes)``
per sample; ``process`` takes ``(n_samples, n_runs, n_axes)``.  A causal denoiser's
``process`` equals stepping it sample by sample.  A denoiser whose ``needs_input`` is true
also receives ``u``, the amplifier output of the previous tick (the known motor drive).

An LTI denoiser is a discrete state-space system per axis, ``x' = A x + B [g, u]``,
``y = C x + D [g, u]``, at the control rate; the loop kernel runs it compiled, and its
transfer function from ``g`` to ``y`` enters the linear model of the loop.
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol, runtime_checkable

import control
import numpy as np

from models.base.errors import check_finite

__all__ = ["Denoiser", "LTIDenoiser", "check_finite"]


@runtime_checkable
class Denoiser(Protocol):
    """What the loop and the offline tools need of a denoiser."""

    name: ClassVar[str]
    needs_input: ClassVar[bool]
    offline: ClassVar[bool]

    @property
    def latency_s(self) -> float:  # pragma: no cover - protocol
        """Group delay at low frequency, s (0 for a filter with no delay)."""

    def reset(self, n_runs: int, n_axes: int) -> None:  # pragma: no cover - protocol
        """Clear the state for a batch of ``n_runs`` runs of ``n_axes`` axes."""

    def step(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:  # pragma: no cover
        """One causal sample for every run and axis."""

    def process(self, xs: np.ndarray, us: np.ndarray | None = None) -> np.ndarray:  # pragma: no cover
        """A whole record, ``(n, n_runs, n_axes)``."""

    def transfer_function(self) -> control.TransferFunction | None:  # pragma: no cover
        """Discrete transfer function from gyro to output (LTI), else None."""




class LTIDenoiser:
    """Base of the LTI denoisers: subclasses set ``self.A, B, C, D`` per axis.

    Shapes: ``A (n_axes, n, n)``, ``B (n_axes, n, 2)``, ``C (n_axes, n)``, ``D (n_axes, 2)``;
    column 1 of ``B``/``D`` is the known-input channel (zero unless ``needs_input``).
    """

    name: ClassVar[str] = "lti"
    needs_input: ClassVar[bool] = False
    offline: ClassVar[bool] = False

    def __init__(self, sample_hz: float, n_axes: int = 2) -> None:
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
