"""How far to trust a run's linear loop: margins, stability, and the confidence of its predictions.

* :func:`loop_warnings`: per axis, a warning when the designed (or given) linear loop is
  unstable, not asymptotically stable, has no gain crossover (it never closes), or has a
  phase margin under :data:`PM_MIN_DEG` or a gain margin under :data:`GM_MIN_DB` (either
  way: :func:`_gm_low`).  Printed loudly by the run and compare tables and
  stored as ``loop_warnings`` in ``metrics.json``.
* :func:`linear_model_stable`: whether a ``(lin ...)`` figure from the axis' linear model is
  a prediction at all (an unstable linear model predicts nothing; its figures are dropped).
* :func:`refuse_unstable`: a loop whose linear model is UNSTABLE (a closed-loop pole
  outside the unit circle; the denoiser and every block are in the model) is refused up
  front, naming the key, the pole and its frequency, unless ``controller.allow_unstable``
  is true; then the run goes ahead and its status is :data:`UNSTABLE_STATUS`
  (:func:`unstable_reason` says why), never ``ok``.
* :func:`low_confidence_reasons`: why an axis' predictions are of low confidence: Coulomb
  friction whose equivalent viscous friction is more than :data:`FRICTION_RATIO` times the
  viscous and back-EMF terms together (the random-input describing function then carries
  the loop), or a loop so close to instability that the figures hang on what the model
  leaves out.  The table marks them ``(lin? ...)``; ``metrics.json`` stores
  ``predicted_confidence``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.core.status import FINISHED, UNSTABLE_STATUS, overall_status  # re-exported: sim.core.status decides

__all__ = [
    "UNSTABLE_STATUS",
    "FINISHED",
    "overall_status",
    "unstable_poles",
    "refuse_unstable",
    "unstable_reason",
    "PM_MIN_DEG",
    "GM_MIN_DB",
    "FRICTION_RATIO",
    "loop_warnings",
    "linear_model_stable",
    "low_confidence_reasons",
]

#: A phase margin below this (deg) is warned about.
PM_MIN_DEG = 30.0
#: A gain margin below this (dB) is warned about.
GM_MIN_DB = 6.0
#: Coulomb friction dominates when its equivalent viscous friction exceeds this many times the
#: viscous and back-EMF terms together.
FRICTION_RATIO = 3.0
_TOL = 1e-9


def _unstable_poles(loop: Any, rep: Any) -> tuple[list[complex], list[complex]]:
    """``(outside, on)``: closed-loop poles outside and on the unit circle.  The neutral pole
    at ``z = 1`` of a loop with a cable spring is not counted: the PI integrator is
    cancelled by the plant's zero at DC (the rate is blind to a constant angle), a mode the
    command does not excite (``controllers.pi.check_design`` accepts it too); nor is the
    integrator's ``z = 1`` of a PI with ``ki = 0`` (a P controller: the state is not fed)."""
    outside = [q for q in rep.poles_z if abs(q) > 1.0 + _TOL]
    cable = float(getattr(loop.plant, "stiffness_nm_per_rad", 0.0)) > 0
    # with ki = 0 the PI's integrator state is disconnected (a P controller): its z = 1 is no mode of the loop
    neutral = cable or float(rep.ki) == 0.0
    on = [q for q in rep.poles_z if abs(abs(q) - 1.0) <= _TOL and not (neutral and abs(q - 1.0) <= 1e-6)]
    return outside, on


def unstable_poles(loops: dict[str, Any], reports: dict[str, Any]) -> dict[str, complex]:
    """Per axis whose linear closed loop is unstable, its pole farthest outside the unit
    circle (``z``); axes with every pole inside or on it are absent."""
    out = {}
    for axis, rep in reports.items():
        outside, _on = _unstable_poles(loops[axis], rep)
        if outside:
            out[axis] = complex(max(outside, key=abs))
    return out


def _pole_text(q: complex, control_hz: float) -> str:
    """``s=+205+969j rad/s (154 Hz; it grows e-fold every 0.00488 s)`` for a pole ``z = q``
    outside the unit circle (``s.real > 0``)."""
    s = complex(np.log(q)) * control_hz
    f = abs(s.imag) / (2 * math.pi)
    freq = f"{f:.4g} Hz" if f > 0 else "a real pole, 0 Hz"
    return f"s={s.real:+.4g}{s.imag:+.4g}j rad/s ({freq}; it grows e-fold every {1 / s.real:.3g} s)"


_FIX = "lower the gains (or design them with controller.closed_loop)"


def refuse_unstable(
    loops: dict[str, Any], reports: dict[str, Any], allow: bool, file: Any, key: str, how: str = "", fix: str = _FIX
) -> None:
    """Refuse (:class:`models.base.errors.ScenarioError` against ``file`` and ``key``) the
    first axis whose linear loop is unstable (:func:`unstable_poles`), unless ``allow``
    (``controller.allow_unstable``).  ``how`` says where the gains come from, ``fix`` what
    to do."""
    from models.base.errors import ScenarioError

    bad = unstable_poles(loops, reports)
    if allow or not bad:
        return
    axis, q = next(iter(bad.items()))
    rep, loop = reports[axis], loops[axis]
    raise ScenarioError(
        file,
        key,
        f"the {axis} loop is UNSTABLE with kp={rep.kp:.4g}, ki={rep.ki:.4g}{how}: its linear model (plant, gyro, "
        f"denoiser and every block) has a closed-loop pole at {_pole_text(q, loop.control_hz)}, |z|={abs(q):.4g}; "
        f"{fix}, or set controller.allow_unstable: true to run it anyway (its status is then {UNSTABLE_STATUS}, "
        "exit code 1)",
    )


def unstable_reason(loops: dict[str, Any], reports: dict[str, Any]) -> str:
    """Why a run's status is :data:`UNSTABLE_STATUS` ("" when every linear loop is stable)."""
    bad = unstable_poles(loops, reports)
    parts = [f"{axis}: pole at {_pole_text(q, loops[axis].control_hz)}" for axis, q in bad.items()]
    if not parts:
        return ""
    return (
        "the linear loop is UNSTABLE (" + "; ".join(parts) + "), run as controller.allow_unstable asks: the "
        "figures are not those of a working loop"
    )


def linear_model_stable(loop: Any, rep: Any) -> bool:
    """True when the axis' linear closed loop (its :class:`controllers.linear_loop.AxisLoop`
    and :class:`controllers.linear_loop.LoopReport`) is asymptotically stable, so that its
    figures are predictions."""
    outside, on = _unstable_poles(loop, rep)
    return not outside and not on


def _gm_low(gm_db: float) -> bool:
    """A gain margin under :data:`GM_MIN_DB` either way: a negative one (a conditionally stable
    loop, e.g. a current-driven inertia under a PI, whose phase is -180 deg at low frequency)
    is the margin for a gain *reduction*, and is as good as its size."""
    return math.isfinite(gm_db) and abs(gm_db) < GM_MIN_DB


def _margins(rep: Any) -> tuple[float, float]:
    return float(rep.phase_margin_deg), float(rep.gain_margin_db)


def loop_warnings(loops: dict[str, Any], reports: dict[str, Any]) -> dict[str, list[str]]:
    """Per axis (``loops``, ``reports``: ``Resolved.loops`` and ``Resolved.reports``), the
    warnings about its linear loop (empty for a loop with PM >= 30 deg and GM >= 6 dB that
    is asymptotically stable)."""
    out: dict[str, list[str]] = {}
    for axis, rep in reports.items():
        w: list[str] = list(getattr(rep, "warnings", []))
        outside, on = _unstable_poles(loops[axis], rep)
        pm, gm = _margins(rep)
        if outside:
            q = max(outside, key=abs)
            w.append(
                f"{axis}: the linear loop is UNSTABLE (closed-loop pole z={q:.4g}, |z|={abs(q):.4g}); "
                "the run's figures are not those of a working loop and no (lin ...) figure is given"
            )
        elif on:
            w.append(
                f"{axis}: the linear loop is not asymptotically stable (pole z={on[0]:.6g} on the unit "
                "circle); no (lin ...) figure is given"
            )
        if not outside and not math.isfinite(float(rep.crossover_hz)):
            w.append(
                f"{axis}: the linear loop has NO gain crossover (|L| never crosses 1 below Nyquist): the loop does not "
                "close (a denoiser that passes nothing of the gyro, gains near 0), so the run is in effect an open "
                "loop; no bandwidth or phase margin is given"
            )
        low = [f"PM {pm:.1f}° < {PM_MIN_DEG:g}°"] if math.isfinite(pm) and pm < PM_MIN_DEG else []
        if _gm_low(gm):
            low.append(f"GM {gm:.1f} dB, |GM| < {GM_MIN_DB:g} dB")
        if low and not outside:
            w.append(
                f"{axis}: the loop is nearly unstable ({', '.join(low)}; kp={rep.kp:.4g}, ki={rep.ki:.4g}): "
                "expect more jitter than the linear model says; lower the gains or the bandwidth"
            )
        elif low:
            w.append(f"{axis}: {', '.join(low)}")
        out[axis] = w
    return out


def low_confidence_reasons(loop: Any, rep: Any, coulomb_equiv_viscous: float) -> list[str]:
    """Why the predictions of one axis are of low confidence (empty: normal confidence).

    Parameters
    ----------
    loop
        The axis' :class:`controllers.linear_loop.AxisLoop` (plant, motor, amplifier mode).
    rep
        Its :class:`controllers.linear_loop.LoopReport`.
    coulomb_equiv_viscous
        The equivalent viscous friction of its linearised Coulomb friction, N·m·s/rad
        (``controllers.predict.AxisPrediction.coulomb_equiv_viscous``; 0 without).
    """
    out = []
    b = float(loop.plant.viscous_nms_per_rad)
    m = loop.motor
    bemf = (
        m.torque_constant_nm_per_a * m.back_emf_v_s_per_rad / m.resistance_ohm if loop.amplifier == "voltage" else 0.0
    )
    linear = b + bemf
    if coulomb_equiv_viscous > FRICTION_RATIO * linear:
        out.append(
            f"Coulomb friction dominates: its equivalent viscous friction {coulomb_equiv_viscous:.3g} N·m·s/rad is "
            f"{coulomb_equiv_viscous / linear if linear > 0 else math.inf:.3g}x the viscous and back-EMF terms "
            f"({linear:.3g}); the describing-function linearisation is poor there"
        )
    pm, gm = _margins(rep)
    if (math.isfinite(pm) and pm < PM_MIN_DEG) or _gm_low(gm):
        out.append(
            f"the loop is nearly unstable (PM {pm:.1f}°, GM {gm:.1f} dB): the figures hang on what the model leaves out"
        )
    return out
