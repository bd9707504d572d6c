"""The one linear model of the rate loop: one ``control.interconnect`` of the blocks' linear faces.

Each block of the loop (``controllers.blocks``: gyro path, denoiser, optional blocks, PI,
amplifier) gives its linear face, a discrete ``StateSpace`` per axis whose inputs and
outputs are labelled with signal names; the plant gives its sampled-data model
(``models.plant_linear``).  :func:`compose` connects them by name, once, for every use:
the PI design (``controllers.pi``), the margins and bandwidth report, the noise gains,
the prediction of the LOS metrics (``controllers.predict``) and the isolation
(``controllers.isolation``).  A drive-aware denoiser's drive input is one more
connection (``drive_prev``: the drive of the previous tick, a unit delay).

Sampling semantics (the same as the compiled kernel, ``sim.core.kernel``; written once in
``docs/conventions.md`` §6): time is ``t_k = k T`` with ``T = 1/control_hz``; at tick
``k`` the gyro senses the true payload-frame rate at ``t_k - tau`` (``tau`` the gyro
latency), filtered by its bandwidth filter at ``T``, plus the additive gyro error; then
the denoiser, the PI ``C(z) = kp + ki T z/(z-1)``, the amplifier; the drive is held over
``[t_k, t_{k+1})`` (ZOH), so the plant is the exact ZOH equivalent of the continuous
plant (or, with ``physics_hz``, the map MuJoCo's integrator computes).

Signals per axis: ``r`` rate command, ``n_gyro`` additive gyro error, ``w_gyro`` the rate
the gyro senses, ``g`` gyro output, ``yf`` denoised feedback, ``u`` controller output,
``drive`` amplifier output (V, or N·m in current mode), ``y`` LOS rate at ``t_k``,
``dtheta`` LOS angle increment over the tick, ``rel`` relative joint rate, and the base
inputs of :data:`models.plant_linear.EXT_INPUTS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import control
import numpy as np
import scipy.linalg

from controllers.blocks.base import Block
from controllers.blocks.compose import compose

# freq_resp and freq_resp_batch live in controllers.freq; still importable from here
from controllers.freq import bandwidth_peak, closed_loop_figures, freq_resp, freq_resp_batch, margins  # noqa: F401
from models.gimbal import AxisPlant, MotorParams
from models.plant_linear import (
    EXT_INPUTS,
    BaseCouplingData,
    discrete_plant_ext,
    discrete_plant_mujoco,
    plant_ss_ext,
)

__all__ = [
    "AxisLoop",
    "LoopReport",
    "LoopSystem",
    "compose",
    "loop_system",
    "freq_resp",
    "freq_resp_batch",
    "modal_step_shares",
    "h2_squared",
    "EXT_INPUTS",
    "BaseCouplingData",
]


@dataclass
class LoopReport:
    """Closed-loop figures of one axis (continuous-equivalent where stated).

    ``bandwidth_hz`` and ``resonance_peak_db`` are NaN where they mean nothing: a loop
    without a gain crossover (its feedback never reaches unit gain: cut by a denoiser, or
    gains near 0) or an unstable one (``controllers.freq.closed_loop_figures``).
    """

    poles_z: list[complex]
    poles_s: list[complex]
    bandwidth_hz: float
    resonance_peak_db: float
    phase_margin_deg: float
    gain_margin_db: float
    crossover_hz: float
    kp: float
    ki: float
    notes: list[str] = field(default_factory=list)
    #: Design warnings (``controllers.pi.check_design``: a slow, lightly damped mode).
    warnings: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        """JSON-friendly form (poles as [re, im])."""
        return {
            "kp": self.kp,
            "ki": self.ki,
            "closed_loop_poles_s": [[p.real, p.imag] for p in self.poles_s],
            "bandwidth_hz": self.bandwidth_hz,
            "resonance_peak_db": self.resonance_peak_db,
            "phase_margin_deg": self.phase_margin_deg,
            "gain_margin_db": self.gain_margin_db,
            "crossover_hz": self.crossover_hz,
            **({"warnings": list(self.warnings)} if self.warnings else {}),
        }


@dataclass(frozen=True)
class AxisLoop:
    """The sampled rate loop of one axis: the plant data and the blocks in tick order.

    Parameters
    ----------
    plant, motor, amplifier
        Plant data (``models.gimbal.axis_plants``), motor and amplifier mode.
    control_hz
        Control rate.
    latency_s
        Gyro signal latency.
    blocks
        The loop's blocks in tick order (``gyro``, ``denoiser``, optional blocks, ``pi``,
        ``amplifier``), each holding the faces of every axis.
    axis
        Which axis of the blocks this loop is.
    coupling
        How the base motion enters the plant (``controllers.isolation.base_couplings``),
        or None.
    """

    plant: AxisPlant
    motor: MotorParams
    amplifier: str
    control_hz: float
    latency_s: float
    blocks: tuple[Block, ...]
    axis: int = 0
    coupling: BaseCouplingData | None = field(default=None, compare=False)

    # -- named access ---------------------------------------------------------------
    def block(self, name: str) -> Block:
        """The block of that name."""
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)

    @property
    def t(self) -> float:
        """Control period, s."""
        return 1.0 / self.control_hz

    @property
    def kp(self) -> float:
        """Proportional gain of the PI."""
        return float(self.block("pi").meta["kp"][self.axis])

    @property
    def ki(self) -> float:
        """Integral gain of the PI."""
        return float(self.block("pi").meta["ki"][self.axis])

    @property
    def egain(self) -> float:
        """The PI's error gain ``comp K_VS``."""
        return float(self.block("pi").meta["egain"][self.axis])

    def amp_gain(self) -> float:
        """From controller units to the drive (V, or N·m in current mode)."""
        return float(self.block("amplifier").meta["gain"][self.axis])

    def with_gains(self, kp: float, ki: float) -> AxisLoop:
        """The same loop with other PI gains on this axis."""
        from controllers.blocks.pi import with_gains

        blocks = tuple(with_gains(b, self.axis, kp, ki) if b.name == "pi" else b for b in self.blocks)
        return replace(self, blocks=blocks)

    # -- the linear model -------------------------------------------------------------
    def plant_d(
        self,
        inputs: tuple[str, ...] = ("drive",),
        *,
        coupling: BaseCouplingData | None = None,
        plant: AxisPlant | None = None,
        physics_hz: float | None = None,
    ) -> control.StateSpace:
        """The sampled plant with the named inputs (``models.plant_linear``)."""
        pe = plant_ss_ext(plant or self.plant, self.motor, self.amplifier, coupling).select(inputs)
        if physics_hz is None:
            return discrete_plant_ext(pe, self.t, self.latency_s)
        pl, mo = plant or self.plant, self.motor
        l0 = mo.k**2 / (mo.resistance_ohm * (pl.motor_side_kgm2 if pl.has_mode else pl.inertia_kgm2))
        l0 = l0 if self.amplifier == "voltage" and mo.inductance_h <= 0 else 0.0
        return discrete_plant_mujoco(pe, self.t, self.latency_s, physics_hz, l0)

    def system(
        self,
        inputs: tuple[str, ...],
        outputs: tuple[str, ...],
        *,
        without: tuple[str, ...] = (),
        plant_inputs: tuple[str, ...] = ("drive",),
        coupling: BaseCouplingData | None = None,
        plant: AxisPlant | None = None,
        physics_hz: float | None = None,
        input_names: tuple[str, ...] | None = None,
        output_names: tuple[str, ...] | None = None,
    ) -> control.StateSpace:
        """The loop (blocks but ``without``) from ``inputs`` to ``outputs`` (:func:`compose`)."""
        pd = self.plant_d(plant_inputs, coupling=coupling, plant=plant, physics_hz=physics_hz)
        blocks = [b for b in self.blocks if b.name not in without]
        return compose(blocks, pd, self.axis, inputs, outputs, input_names=input_names, output_names=output_names)

    def feedback_path(self) -> control.StateSpace:
        """``G_fb``: from the controller output to the PI's error input, ``egain H_{u -> yf}``
        (everything in the loop but the PI), so that ``L(z) = G_fb(z) C(z)``.

        When the path is a chain (every block between the drive and ``yf`` has one input
        on it), it is the series product of the faces, in tick order: the same system as
        the interconnect, realised as the products are, so that the polynomial design
        (``controllers.pi.design_pi``) is the same to the last bit as before the blocks
        existed (the design is ill-conditioned at ~1e-11, and Coulomb friction amplifies
        a gain change of 1e-12 into the drift metric).  Otherwise (a drive-aware
        denoiser) the interconnect of :meth:`system`.
        """
        chain = self._chain_path()
        if chain is not None:
            return chain
        return self.system(("u",), ("yf",), without=("pi",)) * self.egain

    def _chain_path(self) -> control.StateSpace | None:
        """The series product ``yf <- ... <- w_gyro <- plant <- drive`` scaled by ``egain``
        and the amplifier gain, or None when a block on the path takes two loop signals."""
        pd = self.plant_d()
        g = pd[pd.output_labels.index("w_gyro"), 0] * (self.egain * self.amp_gain())
        sig = "w_gyro"
        for b in self.blocks:
            if b.name in ("pi", "amplifier"):
                continue
            face = b.linear(self.axis)
            ins = list(face.input_labels)
            if sig not in ins:
                continue
            if any(s.endswith("_prev") or s == "u" for s in ins):
                return None
            j = ins.index(sig)
            outs = list(face.output_labels)
            if len(outs) != 1:
                return None
            g = face[0, j] * g
            sig = outs[0]
        return g if sig == "yf" else None

    def feedback_at(self, z: complex) -> complex:
        """``G_fb`` evaluated at a complex ``z`` (state space; no polynomial conversion, so
        the cancelled estimation modes of an exact-model filter stay harmless)."""
        g = self.feedback_path()
        a, b, c, d = (np.asarray(x, float) for x in (g.A, g.B, g.C, g.D))
        if a.shape[0] == 0:
            return complex(d[0, 0])
        return complex((c @ np.linalg.solve(z * np.eye(a.shape[0]) - a, b))[0, 0] + d[0, 0])

    def feedback_polys(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator of ``G_fb`` (``control.ss2tf``), for the design."""
        g = control.ss2tf(self.feedback_path())
        return np.asarray(g.num[0][0], float), np.asarray(g.den[0][0], float)

    def pi_ss(self) -> control.StateSpace:
        """The PI ``C(z)`` as a state-space system (without the error gain)."""
        from controllers.blocks.pi import pi_tf

        return control.tf2ss(pi_tf(self.kp, self.ki, self.t))

    def open_loop(self) -> control.StateSpace:
        """Loop transfer ``L(z) = G_fb(z) C(z)`` (broken at the controller output)."""
        return self.feedback_path() * self.pi_ss()

    def closed_loop(self) -> dict[str, control.StateSpace]:
        """Closed-loop systems to the true payload rate at the ticks.

        ``command``: rate command to LOS rate; ``noise``: additive gyro error (after the gyro
        filter, before the denoiser) to LOS rate (the seed's eq. 3, ``-G_c`` for an ideal
        loop); ``sensitivity``: ``1/(1 + L)``.
        """
        both = self.system(("r", "n_gyro"), ("y",))
        one = control.ss([], [], [], [[1.0]], self.t)
        return {
            "command": both[0, 0],
            "noise": both[0, 1],
            "sensitivity": control.feedback(one, self.open_loop()),
        }

    def noise_gain_white(self) -> float:
        """Variance ratio ``var(LOS rate) / var(gyro error)`` for white error at the ticks:
        the squared H2 norm ``sum_k h[k]^2`` of the noise transfer (discrete Lyapunov)."""
        return h2_squared(self.closed_loop()["noise"])

    def noise_gain_held(self, hold_ticks: int) -> float:
        """Variance ratio for error held over ``hold_ticks`` ticks (Simulink's band-limited
        white noise at sample time ``hold_ticks T``), averaged over the hold phase.

        The held sequence has the triangular autocorrelation ``r[m] = s^2 (1 - |m|/n)``, the
        same as white noise through ``F(z) = (1/sqrt(n)) sum_{i<n} z^-i``, so the ratio is
        ``||G_noise F||_2^2``.
        """
        n = int(hold_ticks)
        if n <= 1:
            return self.noise_gain_white()
        fir = control.tf2ss(control.tf(np.ones(n) / math.sqrt(n), np.r_[1.0, np.zeros(n - 1)], self.t))
        return h2_squared(self.closed_loop()["noise"] * fir)

    def report(self) -> LoopReport:
        """Closed-loop poles, bandwidth, resonance peak, margins and crossover."""
        t = self.t
        cls = self.closed_loop()
        cl = cls["command"]
        # the loop's own modes: the sensitivity 1/(1+L) has exactly the plant, filter,
        # denoiser and PI states (the command channel adds those of blocks on the command,
        # a prefilter, which are not modes of the loop)
        poles_z = list(np.linalg.eigvals(np.asarray(cls["sensitivity"].A, float)).astype(complex))
        poles_s = [complex(np.log(p) / t) if abs(p) > 1e-12 else complex(-np.inf) for p in poles_z]
        # figures re unit gain (controllers.freq.bandwidth_peak) on a grid up to Nyquist
        w = np.logspace(-1, math.log10(math.pi / t * 0.999), 4000)
        bp = bandwidth_peak(w / (2 * math.pi), freq_resp(cl, w))
        mg = margins(self.open_loop())
        unstable = any(abs(p) > 1.0 + 1e-9 for p in poles_z)
        bp = closed_loop_figures(bp, mg, unstable)
        return LoopReport(
            poles_z=poles_z,
            poles_s=poles_s,
            bandwidth_hz=bp["bandwidth_hz"],
            resonance_peak_db=bp["resonance_peak_db"],
            phase_margin_deg=mg["phase_margin_deg"],
            gain_margin_db=mg["gain_margin_db"],
            crossover_hz=mg["crossover_hz"],
            kp=self.kp,
            ki=self.ki,
        )


@dataclass
class LoopSystem:
    """The closed loop of one axis at the ticks, every input to every output.

    ``sys`` is a discrete MIMO state-space system; ``inputs`` and ``outputs`` name its
    channels.  Inputs: ``r`` (rate command, rad/s), ``n`` (additive gyro error at the
    ticks, after the gyro filter, rad/s), then :data:`EXT_INPUTS`.  Outputs: ``y`` (LOS
    rate), ``dtheta`` (LOS angle increment over the tick ending at ``t_k``, rad), ``rel``
    (relative joint rate), ``uc`` (controller output), ``yf`` (denoised feedback).
    """

    sys: control.StateSpace
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    def index(self, out: str, inp: str) -> tuple[int, int]:
        """``(output index, input index)`` of a named channel pair."""
        return self.outputs.index(out), self.inputs.index(inp)

    def channel(self, out: str, inp: str) -> control.StateSpace:
        """The SISO system from input ``inp`` to output ``out``."""
        i, j = self.index(out, inp)
        return self.sys[i, j]


#: Inputs and outputs of :func:`loop_system`, and the loop signals they are.
LOOP_INPUTS = ("r", "n") + EXT_INPUTS
LOOP_OUTPUTS = ("y", "dtheta", "rel", "uc", "yf")
_SIGNALS_IN = ("r", "n_gyro") + EXT_INPUTS
_SIGNALS_OUT = ("y", "dtheta", "rel", "u", "yf")


def loop_system(
    loop: AxisLoop,
    coupling: BaseCouplingData | None = None,
    plant: AxisPlant | None = None,
    physics_hz: float | None = None,
) -> LoopSystem:
    """The closed loop of ``loop`` with every input (see :class:`LoopSystem`).

    The same interconnect as every other use of the loop (:meth:`AxisLoop.system`), with
    the plant's base-motion inputs (:func:`models.plant_linear.plant_ss_ext`).  ``plant``
    replaces ``loop.plant`` (e.g. with an equivalent viscous friction for Coulomb
    friction).  With ``physics_hz`` the plant is the one the simulator integrates
    (:func:`models.plant_linear.discrete_plant_mujoco`).
    """
    sys = loop.system(
        _SIGNALS_IN,
        _SIGNALS_OUT,
        plant_inputs=("drive",) + EXT_INPUTS,
        coupling=coupling,
        plant=plant,
        physics_hz=physics_hz,
        input_names=LOOP_INPUTS,
        output_names=LOOP_OUTPUTS,
    )
    return LoopSystem(sys, LOOP_INPUTS, LOOP_OUTPUTS)


def modal_step_shares(sys: control.StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of a discrete SISO system and each mode's share of its step response.

    With ``A = V diag(p) V^-1`` the impulse response is ``sum_i r_i p_i^(k-1)``,
    ``r_i = (C v_i)(w_i B)``; the mode's part of the step response settles to
    ``r_i / (1 - p_i)``.  A mode cancelled by a zero (uncontrollable or unobservable) has
    ``r_i = 0``.
    """
    a, b, c = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C))
    p, v = np.linalg.eig(a)
    r = (c @ v)[0] * np.linalg.solve(v, b)[:, 0]
    share = np.empty(len(p))
    for i in range(len(p)):
        den = abs(1 - p[i])
        share[i] = 0.0 if abs(r[i]) < 1e-12 else (abs(r[i]) / den if den > 1e-12 else np.inf)
    return p, share


def h2_squared(sys: control.StateSpace) -> float:
    """Squared H2 norm of a stable discrete system: ``sum_k h[k]^2`` (discrete Lyapunov).

    A system with modes on or outside the unit circle has an infinite norm, unless those
    modes are hidden (all unobservable, or all uncontrollable: :func:`_without_hidden_modes`),
    when the norm is that of the rest."""
    ss = sys if isinstance(sys, control.StateSpace) else control.tf2ss(sys)
    a, b, c, d = (np.asarray(x, float) for x in (ss.A, ss.B, ss.C, ss.D))
    if a.size == 0:
        return float((d**2).sum())
    if np.max(np.abs(np.linalg.eigvals(a))) >= 1.0:
        hidden = _without_hidden_modes(a, b, c)
        if hidden is None:
            return float("inf")
        a, b, c = hidden
        if a.size == 0:
            return float((d**2).sum())
    p = scipy.linalg.solve_discrete_lyapunov(a, b @ b.conj().T)
    return float(np.real(c @ p @ c.conj().T + d @ d.T)[0, 0])


def _without_hidden_modes(a: np.ndarray, b: np.ndarray, c: np.ndarray, tol: float = 1e-9):
    """``(a, b, c)`` without its modes on or outside the unit circle, when every one of them
    is unobservable or every one uncontrollable (the integrator of a PI with ``ki = 0``:
    driven by the error, seen by nothing), else None.  Ordered complex Schur forms
    ``A = Q T Q^H``: with those modes first, the output does not see them when ``C Q_1 = 0``
    and the rest is ``(T_22, (Q^H B)_2, C Q_2)``; with them last, nothing drives them when
    ``(Q^H B)_2 = 0`` and the rest is ``(T_11, (Q^H B)_1, C Q_1)``."""
    for outside_first in (True, False):

        def sel(x, outside_first=outside_first):
            return (abs(x) >= 1.0 - 1e-12) if outside_first else (abs(x) < 1.0 - 1e-12)

        t, q, k = scipy.linalg.schur(a.astype(complex), output="complex", sort=sel)
        qb, cq = q.conj().T @ b, c @ q
        if outside_first and np.linalg.norm(cq[:, :k]) <= tol * max(np.linalg.norm(c), 1e-300):
            return t[k:, k:], qb[k:], cq[:, k:]
        if not outside_first and np.linalg.norm(qb[k:]) <= tol * max(np.linalg.norm(b), 1e-300):
            return t[:k, :k], qb[:k], cq[:, :k]
    return None
