"""``losim fit-gyro``: characterise a zero-rate gyro recording and write it as a gyro preset.

``fit_gyro_main(FILE, column, sample_hz, units, out)`` reads one rate column of a CSV
(optionally gzipped), and writes into ``out``:

* ``<name>.yaml``: a gyro preset (:class:`models.gyro.GyroConfig`) with the fitted IEEE
  Std 952 terms as its noise (``model: ieee``: ND, B, K); quantisation Q and rate ramp R
  are reported in its comments only (the schema has no field for them);
* ``<name>_ar.yaml``: the same sensor described by the AR(p) fit instead
  (``model: ar``, seed eq. 14-16), also a loadable preset; not written if the fit is not
  stationary;
* ``<name>_fit.json``: every number (terms with 95 % intervals, the Allan curve and its
  EDF, the AR candidates with AIC/BIC, the timestamp check, the round-trip check);
* ``<name>_psd.png`` (Welch PSD, fitted model, AR model) and ``<name>_allan.png`` (Allan
  deviation with its 95 % intervals and the fitted slopes).

``name`` is ``<file stem>_<column>``.  Conventions: docs/conventions.md §2 and
:mod:`models.characterisation.allan_fit`.  What the file's layout means:

* comment lines start with ``#`` and are kept as provenance; the first other line names
  the columns;
* a time column (``t_s``, ``t``, ``time``, ``time_s``, ``timestamp``) is not used to
  resample: the record is taken as uniformly sampled at ``sample_hz`` (a sensor samples on
  its own clock; host timestamps say when samples ARRIVED).  It is checked instead: the
  rate it implies (least-squares slope of time against sample index) must agree with
  ``sample_hz`` within 5 %, and the jitter about that uniform grid is reported;
* a ``movement`` column (BROAD trials) selects the rest segments, ``movement == 0``, each
  trimmed by 1 s at both ends; segments are analysed separately and pooled, never joined.
"""

from __future__ import annotations

import gzip
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import allantools
import numpy as np
import yaml
from scipy import signal

from models.base.errors import ScenarioError
from models.characterisation import allan_fit
from models.characterisation.allan_fit import AllanFit
from models.characterisation.ar_model import ARDescription, fit_ar_description
from models.gyro import GyroConfig, apply_output, gyro_error, gyro_signal
from models.noise import ar_stationary_cov, derived_arw_deg_rth

__all__ = [
    "MIN_SAMPLES",
    "REST_TRIM_S",
    "TimingCheck",
    "GyroRecord",
    "GyroFit",
    "RoundTrip",
    "read_record",
    "fit_record",
    "preset_dicts",
    "round_trip",
    "write_outputs",
    "fit_gyro_main",
]

#: Shortest record (or rest segment) analysed, samples.
MIN_SAMPLES: int = 1000
#: Trimmed from both ends of every rest segment, s (the sensor is picked up or set down).
REST_TRIM_S: float = 1.0
#: Largest disagreement between ``sample_hz`` and the rate the timestamps imply.
RATE_TOLERANCE: float = 0.05
#: Terms the ``model: ieee`` preset carries (Q and R are reported only).
PRESET_TERMS: tuple[str, ...] = ("angle_random_walk", "bias_instability", "rate_random_walk")
TIME_COLUMNS: tuple[str, ...] = ("t_s", "t", "time", "time_s", "timestamp")
REST_COLUMN: str = "movement"

_DPH = 3600.0  # deg/s -> deg/h
_RRW = 3600.0 * 60.0  # deg/s/sqrt(s) -> deg/h/sqrt(h)
_RAMP = 3600.0**2  # deg/s^2 -> deg/h^2


# ---------------------------------------------------------------------------- input


@dataclass(frozen=True)
class TimingCheck:
    """What a time column says about the sampling (times in s).

    ``rate_hz`` is ``1 / slope`` of the least-squares line time = t0 + slope * index;
    ``residual_*`` are the timestamps' deviations from that uniform grid (the jitter);
    ``given_error`` is ``sample_hz / rate_hz - 1``.
    """

    column: str
    n: int
    span_s: float
    rate_hz: float
    median_dt_s: float
    mean_dt_s: float
    min_dt_s: float
    max_dt_s: float
    std_dt_s: float
    residual_rms_s: float
    residual_max_s: float
    given_hz: float
    given_error: float


@dataclass(frozen=True)
class GyroRecord:
    """A rate column read from a recording, in deg/s, split into analysed segments."""

    file: Path
    column: str
    units: str
    segments: list[np.ndarray]
    starts: list[int]
    n_rows: int
    comments: list[str]
    timing: TimingCheck | None
    rest_column: str | None
    quantum_dps: float
    mean_dps: float

    @property
    def n_used(self) -> int:
        """Samples analysed (over all segments)."""
        return sum(len(s) for s in self.segments)


def _open_text(file: Path) -> list[str]:
    if not file.is_file():
        raise ScenarioError(file, "", "no such file")
    raw = file.read_bytes()
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError) as exc:
            raise ScenarioError(file, "", f"corrupt gzip data: {exc}") from None
    try:
        return raw.decode("utf-8").splitlines()
    except UnicodeDecodeError:
        raise ScenarioError(file, "", "not a UTF-8 text CSV") from None


def _column(file: Path, lines: list[str], first: int, idx: int, ncol: int, key: str, name: str) -> np.ndarray:
    """Column ``idx`` of the data lines ``lines[first:]`` as floats; errors name the line."""
    vals: list[str] = []
    for ln, line in enumerate(lines[first:], start=first + 1):
        parts = line.split(",")
        if len(parts) != ncol:
            raise ScenarioError(file, key, f"line {ln}: {len(parts)} fields, the header has {ncol}")
        vals.append(parts[idx])
    try:
        x = np.array(vals, dtype=float)
    except ValueError:
        for r, v in enumerate(vals):
            try:
                float(v)
            except ValueError:
                raise ScenarioError(
                    file, key, f"line {first + r + 1} (data row {r + 1}): '{v}' in column '{name}' is not a number"
                ) from None
        raise
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        r = int(bad[0])
        raise ScenarioError(
            file, key, f"line {first + r + 1} (data row {r + 1}): {vals[r]} in column '{name}' is not finite"
        )
    return x


def _timing(file: Path, t: np.ndarray, name: str, first: int, sample_hz: float) -> TimingCheck:
    dt = np.diff(t)
    if np.any(dt <= 0):
        r = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise ScenarioError(file, name, f"line {first + r + 1}: time does not increase ({t[r - 1]!r} -> {t[r]!r})")
    k = np.arange(t.size, dtype=float)
    slope, t0 = np.polyfit(k, t, 1)
    resid = t - (t0 + slope * k)
    rate = 1.0 / slope
    err = sample_hz / rate - 1.0
    if abs(err) > RATE_TOLERANCE:
        raise ScenarioError(
            file,
            "--sample-hz",
            f"{sample_hz:g} Hz disagrees with the timestamps by {100 * err:+.1f} %: column '{name}' has "
            f"{t.size} samples over {t[-1] - t[0]:.6g} s, i.e. {rate:.6g} Hz (median interval "
            f"{np.median(dt):.6g} s)",
        )
    return TimingCheck(
        column=name,
        n=int(t.size),
        span_s=float(t[-1] - t[0]),
        rate_hz=float(rate),
        median_dt_s=float(np.median(dt)),
        mean_dt_s=float(dt.mean()),
        min_dt_s=float(dt.min()),
        max_dt_s=float(dt.max()),
        std_dt_s=float(dt.std()),
        residual_rms_s=float(np.sqrt(np.mean(resid**2))),
        residual_max_s=float(np.max(np.abs(resid))),
        given_hz=float(sample_hz),
        given_error=float(err),
    )


def _quantum(x: np.ndarray) -> float:
    """The output LSB if the values sit on a grid ``u0 + k q`` (1 % of q), else 0."""
    u = np.unique(x)
    if u.size < 3:
        return 0.0
    q0 = float(np.min(np.diff(u)))
    k = np.round((u - u[0]) / q0)
    if np.max(np.abs((u - u[0]) / q0 - k)) > 0.01:
        return 0.0
    return float(np.sum(k * (u - u[0])) / np.sum(k * k))


def _rest_segments(file: Path, move: np.ndarray, first: int, sample_hz: float) -> list[tuple[int, int]]:
    bad = np.flatnonzero((move != 0) & (move != 1))
    if bad.size:
        r = int(bad[0])
        raise ScenarioError(file, REST_COLUMN, f"line {first + r + 1}: movement must be 0 or 1, got {move[r]:g}")
    rest = np.concatenate(([0], (move == 0).astype(np.int8), [0]))
    edges = np.flatnonzero(np.diff(rest))
    trim = round(REST_TRIM_S * sample_hz)
    return [
        (a + trim, b - trim) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a - 2 * trim >= MIN_SAMPLES
    ]


def read_record(file: Path, column: str, sample_hz: float, units: str) -> GyroRecord:
    """Read one rate column of a (gzipped) CSV recording, in deg/s.

    Raises
    ------
    ScenarioError
        Missing or unreadable file (key ``""``); unknown column, with the list of columns
        (``--column``); a value that is not a number or not finite, naming its line
        (``--column``); ``sample_hz <= 0`` or disagreeing with the file's timestamps
        (``--sample-hz``); unknown units or units that contradict the column's name
        (``--units``); a record (or every rest segment) shorter than :data:`MIN_SAMPLES`.
    """
    file = Path(file)
    if not (isinstance(sample_hz, int | float) and math.isfinite(sample_hz) and sample_hz > 0):
        raise ScenarioError(file, "--sample-hz", f"the sample rate must be a finite number > 0 Hz, got {sample_hz!r}")
    if units not in ("dps", "rps"):
        raise ScenarioError(file, "--units", f"unknown units '{units}'; known: dps (deg/s), rps (rad/s)")
    lines = _open_text(file)
    comments = [ln[1:].strip() for ln in lines if ln.startswith("#")]
    body = [i for i, ln in enumerate(lines) if ln.strip() and not ln.startswith("#")]
    if not body:
        raise ScenarioError(file, "", "no header row and no data")
    hdr_i = body[0]
    names = [c.strip() for c in lines[hdr_i].split(",")]
    if all(re.fullmatch(r"[-+0-9.eE]+|nan|inf", c) for c in names):
        raise ScenarioError(file, "", f"line {hdr_i + 1} should name the columns, got numbers: {lines[hdr_i][:60]}")
    if column not in names:
        raise ScenarioError(file, "--column", f"no column '{column}'; columns: {', '.join(names)}")
    for suffix, u in (("_rps", "rps"), ("_dps", "dps")):
        if column.endswith(suffix) and units != u:
            raise ScenarioError(file, "--units", f"column '{column}' is named in {u}, but --units is {units}")
    data = lines[hdr_i + 1 :]
    while data and not data[-1].strip():
        data.pop()
    lines = lines[: hdr_i + 1] + data
    first = hdr_i + 1
    if any(ln.startswith("#") for ln in data):
        raise ScenarioError(file, "", "comment lines after the header are not supported")
    ncol = len(names)
    x = _column(file, lines, first, names.index(column), ncol, "--column", column)
    x = np.degrees(x) if units == "rps" else x
    timing = None
    tname = next((c for c in TIME_COLUMNS if c in names), None)
    if tname is not None:
        t = _column(file, lines, first, names.index(tname), ncol, tname, tname)
        timing = _timing(file, t, tname, first, float(sample_hz))
    rest = None
    spans = [(0, x.size)]
    if REST_COLUMN in names:
        rest = REST_COLUMN
        move = _column(file, lines, first, names.index(REST_COLUMN), ncol, REST_COLUMN, REST_COLUMN)
        spans = _rest_segments(file, move, first, float(sample_hz))
        if not spans:
            raise ScenarioError(
                file,
                "--column",
                f"no rest segment ({REST_COLUMN} == 0) of at least {MIN_SAMPLES} samples after trimming "
                f"{REST_TRIM_S:g} s at each end",
            )
    elif x.size < MIN_SAMPLES:
        raise ScenarioError(
            file, "--column", f"record too short: {x.size} samples, the fit needs at least {MIN_SAMPLES}"
        )
    segs = [x[a:b] for a, b in spans]
    used = np.concatenate(segs)
    return GyroRecord(
        file=file,
        column=column,
        units=units,
        segments=segs,
        starts=[a for a, _ in spans],
        n_rows=int(x.size),
        comments=comments,
        timing=timing,
        rest_column=rest,
        quantum_dps=_quantum(used),
        mean_dps=float(used.mean()),
    )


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
    def k_dph_rth(self) -> float:
        """Fitted rate random walk K, deg/h/sqrt(h)."""
        return self.allan.terms["rate_random_walk"].value * _RRW


def fit_record(
    record: GyroRecord, sample_hz: float, *, min_m: int = 10, criterion: Literal["aic", "bic"] = "bic"
) -> GyroFit:
    """Welch PSD, overlapping Allan deviation with its IEEE terms, and the AR(p) fit."""
    curve = allan_fit.allan_curve(record.segments, sample_hz)
    fit = allan_fit.fit_allan(curve, min_m=min_m)
    f, p, nper = welch(record.segments, sample_hz)
    ar = fit_ar_description(record.segments, sample_hz, criterion=criterion)
    return GyroFit(record=record, sample_hz=float(sample_hz), allan=fit, f_hz=f, psd=p, nperseg=nper, ar=ar)


# --------------------------------------------------------------------------- presets


def _provenance(fit: GyroFit, kind: str, ar_scale: float = 1.0) -> str:
    r = fit.record
    src = [c for c in r.comments if c.lower().startswith(("source", "units"))]
    rest = f" ({len(r.segments)} rest segments, {REST_COLUMN} == 0, {REST_TRIM_S:g} s trimmed)" if r.rest_column else ""
    parts = [
        f"Fitted by 'losim fit-gyro {r.file.name} --column {r.column} --sample-hz {fit.sample_hz:.10g}"
        f" --units {r.units}' from {r.n_used} samples of column {r.column}{rest}.",
        *src,
    ]
    q = r.quantum_dps
    if kind == "ieee":
        parts.append(
            "Noise: IEEE Std 952 terms fitted to the overlapping Allan variance (allantools, chi^2-weighted NNLS,"
            f" taus >= {fit.allan.curve.m[fit.allan.fit_mask][0]} samples); quantisation Q and rate ramp R are"
            " reported in the comments only. output_hz is the record's rate and white_hold_s one sample, so the"
            " white noise has the fitted density at any physics rate that is a multiple of output_hz."
            f" Quantum q = {q:.6g} deg/s from the data's value grid; its noise (q^2/12 per sample) is part of the"
            " fitted white noise and quantization_dps adds it again, so the preset's ND is"
            f" sqrt(ND^2 - q^2/(6 fs)) = {fit.nd_preset_dps_rthz:.6g} (fitted ND {fit.nd_dps_rthz:.6g})"
            " deg/s/sqrt(Hz)."
        )
    else:
        parts.append(
            f"Noise: AR({fit.ar.order}) least-squares fit (seed eq. 14-16) chosen by"
            f" {fit.ar.selection.criterion.upper()} among AR(1..{max(fit.ar.selection.fits)}), on the longest"
            " segment; the alternative description to the IEEE preset fitted from the same record, generated"
            f" at sample_hz and held. Quantum q = {q:.6g} deg/s from the data's value grid; the AR fit"
            " describes the recorded output, quantisation noise included, so its driving std is scaled by"
            f" {ar_scale:.6f} to leave room for the q^2/12 that quantization_dps adds again."
        )
    parts.append(
        "Not identified from a static record: bandwidth, range (default), scale factor, misalignment; the"
        f" record's mean {r.mean_dps:.5g} deg/s is one turn-on bias, not a preset value."
    )
    if r.timing is not None:
        tc = r.timing
        ratio = tc.given_hz / tc.rate_hz
        parts.append(
            f"Timestamps ({tc.column}) imply {tc.rate_hz:.6g} Hz (given {tc.given_hz:.6g} Hz,"
            f" {100 * tc.given_error:+.2f} %); jitter about the uniform grid {tc.residual_rms_s:.3g} s RMS,"
            f" {tc.residual_max_s:.3g} s max; the record is taken as uniformly sampled at the given rate."
        )
        if abs(tc.given_error) > 1e-4:
            parts.append(
                f"At the timestamps' rate ND would be {100 * (math.sqrt(ratio) - 1):+.2f} % and K"
                f" {100 * (1 / math.sqrt(ratio) - 1):+.2f} % different, B the same, and every tau"
                f" {100 * (ratio - 1):+.2f} % longer."
            )
    return " ".join(parts)


def preset_dicts(fit: GyroFit) -> tuple[dict, dict | None]:
    """The ``model: ieee`` preset and the ``model: ar`` preset (None if not stationary)."""
    fs = fit.sample_hz
    q = fit.record.quantum_dps
    ieee = {
        "source": _provenance(fit, "ieee"),
        "output_hz": float(fs),
        "white_hold_s": 1.0 / fs,
        "quantization_dps": float(q),
        "noise": {
            "model": "ieee",
            "noise_density_dps_rthz": float(f"{fit.nd_preset_dps_rthz:.6g}"),
            "bias_instability_dph": float(f"{fit.b_dph:.6g}"),
            "rate_random_walk_dph_rth": float(f"{fit.k_dph_rth:.6g}"),
        },
    }
    GyroConfig.model_validate(ieee)
    ar = None
    if fit.ar.noise is not None:
        nz = fit.ar.noise
        var = float(ar_stationary_cov(nz.coefficients, nz.driving_std_dps)[0, 0])
        scale = math.sqrt(max(1.0 - q * q / 12.0 / var, 0.0))
        ar = {
            "source": _provenance(fit, "ar", scale),
            "output_hz": float(fs),
            "quantization_dps": float(q),
            "noise": {**nz.model_dump(), "driving_std_dps": nz.driving_std_dps * scale},
        }
        GyroConfig.model_validate(ar)
    return ieee, ar


def _terms_json(fit: AllanFit) -> dict:
    scale = {
        "quantization": ("Q_deg", 1.0),
        "angle_random_walk": ("N_deg_rts", 1.0),
        "bias_instability": ("B_dph", _DPH),
        "rate_random_walk": ("K_dph_rth", _RRW),
        "rate_ramp": ("R_dph_ph", _RAMP),
    }
    out = {}
    for name, t in fit.terms.items():
        key, s = scale[name]
        out[name] = {
            key: t.value * s,
            "low95": t.low * s,
            "high95": t.high * s,
            "detected": t.detected,
            "interval_at_tau_s": t.tau_s,
        }
    n = fit.terms["angle_random_walk"]
    out["angle_random_walk"].update(
        {
            "ND_dps_rthz": math.sqrt(2) * n.value,
            "ND_low95": math.sqrt(2) * n.low,
            "ND_high95": math.sqrt(2) * n.high,
            "ARW_deg_rth": 60 * n.value,
        }
    )
    b = fit.terms["bias_instability"]
    out["bias_instability"]["floor_0664B_dps"] = allan_fit_floor(b.value)
    return out


def allan_fit_floor(b: float) -> float:
    """Flicker floor of the Allan deviation, ``sqrt(2 ln 2 / pi) B`` = 0.664 B."""
    return math.sqrt(2 * math.log(2) / math.pi) * b


# ------------------------------------------------------------------------ round trip


@dataclass(frozen=True)
class RoundTrip:
    """A simulated record from a fitted preset, compared with the fitted model.

    ``inside_fit_band``: per tau, the simulated Allan deviation lies in the model's 95 %
    chi^2 interval for the FITTED record's length (the uncertainty the fit claims);
    ``inside_sim_band``: the same for the simulated data's own length (10x more EDF, a
    stricter test); ``psd_db``: 10 log10(simulated / model) in log bands.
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

    The record is made as a scenario would: :func:`models.gyro.gyro_error` with the preset
    (physics = control = output rate), then :func:`models.gyro.apply_output`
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
    )


# ---------------------------------------------------------------------------- output


def _plots(fit: GyroFit, out: Path, name: str) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = fit.allan
    c = a.curve
    paths = []
    # PSD
    fig, ax = plt.subplots(figsize=(8, 5))
    f, p = fit.f_hz[1:], fit.psd[1:]
    ax.loglog(f, p, color="0.75", lw=0.6, label=f"Welch PSD (Hann, {fit.nperseg} samples)")
    fb, pb = log_bins(fit.f_hz, fit.psd)
    ax.loglog(fb, pb, "k.-", lw=1, ms=4, label="Welch PSD, 1/10-decade bands")
    ax.loglog(f, allan_fit.model_psd(a, f, PRESET_TERMS), "r-", lw=2, label="fitted IEEE model (N, B, K)")
    ax.loglog(f, allan_fit.model_psd(a, f), "r:", lw=1.2, label="fitted incl. Q and rate ramp")
    ax.loglog(f, fit.ar.psd(f), "b--", lw=1.2, label=f"AR({fit.ar.order}) fit")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("one-sided PSD [(deg/s)$^2$/Hz]")
    ax.set_title(f"{fit.record.file.name}: {fit.record.column}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    paths.append(out / f"{name}_psd.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)
    # Allan
    fig, ax = plt.subplots(figsize=(8, 5.5))
    lo, hi = allan_fit.chi2_interval(c.avar, a.edf)
    yerr = np.vstack([c.adev - np.sqrt(lo), np.sqrt(hi) - c.adev])
    mk = a.fit_mask
    ax.errorbar(c.taus_s[mk], c.adev[mk], yerr=yerr[:, mk], fmt="ko", ms=3, lw=0.8, label="overlapping ADEV, 95 %")
    ax.errorbar(c.taus_s[~mk], c.adev[~mk], yerr=yerr[:, ~mk], fmt="o", mfc="none", mec="0.5", ecolor="0.5", ms=3,
                lw=0.8, label="not fitted (m < min_m)")  # fmt: skip
    ax.loglog(c.taus_s, a.model_adev(c.taus_s), "r-", lw=2, label="fitted model")
    labels = {
        "quantization": "Q, slope -1",
        "angle_random_walk": f"ND {a.noise_density:.4g} deg/s/rtHz, slope -1/2",
        "bias_instability": f"B {a.bias_instability * _DPH:.4g} deg/h (floor 0.664 B), slope 0",
        "rate_random_walk": f"K {a.terms['rate_random_walk'].value * _RRW:.4g} deg/h/rth, slope +1/2",
        "rate_ramp": "rate ramp (reported only), slope +1",
    }
    for k, nm in enumerate(allan_fit.TERMS):
        if a.coefficients[k] > 0:
            ax.loglog(
                c.taus_s, np.sqrt(a.coefficients[k] * c.taus_s ** allan_fit.SLOPES[k]), "--", lw=1, label=labels[nm]
            )
    ax.set_ylim(c.adev.min() / 4, c.adev.max() * 3)
    ax.set_xlabel("tau [s]")
    ax.set_ylabel("Allan deviation [deg/s]")
    ax.set_title(f"{fit.record.file.name}: {fit.record.column}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    paths.append(out / f"{name}_allan.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)
    return paths


def _yaml_text(preset: dict, header: list[str]) -> str:
    lines = [f"# {h}" for h in header]
    return "\n".join(lines) + "\n" + yaml.safe_dump(preset, sort_keys=False, width=100)


def write_outputs(fit: GyroFit, out: Path, name: str, rt: RoundTrip | None = None) -> list[Path]:
    """Write the presets, the JSON report and the two plots; return the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ieee, ar = preset_dicts(fit)
    a = fit.allan
    tr = a.terms
    tmin, amin = a.allan_minimum
    q, rr = tr["quantization"], tr["rate_ramp"]
    header = [
        f"Gyro preset fitted from {fit.record.file.name}, column {fit.record.column} (losim fit-gyro).",
        f"ND {fit.nd_dps_rthz:.4g} deg/s/sqrt(Hz) [95 %: {math.sqrt(2) * tr['angle_random_walk'].low:.4g},"
        f" {math.sqrt(2) * tr['angle_random_walk'].high:.4g}], ARW (derived) {fit.arw_deg_rth:.4g} deg/sqrt(h);"
        f" the preset's ND {fit.nd_preset_dps_rthz:.4g} leaves room for the quantisation noise",
        f"B {fit.b_dph:.4g} deg/h [95 %: {tr['bias_instability'].low * _DPH:.4g},"
        f" {tr['bias_instability'].high * _DPH:.4g}],"
        f" flicker floor 0.664 B = {allan_fit_floor(a.bias_instability):.4g} deg/s;"
        f" Allan minimum of the record {amin:.4g} deg/s at {tmin:.4g} s",
        f"K {fit.k_dph_rth:.4g} deg/h/sqrt(h) [95 %: {tr['rate_random_walk'].low * _RRW:.4g},"
        f" {tr['rate_random_walk'].high * _RRW:.4g}]",
        f"Reported only (no preset field): quantisation Q {q.value:.3g} deg [<= {q.high:.3g}],"
        f" rate ramp R {rr.value * _RAMP:.3g} deg/h^2 [<= {rr.high * _RAMP:.3g}]",
        f"Record mean (turn-on bias, not in the preset): {fit.record.mean_dps:.5g} deg/s",
    ]
    paths = [out / f"{name}.yaml"]
    paths[0].write_text(_yaml_text(ieee, header), encoding="utf-8")
    if ar is not None:
        paths.append(out / f"{name}_ar.yaml")
        paths[-1].write_text(
            _yaml_text(
                ar,
                [
                    f"Alternative description of {fit.record.file.name}, column {fit.record.column}: AR({fit.ar.order})"
                    f" chosen by {fit.ar.selection.criterion.upper()} among AR(1..{max(fit.ar.selection.fits)}),"
                    " least squares (seed eq. 14-16).",
                    f"Driving std {ar['noise']['driving_std_dps']:.5g} deg/s at {fit.sample_hz:.6g} Hz (fit"
                    f" {fit.ar.selection.best.driving_std:.5g}, less the quantisation noise); the IEEE preset"
                    f" {name}.yaml is the model, this file the alternative (never both: same noise twice).",
                ],
            ),
            encoding="utf-8",
        )
    report = {
        "file": str(fit.record.file),
        "column": fit.record.column,
        "units_in": fit.record.units,
        "sample_hz": fit.sample_hz,
        "comments": fit.record.comments,
        "n_rows": fit.record.n_rows,
        "segments": [[int(s), int(s) + len(x)] for s, x in zip(fit.record.starts, fit.record.segments, strict=True)],
        "n_used": fit.record.n_used,
        "mean_dps": fit.record.mean_dps,
        "quantum_dps": fit.record.quantum_dps,
        "timing": None if fit.record.timing is None else fit.record.timing.__dict__,
        "allan": {
            "terms": _terms_json(a),
            "allan_minimum": {"tau_s": tmin, "adev_dps": amin},
            "min_m": int(a.curve.m[a.fit_mask][0]),
            "iterations": a.iterations,
            "tau_s": a.curve.taus_s.tolist(),
            "adev_dps": a.curve.adev.tolist(),
            "edf": a.edf.tolist(),
            "model_adev_dps": a.model_adev(a.curve.taus_s).tolist(),
            "fitted": a.fit_mask.tolist(),
        },
        "ar": {
            "criterion": fit.ar.selection.criterion,
            "order": fit.ar.order,
            "segment": fit.ar.segment,
            "problem": fit.ar.problem,
            "candidates": fit.ar.table(),
        },
        "psd": {"nperseg": fit.nperseg, "f_hz": fit.f_hz.tolist(), "psd_dps2_hz": fit.psd.tolist()},
        "presets": {"ieee": ieee, "ar": ar},
    }
    if rt is not None:
        report["round_trip"] = {
            "passed": rt.passed,
            "n_records": rt.n_records,
            "record_samples": rt.record_samples,
            "tau_s": rt.taus_s.tolist(),
            "adev_dps": rt.adev.tolist(),
            "model_adev_dps": rt.model_adev.tolist(),
            "inside_fit_band": rt.inside_fit_band.tolist(),
            "inside_sim_band": rt.inside_sim_band.tolist(),
            "psd_f_hz": rt.f_hz.tolist(),
            "psd_db": rt.psd_db.tolist(),
            "psd_max_abs_db": float(np.max(np.abs(rt.psd_db))),
        }
    paths.append(out / f"{name}_fit.json")
    paths[-1].write_text(json.dumps(report, indent=1), encoding="utf-8")
    return paths + _plots(fit, out, name)


def preset_name(file: Path, column: str) -> str:
    """``<file stem without .csv/.gz>_<column>``, reduced to ``[A-Za-z0-9_-]``."""
    stem = Path(file).name
    for ext in (".gz", ".csv"):
        stem = stem.removesuffix(ext)
    return re.sub(r"[^A-Za-z0-9_\-]+", "_", f"{stem}_{column}")


def fit_gyro_main(file: Path, column: str, sample_hz: float, units: str, out: Path) -> int:
    """Fit a gyro recording and write its presets, report and plots into ``out``.

    Parameters
    ----------
    file
        CSV (or .csv.gz) with a header row; ``#`` lines are provenance comments.
    column
        The rate column to fit.
    sample_hz
        Sample rate, Hz (checked against a time column if the file has one).
    units
        ``"dps"`` (deg/s) or ``"rps"`` (rad/s) of the column.
    out
        Output folder (created).

    Returns
    -------
    int
        0.

    Raises
    ------
    ScenarioError
        For bad input (see :func:`read_record`); ``--out`` naming a file.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ScenarioError(out, "--out", "exists and is not a folder")
    rec = read_record(Path(file), column, sample_hz, units)
    fit = fit_record(rec, float(sample_hz))
    ieee, _ = preset_dicts(fit)
    rt = round_trip(fit, ieee)
    name = preset_name(file, column)
    paths = write_outputs(fit, out, name, rt)
    tmin, amin = fit.allan.allan_minimum
    tr = fit.allan.terms
    print(
        f"{rec.file.name} {column}: ND {fit.nd_dps_rthz:.4g} deg/s/rtHz (ARW {fit.arw_deg_rth:.3g} deg/rth), "
        f"B {fit.b_dph:.4g} deg/h [{tr['bias_instability'].low * _DPH:.3g}, {tr['bias_instability'].high * _DPH:.3g}], "
        f"K {fit.k_dph_rth:.3g} deg/h/rth, Allan min {amin:.3g} deg/s at {tmin:.3g} s, AR({fit.ar.order}); "
        f"round trip {'ok' if rt.passed else 'FAILED'} "
        f"(ADEV in band at {int(rt.inside_fit_band.sum())}/{rt.inside_fit_band.size} taus, "
        f"PSD within {np.max(np.abs(rt.psd_db)):.2f} dB)"
    )
    if rec.timing is not None:
        tc = rec.timing
        print(
            f"  timestamps: {tc.rate_hz:.6g} Hz from {tc.n} samples over {tc.span_s:.6g} s (given {tc.given_hz:.6g} Hz,"
            f" {100 * tc.given_error:+.2f} %); median interval {tc.median_dt_s:.4g} s,"
            f" jitter {tc.residual_rms_s:.3g} s RMS"
        )
    for p in paths:
        print(f"  wrote {p}")
    return 0
