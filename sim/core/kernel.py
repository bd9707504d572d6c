"""The compiled per-tick work of the loop: gyro -> denoiser -> PI -> amplifier.

One call of :func:`tick` does, for every run ``r`` and axis ``a`` of the batch (arrays of
shape ``(n_runs, n_axes)``), in this fixed order (docs/conventions.md §6; the linear model in
``controllers.linear_loop`` states the same semantics):

1. sample the gyro: ``w = M @ sensordata[gyro]`` (scale factor and misalignment; the
   sensor data are current at ``t_k``, latency applied by MuJoCo's sensor delay), the
   bandwidth biquad at the control rate, plus the precomputed additive gyro error
   ``gerr[k]``, then quantisation and range saturation;
2. denoise: a discrete state-space filter per axis (``none`` is ``D = 1``) with inputs
   ``[gyro, previous amplifier output]``;
3. the PI with clamping anti-windup (``controllers.pi``), saturated at ``u_max``;
4. write the amplifier command and the base-servo commands into ``ctrl``, held until the
   next tick (ZOH);
5. record, and flag a run whose numbers are not finite or whose rate exceeds the limit.

Non-LTI denoisers run between :func:`sense` (step 1) and :func:`actuate` (steps 3-5).

Parameter rows of ``P`` (per axis), state columns of ``S`` and record columns are named by
the ``P_*``, ``S_*`` and ``R_*`` constants below.
"""

from __future__ import annotations

import math

import numba as nb

# parameter rows, P[axis, row]
P_EGAIN, P_KP, P_KIT, P_UMAX, P_OUT, P_M0, P_M1, P_M2 = range(8)
P_B0, P_B1, P_B2, P_A1, P_A2, P_LP, P_Q, P_RANGE, P_AW, P_RATE_LIMIT = range(8, 18)
NP = 18
# state columns, S[run, axis, col]
S_LP1, S_LP2, S_INT, S_U = range(4)
S_DEN = 4
# index vector iv: [gyro offset, payload quat offset, n base joints, motor ctrl (2),
# base servo ctrl (n base), ..., true-rate offset at IV_TRUE]
IV_TRUE = 11
# record columns
R_TRUE, R_RAW, R_FILT, R_OUT = 0, 2, 4, 6  # each two axes
R_QUAT = 8  # payload quaternion (4)
NREC_BASE = 12

__all__ = ["tick", "sense", "actuate", "compiled", "NP", "NREC_BASE"]


def compiled(fn, *example_args):
    """The compiled entry point of a kernel for these argument types.

    Calling a numba dispatcher re-derives the type of every argument at every call
    (~0.6 us for the 17 arrays of :func:`tick`); the entry point of the matching overload
    does only the unboxing.  Compiles (or loads from the cache) on first use.
    """
    sig = tuple(nb.typeof(a) for a in example_args)
    if sig not in fn.overloads:
        fn.compile(sig)
    return fn.overloads[sig].entry_point


@nb.njit(cache=True, inline="always")
def _sense_one(r, k, sens, P, S, gerr, iv, ybuf):
    g0 = iv[0]
    ok = True
    for a in range(2):
        w = P[a, P_M0] * sens[r, g0] + P[a, P_M1] * sens[r, g0 + 1] + P[a, P_M2] * sens[r, g0 + 2]
        if P[a, P_LP] > 0.0:  # DF2T biquad
            y = P[a, P_B0] * w + S[r, a, S_LP1]
            S[r, a, S_LP1] = P[a, P_B1] * w - P[a, P_A1] * y + S[r, a, S_LP2]
            S[r, a, S_LP2] = P[a, P_B2] * w - P[a, P_A2] * y
            w = y
        y = w + gerr[k, r, a]
        if not math.isfinite(y):  # before quantising: floor(NaN) is undefined in numba
            ok = False
            ybuf[r, a] = y
            continue
        q = P[a, P_Q]
        if q > 0.0:
            y = q * math.floor(y / q + 0.5)
        rng = P[a, P_RANGE]
        if y > rng:
            y = rng
        elif y < -rng:
            y = -rng
        if not math.isfinite(y):
            ok = False
        ybuf[r, a] = y
    return ok


@nb.njit(cache=True, inline="always")
def _act_one(r, k, sens, ctrl, P, S, cmd, base, yraw, yf, iv, rec, status):
    g0 = iv[IV_TRUE]
    q0 = iv[1]
    nb_ = iv[2]
    if status[r] >= 0:
        for a in range(2):
            ctrl[r, iv[3 + a]] = 0.0
        return
    bad = False
    for a in range(2):
        e = P[a, P_EGAIN] * (cmd[k, a] - yf[r, a])
        x = S[r, a, S_INT] + P[a, P_KIT] * e
        u = P[a, P_KP] * e + x
        um = P[a, P_UMAX]
        if u > um:
            u = um
        elif u < -um:
            u = -um
        if P[a, P_AW] > 0.0:
            lo = -um - P[a, P_KP] * e
            hi = um - P[a, P_KP] * e
            if x > hi:
                x = hi
            elif x < lo:
                x = lo
        S[r, a, S_INT] = x
        out = P[a, P_OUT] * u
        S[r, a, S_U] = out
        ctrl[r, iv[3 + a]] = out
        wt = sens[r, g0 + 2 - a]  # true payload z (azimuth / cross-el), payload y (elevation)
        rec[k, r, R_TRUE + a] = wt
        rec[k, r, R_RAW + a] = yraw[r, a]
        rec[k, r, R_FILT + a] = yf[r, a]
        rec[k, r, R_OUT + a] = out
        if not (math.isfinite(wt) and math.isfinite(yf[r, a])) or abs(wt) > P[a, P_RATE_LIMIT]:
            bad = True
    for j in range(4):
        rec[k, r, R_QUAT + j] = sens[r, q0 + j]
    for j in range(nb_):
        ctrl[r, iv[5 + j]] = base[k, r, j]
    # optional full record: the whole sensordata row after the base columns
    nfull = rec.shape[2] - NREC_BASE
    for j in range(nfull):
        rec[k, r, NREC_BASE + j] = sens[r, j]
    if bad:
        status[r] = k
        for a in range(2):
            ctrl[r, iv[3 + a]] = 0.0


@nb.njit(cache=True)
def sense(k, sens, P, S, gerr, iv, ybuf, status):
    """Step 1 for all runs: gyro samples into ``ybuf`` (n_runs, 2); flags non-finite."""
    for r in range(sens.shape[0]):
        if status[r] < 0:
            if not _sense_one(r, k, sens, P, S, gerr, iv, ybuf):
                status[r] = k


@nb.njit(cache=True)
def actuate(k, sens, ctrl, P, S, cmd, base, yraw, yf, iv, rec, status):
    """Steps 3-5 for all runs, from the denoised feedback ``yf`` (n_runs, 2)."""
    for r in range(sens.shape[0]):
        _act_one(r, k, sens, ctrl, P, S, cmd, base, yraw, yf, iv, rec, status)


@nb.njit(cache=True)
def tick(k, sens, ctrl, P, S, gerr, cmd, base, DA, DB, DC, DD, iv, ybuf, fbuf, rec, status):
    """One control tick for all runs with an LTI denoiser (state-space per axis).

    The denoiser of axis ``a``: ``y = DC[a] x + DD[a] [g, u_prev]``,
    ``x <- DA[a] x + DB[a] [g, u_prev]`` (state in ``S[r, a, S_DEN:]``).
    """
    nd = DA.shape[1]
    for r in range(sens.shape[0]):
        if status[r] < 0:
            if not _sense_one(r, k, sens, P, S, gerr, iv, ybuf):
                status[r] = k
        for a in range(2):
            g = ybuf[r, a]
            up = S[r, a, S_U]
            y = DD[a, 0] * g + DD[a, 1] * up
            for i in range(nd):
                y += DC[a, i] * S[r, a, S_DEN + i]
            if nd > 0:
                for i in range(nd):
                    acc = DB[a, i, 0] * g + DB[a, i, 1] * up
                    for j in range(nd):
                        acc += DA[a, i, j] * S[r, a, S_DEN + j]
                    S[r, a, S_DEN + nd + i] = acc
                for i in range(nd):
                    S[r, a, S_DEN + i] = S[r, a, S_DEN + nd + i]
            fbuf[r, a] = y
        _act_one(r, k, sens, ctrl, P, S, cmd, base, ybuf, fbuf, iv, rec, status)
