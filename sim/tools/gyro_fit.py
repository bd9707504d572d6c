"""Fit of a gyro recording (PSD, Allan terms, AR) and the round-trip check of a fitted preset.

Holds :func:`welch` and :func:`log_bins` (the pooled PSD and its log bands),
:class:`GyroFit` and :func:`fit_record` (Welch PSD, overlapping Allan deviation with its
IEEE Std 952 terms, the AR(p) fit), :class:`RoundTrip` and :func:`round_trip` (a record
simulated from a fitted preset, compared with the fit).  The record comes from
:func:`sim.tools.gyro_record.read_record`; the presets, the report and the plots are
written by :mod:`sim.tools.fitgyro`.  Conventions: docs/conventions.md §2 and
:mod:`models.characterisation.allan_fit`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import allantools
import numpy as np
from scipy import signal

from models.characterisation import allan_deviation, allan_fit
from models.characterisation.allan_fit import AllanFit
from models.characterisation.ar_model import ARDescription, fit_ar_description
from models.gyro import GyroConfig
from models.gyro_signal import apply_output, gyro_error, gyro_signal
from models.noise import derived_arw_deg_rth
from sim.tools.gyro_record import GyroRecord

__all__ = [
    "PRESET_TERMS",
    "GyroFit",
    "RoundTrip",
    "welch",
    "log_bins",
    "fit_record",
    "round_trip",
]

#: Terms the ``model: ieee`` preset carries (Q and R are reported only).
PRESET_TERMS: tuple[str, ...] = ("angle_random_walk", "bias_instability", "rate_random_walk")

_DPH = 3600.0  # deg/s -> deg/h
_RRW = 3600.0 * 60.0  # deg/s/sqrt(s) -> deg/h/sqrt(h)


# ------------------------------------------------------------------------ estimation


def welch(
    segments: list[np.ndarray], sample_hz: float, nperseg: int | None = None
) -> tuple[np.ndarray, np.ndarray, int]:
    """One-sided Welch PSD (Hann, 50 % overlap, mean removed per window), pooled over segments.

    ``nperseg`` defaults to the largest power of two <= a quarter of the shortest segment,
    at most 2^16.  Segments are weighted by their number of windows.  Returns
    ``(f, psd, nperseg)``, psd in (deg/s)^2/Hz.
    """
    if nperseg is None:
        nperseg = int(min(2**16, 2 ** math.floor(math.log2(min(len(s) for s in segments) / 4))))
    acc, wsum, f = 0.0, 0, None
    for s in segments:
        f, p = signal.welch(s, fs=sample_hz, window="hann", nperseg=nperseg, detrend="constant")
        nwin = 1 + (len(s) - nperseg) // (nperseg // 2)
        acc = acc + nwin * p
        wsum += nwin
    return f, acc / wsum, nperseg


def log_bins(f: np.ndarray, p: np.ndarray, per_decade: int = 10, first_bin: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Average a PSD over log-spaced bands (``per_decade``), from Welch bin ``first_bin`` on.

    The first bins are left out: the window's leakage and the per-window mean removal bias
    them.  Returns the band centres (geometric mean of their bins) and the band means.
    """
    f, p = f[first_bin:], p[first_bin:]
    band = np.floor(np.log10(f / f[0]) * per_decade + 1e-9).astype(int)
    fc, pc = [], []
    for b in np.unique(band):
        sel = band == b
        fc.append(float(np.exp(np.mean(np.log(f[sel])))))
        pc.append(float(np.mean(p[sel])))
    return np.array(fc), np.array(pc)


@dataclass(frozen=True)
class GyroFit:
    """Everything :func:`fit_record` estimated from one recording."""

    record: GyroRecord
    sample_hz: float
    allan: AllanFit
    f_hz: np.ndarray
    psd: np.ndarray
    nperseg: int
    ar: ARDescription

    @property
    def nd_dps_rthz(self) -> float:
        """Fitted white-noise density ND, deg/s/sqrt(Hz)."""
        return self.allan.noise_density

    @property
    def arw_deg_rth(self) -> float:
        """Derived angle random walk, deg/sqrt(h) (60 ND / sqrt(2))."""
        return float(derived_arw_deg_rth(self.nd_dps_rthz))

    @property
    def nd_preset_dps_rthz(self) -> float:
        """ND the preset carries: the fitted ND less the quantisation noise the preset adds.

        The record's quantisation error (variance ``q^2 / 12`` per sample, white, one-sided
        density ``q^2 / (6 fs)``, valid while the noise spans several LSB) is part of the
        fitted white noise; the preset's ``quantization_dps`` adds it again in the loop, so
        the preset's ND is ``sqrt(ND^2 - q^2 / (6 fs))``.
        """
        q = self.record.quantum_dps
        return math.sqrt(max(self.nd_dps_rthz**2 - q * q / (6.0 * self.sample_hz), 0.0))

    @property
    def b_dph(self) -> float:
        """Fitted bias instability B, deg/h (Allan floor 0.664 B)."""
        return self.allan.bias_instability * _DPH

    @property
    def bias_instability_allan_min_dph(self) -> float:
        """The datasheet's bias instability, deg/h: the record's Allan minimum / 0.664.

        Not :attr:`b_dph`, the fitted flicker coefficient B: the Allan minimum also holds
        the white and random-walk terms at its tau (in the model it is at or above the
        floor 0.664 B), and it is one reading of a noisy curve where B is fitted over many
        taus; on the ADIS16405 imu2 x record they are 47.6 and 30.3 deg/h.  Data sheets
        quote this one ("in-run bias stability").  Both are reported, named.
        """
        return self.allan.allan_minimum[1] / 0.664 * _DPH

    @property
    def k_dph_rth(self) -> float:
        """Fitted rate random walk K, deg/h/sqrt(h)."""
        return self.allan.terms["rate_random_walk"].value * _RRW


def fit_record(
    record: GyroRecord, sample_hz: float, *, min_m: int = 10, criterion: Literal["aic", "bic"] = "bic"
) -> GyroFit:
    """Welch PSD, overlapping Allan deviation with its IEEE terms, and the AR(p) fit."""
    curve = allan_deviation.allan_curve(record.segments, sample_hz)
    fit = allan_fit.fit_allan(curve, min_m=min_m)
    f, p, nper = welch(record.segments, sample_hz)
    ar = fit_ar_description(record.segments, sample_hz, criterion=criterion)
    return GyroFit(record=record, sample_hz=float(sample_hz), allan=fit, f_hz=f, psd=p, nperseg=nper, ar=ar)


# ------------------------------------------------------------------------ round trip


@dataclass(frozen=True)
class RoundTrip:
    """A simulated record from a fitted preset, compared with the fitted model.

    ``inside_fit_band``: per tau, the simulated Allan deviation lies in the model's 95 %
    chi^2 interval for the FITTED record's length (the uncertainty the fit claims);
    ``inside_sim_band``: the same for the simulated data's own length (10x more EDF, a
    stricter test); ``psd_db``: 10 log10(simulated / model) in log bands.  ``data_adev``:
    the record's own Allan deviation at the same taus, so that the preset is checked
    against the data too (:attr:`ratio_to_data`, :meth:`ratio_at_decades`), not only
    against the model fitted to it.
    """

    n_records: int
    record_samples: int
    taus_s: np.ndarray
    adev: np.ndarray
    model_adev: np.ndarray
    inside_fit_band: np.ndarray
    inside_sim_band: np.ndarray
    f_hz: np.ndarray
    psd_db: np.ndarray
    data_adev: np.ndarray

    @property
    def ratio_to_data(self) -> np.ndarray:
        """Simulated-from-the-preset ADEV / the record's ADEV, per tau."""
        return self.adev / self.data_adev

    def ratio_at_decades(self) -> dict[float, float]:
        """:attr:`ratio_to_data` at the tau nearest each decade (0.01, 0.1, 1 ... s) within the taus."""
        lt = np.log10(self.taus_s)
        out = {}
        for d in range(math.ceil(lt.min() - 0.05), math.floor(lt.max() + 0.05) + 1):
            i = int(np.argmin(np.abs(lt - d)))
            if abs(lt[i] - d) <= 0.15:
                out[float(10.0**d)] = float(self.ratio_to_data[i])
        return out

    def small_tau_note(self) -> str:
        """What the preset does at the smallest tau, against the data (a statement, not a fit)."""
        r = float(self.ratio_to_data[0])
        t = float(self.taus_s[0])
        if abs(r - 1.0) <= 0.1:
            return f"at tau = {t:.3g} s the preset's ADEV is {r:.3f} x the data's: it holds down to one sample"
        return (
            f"at tau = {t:.3g} s the preset's ADEV is {r:.3f} x the data's: the fit starts at min_m samples, and "
            "below it the record's ADEV is shaped by the sensor's own filtering (its PSD is not flat up to "
            "Nyquist), which an ieee preset's white noise does not carry; set gyro.bandwidth_hz to model it, or "
            "read the preset as valid from the first fitted tau on"
        )

    @property
    def passed(self) -> bool:
        """Inside the fitted model's interval at every tau, and the PSD within 1 dB."""
        return bool(self.inside_fit_band.all() and np.max(np.abs(self.psd_db)) <= 1.0)


def round_trip(
    fit: GyroFit,
    preset: dict,
    *,
    factor: int = 10,
    seed: int = 20261213,
    max_record: int = 1_200_000,
) -> RoundTrip:
    """Simulate ``factor`` times the fitted data from ``preset`` and compare with the model.

    The record is made as a scenario would: :func:`models.gyro_signal.gyro_error` with the preset
    (physics = control = output rate), then :func:`models.gyro_signal.apply_output`
    (quantisation).  A record longer than ``max_record`` samples is made as several
    independent records of the fitted length (memory), pooled; the Allan deviation is read
    at the fit's averaging factors, the PSD with the fit's Welch window length.
    """
    cfg = GyroConfig.model_validate(preset)
    fs = fit.sample_hz
    n_fit = fit.allan.curve.lengths
    total = factor * sum(n_fit)
    rec_len = total if total <= max_record else max(n_fit)
    n_rec = max(1, math.ceil(total / rec_len))
    sig = gyro_signal(cfg, fs)
    recs = []
    n_pairs = math.ceil(n_rec / 2)  # both axes of one run are independent records
    for r in range(n_pairs):
        e = gyro_error(cfg, [seed + r], rec_len, fs, fs)[:, 0, :]
        y = np.degrees(apply_output(e, sig))
        recs.extend([y[:, 0], y[:, 1]])
    recs = recs[:n_rec]
    m = fit.allan.curve.m
    taus = m / fs
    num = np.zeros(m.size)
    den = np.zeros(m.size)
    for x in recs:
        _, ad, _, ns = allantools.oadev(x, rate=fs, data_type="freq", taus=taus)
        num += ns * ad**2
        den += ns
    adev = np.sqrt(num / den)
    lo_f, hi_f = fit.allan.band(terms=PRESET_TERMS)
    lo_s, hi_s = fit.allan.band(lengths=[rec_len] * n_rec, terms=PRESET_TERMS)
    f, p, _ = welch(recs, fs, fit.nperseg)
    fb, pb = log_bins(f, p)
    _, mb = log_bins(f, allan_fit.model_psd(fit.allan, np.maximum(f, f[1]), PRESET_TERMS))
    return RoundTrip(
        n_records=n_rec,
        record_samples=rec_len,
        taus_s=taus,
        adev=adev,
        model_adev=fit.allan.model_adev(taus, PRESET_TERMS),
        inside_fit_band=(adev >= lo_f) & (adev <= hi_f),
        inside_sim_band=(adev >= lo_s) & (adev <= hi_s),
        f_hz=fb,
        psd_db=10 * np.log10(pb / mb),
        data_adev=np.asarray(fit.allan.curve.adev, float),
    )
