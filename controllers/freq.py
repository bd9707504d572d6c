"""The frequency-domain toolkit: one implementation of each loop figure, for models and data.

Used by the linear model's report (``controllers.linear_loop.AxisLoop.report``), by
``losim analyze`` (``sim.studies.analyze``), by the identification of non-LTI denoisers
(``sim.studies.identify``) and through them by ``losim compare``.

* :func:`freq_resp` and :func:`freq_resp_batch`: frequency response of a *discrete*
  state-space system, ``H(e^{j w T}) = C (zI - A)^{-1} B + D``; python-control's
  ``frequency_response`` gives the same numbers but is far slower on the prediction grids
  (10^4 frequencies, MIMO);
* :func:`phasors` and :func:`sine_grid`: least-squares phasors of measured multisine
  responses, and the frequency lines that are orthogonal over a record;
* :func:`margins` (a model) and :func:`margins_from_data` (a response on a grid):
  gain and phase margins and their crossover frequencies, both by python-control's
  ``stability_margins`` (the data through ``control.frd``, a cubic-spline interpolation of
  the complex response between the grid points);
* :func:`bandwidth_peak`: the closed-loop bandwidth and resonance peak of a response on a
  grid (a model evaluated on a grid, or measured data);
* :func:`unwrapped_phase_deg`: the loop phase as plotted.

Conventions: frequencies ``f_hz`` in Hz, ``w`` in rad/s; a phasor is the complex amplitude
``c`` of ``Re(c) sin(2 pi f t) + Im(c) cos(2 pi f t)``, i.e. ``x = |c| sin(2 pi f t + arg c)``;
the margins are those of the loop ``L`` in negative feedback (``1 + L = 0``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import control
import numpy as np
import scipy.linalg

__all__ = [
    "freq_resp",
    "freq_resp_batch",
    "phasors",
    "sine_grid",
    "margins",
    "margins_from_data",
    "bandwidth_peak",
    "closed_loop_figures",
    "unwrapped_phase_deg",
    "BANDWIDTH_LEVEL",
]

#: :func:`freq_resp` of a system with more states than this goes through the Schur form of
#: :func:`freq_resp_batch` (the same response to rounding, far cheaper for delay chains).
SCHUR_ABOVE_STATES = 32

#: Level of the closed-loop bandwidth, re unit gain: -3.0103 dB.
BANDWIDTH_LEVEL = 1.0 / math.sqrt(2.0)


# ------------------------------------------------------------------ frequency response


def freq_resp(sys: control.StateSpace, w_rad_s: np.ndarray | Sequence[float], chunk: int = 1024) -> np.ndarray:
    """Complex frequency response of a discrete SISO state-space system.

    Parameters
    ----------
    sys
        Discrete SISO system (``sys.dt`` the sampling period).
    w_rad_s
        Frequencies, rad/s.
    chunk
        Frequencies solved at once (memory ``chunk n^2``).

    Returns
    -------
    numpy.ndarray
        ``H(z) = C (zI - A)^{-1} B + D`` at ``z = exp(j w T)``, complex, one per frequency
        (at least 1-D).  One LU solve per frequency, stacked (the same LAPACK solve as a loop
        over the frequencies, bit for bit).
    """
    z = np.atleast_1d(np.exp(1j * np.asarray(w_rad_s, float) * sys.dt))
    a, b, c, d = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    n = a.shape[0]
    if n == 0:
        return np.full(z.shape, d[0, 0], dtype=complex)
    if n > SCHUR_ABOVE_STATES:
        # a long delay chain (gyro latency): one Schur form, then O(n^2) per frequency
        # instead of an O(n^3) solve each; small systems keep the solve, bit for bit
        w = np.atleast_1d(np.asarray(w_rad_s, float))
        return freq_resp_batch(sys, w / (2 * math.pi))[:, 0, 0]
    eye = np.eye(n)
    out = np.empty(z.shape, complex)
    for i0 in range(0, z.size, chunk):
        zz = z[i0 : i0 + chunk]
        x = np.linalg.solve(zz[:, None, None] * eye - a, np.broadcast_to(b, (zz.size, *b.shape)))
        out[i0 : i0 + chunk] = (c @ x)[:, 0, 0] + d[0, 0]
    return out


def freq_resp_batch(sys: control.StateSpace, f_hz: np.ndarray, chunk: int = 8192) -> np.ndarray:
    """Frequency response ``(nf, ny, nu)`` of a discrete MIMO state-space system.

    Parameters
    ----------
    sys
        Discrete system (``sys.dt`` the sampling period).
    f_hz
        Frequencies, Hz.
    chunk
        Frequencies evaluated at once.

    Returns
    -------
    numpy.ndarray
        ``H(z) = C (zI - A)^{-1} B + D`` at ``z = exp(j 2 pi f T)``, shape ``(nf, ny, nu)``.
        Complex Schur form ``A = Q T Q^H`` (backward stable, defective ``A`` included: delay
        chains, cancelled integrators), then ``(zI - T) x = Q^H B`` by back substitution,
        vectorised over the frequencies.
    """
    a, b, c, d = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    f = np.asarray(f_hz, float)
    z = np.exp(2j * math.pi * f * sys.dt)
    n = a.shape[0]
    out = np.empty((f.size, c.shape[0], b.shape[1]), complex)
    if n == 0:
        out[:] = d
        return out
    tt, q = scipy.linalg.schur(a, output="complex")
    qb = q.conj().T @ b
    cq = c @ q
    diag = np.diag(tt)
    for i0 in range(0, f.size, chunk):
        zz = z[i0 : i0 + chunk]
        x = np.empty((zz.size, n, b.shape[1]), complex)
        for i in range(n - 1, -1, -1):
            rhs = qb[i][None, :] + np.einsum("j,fjk->fk", tt[i, i + 1 :], x[:, i + 1 :, :])
            x[:, i, :] = rhs / (zz - diag[i])[:, None]
        out[i0 : i0 + chunk] = np.einsum("ij,fjk->fik", cq, x) + d
    return out


# ------------------------------------------------------------------------ measured data


def phasors(x: np.ndarray, t: np.ndarray, freqs: np.ndarray | Sequence[float], trend: bool = True) -> np.ndarray:
    """Least-squares phasors of a measured multisine response.

    Fits ``x(t) = sum_i [s_i sin(2 pi f_i t) + c_i cos(2 pi f_i t)] + a + b (t - mean t)``
    (the linear trend only with ``trend``) by linear least squares and returns
    ``s_i + j c_i``, the complex amplitude of ``sin`` (see the module conventions).  With
    the lines on whole periods of the record (:func:`sine_grid`) the fit is the DFT at those
    lines.

    Parameters
    ----------
    x
        Samples, shape ``(n,)`` or ``(n, runs)`` (one fit per column).
    t
        Sample times, s, shape ``(n,)``.
    freqs
        Frequencies of the lines, Hz.
    trend
        Also fit a linear trend (a drifting integrator, a slow bias).

    Returns
    -------
    numpy.ndarray
        Complex phasors, shape ``(len(freqs),)`` or ``(len(freqs), runs)``.
    """
    t = np.asarray(t, float)
    f = np.asarray(freqs, float).ravel()
    cols = [fn(2 * np.pi * fi * t) for fi in f for fn in (np.sin, np.cos)] + [np.ones_like(t)]
    if trend:
        cols.append(t - t.mean())
    c = np.linalg.lstsq(np.column_stack(cols), np.asarray(x, float), rcond=None)[0]
    return c[0 : 2 * f.size : 2] + 1j * c[1 : 2 * f.size : 2]


def sine_grid(f_lo: float, f_hi: float, n: int, df: float) -> np.ndarray:
    """``n`` log-spaced frequencies from ``f_lo`` to ``f_hi`` rounded to multiples of ``df``.

    With ``df = 1 / record`` every line has a whole number of periods in the record, so the
    sines are orthogonal over it.  Duplicates after rounding and zero are dropped, so fewer
    than ``n`` may come back.

    Returns
    -------
    numpy.ndarray
        Distinct positive frequencies, Hz, ascending.
    """
    f = np.unique(np.round(np.geomspace(f_lo, f_hi, n) / df) * df)
    return f[f > 0]


# ------------------------------------------------------------------------------ margins


def _figures(sysdata) -> dict[str, float]:
    """python-control's ``stability_margins`` of ``sysdata`` as the loop figures."""
    with warnings.catch_warnings():
        # 'best' warns when it falls back from the polynomial method to its own frd grid
        warnings.simplefilter("ignore")
        gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(sysdata)
    gm = float(gm)
    return {
        "crossover_hz": float(wgc) / (2 * math.pi),
        "phase_margin_deg": float(pm),
        "gain_margin_db": 20 * math.log10(gm) if math.isfinite(gm) and gm > 0 else math.inf,
        "phase_crossover_hz": float(wpc) / (2 * math.pi),
    }


def margins(loop: control.LTI) -> dict[str, float]:
    """Gain and phase margins of a loop transfer function (a model).

    python-control's ``stability_margins`` (the polynomial method; its frd fallback when
    that is ill-conditioned, as ``control.margin`` does).  Where ``|L|`` crosses 1 more than
    once, the crossing of the smallest ``|phase margin|``; of several phase crossovers,
    the one with the gain margin nearest 0 dB.

    Parameters
    ----------
    loop
        SISO loop transfer ``L`` (continuous or discrete), broken so that the closed loop is
        ``L / (1 + L)``.

    Returns
    -------
    dict
        ``crossover_hz`` (gain crossover, ``|L| = 1``; NaN without one),
        ``phase_margin_deg`` (``180 + arg L`` there, wrapped to [-180, 180); inf without a
        gain crossover), ``gain_margin_db`` (``-20 log10 |L|`` where ``L`` crosses the
        negative real axis; inf without one) and ``phase_crossover_hz`` (that frequency).
    """
    return _figures(loop)


def margins_from_data(f_hz: np.ndarray, loop_h: np.ndarray) -> dict[str, float]:
    """Gain and phase margins of a loop transfer known on a frequency grid (measured data).

    The data become ``control.frd(loop_h, 2 pi f_hz, smooth=True)`` (a cubic spline through
    the real and imaginary parts between the grid points) and go through the same
    ``stability_margins`` as a model (:func:`margins`): crossings are found by root finding
    on the spline, only inside the grid.

    Parameters
    ----------
    f_hz
        Distinct frequencies, Hz (any order; sorted here).
    loop_h
        Complex loop transfer ``L`` at ``f_hz``.

    Returns
    -------
    dict
        As :func:`margins`.
    """
    f = np.asarray(f_hz, float)
    h = np.asarray(loop_h, complex)
    order = np.argsort(f)
    return _figures(control.frd(h[order], 2 * np.pi * f[order], smooth=True))


# ------------------------------------------------------------------ bandwidth and peak


def bandwidth_peak(f_hz: np.ndarray, cl_h: np.ndarray) -> dict[str, float]:
    """Closed-loop bandwidth and resonance peak of a command-to-rate response on a grid.

    An ideal rate loop tracks with unit gain, so both are read re 1 (not re the DC gain,
    which a cable spring's zero at DC takes to 0): the resonance peak is ``max |T|`` over
    the grid, the bandwidth the first frequency above that peak where ``|T|`` falls below
    ``1/sqrt(2)`` (-3.0103 dB), interpolated linearly in (log f, dB) between the two grid
    points around the fall.  If the peak itself lies below the level, the bandwidth is the
    peak's frequency; if ``|T|`` never falls below it on the grid, NaN.

    Parameters
    ----------
    f_hz
        Ascending frequencies, Hz (a model evaluated on a grid, or measured lines).
    cl_h
        Complex (or magnitude) closed-loop response ``T`` at ``f_hz``.

    Returns
    -------
    dict
        ``bandwidth_hz`` and ``resonance_peak_db``.
    """
    f = np.asarray(f_hz, float)
    mag = np.abs(np.asarray(cl_h))
    i_pk = int(np.argmax(mag))
    out = {"bandwidth_hz": math.nan, "resonance_peak_db": float(20 * np.log10(mag[i_pk]))}
    below = np.nonzero(mag[i_pk:] < BANDWIDTH_LEVEL)[0]
    if below.size:
        j = i_pk + int(below[0])
        if j == i_pk:
            out["bandwidth_hz"] = float(f[j])
        else:
            lvl = 20 * math.log10(BANDWIDTH_LEVEL)
            with np.errstate(divide="ignore"):
                m0, m1 = 20 * np.log10(mag[j - 1 : j + 1])
            s = (m0 - lvl) / (m0 - m1) if math.isfinite(m1) else 0.0
            l0, l1 = math.log10(f[j - 1]), math.log10(f[j])
            out["bandwidth_hz"] = float(10 ** (l0 + s * (l1 - l0)))
    return out


def closed_loop_figures(bp: dict[str, float], mg: dict[str, float], unstable: bool = False) -> dict[str, float]:
    """The closed-loop bandwidth and resonance peak (``bp``, :func:`bandwidth_peak`) as
    reported beside the margins ``mg`` (:func:`margins`): NaN both when the loop has no gain
    crossover (``|L| = 1`` nowhere: the loop never closes, and ``|T|`` is then the forward
    path's, not a closed loop's: a denoiser that cuts the feedback showed a 38.8 Hz
    "bandwidth" beside a null phase margin) or is ``unstable`` (it has no steady-state
    response); otherwise ``bp`` as it is."""
    if unstable or not math.isfinite(mg.get("crossover_hz", math.nan)):
        return {**bp, "bandwidth_hz": math.nan, "resonance_peak_db": math.nan}
    return bp


def unwrapped_phase_deg(h: np.ndarray) -> np.ndarray:
    """Phase of a response along a grid, deg: unwrapped, then shifted by a multiple of 360
    so that the first point lies in (-270, 90] (a loop with a PI starts near -90)."""
    ph = np.degrees(np.unwrap(np.angle(np.asarray(h, complex))))
    return ph - 360.0 * np.round((ph[0] + 90.0) / 360.0)
