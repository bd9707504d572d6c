"""``losim denoise``: the seed's offline denoising study, on synthetic and real gyro records.

``denoise_main(files, column, sample_hz, units, denoisers, out)`` writes into ``out``:

* ``table1.csv`` -- the seed's Table 1 (mean and std before and after, deg/s) per record and
  denoiser, plus the std of the band below 5 Hz (``low_std_dps``);
* ``dynamic.csv`` -- the seed's 0.5 Hz dynamic test (Fig. 7 text): gain and phase lag at
  0.5 Hz, error against the true rate, total and below 5 Hz;
* ``error.csv`` -- error against truth on records with known motion: a synthetic
  plant-driven rate below 5 Hz plus the seed-gyro noise, and the BROAD trials against
  their optical reference (movement phases);
* ``response.csv`` -- each denoiser's gain and phase lag at 1, 5 and 20 Hz (per sample rate);
* ``colored_vs_ar2.csv`` -- ``kalman-colored`` against ``kalman-ar2`` on the linear plant
  with the noise exactly as modelled, rate-estimate error below 5 Hz, per disturbance level;
* ``denoise.json`` -- all of it, with the models used; ``psd_<record>.png`` (PSD before and
  after, as the seed's Fig. 5-6) and ``dynamic.png`` (as Fig. 7).

The synthetic part always runs: the ``seed_gyro`` preset (AR(2) + white floor, 250 Hz), 16 s
records as the seed's (§3), one record (seed 0) as "the" Table 1 and 50 independent ones for
its spread.  The preset is calibrated on two of the seed's numbers, the raw std 0.1763 and
the Kalman std 0.0712 deg/s (text of §4; Table 1 prints 0.0675); everything else is a
prediction (docs/denoisers.md).

Records and conventions:

* every record is demeaned before denoising (the seed's raw mean is 5.6e-13: its record was
  demeaned); a BROAD record by the mean of its rest phases (a start-up calibration);
* a file is read by :func:`sim.tools.fitgyro.read_record` (same checks, same errors; a time column
  only checks ``sample_hz`` within 5 %: the MPU6050 log's host timestamps arrive in bursts,
  and the record is taken as uniformly sampled at ``sample_hz``);
* ``kalman-ar2`` and ``kalman-colored`` need a noise model: the preset's for the synthetic
  records, else an AR(2) + white-floor maximum-likelihood fit to the record's static part
  (:func:`fit_ar2_floor`; the seed's eq. 16 fit alone gives no ``R``);
* ``kalman-colored`` needs a plant: the seed loop's elevation axis
  (``scenarios/paper_rate_noise.yaml``) with a white disturbance torque of
  :data:`NOMINAL_DISTURBANCE_NM_RTHZ`.  With the drive known (synthetic plant-driven records)
  it gets ``u``; on a recording there is no drive, so it runs with ``u = 0`` (row label
  ``kalman-colored, u=0``): what it does then is the point of that row;
* a denoiser spec is ``name[:key=value]...`` (values parsed as YAML), as ``losim compare``.
"""

from __future__ import annotations

import csv
import gzip
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize
from pydantic import ValidationError
from scipy import signal

from filters.base import LTIDenoiser
from filters.kalman_ar2 import kalman_ar2_params_from_ar
from filters.kalman_colored import (
    ColoredPlantParams,
    KalmanColoredDenoiser,
    KalmanColoredParams,
    build_model,
    run_lti,
    simulate_model,
)
from filters.registry import REGISTRY, denoiser_class
from filters.spec import parse_denoiser_spec
from filters.wavelet_causal import frequency_response
from models.base.errors import ScenarioError
from models.gyro import ARNoise, GyroConfig, gyro_error, resolve_gyro
from sim.tools.fitgyro import REST_COLUMN, read_record

__all__ = [
    "DEFAULT_DENOISERS",
    "SEED_TABLE1",
    "NOMINAL_DISTURBANCE_NM_RTHZ",
    "DenoiserSpec",
    "parse_denoisers",
    "fit_ar2_floor",
    "nominal_plant",
    "low_band",
    "optical_rate",
    "StudyResult",
    "run_study",
    "denoise_main",
]

DEFAULT_DENOISERS: tuple[str, ...] = ("kalman-ar2", "wavelet", "wavelet-causal", "kalman-colored")
#: The seed's Table 1 (deg/s): (mean, std) of the raw record, after Kalman, after the wavelet.
SEED_TABLE1: dict[str, tuple[float, float]] = {
    "raw": (5.6175e-13, 0.1763),
    "kalman-ar2": (5.6213e-4, 0.0675),
    "wavelet": (1.6988e-15, 0.016053),
}
SEED_TEXT_KALMAN_STD_DPS = 0.0712
LOW_BAND_HZ = 5.0
FREQS_HZ = (1.0, 5.0, 20.0)
SEED_FS = 250.0
SEED_RECORD_S = 16.0
N_REPEATS = 50
DYNAMIC_HZ = 0.5
DYNAMIC_AMP_DPS = 1.0
MOTION_STD_DPS = 1.0
MOTION_S = 120.0
NOMINAL_DISTURBANCE_NM_RTHZ = 1e-4
SWEEP_DISTURBANCE = (1e-5, 1e-4, 1e-3, 1e-2)
PAPER_SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "paper_rate_noise.yaml"
U0 = "kalman-colored, u=0"


# ------------------------------------------------------------------------ denoisers


@dataclass(frozen=True)
class DenoiserSpec:
    """A denoiser name and the parameters given beside it."""

    name: str
    overrides: dict[str, Any] = field(default_factory=dict)


def parse_denoisers(specs: list[str]) -> list[DenoiserSpec]:
    """``name[:key=value]...`` each; refuses unknown names and malformed parameters (``--denoisers``)."""
    out = []
    for spec in specs:
        try:
            name, over = parse_denoiser_spec(spec)
            denoiser_class(name)  # unknown name, broken plug-in
        except ValueError as exc:  # SpecError, DenoiserSpecError
            raise ScenarioError("--denoisers", "", str(exc)) from None
        out.append(DenoiserSpec(name, over))
    if not out:
        raise ScenarioError("--denoisers", "", "no denoiser given")
    return out


def nominal_plant() -> ColoredPlantParams:
    """The seed loop's elevation axis (``scenarios/paper_rate_noise.yaml``), voltage amplifier."""
    from sim.core.resolve import resolve
    from sim.core.scenario import load_scenario

    built = resolve(load_scenario(PAPER_SCENARIO, []), PAPER_SCENARIO)
    lp = built.loops["elevation"]
    return ColoredPlantParams.from_loop_parts(lp.plant, lp.motor, lp.amplifier)


def _colored_params(noise: ARNoise, fs: float, plant: ColoredPlantParams, dist: float) -> dict[str, Any]:
    return {
        "plants": [plant.model_dump()],
        "disturbance_torque_nm_rthz": dist,
        "noise_model": "ar",
        "ar_coefficients": list(noise.coefficients),
        "ar_driving_std_dps": noise.driving_std_dps,
        "model_sample_hz": fs,
        "white_std_dps": noise.white_floor_std_dps,
    }


def _make(spec: DenoiserSpec, fs: float, noise: ARNoise, plant: ColoredPlantParams) -> Any:
    cls = REGISTRY[spec.name]
    base: dict[str, Any] = {}
    if spec.name == "kalman-ar2":
        base = kalman_ar2_params_from_ar(noise, fs).model_dump()
    elif spec.name == "kalman-colored":
        base = _colored_params(noise, fs, plant, NOMINAL_DISTURBANCE_NM_RTHZ)
    try:
        return cls(cls.Params(**{**base, **spec.overrides}), fs, 1)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"])
        raise ScenarioError("--denoisers", "", f"{spec.name}: {loc}: {err['msg']}") from None
    except ValueError as exc:
        raise ScenarioError("--denoisers", "", f"{spec.name}: {exc}") from None


def _apply(den: Any, x_dps: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
    """Denoise a 1-D record in deg/s (the loop's unit is rad/s); ``u[k]`` is the drive held over tick k."""
    xr = np.radians(np.asarray(x_dps, dtype=float))
    if isinstance(den, LTIDenoiser):
        up = None if u is None else np.concatenate([[0.0], np.asarray(u, dtype=float)[:-1]])
        return np.degrees(run_lti(den, xr, up))
    return np.degrees(den.process(xr[:, None, None])[:, 0, 0])


# -------------------------------------------------------------------------- helpers


def low_band(x: np.ndarray, fs: float, f_hz: float = LOW_BAND_HZ) -> np.ndarray:
    """The part of ``x`` below ``f_hz``: zero-phase 4th-order Butterworth (``sosfiltfilt``)."""
    sos = signal.butter(4, f_hz, fs=fs, output="sos")
    return signal.sosfiltfilt(sos, np.asarray(x, dtype=float))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def fit_ar2_floor(x: np.ndarray, fs: float, max_samples: int = 2**18) -> ARNoise:
    """AR(2) intrinsic noise + white floor (the seed's §3-4 model) from a zero-rate record.

    The floor first: the mean periodogram over the top 40 % of the band (seed §3: the
    measurement noise is white over all bands, the intrinsic noise sits low; a free floor is
    not identifiable when the record is nearly white, the AR part can then take it all).
    Then the AR(2) part by maximum likelihood with that floor: Whittle's approximation
    ``sum_j log f(w_j) + I(w_j) / f(w_j)`` over the periodogram ``I`` (the record's start, at
    most ``max_samples`` samples, mean removed), ``f(w) = sigma_w^2 / |1 - a1 e^-jw - a2 e^-2jw|^2
    + sigma_v^2``, over the reflection coefficients (always stationary) and ``log sigma_w``, by
    Nelder-Mead from a double pole at 2 Hz.  The seed's eq. 16 fit alone gives no ``R``.
    """
    from models.noise import ar_stationary_cov

    z = np.asarray(x, dtype=float)[:max_samples]
    z = z - z.mean()
    n = z.size
    per = np.abs(np.fft.rfft(z)) ** 2 / n
    j = np.arange(1, (n - 1) // 2 + 1)
    per = per[j]
    w = 2 * np.pi * j / n
    e1, e2 = np.exp(-1j * w), np.exp(-2j * w)
    var = float(z.var())
    floor_var = float(np.mean(per[w > 0.6 * np.pi]))
    floor_var = min(max(floor_var, 1e-9 * var), var)
    sv = math.sqrt(floor_var)

    def model(th: np.ndarray) -> tuple[list[float], float]:
        k1, k2 = np.tanh(th[0]), np.tanh(th[1])
        return [float(k1 * (1 - k2)), float(k2)], float(np.exp(th[2]))

    def nll(th: np.ndarray) -> float:
        a, sw = model(th)
        f = sw * sw / np.abs(1.0 - a[0] * e1 - a[1] * e2) ** 2 + sv * sv
        return float(np.sum(np.log(f) + per / f))

    r = math.exp(-2 * math.pi * 2.0 / fs)
    a1, a2 = 2 * r, -r * r
    sx2 = max(var - floor_var, 1e-3 * var)
    sw0 = math.sqrt(sx2 / ar_stationary_cov([a1, a2], 1.0)[0, 0])
    th0 = np.array([np.arctanh(a1 / (1 - a2)), np.arctanh(a2), math.log(sw0)])
    best = scipy.optimize.minimize(
        nll, th0, method="Nelder-Mead", options={"maxiter": 4000, "xatol": 1e-7, "fatol": 1e-9}
    )
    a, sw = model(best.x)
    return ARNoise(model="ar", coefficients=a, driving_std_dps=sw, sample_hz=fs, white_floor_std_dps=sv)


def optical_rate(t: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """Body-frame angular rate from orientation samples: ``rotvec(R_k^-1 R_{k+1}) / dt`` at the
    midpoints, interpolated back to the samples (NaN where either neighbour is missing)."""
    from scipy.spatial.transform import Rotation

    q = np.asarray(quat_wxyz, dtype=float)
    ok = np.all(np.isfinite(q), axis=1)
    qq = np.where(ok[:, None], q[:, [1, 2, 3, 0]], [0.0, 0.0, 0.0, 1.0])
    rot = Rotation.from_quat(qq)
    w_mid = (rot[:-1].inv() * rot[1:]).as_rotvec() / np.diff(t)[:, None]
    w_mid[~(ok[:-1] & ok[1:])] = np.nan
    out = np.full((t.size, 3), np.nan)
    out[1:-1] = 0.5 * (w_mid[:-1] + w_mid[1:])
    return out


def _spans(mask: np.ndarray, min_len: int) -> list[tuple[int, int]]:
    m = np.concatenate(([0], mask.astype(np.int8), [0]))
    e = np.flatnonzero(np.diff(m))
    return [(a, b) for a, b in zip(e[::2], e[1::2], strict=True) if b - a >= min_len]


def _sine_phasor(y: np.ndarray, t: np.ndarray, f: float) -> complex:
    basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
    (s, c, _), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return complex(s, c)


def _read_columns(file: Path, names: list[str]) -> dict[str, np.ndarray]:
    """Columns of a (gzipped) CSV as floats, NaN allowed (``read_record`` has checked the file)."""
    raw = Path(file).read_bytes()
    text = (gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw).decode("utf-8").splitlines()
    body = [ln for ln in text if ln.strip() and not ln.startswith("#")]
    hdr = [c.strip() for c in body[0].split(",")]
    idx = [hdr.index(n) for n in names]
    rows = np.array([[float(v) for v in ln.split(",")] for ln in body[1:]])
    return {n: rows[:, i] for n, i in zip(names, idx, strict=True)}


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
                out.append(("kalman-colored", _apply(den, x, u)))
            out.append((U0, _apply(den, x, None)))
        else:
            out.append((spec.name, _apply(den, x)))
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
    dens = [(s, _make(s, fs, noise, plant)) for s in specs]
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
        ph = _sine_phasor(y[sel], t[sel], DYNAMIC_HZ) / _sine_phasor(truth[sel], t[sel], DYNAMIC_HZ)
        e = (y - truth)[sel]
        res.dynamic.append(
            {
                "record": f"seed_gyro + {DYNAMIC_AMP_DPS:g} deg/s at {DYNAMIC_HZ:g} Hz, 16 s",
                "denoiser": label,
                "std_dps": float(np.std(y)),
                "gain_0.5hz": float(abs(ph)),
                "lag_deg_0.5hz": float(-np.degrees(np.angle(ph))),
                "error_rms_dps": _rms(e),
                "error_low_rms_dps": _rms(low_band(y - truth, fs)[sel]),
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
                "error_rms_dps": _rms(e[sel]),
                "error_low_rms_dps": _rms(low_band(e, fs)[sel]),
            }
        )
    noise_white = noise.white_floor_std_dps
    res.response += _response_rows(dens, fs, noise_white, "seed_gyro")
    # kalman-colored against kalman-ar2 on the linear plant, noise exactly as modelled
    ar2 = _make(DenoiserSpec("kalman-ar2"), fs, noise, plant)
    nsw = 100_000
    t = np.arange(nsw) / fs
    for dist in SWEEP_DISTURBANCE:
        kc = KalmanColoredDenoiser(KalmanColoredParams(**_colored_params(noise, fs, plant, dist)), fs, 1)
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
                ("kalman-colored", _apply(kc, z, uu)),
                (U0, _apply(kc, z, None)),
                ("kalman-ar2", _apply(ar2, z)),
            ):
                row[f"{name} error_rms_dps"] = _rms((y - rate)[w])
                row[f"{name} error_low_rms_dps"] = _rms(low_band(y - rate, fs)[w])
            res.colored_vs_ar2.append(row)


def _real(res: StudyResult, specs: list[DenoiserSpec], plant: ColoredPlantParams, rec: Any, fs: float) -> None:
    file, column, units = rec.file, rec.column, rec.units
    name = rec.file.name.removesuffix(".gz").removesuffix(".csv") + f"_{column}"
    broad = rec.rest_column is not None
    if broad:
        cols = _read_columns(file, ["t_s", column, REST_COLUMN, "quat_w", "quat_x", "quat_y", "quat_z"])
        x = cols[column] * (180.0 / math.pi if units == "rps" else 1.0)
        bias = float(np.mean(np.concatenate(rec.segments)))
        x = x - bias
        rest_idx = np.concatenate([np.arange(s, s + len(seg)) for s, seg in zip(rec.starts, rec.segments, strict=True)])
    else:
        x = np.concatenate(rec.segments)
        bias = float(x.mean())
        x = x - bias
        rest_idx = np.arange(x.size)
    noise = fit_ar2_floor(x[rest_idx] if broad else x, fs)
    res.models[name] = {
        "ar2_floor_fit": noise.model_dump(),
        "removed_mean_dps": bias,
        "timing": None if rec.timing is None else asdict(rec.timing),
        "quantum_dps": rec.quantum_dps,
        "static_samples": int(rest_idx.size),
    }
    dens = [(s, _make(s, fs, noise, plant)) for s in specs]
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
    spans = _spans(move, int(10 * fs))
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
                "error_rms_dps": _rms(np.concatenate(e_all)),
                "error_low_rms_dps": _rms(np.concatenate(el_all)),
            }
        )


def run_study(files: list[Path], column: str, sample_hz: float, units: str, denoisers: list[str]) -> StudyResult:
    """The whole study (module docstring); raises :class:`ScenarioError` for bad input."""
    specs = parse_denoisers(denoisers)
    plant = nominal_plant()
    res = StudyResult()
    # read (and refuse) every input before the long synthetic part
    recs = [read_record(Path(f), column, sample_hz, units) for f in files]
    _synthetic(res, specs, plant)
    for rec in recs:
        _real(res, specs, plant, rec, float(sample_hz))
    return res


# --------------------------------------------------------------------------- output


def _write_csv(path: Path, rows: list[dict]) -> None:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def _plots(res: StudyResult, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for rec, d in res.psd.items():
        fig, ax = plt.subplots(figsize=(8, 5))
        f = np.asarray(d["f_hz"])
        for label, p in d.items():
            if label == "f_hz":
                continue
            ax.loglog(f[1:], np.asarray(p)[1:], lw=1.6 if label == "raw" else 1.0, label=label)
        ax.axvline(LOW_BAND_HZ, color="0.5", ls=":", lw=1)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("one-sided PSD [(deg/s)$^2$/Hz]")
        ax.set_title(f"{rec}: PSD before and after (seed Fig. 5-6)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in rec)
        paths.append(out / f"psd_{safe}.png")
        fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
        plt.close(fig)
    d = res.dynamic_trace
    if d:
        fig, ax = plt.subplots(figsize=(9, 5))
        t = np.asarray(d["t_s"])
        sel = t <= 8.0
        for label, y in d.items():
            if label == "t_s":
                continue
            if label == "truth":
                ax.plot(t[sel], np.asarray(y)[sel], "k-", lw=2.2, label=label, zorder=10)
            else:
                ax.plot(t[sel], np.asarray(y)[sel], lw=0.9, label=label)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("rate [deg/s]")
        ax.set_title(f"{DYNAMIC_AMP_DPS:g} deg/s at {DYNAMIC_HZ:g} Hz + seed_gyro noise (seed Fig. 7)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
        paths.append(out / "dynamic.png")
        fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
        plt.close(fig)
    return paths


def _tables(res: StudyResult) -> list[Any]:
    from rich.table import Table

    def fmt(v: Any) -> str:
        return "" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))

    out = []
    specs = [
        ("Table 1 (deg/s): mean and std before/after, std below 5 Hz", res.table1,
         ["record", "denoiser", "mean_dps", "std_dps", "low_std_dps", f"std_dps_avg{N_REPEATS}",
          f"std_dps_sd{N_REPEATS}", "seed_std_dps"]),
        ("0.5 Hz dynamic test", res.dynamic,
         ["denoiser", "std_dps", "gain_0.5hz", "lag_deg_0.5hz", "error_rms_dps", "error_low_rms_dps"]),
        ("Error against truth (deg/s)", res.error,
         ["record", "denoiser", "truth_std_dps", "error_rms_dps", "error_low_rms_dps"]),
        ("Gain and phase lag at 1, 5, 20 Hz", res.response,
         ["record", "denoiser", "gain_1hz", "lag_deg_1hz", "gain_5hz", "lag_deg_5hz", "gain_20hz", "lag_deg_20hz"]),
        ("kalman-colored vs kalman-ar2 below 5 Hz (linear plant, noise as modelled; deg/s)", res.colored_vs_ar2,
         ["disturbance_nm_rthz", "motion", "rate_std_dps", "raw error_low_rms_dps", "kalman-colored error_low_rms_dps",
          f"{U0} error_low_rms_dps", "kalman-ar2 error_low_rms_dps"]),
    ]  # fmt: skip
    for title, rows, cols in specs:
        if not rows:
            continue
        t = Table(title=title)
        for c in cols:
            t.add_column(c, justify="left" if c in ("record", "denoiser", "motion") else "right")
        for r in rows:
            t.add_row(*(fmt(r.get(c)) for c in cols))
        out.append(t)
    return out


def write_outputs(res: StudyResult, out: Path) -> list[Path]:
    """CSV tables, ``denoise.json`` and the PNGs into ``out``; returns the paths."""
    from sim.core.results import write_json

    paths = []
    for name in ("table1", "dynamic", "error", "response", "colored_vs_ar2"):
        rows = getattr(res, name)
        if rows:
            paths.append(out / f"{name}.csv")
            _write_csv(paths[-1], rows)
    data = {k: getattr(res, k) for k in ("table1", "dynamic", "error", "response", "colored_vs_ar2", "models", "notes")}
    data["seed_table1"] = {k: {"mean_dps": m, "std_dps": s} for k, (m, s) in SEED_TABLE1.items()}
    data["seed_text_kalman_std_dps"] = SEED_TEXT_KALMAN_STD_DPS
    data["calibrated_on"] = ["raw std 0.1763 deg/s", "Kalman std 0.0712 deg/s (seed §4 text)"]
    paths.append(out / "denoise.json")
    write_json(paths[-1], data)
    return paths + _plots(res, out)


def denoise_main(files: list[Path], column: str, sample_hz: float, units: str, denoisers: list[str], out: Path) -> int:
    """Run the study (module docstring), print its tables, write ``out`` atomically; returns 0.

    Raises
    ------
    ScenarioError
        Unknown denoiser or bad parameter (``--denoisers``); a file, column, rate or unit that
        :func:`sim.tools.fitgyro.read_record` refuses; ``out`` naming a file (``--out``).
    """
    from rich.console import Console

    from sim.core.results import atomic_dir

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ScenarioError(out, "--out", "exists and is not a folder")
    res = run_study([Path(f) for f in files], column, sample_hz, units, list(denoisers))
    with atomic_dir(out) as tmp:
        write_outputs(res, tmp)
    console = Console(width=None if sys.stdout.isatty() else 200)
    for t in _tables(res):
        console.print(t)
    for n in res.notes:
        console.print(f"note: {n}")
    console.print(
        f"wrote {out}/table1.csv, dynamic.csv, error.csv, response.csv, colored_vs_ar2.csv, denoise.json, *.png"
    )
    return 0
