"""The PI rate controller of the seed's Fig. 1: its scenario section and its design.

The law (per axis, at the control rate, see ``sim.core.kernel`` for the compiled form)::

    e_k  = comp K_VS (w_cmd,k - w_f,k)           comp = sec(elevation) on azimuth, 1 on elevation
    x_k  = x_{k-1} + ki T e_k                    backward-rectangle integrator
    u_k  = sat(kp e_k + x_k, +-u_max)            u_max = supply_v / K_PWM (voltage) or
                                                 current_limit_a / K_PWM (current)
    anti-windup (clamp): x_k <- clip(x_k, -u_max - kp e_k, u_max - kp e_k)
    amplifier input = K_PWM u_k                  (V, or A in current mode)

so ``C(z) = kp + ki T z/(z-1)``.  Gains are given, or designed from
``closed_loop: {natural_hz, damping}`` on the linear model (``controllers.linear_loop``):
the closed loop's characteristic polynomial is linear in ``(kp, ki)``, so requiring it to
vanish at ``z = exp(s T)``, ``s = -xi w_n + j w_n sqrt(1 - xi^2)``, gives two real linear
equations whose solution places the dominant pair exactly, delays, sampling and filters
included.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

import numpy as np
from pydantic import Field, model_validator

from models.base.schema import Pos, StrictModel

if TYPE_CHECKING:  # the linear model (python-control, scipy) is imported by the design, not
    # by the schema: a scenario the schema refuses must not pay seconds for it
    from controllers.linear_loop import AxisLoop, LoopReport

__all__ = ["ClosedLoopSpec", "PIGains", "ControllerConfig", "DesignError", "design_pi", "check_design"]


class ClosedLoopSpec(StrictModel):
    """Desired dominant closed-loop pole pair of the rate loop."""

    natural_hz: Pos = Field(description="Natural frequency of the dominant pole pair, Hz.")
    damping: float = Field(gt=0.0, lt=1.0, description="Damping ratio of the dominant pair.")


class PIGains(StrictModel):
    """PI gains of one axis, in controller units."""

    kp: float = Field(ge=0.0, description="Proportional gain, controller units per rad/s.")
    ki: float = Field(ge=0.0, description="Integral gain, controller units per rad.")


class ControllerConfig(StrictModel):
    """The rate controller: command gain, PI, amplifier gain, saturation, anti-windup."""

    k_vs: Pos = Field(1.0, description="Command (error) gain K_VS of the seed's Fig. 1.")
    k_pwm: Pos = Field(
        1.0,
        description="Amplifier gain K_PWM: V per controller unit (voltage amplifier) or A per "
        "unit (current amplifier).",
    )
    closed_loop: ClosedLoopSpec | None = Field(
        None, description="Design the PI of both axes for this dominant pole pair."
    )
    gains: dict[Literal["azimuth", "elevation"], PIGains] | None = Field(
        None, description="Explicit PI gains per axis (instead of closed_loop)."
    )
    anti_windup: Literal["clamp", "none"] = Field(
        "clamp", description="Integrator anti-windup: clamp the integrator at saturation, or none."
    )
    strict: bool = Field(
        False,
        description="Refuse a design that leaves a slow, lightly damped closed-loop mode (else it goes "
        "through with a warning naming the mode's damping and step share); `--strict` sets it.",
    )
    allow_unstable: bool = Field(
        False,
        description="Run a loop whose linear model is UNSTABLE (given or pinned gains, with the denoiser and "
        "every block in the model; a design that is unstable is refused whatever this says). Without it such "
        "a loop is refused up front, naming the pole; with it the run goes ahead and its status is "
        "`unstable_linear` (exit code 1), never `ok`.",
    )

    @model_validator(mode="after")
    def _one_source(self) -> ControllerConfig:
        if (self.closed_loop is None) == (self.gains is None):
            raise ValueError("give exactly one of closed_loop or gains")
        if self.gains is not None and set(self.gains) != {"azimuth", "elevation"}:
            raise ValueError("gains needs both azimuth and elevation")
        return self


#: A closed-loop mode with a damping ratio under this is "lightly damped": a slow one warns
#: (a structural resonance the loop is too fast for), it is not refused (``check_design``).
LIGHT_DAMPING = 0.2


class DesignError(ValueError):
    """A closed-loop spec that the loop cannot meet; the message names the spec."""


def design_pi(loop: AxisLoop, spec: ClosedLoopSpec) -> tuple[float, float]:
    """Gains that put the loop's dominant closed-loop pair at ``spec`` (exact placement).

    Solves ``(p-1) D(p) + kp (p-1) N(p) + ki T p N(p) = 0`` for real ``kp, ki`` at
    ``p = exp(s T)``, with ``N/D`` the feedback path without the PI
    (:meth:`controllers.linear_loop.AxisLoop.feedback_polys`; see
    ``AxisLoop.feedback_path`` for why the polynomial form and its realisation are kept).
    """
    t = loop.t
    wn = 2 * math.pi * spec.natural_hz
    xi = spec.damping
    s = complex(-xi * wn, wn * math.sqrt(1 - xi * xi))
    p = np.exp(s * t)
    ng, dg = loop.feedback_polys()
    a0 = (p - 1) * np.polyval(dg, p)
    a1 = (p - 1) * np.polyval(ng, p)
    a2 = t * p * np.polyval(ng, p)
    m = np.array([[a1.real, a2.real], [a1.imag, a2.imag]])
    rhs = -np.array([a0.real, a0.imag])
    kp, ki = np.linalg.solve(m, rhs)
    return float(kp), float(ki)


def check_design(loop: AxisLoop, spec: ClosedLoopSpec, axis: str, strict: bool = False) -> LoopReport:
    """Check a design on two levels: refuse what a PI cannot do, warn about a slow mode.

    Refused (:class:`DesignError`): negative gains, a closed-loop pole outside or on the
    unit circle (but a cable's cancelled neutral pole).  A pole other than the dominant
    pair is *sound* when its decay rate ``-Re(s)`` is at least 3 ``xi w_n``, or when its
    mode's share of the command step response ``|r/(1-p)|`` (the residue of the closed loop
    at that pole, ``scipy.signal.residuez``) is under 5 %: a closed-loop zero cancels it.
    Otherwise the design is refused, but for a lightly damped oscillatory mode (closed-loop
    damping under :data:`LIGHT_DAMPING`: a structural resonance the loop is too fast for),
    with which the design goes through with a warning in ``LoopReport.warnings`` that names the mode's frequency,
    closed-loop damping and step share and what to do; with ``strict`` it is refused.
    """
    key = "controller.closed_loop"
    t = loop.t
    wn = 2 * math.pi * spec.natural_hz
    xi = spec.damping
    if loop.kp < 0 or loop.ki < 0:
        raise DesignError(
            f"{key}: {spec.natural_hz} Hz / damping {spec.damping} on {axis} needs negative PI "
            f"gains (kp={loop.kp:.4g}, ki={loop.ki:.4g}); the plant cannot be placed there by a PI"
        )
    rep = loop.report()
    target = np.exp(complex(-xi * wn, wn * math.sqrt(1 - xi * xi)) * t)
    cl = loop.closed_loop()["command"]
    from controllers.linear_loop import modal_step_shares

    pz, shares = modal_step_shares(cl)
    for q in rep.poles_z:
        if abs(q - target) < 1e-6 * max(1, abs(target)) or abs(q - np.conj(target)) < 1e-6:
            continue
        share = float(shares[int(np.argmin(np.abs(pz - q)))])
        if abs(q) > 1.0 + 1e-9:
            sq = complex(np.log(complex(q))) / t
            raise DesignError(
                f"{key}: the loop of {axis} is unstable with that spec (pole z={q:.4g}: s={sq.real:+.4g}"
                f"{sq.imag:+.4g}j rad/s, {abs(sq.imag) / (2 * math.pi):.4g} Hz); lower "
                "controller.closed_loop.natural_hz, or move a slow denoiser or gyro filter out of the loop's band"
            )
        if abs(q) >= 1.0 - 1e-9:
            if share < 1e-6:
                # the PI integrator cancelled by the plant's zero at DC (a cable spring makes
                # the rate output blind to a constant angle): a neutral mode the command does
                # not excite; a rate loop does not hold the angle
                rep.notes.append(f"neutral closed-loop pole at z={q:.6g} cancelled by a zero (cable stiffness)")
                continue
            raise DesignError(f"{key}: the loop of {axis} is not asymptotically stable (pole z={q:.6g})")
        if abs(q) < 1e-9:
            continue
        sq = np.log(complex(q)) / t
        if -sq.real >= 3 * xi * wn:
            continue
        if share < 0.05:
            continue
        what = (
            f"{spec.natural_hz} Hz / damping {spec.damping} on {axis} leaves a closed-loop "
            f"pole at s={sq.real:.4g}{sq.imag:+.4g}j rad/s, neither 3x faster than the dominant "
            f"pair (decay {xi * wn:.4g}/s) nor cancelled (step share {share:.1%} >= 5%)"
        )
        f_mode = abs(sq) / (2 * math.pi)
        zeta = -sq.real / abs(sq) if abs(sq) > 0 else 1.0
        if strict or sq.imag == 0 or zeta >= LIGHT_DAMPING:
            # strict, or a slow real or well-damped pole: the spec is not what the loop does
            raise DesignError(f"{key}: {what}")
        if sq.imag < 0:
            continue  # the conjugate of a mode warned about
        rep.warnings.append(
            f"{axis}: a lightly damped closed-loop mode at {f_mode:.4g} Hz (closed-loop damping {zeta:.3g}, "
            f"{share:.1%} of the step response) is slower than 3x the dominant pair and not cancelled "
            f"({what}); lower controller.closed_loop.natural_hz, or put a notch at {f_mode:.3g} Hz "
            f"(denoiser notch); controller.strict / --strict refuses this design"
        )
    return rep


def inductance_for_cancellation(loop: AxisLoop, spec: ClosedLoopSpec) -> float:
    """Winding inductance for which the designed PI zero cancels the mechanical pole.

    The seed's eq. 2 holds exactly when the PI zero ``z_c = kp/(kp + ki T)`` of the
    designed PI sits on the discrete mechanical pole ``exp(-T/T_m)``, ``T_m = J R/K^2``;
    continuous-time that needs ``T_e = L/R = 1/(2 xi w_n)``, the sampled loop (ZOH) a
    little less.  Found by bisection on ``L`` (voltage amplifier, rigid plant).
    """
    from dataclasses import replace

    tm = loop.plant.inertia_kgm2 * loop.motor.resistance_ohm / loop.motor.k**2
    target = math.exp(-loop.t / tm)
    l_cont = loop.motor.resistance_ohm / (2 * spec.damping * 2 * math.pi * spec.natural_hz)
    lo, hi = 0.3 * l_cont, 1.2 * l_cont

    def resid(ind: float) -> float:
        trial = replace(loop, motor=replace(loop.motor, inductance_h=ind))  # plant data only: blocks unchanged
        kp, ki = design_pi(trial, spec)
        return kp / (kp + ki * loop.t) - target

    f_lo = resid(lo)
    if f_lo * resid(hi) > 0:
        raise DesignError("controller.closed_loop: no inductance in range cancels the mechanical pole")
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if resid(mid) * f_lo > 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
