"""The IEEE Std 952 terms of an Allan curve: the non-negative chi^2-weighted fit, with confidence.

Holds :data:`TERMS`, :data:`SLOPES`, :class:`TermEstimate`, :class:`AllanFit`,
:func:`fit_allan` and :func:`model_psd`.  The curve itself (estimator, pooling, EDF,
chi^2 interval) is :mod:`models.characterisation.allan_deviation`.

The Allan variance of a gyro rate record is modelled (IEEE Std 952-1997, Annex C) as a sum
of independent terms, each a power of ``tau``::

    AVAR(tau) = 3 Q^2 / tau^2          quantisation (angle quantum Q)
              + N^2 / tau              angle random walk, N = ND / sqrt(2)
              + (2 ln 2 / pi) B^2      bias instability (flicker floor 0.664 B)
              + K^2 tau / 3            rate random walk
              + R^2 tau^2 / 2          rate ramp

i.e. ``AVAR = sum_k c_k tau^s_k`` with ``s = (-2, -1, 0, 1, 2)`` and every ``c_k >= 0``.
Conventions as in docs/conventions.md §2: ND is the one-sided density of the white rate
noise, so its Allan deviation is ``ND / sqrt(2 tau)`` and ``ARW = 60 ND / sqrt(2)``
deg/sqrt(h); B is the IEEE bias instability, whose flicker floor of the Allan deviation is
``0.664 B`` (``sqrt(2 ln 2 / pi) = 0.6643``).

Estimator: the overlapping Allan deviation, see :mod:`models.characterisation.allan_deviation`.

Fit: the coefficients ``c_k`` minimise the chi^2-weighted squares
``sum_i (edf_i / 2) (AVAR_i - model_i)^2 / model_i^2`` under ``c_k >= 0``
(:func:`scipy.optimize.nnls`), iterated: the estimated Allan variance of ``edf``
equivalent degrees of freedom is ``model * chi^2_edf / edf``, of variance
``2 model^2 / edf``, so the weights come from the model (not from the noisy estimate,
which would bias the fit low); the EDF of each tau comes from Greenhall's algorithm
(:func:`allantools.edf_greenhall`) for the noise type that dominates the model there.
Each term is to be fitted on its own slope: quantisation (ADEV slope -1) and rate ramp (+1)
appear only at the two ends of the curve, and a Q or R that is not the largest term at
two fitted taus at least (a slope needs two points) only stands in for N or K over a short
range of tau (a pure white record was seen to put 40 % of the variance at the shortest
fitted tau into Q); such a term is dropped and the rest refitted.  B is kept even where it
is never the largest term: at the bottom of a real curve white noise and rate random walk
are often each larger.

Confidence: an Allan variance estimate lies in ``[model edf / chi^2_{0.975}, model edf /
chi^2_{0.025}]`` with 95 % probability.  A term's interval is built from that interval at
one tau: first attributed entirely to the term, the other terms held at their fitted
values, at the fitted tau where this is narrowest among those where the term carries at
least half of the model (or, if it never does, at the tau of its largest share); then
widened, in quadrature, by the other terms' own half-widths scaled to that tau (their
contributions there are uncertain too).  One tau, not the pooled
least-squares covariance, because neighbouring taus of the overlapping estimator are
strongly correlated, which makes a covariance that assumes independence too optimistic.
For a term the fit finds zero, the interval is ``[0, tightest such bound]``.

Units: whatever the record is in (deg/s here); tau in s.

References
----------
IEEE Std 952-1997, Annex C (Allan variance method).
C. A. Greenhall, W. J. Riley, "Uncertainty of stability variances based on finite
differences", 35th PTTI (2003); allantools.ci.
W. J. Riley, "Handbook of Frequency Stability Analysis", NIST SP 1065 (2008), 5.3.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from models.characterisation.allan_deviation import AllanCurve, chi2_interval, edf

__all__ = [
    "TERMS",
    "SLOPES",
    "TermEstimate",
    "AllanFit",
    "fit_allan",
    "model_psd",
]

#: Names of the IEEE Std 952 terms, in the order of :data:`SLOPES`.
TERMS: tuple[str, ...] = ("quantization", "angle_random_walk", "bias_instability", "rate_random_walk", "rate_ramp")
#: Exponent of tau of each term in the Allan VARIANCE.
SLOPES: tuple[int, ...] = (-2, -1, 0, 1, 2)
#: Frequency-noise exponent alpha (S_y ~ f^alpha) of each term, for the EDF.  Rate ramp
#: (alpha = -3) is outside Greenhall's range for the Allan variance (alpha > -3): -2 is used.
_ALPHA: tuple[int, ...] = (2, 0, -1, -2, -2)
#: c_k = _COEF[k] * value_k^2 (see the module docstring).
_COEF: tuple[float, ...] = (3.0, 1.0, 2.0 * math.log(2.0) / math.pi, 1.0 / 3.0, 0.5)


# ------------------------------------------------------------------------------- fit


@dataclass(frozen=True)
class TermEstimate:
    """One IEEE Std 952 term with its 95 % interval, in the record's unit (e.g. deg/s).

    Attributes
    ----------
    name
        One of :data:`TERMS`.
    value
        ``Q`` (unit*s), ``N`` (unit*sqrt(s), two-sided; ND = sqrt(2) N), ``B`` (unit),
        ``K`` (unit/sqrt(s)) or ``R`` (unit/s).
    low, high
        95 % interval (see the module docstring); ``low = 0`` for an undetected term.
    tau_s
        The tau the interval was read at.
    detected
        The fit gave the term a positive coefficient.
    """

    name: str
    value: float
    low: float
    high: float
    tau_s: float
    detected: bool


@dataclass(frozen=True)
class AllanFit:
    """Result of :func:`fit_allan`.

    Attributes
    ----------
    coefficients
        ``c_k`` of ``AVAR = sum_k c_k tau^s_k`` (order of :data:`TERMS`).
    terms
        Name -> :class:`TermEstimate`.
    curve
        The Allan curve that was fitted.
    fit_mask
        Which taus of ``curve`` entered the fit.
    edf
        EDF of each tau of ``curve``, for the record length(s) of ``curve`` and the fitted
        model's dominant noise.
    iterations
        Reweighting iterations used (last fit).
    dropped
        Edge terms (Q, R) removed because they were the largest term at fewer than two taus.
    """

    coefficients: np.ndarray
    terms: dict[str, TermEstimate]
    curve: AllanCurve
    fit_mask: np.ndarray
    edf: np.ndarray
    iterations: int
    dropped: tuple[str, ...] = ()

    def model_avar(self, tau: np.ndarray | float, terms: Sequence[str] = TERMS) -> np.ndarray:
        """Allan variance of the fitted model (only ``terms``) at ``tau``."""
        tau = np.asarray(tau, dtype=float)
        out = np.zeros_like(tau)
        for k, name in enumerate(TERMS):
            if name in terms:
                out = out + self.coefficients[k] * tau ** SLOPES[k]
        return out

    def model_adev(self, tau: np.ndarray | float, terms: Sequence[str] = TERMS) -> np.ndarray:
        """Allan deviation of the fitted model (only ``terms``) at ``tau``."""
        return np.sqrt(self.model_avar(tau, terms))

    def model_edf(self, m: np.ndarray, lengths: Sequence[int], terms: Sequence[str] = TERMS) -> np.ndarray:
        """EDF at factors ``m`` of records of ``lengths`` samples, for this model's noise."""
        return _model_edf(self.coefficients, np.asarray(m), self.curve.sample_hz, lengths, terms)

    def band(
        self,
        m: np.ndarray | None = None,
        lengths: Sequence[int] | None = None,
        conf: float = 0.95,
        terms: Sequence[str] = TERMS,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Interval of the Allan DEVIATION an estimate from such records falls in.

        ``chi2_interval(model, edf)`` at factors ``m`` (default: the curve's) for records
        of ``lengths`` samples (default: the fitted records), returned as deviations.
        """
        m = self.curve.m if m is None else np.asarray(m)
        lengths = self.curve.lengths if lengths is None else lengths
        dof = self.model_edf(m, lengths, terms)
        lo, hi = chi2_interval(self.model_avar(m / self.curve.sample_hz, terms), dof, conf)
        return np.sqrt(lo), np.sqrt(hi)

    # Convenience figures in gyro units (the record in deg/s).
    @property
    def noise_density(self) -> float:
        """One-sided white-noise density ND = sqrt(2) N, unit/sqrt(Hz)."""
        return math.sqrt(2.0) * self.terms["angle_random_walk"].value

    @property
    def bias_instability(self) -> float:
        """Bias instability B (IEEE), unit; the flicker floor is 0.664 B."""
        return self.terms["bias_instability"].value

    @property
    def allan_minimum(self) -> tuple[float, float]:
        """``(tau_s, adev)`` of the lowest point of the estimated curve."""
        i = int(np.argmin(self.curve.adev))
        return float(self.curve.taus_s[i]), float(self.curve.adev[i])


def _design(tau: np.ndarray) -> np.ndarray:
    return np.column_stack([tau**s for s in SLOPES])


def _dominant_alpha(c: np.ndarray, tau: np.ndarray, terms: Sequence[str] = TERMS) -> np.ndarray:
    use = np.array([name in terms for name in TERMS], dtype=float)
    parts = _design(np.asarray(tau, dtype=float)) * (c * use)
    k = np.argmax(parts, axis=1)
    alpha = np.array(_ALPHA)[k]
    alpha[parts.max(axis=1) <= 0] = 0
    return alpha


def _model_edf(
    c: np.ndarray, m: np.ndarray, sample_hz: float, lengths: Sequence[int], terms: Sequence[str] = TERMS
) -> np.ndarray:
    alpha = _dominant_alpha(c, np.asarray(m, dtype=float) / sample_hz, terms)
    return np.array([sum(edf(int(a), int(mm), n) for n in lengths) for a, mm in zip(alpha, m, strict=True)])


def _weighted_nnls(a: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    aw = a * w[:, None]
    scale = np.linalg.norm(aw, axis=0)
    scale[scale == 0] = 1.0
    sol, _ = optimize.nnls(aw / scale, y * w)
    return sol / scale


def fit_allan(
    curve: AllanCurve,
    *,
    min_m: int = 10,
    terms: Sequence[str] = TERMS,
    max_iter: int = 30,
    conf: float = 0.95,
) -> AllanFit:
    """Fit the IEEE Std 952 terms to an Allan curve (chi^2-weighted, non-negative).

    Parameters
    ----------
    curve
        From :func:`allan_curve`.
    min_m
        Smallest averaging factor that enters the fit.  The first taus are left out because
        a sensor's anti-alias or decimation filter bends the curve there (white noise
        averaged over fewer than ~10 samples of a filtered record sits below
        ``ND / sqrt(2 tau)``); the ADIS16405 logs, whose PSD falls above ~10 Hz, show it.
    terms
        Terms allowed in the model (default all five).
    max_iter
        Reweighting iterations (the weights depend on the model).
    conf
        Confidence level of the term intervals.

    Returns
    -------
    AllanFit
    """
    unknown = set(terms) - set(TERMS)
    if unknown:
        raise ValueError(f"unknown Allan terms {sorted(unknown)}; known: {', '.join(TERMS)}")
    mask = curve.m >= min_m
    if mask.sum() < 3:
        raise ValueError(f"only {int(mask.sum())} averaging times with m >= {min_m}: record too short for an Allan fit")
    tau = curve.taus_s[mask]
    y = curve.avar[mask]
    m = curve.m[mask]
    use = np.array([name in terms for name in TERMS])
    dropped: list[str] = []
    while True:
        c, it = _irls(tau, y, m, use, curve, max_iter)
        # Q and R show only at the ends of the curve; a Q or R that is not the largest term
        # at two fitted taus at least (a slope) is a collinear stand-in for N or K: drop it.
        largest = np.argmax(_design(tau) * c, axis=1)
        edge = [k for k in (0, 4) if c[k] > 0 and np.count_nonzero(largest == k) < 2]
        if not edge:
            break
        k = min(edge, key=lambda j: float(np.max(_design(tau)[:, j] * c[j] / (_design(tau) @ c))))
        use[k] = False
        dropped.append(TERMS[k])
    all_edf = _model_edf(c, curve.m, curve.sample_hz, curve.lengths)
    return AllanFit(
        coefficients=c,
        terms=_term_intervals(c, tau, all_edf[mask], conf, terms),
        curve=curve,
        fit_mask=mask,
        edf=all_edf,
        iterations=it,
        dropped=tuple(dropped),
    )


def _irls(
    tau: np.ndarray, y: np.ndarray, m: np.ndarray, use: np.ndarray, curve: AllanCurve, max_iter: int
) -> tuple[np.ndarray, int]:
    """Chi^2-weighted NNLS of the terms ``use``, reweighted from the model until it settles."""
    a = _design(tau)[:, use]
    # Start: white-noise EDF, weights from the estimate itself.
    dof = np.array([sum(edf(0, int(mm), n) for n in curve.lengths) for mm in m])
    w = np.sqrt(dof / 2.0) / y
    c_use = _weighted_nnls(a, y, w)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported
        c = np.zeros(len(TERMS))
        c[use] = c_use
        model = a @ c_use
        dof = _model_edf(c, m, curve.sample_hz, curve.lengths)
        w = np.sqrt(dof / 2.0) / np.maximum(model, 1e-300)
        c_new = _weighted_nnls(a, y, w)
        done = np.allclose(c_new, c_use, rtol=1e-6, atol=1e-12 * max(float(np.max(c_new)), 1e-300))
        c_use = c_new
        if done:
            break
    c = np.zeros(len(TERMS))
    c[use] = c_use
    return c, it


def _term_intervals(
    c: np.ndarray, tau: np.ndarray, dof: np.ndarray, conf: float, terms: Sequence[str]
) -> dict[str, TermEstimate]:
    a = _design(tau)
    parts = a * c
    model = parts.sum(axis=1)
    lo, hi = chi2_interval(model, dof, conf)
    idx = [k for k, name in enumerate(TERMS) if name in terms]
    # Step 1: each term's own interval at one tau, the other terms held at their values.
    at, h_lo, h_hi = {}, {}, {}
    for k in idx:
        tk = tau ** SLOPES[k]
        if c[k] > 0:
            w_lo = (model - lo) / tk
            w_hi = (hi - model) / tk
            share = parts[:, k] / model
            where = share >= 0.5 if np.any(share >= 0.5) else share == share.max()
            i = int(np.flatnonzero(where)[np.argmin((w_lo + w_hi)[where])])
        else:
            w_lo = np.zeros_like(tau)
            w_hi = (hi - model) / tk
            i = int(np.argmin(w_hi))
        at[k], h_lo[k], h_hi[k] = i, float(w_lo[i]), float(w_hi[i])
    # Step 2: the other terms are not exact: add, in quadrature, the uncertainty of their
    # contribution at the same tau (first-order propagation).
    out: dict[str, TermEstimate] = {}
    for k in idx:
        i = at[k]
        others = sum((max(h_lo[j], h_hi[j]) * tau[i] ** (SLOPES[j] - SLOPES[k])) ** 2 for j in idx if j != k)
        c_lo = max(c[k] - math.sqrt(h_lo[k] ** 2 + others), 0.0) if c[k] > 0 else 0.0
        c_hi = c[k] + math.sqrt(h_hi[k] ** 2 + others)
        out[TERMS[k]] = TermEstimate(
            name=TERMS[k],
            value=math.sqrt(c[k] / _COEF[k]),
            low=math.sqrt(c_lo / _COEF[k]),
            high=math.sqrt(c_hi / _COEF[k]),
            tau_s=float(tau[i]),
            detected=bool(c[k] > 0),
        )
    return out


# ------------------------------------------------------------------------------- PSD


def model_psd(fit: AllanFit, f: np.ndarray, terms: Sequence[str] = TERMS) -> np.ndarray:
    """One-sided rate PSD of the fitted terms at ``f`` (Hz), (unit)^2/Hz.

    IEEE Std 952, Annex C, Table C.1 gives the two-sided PSDs; doubled here:
    quantisation ``2 (2 pi f)^2 Q^2 / fs``, white ``2 N^2 = ND^2``, flicker
    ``B^2 / (pi f)``, rate random walk ``2 K^2 / (2 pi f)^2``, rate ramp
    ``2 R^2 / (2 pi f)^3``.
    """
    f = np.asarray(f, dtype=float)
    v = {name: fit.terms[name].value if name in fit.terms else 0.0 for name in TERMS}
    w = 2.0 * np.pi * f
    parts = {
        "quantization": 2.0 * w**2 * v["quantization"] ** 2 / fit.curve.sample_hz,
        "angle_random_walk": 2.0 * v["angle_random_walk"] ** 2 * np.ones_like(f),
        "bias_instability": v["bias_instability"] ** 2 / (np.pi * f),
        "rate_random_walk": 2.0 * v["rate_random_walk"] ** 2 / w**2,
        "rate_ramp": 2.0 * v["rate_ramp"] ** 2 / w**3,
    }
    return sum(parts[name] for name in terms)
