"""The offline denoise study's computations: the synthetic part, the recordings, the result.

Holds :class:`StudyResult` (every table as row dicts, the models, the PSDs and the dynamic
trace) and :func:`run_study`; the tables, JSON and plots are written by
:mod:`sim.tools.denoise` (``losim denoise``), the denoisers are made by
:mod:`sim.tools.denoise_filters`, the signal helpers are :mod:`sim.tools.denoise_signals`.

The synthetic part always runs: the ``seed_gyro`` preset (AR(2) + white floor, 250 Hz), 16 s
records as the seed's (§3), one record (seed 0) as "the" Table 1 and 50 independent ones for
its spread.  The preset is calibrated on two of the seed's numbers, the raw std 0.1763 and
the Kalman std 0.0712 deg/s (text of §4; Table 1 prints 0.0675); everything else is a
prediction (docs/denoisers.md).

Records and conventions:

* every record is demeaned before denoising (the seed's raw mean is 5.6e-13: its record was
  demeaned); a BROAD record by the mean of its rest phases (a start-up calibration);
* a file is read by :func:`sim.tools.gyro_record.read_record` (same checks, same errors; a time column
  only checks ``sample_hz`` within 5 %: the MPU6050 log's host timestamps arrive in bursts,
  and the record is taken as uniformly sampled at ``sample_hz``);
* ``kalman-ar2`` and ``kalman-colored`` need a noise model: the preset's for the synthetic
  records, else an AR(2) + white-floor maximum-likelihood fit to the record's static part
  (:func:`sim.tools.denoise_signals.fit_ar2_floor`; the seed's eq. 16 fit alone gives no ``R``);
* ``kalman-colored`` needs a plant: the seed loop's elevation axis
  (``scenarios/paper_rate_noise.yaml``) with a white disturbance torque of
  :data:`sim.tools.denoise_filters.NOMINAL_DISTURBANCE_NM_RTHZ`.  With the drive known
  (synthetic plant-driven records) it gets ``u``; on a recording there is no drive, so it
  runs with ``u = 0`` (row label ``kalman-colored, u=0``): what it does then is the point
  of that row;
* a denoiser spec is ``name[:key=value]...`` (values parsed as YAML), as ``losim compare``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import signal

from filters.kalman_colored import KalmanColoredDenoiser
from filters.kalman_colored_checks import simulate_model
from filters.kalman_colored_model import ColoredPlantParams, KalmanColoredParams, build_model
from filters.wavelet_causal import frequency_response
from models.base.errors import ScenarioError
from models.gyro import GyroConfig, resolve_gyro
from models.gyro_signal import gyro_error
from sim.tools.denoise_filters import (
    NOMINAL_DISTURBANCE_NM_RTHZ,
    DenoiserSpec,
    apply_denoiser,
    build_denoiser,
    colored_params,
    nominal_plant,
    parse_denoisers,
)
from sim.tools.denoise_signals import (
    LOW_BAND_HZ,
    fit_ar2_floor,
    low_band,
    mask_spans,
    optical_rate,
    read_columns,
    rms,
    sine_phasor,
)
from sim.tools.gyro_record import REST_COLUMN, read_record
from sim.tools.gyro_record_checks import fit_failures

__all__ = [
    "SEED_TABLE1",
    "SEED_TEXT_KALMAN_STD_DPS",
    "N_REPEATS",
    "DYNAMIC_HZ",
    "DYNAMIC_AMP_DPS",
    "U0",
    "StudyResult",
    "run_study",
]

#: The seed's Table 1 (deg/s): (mean, std) of the raw record, after Kalman, after the wavelet.
SEED_TABLE1: dict[str, tuple[float, float]] = {
    "raw": (5.6175e-13, 0.1763),
    "kalman-ar2": (5.6213e-4, 0.0675),
    "wavelet": (1.6988e-15, 0.016053),
}
SEED_TEXT_KALMAN_STD_DPS = 0.0712
FREQS_HZ = (1.0, 5.0, 20.0)
SEED_FS = 250.0
SEED_RECORD_S = 16.0
N_REPEATS = 50
DYNAMIC_HZ = 0.5
DYNAMIC_AMP_DPS = 1.0
MOTION_STD_DPS = 1.0
MOTION_S = 120.0
SWEEP_DISTURBANCE = (1e-5, 1e-4, 1e-3, 1e-2)
#: The lowest --sample-hz of a record: the response is read at FREQS_HZ and the low band
#: below LOW_BAND_HZ, which need a rate above twice the highest of them.
MIN_SAMPLE_HZ = 2.0 * max(*FREQS_HZ, LOW_BAND_HZ)
U0 = "kalman-colored, u=0"


# --------------------------------------------------------------------------- study


@dataclass
class StudyResult:
    """Every table of the study as lists of row dicts (deg/s, Hz, deg), plus the models used."""

    table1: list[dict] = field(default_factory=list)
    dynamic: list[dict] = field(default_factory=list)
    error: list[dict] = field(default_factory=list)
    response: list[dict] = field(default_factory=list)
    colored_vs_ar2: list[dict] = field(default_factory=list)
    models: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    psd: dict[str, dict[str, Any]] = field(default_factory=dict)
    dynamic_trace: dict[str, Any] = field(default_factory=dict)


def _stats(y: np.ndarray, fs: float) -> dict[str, float]:
    return {"mean_dps": float(np.mean(y)), "std_dps": float(np.std(y)), "low_std_dps": float(np.std(low_band(y, fs)))}


def _welch(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    return signal.welch(x, fs=fs, nperseg=min(1024, max(64, x.size // 8)))


def _outputs(dens: list[tuple[DenoiserSpec, Any]], x: np.ndarray, u: np.ndarray | None) -> list[tuple[str, np.ndarray]]:
    """``(label, output)`` per denoiser; ``kalman-colored`` twice when a drive is known (with it, u=0)."""
    out = []
    for spec, den in dens:
        if spec.name == "kalman-colored":
            if u is not None:
                out.append(("kalman-colored", apply_denoiser(den, x, u)))
            out.append((U0, apply_denoiser(den, x, None)))
        else:
            out.append((spec.name, apply_denoiser(den, x)))
    return out


def _seed_records(cfg: GyroConfig, n: int, seeds: range) -> np.ndarray:
    e = np.degrees(gyro_error(cfg, list(seeds), n, SEED_FS, SEED_FS)[:, :, 0])  # (n, runs)
    return e - e.mean(axis=0)


def _drive_for_sine(model: Any, f: float, amp_dps: float) -> float:
    """Drive amplitude (plant input units) giving a rate sine of ``amp_dps`` at ``f``."""
    z = np.exp(2j * np.pi * f * model.dt)
    n = model.n
    h = model.c_rate @ np.linalg.solve(z * np.eye(n) - model.phi, model.gamma)
    return math.radians(amp_dps) / abs(h)


def _plant_rate(plant: ColoredPlantParams, fs: float, u: np.ndarray, dist: float, seed: int) -> np.ndarray:
    """True gyro-axis rate (deg/s) of the plant driven by ``u`` plus white disturbance torque."""
    p = KalmanColoredParams(plants=[plant], disturbance_torque_nm_rthz=dist, noise_model="none", white_std_dps=1e-12)
    model = build_model(p, fs)
    _, rate = simulate_model(model, u.size, np.random.default_rng(seed), u)
    return np.degrees(rate)


def _response_rows(dens: list[tuple[DenoiserSpec, Any]], fs: float, noise_dps: float, record: str) -> list[dict]:
    rows = []
    for spec, den in dens:
        fr = frequency_response(
            den, FREQS_HZ, fs, amplitude=math.radians(1.0), noise_std=math.radians(noise_dps), duration_s=16.0
        )
        row = {"record": record, "sample_hz": fs, "denoiser": spec.name, "method": fr.method}
        for f, g, ph in zip(fr.f_hz, fr.gain, fr.phase_lag_deg, strict=True):
            row[f"gain_{f:g}hz"] = float(g)
            row[f"lag_deg_{f:g}hz"] = float(ph)
        if fr.method == "measured":
            row["method"] = f"measured (1 deg/s sine + {noise_dps:.3g} deg/s white)"
        if spec.name == "kalman-colored":
            row["method"] = "transfer function, gyro path H_g (u = 0)"
            rows.append(row)
            row = {**row, "denoiser": "kalman-colored, drive known", "method": "(H_g S + H_u z^-1) / P, own model"}
            m = den.models[0]
            hg, hu = den.transfer_function(0), den.input_transfer_function(0)
            for f in FREQS_HZ:
                z = np.exp(2j * np.pi * f / fs)
                x = np.linalg.solve(z * np.eye(m.n) - m.phi, m.gamma)
                h = (complex(hg(z)) * (m.h @ x) + complex(hu(z)) / z) / (m.c_rate @ x)
                row[f"gain_{f:g}hz"] = float(abs(h))
                row[f"lag_deg_{f:g}hz"] = float(-np.degrees(np.angle(h)))
        rows.append(row)
    return rows


def _synthetic(res: StudyResult, specs: list[DenoiserSpec], plant: ColoredPlantParams) -> None:
    cfg = resolve_gyro(GyroConfig(preset="seed_gyro"))
    noise = cfg.noise
    fs = SEED_FS
    n = int(SEED_RECORD_S * fs)
    dens = [(s, build_denoiser(s, fs, noise, plant)) for s in specs]
    res.models["seed_gyro"] = noise.model_dump()
    res.models["plant"] = plant.model_dump()
    # Table 1: record 0, and the spread over N_REPEATS records
    recs = _seed_records(cfg, n, range(N_REPEATS))
    per: dict[str, list[dict]] = {}
    psd_acc: dict[str, np.ndarray] = {}
    for r in range(recs.shape[1]):
        x = recs[:, r]
        outs = [("raw", x)] + _outputs(dens, x, None)
        for label, y in outs:
            per.setdefault(label, []).append(_stats(y, fs))
            f, p = _welch(y, fs)
            psd_acc[label] = psd_acc.get(label, 0.0) + p / recs.shape[1]
    for label, st in per.items():
        row = {"record": "seed_gyro static 16 s (seed 0)", **st[0]}
        for k in ("mean_dps", "std_dps", "low_std_dps"):
            vals = np.array([s[k] for s in st])
            row[f"{k}_avg{N_REPEATS}"] = float(vals.mean())
            row[f"{k}_sd{N_REPEATS}"] = float(vals.std(ddof=1))
        seed = SEED_TABLE1.get(label)
        row["seed_mean_dps"], row["seed_std_dps"] = seed if seed else (None, None)
        res.table1.append({"denoiser": label, **row})
    res.psd["seed_gyro static"] = {"f_hz": f.tolist(), **{k: v.tolist() for k, v in psd_acc.items()}}
    # 0.5 Hz dynamic test: a plant-driven sine of 1 deg/s (10 s lead-in dropped), seed-gyro noise
    model = build_model(
        KalmanColoredParams(plants=[plant], disturbance_torque_nm_rthz=0.0, noise_model="none", white_std_dps=1e-12),
        fs,
    )
    lead = int(10 * fs)
    tt = (np.arange(n + lead) - lead) / fs
    u_full = _drive_for_sine(model, DYNAMIC_HZ, DYNAMIC_AMP_DPS) * np.sin(2 * np.pi * DYNAMIC_HZ * tt)
    truth = _plant_rate(plant, fs, u_full, 0.0, 0)[lead:]
    u = u_full[lead:]
    t = np.arange(n) / fs
    x = truth + _seed_records(cfg, n, range(1000, 1001))[:, 0]
    sel = t >= 2.0
    res.dynamic_trace = {"t_s": t.tolist(), "truth": truth.tolist(), "raw": x.tolist()}
    for label, y in [("raw", x)] + _outputs(dens, x, u):
        ph = sine_phasor(y[sel], t[sel], DYNAMIC_HZ) / sine_phasor(truth[sel], t[sel], DYNAMIC_HZ)
        e = (y - truth)[sel]
        res.dynamic.append(
            {
                "record": f"seed_gyro + {DYNAMIC_AMP_DPS:g} deg/s at {DYNAMIC_HZ:g} Hz, 16 s",
                "denoiser": label,
                "std_dps": float(np.std(y)),
                "gain_0.5hz": float(abs(ph)),
                "lag_deg_0.5hz": float(-np.degrees(np.angle(ph))),
                "error_rms_dps": rms(e),
                "error_low_rms_dps": rms(low_band(y - truth, fs)[sel]),
            }
        )
        res.dynamic_trace[label] = y.tolist()
    # known motion: plant-driven random rate below 5 Hz + the nominal disturbance, seed-gyro noise
    nm = int(MOTION_S * fs)
    rng = np.random.default_rng(7)
    sos = signal.butter(2, 1.0, fs=fs, output="sos")
    u = signal.sosfilt(sos, rng.standard_normal(nm))
    u *= MOTION_STD_DPS / np.std(_plant_rate(plant, fs, u, 0.0, 0)[int(5 * fs) :])
    truth = _plant_rate(plant, fs, u, NOMINAL_DISTURBANCE_NM_RTHZ, 11)
    x = truth + _seed_records(cfg, nm, range(2000, 2001))[:, 0]
    sel = slice(int(5 * fs), None)
    for label, y in [("raw", x)] + _outputs(dens, x, u):
        e = y - truth
        res.error.append(
            {
                "record": f"seed_gyro + plant-driven rate (std {np.std(truth[sel]):.3g} deg/s, < 5 Hz), {MOTION_S:g} s",
                "denoiser": label,
                "truth_std_dps": float(np.std(truth[sel])),
                "error_rms_dps": rms(e[sel]),
                "error_low_rms_dps": rms(low_band(e, fs)[sel]),
            }
        )
    noise_white = noise.white_floor_std_dps
    res.response += _response_rows(dens, fs, noise_white, "seed_gyro")
    # kalman-colored against kalman-ar2 on the linear plant, noise exactly as modelled
    ar2 = build_denoiser(DenoiserSpec("kalman-ar2"), fs, noise, plant)
    nsw = 100_000
    t = np.arange(nsw) / fs
    for dist in SWEEP_DISTURBANCE:
        kc = KalmanColoredDenoiser(KalmanColoredParams(**colored_params(noise, fs, plant, dist)), fs, 1)
        mdl = kc.models[0]
        drive = _drive_for_sine(mdl, DYNAMIC_HZ, DYNAMIC_AMP_DPS) * np.sin(2 * np.pi * DYNAMIC_HZ * t)
        for label, uu in (("no drive", None), (f"{DYNAMIC_AMP_DPS:g} deg/s at {DYNAMIC_HZ:g} Hz", drive)):
            z, rate = simulate_model(mdl, nsw, np.random.default_rng(3), uu)
            z, rate = np.degrees(z), np.degrees(rate)
            w = slice(2000, None)
            row = {
                "disturbance_nm_rthz": dist,
                "motion": label,
                "rate_std_dps": float(np.std(rate[w])),
                "riccati_error_std_dps": math.degrees(kc.rate_error_std(0)),
                "gyro_path_dc_gain": kc.dc_gain(0),
            }
            for name, y in (
                ("raw", z),
                ("kalman-colored", apply_denoiser(kc, z, uu)),
                (U0, apply_denoiser(kc, z, None)),
                ("kalman-ar2", apply_denoiser(ar2, z)),
            ):
                row[f"{name} error_rms_dps"] = rms((y - rate)[w])
                row[f"{name} error_low_rms_dps"] = rms(low_band(y - rate, fs)[w])
            res.colored_vs_ar2.append(row)


@dataclass
class _Prepared:
    """A record read for the study, its bias removed, and its AR(2) + white floor fit."""

    broad: bool
    cols: dict[str, np.ndarray]
    x: np.ndarray
    bias: float
    rest_idx: np.ndarray
    noise: Any


def _prepare(rec: Any, fs: float) -> _Prepared:
    """Read and fit a record, before the long synthetic part (a record that cannot be fitted
    at ``fs`` is refused first, in one line: ``fit_failures``)."""
    file, column, units = rec.file, rec.column, rec.units
    broad = rec.rest_column is not None
    cols: dict[str, np.ndarray] = {}
    if broad:
        cols = read_columns(file, ["t_s", column, REST_COLUMN, "quat_w", "quat_x", "quat_y", "quat_z"])
        x = cols[column] * (180.0 / math.pi if units == "rps" else 1.0)
        bias = float(np.mean(np.concatenate(rec.segments)))
        x = x - bias
        rest_idx = np.concatenate([np.arange(s, s + len(seg)) for s, seg in zip(rec.starts, rec.segments, strict=True)])
    else:
        x = np.concatenate(rec.segments)
        bias = float(x.mean())
        x = x - bias
        rest_idx = np.arange(x.size)
    with fit_failures(file, column, fs):
        noise = fit_ar2_floor(x[rest_idx] if broad else x, fs)
    return _Prepared(broad, cols, x, bias, rest_idx, noise)


def _real(
    res: StudyResult, specs: list[DenoiserSpec], plant: ColoredPlantParams, rec: Any, fs: float, prep: _Prepared
) -> None:
    column = rec.column
    name = rec.file.name.removesuffix(".gz").removesuffix(".csv") + f"_{column}"
    broad, cols, x, bias, rest_idx, noise = prep.broad, prep.cols, prep.x, prep.bias, prep.rest_idx, prep.noise
    res.models[name] = {
        "ar2_floor_fit": noise.model_dump(),
        "removed_mean_dps": bias,
        "timing": None if rec.timing is None else asdict(rec.timing),
        "quantum_dps": rec.quantum_dps,
        "static_samples": int(rest_idx.size),
    }
    dens = [(s, build_denoiser(s, fs, noise, plant)) for s in specs]
    outs = [("raw", x)] + _outputs(dens, x, None)
    psd: dict[str, Any] = {}
    for label, y in outs:
        ys = y[rest_idx]
        row = {"record": f"{name} (static{' phases' if broad else ''})", "denoiser": label}
        if broad:
            low = np.concatenate(
                [low_band(y[s : s + len(g)], fs) for s, g in zip(rec.starts, rec.segments, strict=True)]
            )
            row.update(mean_dps=float(ys.mean()), std_dps=float(ys.std()), low_std_dps=float(low.std()))
        else:
            row.update(_stats(ys, fs))
        res.table1.append(row)
        segs = [y[s : s + len(g)] for s, g in zip(rec.starts, rec.segments, strict=True)] if broad else [y]
        f, p = _welch(max(segs, key=len), fs)
        psd[label] = p.tolist()
    res.psd[name] = {"f_hz": f.tolist(), **psd}
    res.response += _response_rows(dens, fs, noise.white_floor_std_dps, name)
    if not broad:
        return
    axis = "xyz".index(column.split("_")[1]) if column.split("_")[1] in "xyz" else 0
    quat = np.column_stack([cols[k] for k in ("quat_w", "quat_x", "quat_y", "quat_z")])
    w_opt = np.degrees(optical_rate(cols["t_s"], quat)[:, axis])
    # the reference's residual lag: the shift (samples, parabolic) that maximises the correlation
    move = (cols[REST_COLUMN] == 1) & np.isfinite(w_opt)
    spans = mask_spans(move, int(10 * fs))
    if not spans:
        res.notes.append(f"{name}: no movement phase with 10 s of continuous optical reference")
        return
    lags = np.arange(-8, 9)
    xc = []
    for lag in lags:
        num = den = 0.0
        for a, b in spans:
            g = x[a + 8 : b - 8]
            o = w_opt[a + 8 + lag : b - 8 + lag]
            num += float(np.dot(g - g.mean(), o - o.mean()))
            den += math.sqrt(float(np.dot(g - g.mean(), g - g.mean()) * np.dot(o - o.mean(), o - o.mean())))
        xc.append(num / den)
    i = int(np.argmax(xc))
    y0, y1, y2 = xc[max(i - 1, 0)], xc[i], xc[min(i + 1, len(xc) - 1)]
    frac = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) if (y0 - 2 * y1 + y2) != 0 else 0.0
    lag = float(lags[i] + frac)
    idx = np.arange(x.size, dtype=float)
    ok = np.isfinite(w_opt)
    w_ref = np.interp(idx + lag, idx[ok], w_opt[ok])
    res.models[name]["optical"] = {
        "axis": "xyz"[axis],
        "lag_samples": lag,
        "lag_ms": 1e3 * lag / fs,
        "correlation": float(max(xc)),
        "movement_spans": [[int(a), int(b)] for a, b in spans],
    }
    trim = int(fs)
    for label, y in outs:
        e_all, el_all, ref_all = [], [], []
        for a, b in spans:
            e = y[a:b] - w_ref[a:b]
            e_all.append(e[trim:-trim])
            el_all.append(low_band(e, fs)[trim:-trim])
            ref_all.append(w_ref[a:b][trim:-trim])
        res.error.append(
            {
                "record": f"{name} movement vs optical reference",
                "denoiser": label,
                "truth_std_dps": float(np.std(np.concatenate(ref_all))),
                "error_rms_dps": rms(np.concatenate(e_all)),
                "error_low_rms_dps": rms(np.concatenate(el_all)),
            }
        )


def run_study(files: list[Path], column: str, sample_hz: float, units: str, denoisers: list[str]) -> StudyResult:
    """The whole study (module docstring); raises :class:`ScenarioError` for bad input."""
    specs = parse_denoisers(denoisers)
    if float(sample_hz) <= MIN_SAMPLE_HZ:
        raise ScenarioError(
            "denoise",
            "--sample-hz",
            f"{float(sample_hz):g} Hz is not above {MIN_SAMPLE_HZ:g} Hz: the study reads the records at the "
            f"frequencies {', '.join(f'{f:g}' for f in FREQS_HZ)} Hz and in the band below {LOW_BAND_HZ:g} Hz, "
            "which need a sample rate above twice the highest",
        )
    plant = nominal_plant()
    res = StudyResult()
    # read (and refuse) every input before the long synthetic part
    recs = [read_record(Path(f), column, sample_hz, units) for f in files]
    preps = [_prepare(rec, float(sample_hz)) for rec in recs]  # a record that cannot be fitted: refused now
    _synthetic(res, specs, plant)
    for rec, prep in zip(recs, preps, strict=True):
        _real(res, specs, plant, rec, float(sample_hz), prep)
    return res
