"""Gyro error model, signal path: what the controller measures, and the additive error record.

Holds :class:`GyroSignal` and :func:`gyro_signal` (the deterministic path: scale factor,
misalignment, bandwidth low-pass, quantum, range, latency), :func:`apply_output` (quantise,
saturate) and :func:`gyro_error` (bias and every noise component, generated up front for
the whole run).  The configuration they read is :class:`models.gyro.GyroConfig`.

The gyro measures two axes, in this order everywhere (arrays ``(..., 2)``):

* index 0, ``"azimuth"``: the payload z axis (cross-elevation rate);
* index 1, ``"elevation"``: the payload y axis.

What the controller measures at control tick ``k`` (time ``k / control_hz``) is::

    y[k] = apply_output(u[m(k)] + gyro_error(...)[k], sig)

* ``u = LP(M @ omega)``: ``omega`` is the payload-frame inertial rate ``[x, y, z]`` from
  MuJoCo's gyro sensor, ``M`` is :attr:`GyroSignal.matrix` (scale factor, misalignment),
  ``LP`` the gyro's low-pass (:attr:`GyroSignal.lp_coeffs`, at the control rate);
* ``m(k)`` is the gyro sample the tick sees: the latest taken at or before
  ``k / control_hz - latency_s`` on the ``output_hz`` grid (:func:`gyro_error`, Notes);
* :func:`gyro_error` supplies, up front for the whole run, everything random plus the
  bias, already filtered, sampled, delayed and calibrated in the same way.

Units: SI inside (rad/s); the YAML speaks the datasheet's units with the unit in the key,
converted here, once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from scipy import signal

from models import noise
from models.gyro import AXES, ARNoise, GyroConfig, IEEENoise, resolve_gyro, warmup_samples
from models.rng import stream

__all__ = [
    "RecordPlan",
    "record_plan",
    "GyroSignal",
    "gyro_signal",
    "apply_output",
    "gyro_error",
    "flicker_hold",
    "warmup_samples",
]

_DEG = math.pi / 180.0
_DPH = _DEG / 3600.0  # deg/h -> rad/s
_RRW = _DEG / 3600.0 / 60.0  # deg/h/sqrt(h) -> rad/s/sqrt(s)  (sqrt(h) = 60 sqrt(s))
_TOL = 1e-9


# ----------------------------------------------------------------------- signal path


@dataclass(frozen=True)
class GyroSignal:
    """The deterministic part of the gyro, applied to the true rate inside the loop.

    Attributes
    ----------
    matrix
        ``(2, 3)``: true payload-frame rate ``[x, y, z]`` -> measured ``[azimuth (z),
        elevation (y)]``, each row the sensitive axis (misalignment) times
        ``1 + scale factor error``.
    lp_coeffs
        ``(b0, b1, b2, a1, a2)`` of the bandwidth low-pass discretised at the control rate
        (first-order hold, exact for a true rate linear between ticks):
        ``y[k] = b0 u[k] + b1 u[k-1] + b2 u[k-2] - a1 y[k-1] - a2 y[k-2]``; the same
        continuous filter as the noise path.  None = no filter.
    quantum_rad_s
        Output quantum, rad/s (0 = none).
    range_rad_s
        Output saturation, rad/s.
    latency_s
        Transport latency, s (see :func:`gyro_error` for the sampling semantics).
    output_hz
        Gyro output sample rate, Hz (the control rate when the config leaves it unset).
    """

    matrix: np.ndarray
    lp_coeffs: np.ndarray | None
    quantum_rad_s: float
    range_rad_s: float
    latency_s: float
    output_hz: float | None = None


def gyro_signal(cfg: GyroConfig, control_hz: float) -> GyroSignal:
    """Build the deterministic signal path of ``cfg`` for a loop running at ``control_hz``.

    Parameters
    ----------
    cfg
        The gyro section (resolved here if it names a preset).
    control_hz
        Control rate, Hz: the rate the loop filters the true rate at.

    Returns
    -------
    GyroSignal
        Matrix, low-pass coefficients (first-order-hold discretisation of the same
        continuous filter as the noise path), quantum, range, latency, output rate.
    """
    cfg = resolve_gyro(cfg)
    m0, m1 = (v * 1e-3 for v in cfg.misalignment_mrad)
    g0, g1 = (1.0 + v * 1e-6 for v in cfg.scale_factor_error_ppm)
    matrix = np.array([[g0 * math.sin(m0), 0.0, g0 * math.cos(m0)], [g1 * math.sin(m1), g1 * math.cos(m1), 0.0]])
    lp = None
    if cfg.bandwidth_hz is not None:
        b, a = noise.lowpass2(cfg.bandwidth_hz, cfg.bandwidth_damping, control_hz, "foh")
        lp = np.array([b[0], b[1], b[2], a[1], a[2]])
    return GyroSignal(
        matrix=matrix,
        lp_coeffs=lp,
        quantum_rad_s=cfg.quantization_dps * _DEG,
        range_rad_s=cfg.range_dps * _DEG,
        latency_s=cfg.latency_s,
        output_hz=float(cfg.output_hz or control_hz),
    )


def apply_output(y: np.ndarray, sig: GyroSignal) -> np.ndarray:
    """Quantise to the nearest quantum (``np.round``: halves to even), then saturate.

    The reference for the compiled loop kernel.

    Parameters
    ----------
    y
        Measured rate (true-rate path + :func:`gyro_error`), rad/s, any shape.
    sig
        The gyro's :class:`GyroSignal`.

    Returns
    -------
    numpy.ndarray
        ``clip(round(y / q) * q, -range, range)`` (no rounding when ``q == 0``).
    """
    y = np.asarray(y, dtype=float)
    if sig.quantum_rad_s > 0.0:
        y = np.round(y / sig.quantum_rad_s) * sig.quantum_rad_s
    return np.clip(y, -sig.range_rad_s, sig.range_rad_s)


# ---------------------------------------------------------------------- noise record


def _ratio(num: float, den: float, what: str) -> int:
    r = num / den
    n = round(r)
    if n < 1 or abs(r - n) > _TOL * max(1.0, r):
        raise ValueError(f"{what}: {num:g} / {den:g} = {r:g} is not a whole number")
    return int(n)


def _integer_multiple(a: float, b: float, what: str) -> None:
    big, small = max(a, b), min(a, b)
    _ratio(big, small, what)


def _fraction(x: float, what: str) -> Fraction:
    """``x`` as an exact ratio of small integers (a ratio of two rates of the grids)."""
    fr = Fraction(x).limit_denominator(1_000_000)
    if fr <= 0 or abs(float(fr) - x) > _TOL * max(1.0, x):
        raise ValueError(f"{what}: {x:g} is not a ratio of whole numbers")
    return fr


#: Rate (at most) at which the bias-instability bank is generated, Hz.
FLICKER_RATE_HZ = 1000.0


def flicker_hold(output_hz: float) -> int:
    """Output samples per flicker sample: the largest integer divisor of ``output_hz``
    giving a rate of at least :data:`FLICKER_RATE_HZ` (1 when the output is slower)."""
    for hold in range(max(1, int(output_hz // FLICKER_RATE_HZ)), 0, -1):
        if abs(output_hz / hold - round(output_hz / hold)) < 1e-9:
            return hold
    return 1


def _block_index(n_neg: int, n_pos: int, per_sample: Fraction) -> np.ndarray:
    """Block of each output sample ``m = -n_neg ... n_pos - 1`` for blocks at
    ``per_sample`` blocks per output sample, aligned to ``t = 0``: ``floor(m * per_sample)``
    (exact, in integers)."""
    m = np.arange(-n_neg, n_pos, dtype=np.int64)
    return (m * per_sample.numerator) // per_sample.denominator


def _held_blocks(fwd: np.random.Generator, bwd: np.random.Generator, b: np.ndarray, std: float) -> np.ndarray:
    """Independent N(0, std^2) values of the blocks ``b`` (block ``i >= 0`` the ``i``-th draw of
    ``fwd``, block ``-i`` the ``i``-th draw of ``bwd``: as :func:`models.noise.held`)."""
    lo, hi = min(int(b[0]), 0), max(int(b[-1]), -1)
    vals = np.concatenate((bwd.standard_normal(-lo)[::-1], fwd.standard_normal(hi + 1)))
    return vals[b - lo] * std


def _output_noise(cfg: GyroConfig, seed: int, axis: str, n_neg: int, n_pos: int, fo: float) -> np.ndarray:
    """Sum of the random components at the gyro output instants ``m / fo``, rad/s,
    samples ``m = -n_neg ... n_pos - 1`` (:func:`gyro_error`, Notes, step 1)."""
    out = np.zeros(n_neg + n_pos)
    nz = cfg.noise
    dt = 1.0 / fo

    def s(part: str, suffix: str = "") -> np.random.Generator:
        return stream(seed, f"gyro.{part}.{axis}{suffix}")

    if isinstance(nz, IEEENoise):
        nd = nz.noise_density_dps_rthz * _DEG
        if nd > 0.0:
            if cfg.white_hold_s is None:
                out += noise.white(s("white"), s("white", ".before"), n_neg, n_pos, nd * math.sqrt(fo / 2.0))
            else:
                per = _fraction(1.0 / (cfg.white_hold_s * fo), "output period / white_hold_s")
                b = _block_index(n_neg, n_pos, per)
                out += _held_blocks(s("white"), s("white", ".before"), b, nd / math.sqrt(2.0 * cfg.white_hold_s))
        b = nz.bias_instability_dph * _DPH
        if b > 0.0:
            # The flicker bank's corners stop at 10 Hz: above 1 kHz output it is generated at
            # (about) 1 kHz and held, which changes its PSD only near 500 Hz and above, where
            # the bank is 1e-4 of its 1 Hz level and white noise dominates any gyro.
            hold = flicker_hold(fo)
            nb_neg, nb_pos = noise.blocks(n_neg, n_pos, hold)
            x = noise.flicker(
                b,
                dt * hold,
                s("bias_instability", ".init"),
                s("bias_instability"),
                s("bias_instability", ".before"),
                nb_neg,
                nb_pos,
            )
            out += noise.zoh(x, nb_neg, hold, n_neg, n_pos)
        k = nz.rate_random_walk_dph_rth * _RRW
        if k > 0.0:
            out += noise.random_walk(
                s("rate_random_walk"), s("rate_random_walk", ".before"), n_neg, n_pos, k * math.sqrt(dt)
            )
    elif isinstance(nz, ARNoise):
        b = _block_index(n_neg, n_pos, _fraction(nz.sample_hz / fo, "noise.sample_hz / output rate"))
        if nz.driving_std_dps > 0.0:
            lo, hi = min(int(b[0]), 0), max(int(b[-1]), -1)
            x = noise.ar_process(
                nz.coefficients,
                nz.driving_std_dps * _DEG,
                s("ar", ".init"),
                s("ar"),
                s("ar", ".before"),
                -lo,
                hi + 1,
            )
            out += x[b - lo]
        if nz.white_floor_std_dps > 0.0:
            out += _held_blocks(s("ar_floor"), s("ar_floor", ".before"), b, nz.white_floor_std_dps * _DEG)
    return out


def gyro_error(
    cfg: GyroConfig,
    seeds: Sequence[int],
    n_ticks: int,
    physics_hz: float,
    control_hz: float,
) -> np.ndarray:
    """Additive gyro error (bias + all noise) seen by the controller, rad/s.

    Parameters
    ----------
    cfg
        The gyro section (resolved here if it names a preset).
    seeds
        One seed per run.  Run ``i`` draws only from the streams of ``seeds[i]``
        (``"gyro.<component>.<axis>[.init|.before]"``), so a batch equals its runs computed
        one by one, bit for bit.
    n_ticks
        Number of control ticks; tick ``k`` is at ``t = k / control_hz``.
    physics_hz, control_hz
        Physics (internal) rate and control rate, Hz; ``control_hz`` divides ``physics_hz``.

    Returns
    -------
    numpy.ndarray
        ``(n_ticks, n_runs, 2)`` float64: element ``[k, i, a]`` is what the controller of
        run ``i`` sees on axis ``a`` (0 azimuth, 1 elevation) at tick ``k``, on top of the
        (scaled, misaligned, low-passed, delayed, sampled) true rate of
        :func:`gyro_signal`.  Quantisation and saturation act on the sum, in the loop
        (:func:`apply_output`).

    Raises
    ------
    ValueError
        ``output_hz`` not dividing ``physics_hz``; ``output_hz`` and ``control_hz`` not
        integer multiples one of the other; ``white_hold_s`` not a whole number of physics
        steps; ``noise.sample_hz`` not dividing ``physics_hz`` (the scenario's rules,
        docs/conventions.md §5: the record itself does not depend on ``physics_hz``).

    Notes
    -----
    Sampling semantics, in order (docs/conventions.md §3):

    1. Every random component is generated **on the gyro output grid**, sample ``m`` at
       ``t = m / output_hz`` (``output_hz`` defaults to the control rate, i.e. the tick
       grid), anchored at ``t = 0``, including the history before ``t = 0`` that
       latency, start-up calibration and the low-pass warm-up need.  Nothing depends on
       ``physics_hz``: a run at 4 kHz and one at 16 kHz physics see the same record for
       the same seed, bit for bit.  Components:

       * white rate noise of one-sided density ND: independent output samples of
         variance ``ND^2 * output_hz / 2``, i.e. two-sided PSD ``ND^2 / 2`` up to the
         output Nyquist frequency: ND is the density *at the output* (a sensor whose
         decimation filter removes the band above ``output_hz / 2``).  With
         ``white_hold_s = h``: values of variance ``ND^2 / (2 h)`` held for ``h``
         (Simulink's band-limited white noise block with noise power ``ND^2 / 2``),
         blocks aligned to ``t = 0``, read at the output instants;
       * bias instability B (IEEE Std 952): a bank of first-order Gauss-Markov processes,
         two corners per decade from 1e-6 Hz to 10 Hz (:func:`models.noise.flicker`,
         exact discretisation), generated at the output rate (at about 1 kHz and held
         when the output is faster), Allan floor ``0.664 B`` for 0.3 s <= tau <= 1e4 s;
       * rate random walk K (IEEE Std 952): the continuous walk sampled at the output
         instants (steps of variance ``K^2 / output_hz``), zero at ``t = 0``;
       * or the AR(p) intrinsic noise of seed eq. 14 plus its white measurement floor
         (seed section 3), generated at ``noise.sample_hz`` and zero-order held: output
         sample ``m`` reads AR sample ``floor(m * sample_hz / output_hz)``.

    2. The sum passes through the second-order low-pass ``bandwidth_hz``, zero-order-hold
       discretised at the output rate (``scipy.signal.lfilter``): unit gain at DC, so ND
       stays the low-frequency density of the output.
    3. The constant bias is added to every output sample.
    4. Start-up calibration: the mean of the ``round(startup_calibration_s * output_hz)``
       samples just before ``t = 0`` (``m = -n_cal ... -1``; a still period, zero true
       rate; before quantisation) is subtracted from every sample.
    5. The controller at tick ``k`` sees sample
       ``m = floor((k / control_hz - latency_s) * output_hz)``: the latest one taken at or
       before ``k / control_hz - latency_s``.  The true-rate path must use the same ``m``.

    The noise at a given instant depends neither on ``n_ticks`` nor on latency or
    calibration length: samples before ``t = 0`` are drawn backward in time from separate
    ``".before"`` streams, starting from the state at ``t = 0`` (stationary processes are
    time-reversible).  The only exception is the low-pass start-up, which begins 40 time
    constants early, so its remnant is below 1e-17 relative.
    """
    cfg = resolve_gyro(cfg)
    pl = record_plan(cfg, max(n_ticks, 1), physics_hz, control_hz)
    n_runs = len(seeds)
    out = np.zeros((n_ticks, n_runs, 2))
    if n_ticks == 0 or n_runs == 0:
        return out
    m_tick = pl.m_tick(0, n_ticks)
    m_lo, n_cal = pl.m_lo, pl.n_cal
    i_samples = np.arange(m_lo, pl.m_hi + 1) + pl.n_neg
    for r, seed in enumerate(seeds):
        for ax, axis in enumerate(AXES):
            e = _output_noise(cfg, int(seed), axis, pl.n_neg, pl.n_pos, pl.fo)
            if pl.lp is not None:
                e = signal.lfilter(pl.lp[0], pl.lp[1], e)
            g = e[i_samples] + pl.bias[ax]
            if n_cal:
                g -= g[-n_cal - m_lo : -m_lo].mean()
            out[:, r, ax] = g[m_tick - m_lo]
    return out


@dataclass(frozen=True)
class RecordPlan:
    """The output-grid record :func:`gyro_error` makes for ``n_ticks`` ticks (its Notes):
    output samples ``m = -n_neg ... n_pos - 1`` generated (``n_neg`` includes the low-pass
    warm-up), ``m_lo ... m_hi`` used (the ticks' samples and the calibration's ``m =
    -n_cal ... -1``), the low-pass ``(b, a)`` at the output rate ``fo``, the bias (rad/s)."""

    fo: float
    fc: float
    latency_s: float
    n_cal: int
    m_lo: int
    m_hi: int
    n_neg: int
    n_pos: int
    lp: tuple[np.ndarray, np.ndarray] | None
    bias: np.ndarray

    def m_tick(self, k0: int, k1: int) -> np.ndarray:
        """The output sample each tick ``k0 .. k1 - 1`` sees (step 5 of :func:`gyro_error`)."""
        return np.floor(np.arange(k0, k1) * (self.fo / self.fc) - self.latency_s * self.fo + _TOL).astype(np.int64)


def record_plan(cfg: GyroConfig, n_ticks: int, physics_hz: float, control_hz: float) -> RecordPlan:
    """The :class:`RecordPlan` of ``cfg`` (resolved) for ``n_ticks >= 1`` ticks, after the
    checks of the rates (the ``ValueError`` of :func:`gyro_error`)."""
    fp, fc = float(physics_hz), float(control_hz)
    fo = float(cfg.output_hz or fc)
    _ratio(fp, fc, "physics_hz / control_hz")
    _ratio(fp, fo, "physics_hz / output_hz")
    _integer_multiple(fo, fc, "output_hz and control_hz must be integer multiples")
    if cfg.white_hold_s is not None and isinstance(cfg.noise, IEEENoise):
        _ratio(cfg.white_hold_s, 1.0 / fp, "white_hold_s / physics step")
    if isinstance(cfg.noise, ARNoise):
        _ratio(fp, cfg.noise.sample_hz, "physics_hz / noise.sample_hz")
    first, last = (
        int(np.floor(np.array([k]) * (fo / fc) - cfg.latency_s * fo + _TOL).astype(np.int64)[0])
        for k in (0, n_ticks - 1)
    )
    n_cal = 0
    if cfg.startup_calibration_s > 0.0:
        n_cal = max(1, round(cfg.startup_calibration_s * fo))
    m_lo = min(first, -n_cal)
    m_hi = max(last, -1) if n_cal else last  # the calibration needs m = -1
    lp = None
    n_warm = 0
    if cfg.bandwidth_hz is not None:
        lp = noise.lowpass2(cfg.bandwidth_hz, cfg.bandwidth_damping, fo, "zoh")
        n_warm = warmup_samples(cfg.bandwidth_hz, cfg.bandwidth_damping, fo)
    n_neg, n_pos = max(n_warm - m_lo, 0), max(m_hi + 1, 0)
    bias = np.asarray(cfg.bias_dps) * _DEG
    return RecordPlan(fo, fc, cfg.latency_s, n_cal, m_lo, m_hi, n_neg, n_pos, lp, bias)
