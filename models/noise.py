"""Noise primitives of the gyro error model, and the analytic oracles that check them.

Every generator here produces one record (one run, one axis) on an integer time grid
that is anchored at ``t = 0``: sample index ``j`` is time ``j * dt`` and a record covers
``j = -n_neg ... n_pos - 1``.  Samples at ``j >= 0`` are drawn forward in time from a
"forward" generator, samples at ``j < 0`` backward in time from a separate "backward"
generator, both starting from the state at ``t = 0`` (a stationary draw for stationary
processes, zero for the random walk).  A stationary Gaussian Markov process run backward
in time has the same law as forward, so the record is exact; and the noise at a given
instant does not depend on how much history before ``t = 0`` a caller asks for (latency,
start-up calibration) nor on how long the record runs.

Conventions (IEEE Std 952-1997, Annex C; docs/conventions.md §2):

* ``ND`` is the one-sided density of white rate noise.  Its two-sided PSD is
  ``N^2 = ND^2 / 2``, so its Allan deviation is ``N / sqrt(tau) = ND / sqrt(2 tau)``,
  the angle random walk ``ARW [deg/sqrt(h)] = 60 * ND [deg/s/sqrt(Hz)] / sqrt(2)``, and a
  white sequence at ``fs`` has per-sample standard deviation ``ND * sqrt(fs / 2)``.
* Bias instability ``B``: two-sided flicker PSD ``B^2 / (2 pi f)``, Allan floor
  ``B * sqrt(2 ln 2 / pi) = 0.664 B``.
* Rate random walk ``K``: two-sided PSD ``(K / 2 pi f)^2``, Allan deviation
  ``K * sqrt(tau / 3)``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

# scipy (about 2 s to import here) is imported by the functions that use it: the gyro schema
# imports this module, and a scenario that the schema refuses must not pay for scipy

__all__ = [
    "FLICKER_CORNERS_HZ",
    "allan_white",
    "allan_flicker",
    "allan_rrw",
    "derived_arw_deg_rth",
    "ar_psd",
    "ar_roots",
    "ar_stationary_cov",
    "flicker_psd",
    "zoh",
    "blocks",
    "held",
    "white",
    "random_walk",
    "ar_process",
    "flicker",
    "lowpass2",
]

#: Corner frequencies of the first-order Gauss-Markov bank that approximates flicker
#: (1/f) noise: two per decade from 1e-6 Hz to 10 Hz.  With these, the Allan deviation
#: of the bank is 0.664 B within 1 % for 0.3 s <= tau <= 1e4 s (see :func:`flicker_psd`).
FLICKER_CORNERS_HZ: np.ndarray = 10.0 ** (np.arange(-12, 3) / 2.0)
_LN_STEP = np.log(10.0) / 2.0  # spacing of the corners in ln f


# --------------------------------------------------------------------------- oracles


def allan_white(nd: float | np.ndarray, tau: float | np.ndarray) -> np.ndarray:
    """Allan deviation of white rate noise of one-sided density ``nd`` at ``tau``.

    ``sigma(tau) = nd / sqrt(2 tau)`` (IEEE Std 952, angle random walk, with the two-sided
    coefficient ``N = nd / sqrt(2)``).  Units: ``nd`` in (unit)/sqrt(Hz), result in (unit).
    """
    return np.asarray(nd) / np.sqrt(2.0 * np.asarray(tau, dtype=float))


def allan_flicker(b: float) -> float:
    """Flicker floor of the Allan deviation for bias instability ``b``: ``0.664 b``.

    Exactly ``b * sqrt(2 ln 2 / pi)`` (IEEE Std 952, Annex C, bias instability).
    """
    return float(b * np.sqrt(2.0 * np.log(2.0) / np.pi))


def allan_rrw(k: float, tau: float | np.ndarray) -> np.ndarray:
    """Allan deviation of rate random walk of coefficient ``k``: ``k * sqrt(tau / 3)``.

    IEEE Std 952, Annex C: the rate is the integral of white noise of two-sided PSD
    ``k^2``; ``k`` is read off the +1/2 slope at ``tau = 3``.
    """
    return k * np.sqrt(np.asarray(tau, dtype=float) / 3.0)


def derived_arw_deg_rth(nd: float) -> float:
    """Angle random walk in deg/sqrt(h) from the noise density ``nd`` in deg/s/sqrt(Hz).

    ``ARW = 60 * nd / sqrt(2)``: the Allan deviation at ``tau = 1 s`` is ``nd / sqrt(2)``
    deg/s, i.e. deg/sqrt(s), and 1 deg/sqrt(s) = 60 deg/sqrt(h).  A derived figure only;
    the model takes ``nd``.
    """
    return 60.0 * nd / np.sqrt(2.0)


def ar_roots(coefficients: Sequence[float]) -> np.ndarray:
    """Roots of the characteristic polynomial ``z^p - a1 z^(p-1) - ... - ap`` (seed eq. 14).

    The AR process is stationary if and only if every root lies inside the unit circle.
    """
    a = np.asarray(coefficients, dtype=float)
    return np.roots(np.concatenate(([1.0], -a)))


def ar_psd(
    coefficients: Sequence[float],
    driving_std: float,
    sample_hz: float,
    f: float | np.ndarray,
) -> np.ndarray:
    """One-sided PSD of the AR(p) process of seed eq. 14, in (unit)^2/Hz.

    ``x(k) = sum_i a_i x(k - i) + w(k)``, ``w`` white with standard deviation
    ``driving_std`` at ``sample_hz``::

        S(f) = (2 sigma_w^2 / fs) / |1 - sum_i a_i exp(-j 2 pi f i / fs)|^2,  0 < f < fs/2

    (the factor 2 makes it one-sided).

    Parameters
    ----------
    coefficients
        ``a_1 ... a_p`` of eq. 14.
    driving_std
        Standard deviation of ``w(k)``, (unit).
    sample_hz
        Rate the model is defined at, Hz.
    f
        Frequencies, Hz.

    Returns
    -------
    numpy.ndarray
        One-sided PSD at ``f``, (unit)^2/Hz.
    """
    a = np.asarray(coefficients, dtype=float)
    f = np.asarray(f, dtype=float)
    i = np.arange(1, a.size + 1)
    z = np.exp(-2j * np.pi * np.multiply.outer(f, i) / sample_hz)
    denom = np.abs(1.0 - z @ a) ** 2
    return 2.0 * driving_std**2 / sample_hz / denom


def ar_stationary_cov(coefficients: Sequence[float], driving_std: float) -> np.ndarray:
    """Stationary covariance of ``(x(k-1), ..., x(k-p))`` of the AR(p) process of eq. 14.

    Solves the discrete Lyapunov equation ``P = F P F' + Q`` of the companion form, the
    state-space form the seed uses in its Kalman filter (section 4, ``Phi``).  ``P[0, 0]``
    is the process variance.
    """
    a = np.asarray(coefficients, dtype=float)
    p = a.size
    f = np.zeros((p, p))
    f[0, :] = a
    f[1:, :-1] = np.eye(p - 1)
    q = np.zeros((p, p))
    q[0, 0] = driving_std**2
    from scipy import linalg

    cov = linalg.solve_discrete_lyapunov(f, q)
    return 0.5 * (cov + cov.T)


def flicker_psd(b: float, f: float | np.ndarray) -> np.ndarray:
    """One-sided PSD of the Gauss-Markov bank that :func:`flicker` generates.

    Each corner ``f_c`` carries a first-order Gauss-Markov process of variance
    ``s^2 = (B^2 / pi) * dln`` (``dln`` = spacing of the corners in ln f) whose one-sided PSD
    is ``4 s^2 T / (1 + (2 pi f T)^2)``, ``T = 1 / (2 pi f_c)``.  Summed over corners spread
    evenly in ln f this approximates the one-sided flicker PSD ``B^2 / (pi f)`` (IEEE Std
    952's two-sided ``B^2 / (2 pi f)``) between the corners: replacing the sum by an
    integral over ln f_c, ``sum_c 4 s^2 T_c / (1 + (f / f_c)^2)`` becomes
    ``(2 s^2 / (pi f dln)) * int_0^inf du / (1 + u^2) = s^2 / (f dln)``, which is
    ``B^2 / (pi f)`` for the variance above.  The ripple of the discrete sum (two corners
    per decade) is below 0.5 % in the Allan deviation.
    """
    f = np.asarray(f, dtype=float)
    var = b**2 / np.pi * _LN_STEP
    tc = 1.0 / (2.0 * np.pi * FLICKER_CORNERS_HZ)
    return np.sum(4.0 * var * tc / (1.0 + (2.0 * np.pi * np.multiply.outer(f, tc)) ** 2), axis=-1)


# ------------------------------------------------------------------------ generators


def zoh(values: np.ndarray, nb_neg: int, hold: int, n_neg: int, n_pos: int) -> np.ndarray:
    """Zero-order hold of block values onto the fine grid, blocks aligned to ``t = 0``.

    ``values[i]`` is block ``b = i - nb_neg``, which covers the fine samples
    ``b*hold ... (b+1)*hold - 1``.  Returns the fine samples ``j = -n_neg ... n_pos - 1``
    (``nb_neg >= ceil(n_neg / hold)`` blocks before 0 must be given).
    """
    full = np.repeat(values, hold)
    start = nb_neg * hold - n_neg
    return full[start : start + n_neg + n_pos]


def blocks(n_neg: int, n_pos: int, hold: int) -> tuple[int, int]:
    """Numbers of hold blocks before and from ``t = 0`` that cover ``-n_neg ... n_pos - 1``."""
    return -(-n_neg // hold), -(-n_pos // hold)


def held(
    fwd: np.random.Generator,
    bwd: np.random.Generator,
    n_neg: int,
    n_pos: int,
    std: float,
    hold: int = 1,
) -> np.ndarray:
    """White Gaussian values, each held for ``hold`` samples (zero-order hold).

    Block ``b`` covers samples ``b*hold ... (b+1)*hold - 1``, so blocks are aligned to
    ``t = 0``; blocks ``b >= 0`` come from ``fwd`` in time order, blocks ``b < 0`` from
    ``bwd`` going back in time.  Returns the samples ``j = -n_neg ... n_pos - 1``.
    """
    nb_neg, nb_pos = blocks(n_neg, n_pos, hold)
    vals = np.concatenate((bwd.standard_normal(nb_neg)[::-1], fwd.standard_normal(nb_pos)))
    return zoh(vals * std, nb_neg, hold, n_neg, n_pos)


def white(fwd: np.random.Generator, bwd: np.random.Generator, n_neg: int, n_pos: int, std: float) -> np.ndarray:
    """White Gaussian samples of standard deviation ``std`` (see :func:`held`, hold 1).

    For a one-sided density ``ND`` at sample rate ``fs`` use ``std = ND * sqrt(fs / 2)``:
    the two-sided PSD of a white sequence is ``std^2 / fs``, which must equal
    ``ND^2 / 2``.  Only when nothing band-limits the record below ``fs / 2`` is that also
    the standard deviation of what is observed.
    """
    return held(fwd, bwd, n_neg, n_pos, std, 1)


def random_walk(
    fwd: np.random.Generator, bwd: np.random.Generator, n_neg: int, n_pos: int, step_std: float
) -> np.ndarray:
    """Gaussian random walk pinned to 0 at ``j = 0`` (rate random walk, IEEE Std 952).

    ``r(j + 1) = r(j) + step_std * n(j)``.  For a coefficient ``K`` (rad/s/sqrt(s)) at step
    ``dt``, ``step_std = K * sqrt(dt)``; its Allan deviation is ``K * sqrt(tau / 3)``.
    """
    pos = np.zeros(n_pos)
    if n_pos > 1:
        pos[1:] = np.cumsum(fwd.standard_normal(n_pos - 1) * step_std)
    neg = np.cumsum(bwd.standard_normal(n_neg) * step_std)[::-1]
    out = np.concatenate((neg, pos))
    if n_pos == 0:  # j = 0 not in the record: the walk still starts from 0 at j = 0
        out = out[:n_neg]
    return out


def ar_process(
    coefficients: Sequence[float],
    driving_std: float,
    init: np.random.Generator,
    fwd: np.random.Generator,
    bwd: np.random.Generator,
    n_neg: int,
    n_pos: int,
) -> np.ndarray:
    """Stationary AR(p) process of seed eq. 14 (eq. 15 for p = 2), samples ``-n_neg ... n_pos-1``.

    The state ``(x(-p), ..., x(-1))`` is drawn from the stationary distribution
    (:func:`ar_stationary_cov`) with ``init``; ``x(0), x(1), ...`` follow by eq. 14 with
    innovations from ``fwd``; ``x(-p-1), x(-p-2), ...`` follow by the same recursion run
    backward (a stationary Gaussian AR process reversed in time has the same coefficients)
    with innovations from ``bwd``.  Exact: no start-up transient.
    """
    a = np.asarray(coefficients, dtype=float)
    p = a.size
    den = np.concatenate(([1.0], -a))
    cov = ar_stationary_cov(a, driving_std)
    chol = np.linalg.cholesky(cov) if driving_std > 0 else np.zeros((p, p))
    # state[i] = x(-1 - i); reversed -> (x(-p), ..., x(-1))
    state = chol @ init.standard_normal(p)
    past = state[::-1]
    w_f = fwd.standard_normal(n_pos) * driving_std
    from scipy import signal

    zi_f = signal.lfiltic([1.0], den, y=state)
    pos = signal.lfilter([1.0], den, w_f, zi=zi_f)[0]
    n_back = max(n_neg - p, 0)
    w_b = bwd.standard_normal(n_back) * driving_std
    zi_b = signal.lfiltic([1.0], den, y=past)
    back = signal.lfilter([1.0], den, w_b, zi=zi_b)[0][::-1]
    neg = np.concatenate((back, past))[len(back) + p - n_neg :]
    return np.concatenate((neg, pos))


def flicker(
    b: float,
    dt: float,
    init: np.random.Generator,
    fwd: np.random.Generator,
    bwd: np.random.Generator,
    n_neg: int,
    n_pos: int,
) -> np.ndarray:
    """Bias instability: flicker noise from a bank of first-order Gauss-Markov processes.

    One process per corner of :data:`FLICKER_CORNERS_HZ`, each of stationary variance
    ``(b^2 / pi) * dln`` (see :func:`flicker_psd`), discretised exactly at step ``dt``:
    ``x(k) = phi x(k-1) + sqrt(1 - phi^2) s n(k)``, ``phi = exp(-2 pi f_c dt)``; started
    from the stationary distribution and run backward for ``j < 0`` (see the module
    docstring).  Its Allan deviation is ``0.664 b`` within 1 % for 0.3 s <= tau <= 1e4 s;
    below 1e-6 Hz the PSD levels off (a real 1/f spectrum cannot extend to DC), above
    10 Hz it falls as 1/f^2, where white noise dominates in any real gyro.

    Draws are time-major (``(n, n_corners)``), so a longer record starts with the same
    values.
    """
    nc = FLICKER_CORNERS_HZ.size
    s = np.sqrt(b**2 / np.pi * _LN_STEP)
    phi = np.exp(-2.0 * np.pi * FLICKER_CORNERS_HZ * dt)
    gain = np.sqrt(1.0 - phi**2) * s
    x0 = init.standard_normal(nc) * s  # x(-1) of every process
    w_f = fwd.standard_normal((n_pos, nc)) * gain
    w_b = bwd.standard_normal((max(n_neg - 1, 0), nc)) * gain
    from models._flicker_kernel import bank  # compiled; bit for bit the per-corner lfilter

    return bank(w_f, w_b, phi, x0, n_neg)


def lowpass2(bandwidth_hz: float, damping: float, fs: float, method: str = "zoh") -> tuple[np.ndarray, np.ndarray]:
    """Second-order low-pass ``wn^2 / (s^2 + 2 zeta wn s + wn^2)`` discretised at ``fs``.

    Returns ``(b, a)`` for ``scipy.signal.lfilter`` (``a[0] = 1``), each of length 3.
    ``method="zoh"`` is exact for an input held constant over each step (``b[0] = 0``);
    ``method="foh"`` is exact for an input linear between samples.  Computed once per
    argument set (a matrix exponential: ~1 ms, once per run otherwise); new arrays each call.
    """
    bd, ad = _lowpass2(float(bandwidth_hz), float(damping), float(fs), method)
    return bd.copy(), ad.copy()


@functools.lru_cache(maxsize=256)
def _lowpass2(bandwidth_hz: float, damping: float, fs: float, method: str) -> tuple[np.ndarray, np.ndarray]:
    wn = 2.0 * np.pi * bandwidth_hz
    num, den = [wn**2], [1.0, 2.0 * damping * wn, wn**2]
    from scipy import signal

    bd, ad, _ = signal.cont2discrete((num, den), 1.0 / fs, method=method)
    bd = np.ravel(bd)
    bd = np.concatenate((np.zeros(3 - bd.size), bd))
    return bd / ad[0], np.asarray(ad, dtype=float) / ad[0]


def ar_at_rate(
    coefficients: Sequence[float], driving_std: float, white_std: float, from_hz: float, to_hz: float
) -> tuple[list[float], float, float]:
    """The same AR(p) intrinsic noise and white floor described at another sample rate.

    Each pole ``p`` of the AR polynomial maps to ``p ** (from_hz / to_hz)`` (the same
    continuous-time pole ``s = ln(p) from_hz``); the driving std is set so the stationary
    variance is unchanged (:func:`ar_stationary_cov`), and the white floor keeps its
    one-sided density ``2 s_f^2 / fs``, so its per-sample std scales by ``sqrt(to/from)``.
    The spectra agree below both Nyquist frequencies.

    Returns
    -------
    (coefficients, driving_std, white_std) at ``to_hz``.
    """
    roots = ar_roots(coefficients).astype(complex)
    new_roots = roots ** (from_hz / to_hz)
    poly = np.real(np.poly(new_roots))  # 1, -a1, -a2, ...
    new_coeffs = [float(-c) for c in poly[1:]]
    var = ar_stationary_cov(coefficients, 1.0)[0, 0] * driving_std**2
    new_unit = ar_stationary_cov(new_coeffs, 1.0)[0, 0]
    return new_coeffs, float(np.sqrt(var / new_unit)), float(white_std * np.sqrt(to_hz / from_hz))
