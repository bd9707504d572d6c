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
:mod:`models.characterisation.allan_fit`.

Holds the command (:func:`fit_gyro_main`) and what it writes: the preset dicts
(:func:`preset_dicts`), the JSON report, the plots (:func:`write_outputs`).  The record is
read by :mod:`sim.tools.gyro_record` (the file's layout is described there), the fit and
the round trip are :mod:`sim.tools.gyro_fit`.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from models.base.filename import file_name
from models.base.yamlio import dump_yaml
from models.gyro import GyroConfig
from models.noise import ar_stationary_cov
from sim.tools.gyro_record import REST_COLUMN, REST_TRIM_S, read_record
from sim.tools.gyro_record_checks import fit_failures

if TYPE_CHECKING:  # the fit (allantools, scipy) is imported by the functions that use it: a
    # record refused by read_record (the file, the column, the values) costs no second of imports
    from models.characterisation.allan_fit import AllanFit
    from sim.tools.gyro_fit import GyroFit, RoundTrip

__all__ = [
    "preset_dicts",
    "write_outputs",
    "fit_gyro_main",
]

_DPH = 3600.0  # deg/s -> deg/h
_RRW = 3600.0 * 60.0  # deg/s/sqrt(s) -> deg/h/sqrt(h)
_RAMP = 3600.0**2  # deg/s^2 -> deg/h^2
_PRESET_UNSAFE = re.compile(r"[^A-Za-z0-9_\-]+")  # what a preset name may not hold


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


# ---------------------------------------------------------------------------- output


def _plots(fit: GyroFit, out: Path, name: str) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from models.characterisation import allan_deviation, allan_fit
    from sim.tools.gyro_fit import PRESET_TERMS, log_bins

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
    lo, hi = allan_deviation.chi2_interval(c.avar, a.edf)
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
    return "\n".join(lines) + "\n" + dump_yaml(preset)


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
        f" flicker floor 0.664 B = {allan_fit_floor(a.bias_instability):.4g} deg/s (B: the fitted flicker"
        f" coefficient, what the preset carries); bias instability as data sheets give it (Allan minimum"
        f" / 0.664): {fit.bias_instability_allan_min_dph:.4g} deg/h, Allan minimum {amin:.4g} deg/s at {tmin:.4g} s",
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
            "bias_instability": {
                "fitted_B_dph": fit.b_dph,
                "fitted_B_low95_dph": tr["bias_instability"].low * _DPH,
                "fitted_B_high95_dph": tr["bias_instability"].high * _DPH,
                "allan_minimum_over_0664_dph": fit.bias_instability_allan_min_dph,
                "note": "B is the fitted flicker coefficient (the preset's bias_instability_dph); data sheets "
                "quote the Allan minimum / 0.664, which also holds the white and random-walk terms at its tau",
            },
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
            "data_adev_dps": rt.data_adev.tolist(),
            "ratio_to_data": rt.ratio_to_data.tolist(),
            "ratio_to_data_at_decades": {f"{t:g}": v for t, v in rt.ratio_at_decades().items()},
            "small_tau": rt.small_tau_note(),
        }
    paths.append(out / f"{name}_fit.json")
    paths[-1].write_text(json.dumps(report, indent=1), encoding="utf-8")
    return paths + _plots(fit, out, name)


def preset_name(file: Path, column: str, limit: int = 80) -> str:
    """``<file stem without .csv/.gz>_<column>``, reduced to ``[A-Za-z0-9_-]``; a changed or
    longer one than ``limit`` ends with 8 hex digits of its hash
    (:func:`models.base.filename.file_name`)."""
    stem = Path(file).name
    for ext in (".gz", ".csv"):
        stem = stem.removesuffix(ext)
    return file_name(f"{stem}_{column}", limit, _PRESET_UNSAFE)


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
        Output folder, written atomically (replaced whole when everything is written, see
        :func:`sim.core.atomic.atomic_dir`).

    Returns
    -------
    int
        0.

    Raises
    ------
    ScenarioError
        For bad input (see :func:`read_record`); an ``out`` that
        :func:`sim.core.outdir.check_out_dir` refuses.
    """
    from sim.core.atomic import atomic_dir
    from sim.core.limits import OUTPUT_BYTES, check_free_space
    from sim.core.outdir import check_out_dir

    out = Path(out)
    check_out_dir(out, [file], command="fit-gyro")  # before any work
    check_free_space(
        OUTPUT_BYTES["fit-gyro"], out, out, "--out", "the output", "free some space or choose another --out"
    )
    rec = read_record(Path(file), column, sample_hz, units)
    from sim.tools.gyro_fit import fit_record, round_trip

    with fit_failures(Path(file), column, float(sample_hz)):
        fit = fit_record(rec, float(sample_hz))
        ieee, _ = preset_dicts(fit)
        rt = round_trip(fit, ieee)
    name = preset_name(file, column)
    with atomic_dir(out, "fit-gyro") as tmp:  # the presets never without their report and plots
        paths = [out / p.relative_to(tmp) for p in write_outputs(fit, tmp, name, rt)]
    tmin, amin = fit.allan.allan_minimum
    tr = fit.allan.terms
    print(
        f"{rec.file.name} {column}: ND {fit.nd_dps_rthz:.4g} deg/s/rtHz (ARW {fit.arw_deg_rth:.3g} deg/rth), "
        f"B (fitted) {fit.b_dph:.4g} deg/h [{tr['bias_instability'].low * _DPH:.3g}, "
        f"{tr['bias_instability'].high * _DPH:.3g}], "
        f"bias instability (Allan min / 0.664) {fit.bias_instability_allan_min_dph:.4g} deg/h, "
        f"K {fit.k_dph_rth:.3g} deg/h/rth, Allan min {amin:.3g} deg/s at {tmin:.3g} s, AR({fit.ar.order}); "
        f"round trip {'ok' if rt.passed else 'FAILED'} "
        f"(ADEV in band at {int(rt.inside_fit_band.sum())}/{rt.inside_fit_band.size} taus, "
        f"PSD within {np.max(np.abs(rt.psd_db)):.2f} dB)"
    )
    dec = ", ".join(f"{t:g} s {v:.3f}" for t, v in rt.ratio_at_decades().items())
    print(f"  preset vs data ADEV (simulated / record): {dec}; {rt.small_tau_note()}")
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
