"""``kalman-colored``: a Kalman filter that knows the plant and the motor drive (beyond the seed).

Holds :class:`KalmanColoredDenoiser`, the registered ``kalman-colored``.  Its model (the
parameters, the states, the discretisation) is :mod:`filters.kalman_colored_model`; the
detectability test, the simulation and the consistency check are
:mod:`filters.kalman_colored_checks`; its parameters from the loop and the feedback path the
loop's linear model needs are :mod:`filters.kalman_colored_plant`.

Why.  The seed's filter (§4, :mod:`filters.kalman_ar2`) models the gyro output as one AR(2)
process in white noise; the true rate and the intrinsic low-frequency noise are lumped
together, so below 5 Hz it can only pass both or remove both (seed §4: it "does not
suppress the noise below 5 Hz").  From the gyro alone the two cannot be told apart.  In
the loop they can: the controller knows what it told the motor, and the plant model says
what rate that drive produces.  What the gyro shows beyond that prediction is either a
disturbance torque (through the plant: a low-pass, so it is slow and bounded by the
torque's level) or intrinsic noise (its own spectrum): the filter weighs the two by
their modelled spectra.

The estimate is the filtered true rate at ``t_k`` (before the biquad: the filter also
removes the gyro filter's lag, by the model).  With the constant gain ``K`` from the
steady-state Riccati equation (``steady_state_gain``, :mod:`filters.kalman_ar2`) the filter
is an LTI state space per axis with inputs ``[z, u]`` and state ``s_k = x_hat_{k-1|k-1}``::

    y_k     = C_w (I - K H) Phi s_k + C_w K z_k + C_w (I - K H) Gamma u_{k-1}
    s_{k+1} = (I - K H) Phi s_k + K z_k + (I - K H) Gamma u_{k-1}

What it cannot do.  Below the frequency where the disturbance-driven rate spectrum
crosses the intrinsic-noise spectrum it trusts the model over the gyro: a constant
disturbance torque (imbalance, Coulomb friction) is then partly taken for noise, and a
loop that uses the estimate rejects only the fraction ``H_g(1)`` of it
(:meth:`KalmanColoredDenoiser.describe`); a bias state makes ``H_g(1) = 0``, so nothing.
A random-walk torque state restores ``H_g(1) = 1`` (and passes the intrinsic noise at
DC again).  Offline, without the motor drive (``u = 0``), the true rate is only "disturbance"
to it: it is then a Wiener filter between two assumed spectra, and the assumed
disturbance level decides how much of a real low-frequency rate it removes.

Not modelled: gyro latency (refused by :func:`filters.kalman_colored_plant.params_from_plant`),
scale factor and misalignment, quantisation beyond its white variance ``q^2/12``, the colour
that the gyro's low-pass gives the white noise (its per-sample variance is used), Coulomb
friction, cross-coupling between axes, base motion (it is disturbance torque).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import control
import numpy as np

from filters.base import LTIDenoiser
from filters.kalman_ar2 import steady_state_gain
from filters.kalman_colored_checks import detectability
from filters.kalman_colored_model import ColoredModel, KalmanColoredParams, build_model
from filters.kalman_colored_plant import PlantContext, params_from_plant

__all__ = ["KalmanColoredDenoiser"]


# ------------------------------------------------------------------------------ filter


class KalmanColoredDenoiser(LTIDenoiser):
    """Steady-state Kalman filter of the plant + coloured gyro noise model, inputs ``[gyro, u]``."""

    name: ClassVar[str] = "kalman-colored"
    Params = KalmanColoredParams
    needs_input: ClassVar[bool] = True

    def __init__(self, params: KalmanColoredParams, sample_hz: float, n_axes: int = 2) -> None:
        super().__init__(sample_hz, n_axes)
        if len(params.plants) not in (1, n_axes):
            raise ValueError(f"kalman-colored: give 1 or {n_axes} plants, got {len(params.plants)}")
        self.params = params
        self.models: list[ColoredModel] = []
        self.p_prior: list[np.ndarray] = []
        self.gain: list[np.ndarray] = []
        mats = []
        for ax in range(n_axes):
            m = build_model(params, sample_hz, ax)
            det = detectability(m)
            if not det.ok:
                raise ValueError(
                    f"kalman-colored: the model of axis {ax} is not detectable: the mode at z = "
                    f"{det.eigenvalue.real:.9g} (states {', '.join(det.states)}) does not reach the gyro; {det.reason}"
                )
            try:
                with np.errstate(all="raise"):
                    p, k = steady_state_gain(m.phi, m.h[None, :], m.q, np.array([[m.r]]))
            except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
                raise ValueError(f"kalman-colored: the Riccati equation of axis {ax} has no solution ({exc})") from None
            self.models.append(m)
            self.p_prior.append(p)
            self.gain.append(k)
            ikh = np.eye(m.n) - np.outer(k, m.h)
            a = ikh @ m.phi
            bb = np.column_stack([k, ikh @ m.gamma])
            cc = m.c_rate @ a
            dd = np.array([m.c_rate @ k, m.c_rate @ ikh @ m.gamma])
            mats.append((a, bb, cc, dd))
        orders = {mm[0].shape[0] for mm in mats}
        if len(orders) != 1:
            raise ValueError("kalman-colored: every axis needs the same state dimension (same plant structure)")
        self.A = np.stack([mm[0] for mm in mats])
        self.B = np.stack([mm[1] for mm in mats])
        self.C = np.stack([mm[2] for mm in mats])
        self.D = np.stack([mm[3] for mm in mats])
        self._x = np.zeros((1, n_axes, self.order))

    # -- hook for the runner --------------------------------------------------------
    @classmethod
    def params_from_plant(cls, gyro: Any, sample_hz: float, plant: PlantContext) -> KalmanColoredParams:
        """Parameters from the scenario's resolved gyro and loop plant (see :func:`params_from_plant`)."""
        return params_from_plant(gyro, sample_hz, plant)

    # -- facts ----------------------------------------------------------------------
    def posterior_cov(self, axis: int = 0) -> np.ndarray:
        """``P(k|k) = (I - K H) P(k|k-1)``, the steady-state posterior error covariance (rad/s units)."""
        m = self.models[axis]
        return (np.eye(m.n) - np.outer(self.gain[axis], m.h)) @ self.p_prior[axis]

    def rate_error_std(self, axis: int = 0) -> float:
        """Std of the rate-estimate error the Riccati solution claims, rad/s."""
        m = self.models[axis]
        return float(math.sqrt(m.c_rate @ self.posterior_cov(axis) @ m.c_rate))

    def input_transfer_function(self, axis: int = 0) -> control.TransferFunction:
        """Discrete transfer function from ``u`` (the previous tick's amplifier output) to the output."""
        sys = control.ss(
            self.A[axis], self.B[axis][:, 1:], self.C[axis][None, :], self.D[axis][None, 1:], 1.0 / self.sample_hz
        )
        return control.ss2tf(sys)

    def describe(self) -> dict[str, Any]:
        """States, gain, claimed error std, gyro-path gain at low frequencies and at 1/5/20 Hz."""
        tf = self.transfer_function(0)
        f = np.array([0.0, 0.01, 0.1, 1.0, 5.0, 20.0])
        hz = np.array([complex(tf(np.exp(2j * np.pi * fi / self.sample_hz))) for fi in f])
        return {
            "name": self.name,
            "states": list(self.models[0].names),
            "gain": self.gain[0].tolist(),
            "rate_error_std_dps": math.degrees(self.rate_error_std(0)),
            "gyro_path_gain": dict(zip(f.tolist(), np.abs(hz).tolist(), strict=True)),
            "gyro_path_phase_lag_deg": dict(zip(f.tolist(), (-np.angle(hz, deg=True)).tolist(), strict=True)),
            "latency_s": self.latency_s,
            "dc_gain": self.dc_gain(),
        }
