"""Overlapping Allan deviation of a rate record: the estimator, pooling, its EDF and interval.

Holds :class:`AllanCurve`, :func:`allan_curve` (one record or several pooled),
:func:`pool_curves`, :func:`edf` (Greenhall's equivalent degrees of freedom) and
:func:`chi2_interval`.  The IEEE Std 952 terms fitted to such a curve are in
:mod:`models.characterisation.allan_fit`.

Estimator: the overlapping Allan deviation of :func:`allantools.oadev` on the rate record
(``data_type="freq"``, the trap of docs/conventions.md §2).  Several records (rest segments of one
recording) are pooled by weighting each segment's Allan variance with its number of terms.

Uncertainty: an Allan variance estimate of ``edf`` equivalent degrees of freedom is
``model * chi^2_edf / edf``; the EDF of each tau comes from Greenhall's algorithm
(:func:`allantools.edf_greenhall`) for the noise type that dominates there.

Units: whatever the record is in (deg/s here); tau in s.

References
----------
C. A. Greenhall, W. J. Riley, "Uncertainty of stability variances based on finite
differences", 35th PTTI (2003); allantools.ci.
W. J. Riley, "Handbook of Frequency Stability Analysis", NIST SP 1065 (2008), 5.3.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import allantools
import numpy as np
from scipy import stats

__all__ = [
    "AllanCurve",
    "allan_curve",
    "pool_curves",
    "edf",
    "chi2_interval",
]


# ------------------------------------------------------------------------- estimator


@dataclass(frozen=True)
class AllanCurve:
    """Overlapping Allan deviation of one record or of several pooled records.

    Attributes
    ----------
    taus_s
        Averaging times, s (``m / sample_hz``).
    m
        Averaging factors (samples per tau).
    adev
        Overlapping Allan deviation, record unit.
    n_terms
        Number of terms averaged at each tau (summed over the pooled records).
    sample_hz
        Sample rate of the record(s), Hz.
    lengths
        Number of samples of each pooled record (one entry for a single record).
    """

    taus_s: np.ndarray
    m: np.ndarray
    adev: np.ndarray
    n_terms: np.ndarray
    sample_hz: float
    lengths: tuple[int, ...]

    @property
    def avar(self) -> np.ndarray:
        """Allan variance, (record unit)^2."""
        return self.adev**2


def _m_grid(n: int, points_per_decade: float, max_fraction: float) -> np.ndarray:
    m_max = max(1, int(n * max_fraction))
    k = np.arange(0, math.floor(math.log10(m_max) * points_per_decade) + 1)
    return np.unique(np.round(10.0 ** (k / points_per_decade)).astype(np.int64))


def allan_curve(
    records: np.ndarray | Sequence[np.ndarray],
    sample_hz: float,
    *,
    points_per_decade: float = 8.0,
    max_fraction: float = 0.25,
) -> AllanCurve:
    """Overlapping Allan deviation of a rate record (or pooled records), by allantools.

    Parameters
    ----------
    records
        One 1-D rate record, or a sequence of them (rest segments of one recording).
    sample_hz
        Sample rate, Hz.
    points_per_decade
        Density of the log-spaced averaging factors ``m`` (rounded, duplicates removed).
    max_fraction
        Longest ``m`` as a fraction of the shortest record (0.25: the Allan variance at
        ``tau = T/4`` still averages ``T/2`` of data, with about 3 EDF for random walk).

    Returns
    -------
    AllanCurve
        With records pooled as ``sum_r n_r AVAR_r / sum_r n_r`` (``n_r`` terms of record r).

    Notes
    -----
    allantools reads phase data unless told otherwise; a rate record is frequency data,
    hence ``data_type="freq"`` (docs/conventions.md §2).
    """
    recs = (
        [np.asarray(records, dtype=float)]
        if isinstance(records, np.ndarray)
        else [np.asarray(r, dtype=float) for r in records]
    )
    lengths = tuple(int(r.size) for r in recs)
    m = _m_grid(min(lengths), points_per_decade, max_fraction)
    taus = m / float(sample_hz)
    num = np.zeros(m.size)
    den = np.zeros(m.size)
    for r in recs:
        t, ad, _, ns = allantools.oadev(r, rate=float(sample_hz), data_type="freq", taus=taus)
        if t.size != m.size:
            raise ValueError("allantools dropped an averaging time: record too short")
        num += np.asarray(ns, float) * ad**2
        den += np.asarray(ns, float)
    return AllanCurve(
        taus_s=taus,
        m=m,
        adev=np.sqrt(num / den),
        n_terms=den,
        sample_hz=float(sample_hz),
        lengths=lengths,
    )


def pool_curves(curves: Sequence[AllanCurve]) -> AllanCurve:
    """Pool Allan curves of several records taken on the same ``m`` grid (by terms)."""
    c0 = curves[0]
    for c in curves[1:]:
        if not np.array_equal(c.m, c0.m) or c.sample_hz != c0.sample_hz:
            raise ValueError("pooled Allan curves need the same averaging factors and sample rate")
    num = sum(c.n_terms * c.avar for c in curves)
    den = sum(c.n_terms for c in curves)
    return AllanCurve(
        taus_s=c0.taus_s,
        m=c0.m,
        adev=np.sqrt(num / den),
        n_terms=den,
        sample_hz=c0.sample_hz,
        lengths=tuple(n for c in curves for n in c.lengths),
    )


# ----------------------------------------------------------------------- uncertainty


def edf(alpha: int, m: int, n_samples: int) -> float:
    """Equivalent degrees of freedom of the overlapping Allan variance (Greenhall).

    Parameters
    ----------
    alpha
        Frequency-noise exponent of the dominant noise (``S_y ~ f^alpha``): 2 white phase
        (quantisation), 0 white rate (ARW), -1 flicker rate (bias instability), -2 random
        walk of rate.
    m
        Averaging factor.
    n_samples
        Number of RATE samples of the record; Greenhall counts phase points, one more.

    Notes
    -----
    :func:`allantools.edf_greenhall` has no formula for white phase noise when fewer than
    three non-overlapping differences fit the record; there the white-rate EDF is used.
    """
    n_phase = int(n_samples) + 1
    try:
        return float(allantools.edf_greenhall(alpha=alpha, d=2, m=int(m), N=n_phase, overlapping=True))
    except NotImplementedError:
        return float(allantools.edf_greenhall(alpha=0, d=2, m=int(m), N=n_phase, overlapping=True))


def chi2_interval(avar: np.ndarray, dof: np.ndarray, conf: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided chi^2 interval of a variance: ``(avar dof / chi2_hi, avar dof / chi2_lo)``.

    For an estimate ``avar`` of ``dof`` EDF this is the confidence interval of the true
    variance; for a true (model) variance it is the interval an estimate falls in with
    probability ``conf`` (Riley, NIST SP 1065, eq. 5.3.4).
    """
    avar = np.asarray(avar, dtype=float)
    dof = np.asarray(dof, dtype=float)
    q = (1.0 - conf) / 2.0
    return avar * dof / stats.chi2.ppf(1.0 - q, dof), avar * dof / stats.chi2.ppf(q, dof)
