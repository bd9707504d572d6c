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

Holds :func:`denoise_main` and what it writes (:func:`write_outputs`: the CSV tables,
``denoise.json``, the plots) and prints.  The study itself is :mod:`sim.tools.denoise_study`
(its module docstring: what runs, records and conventions).
"""

from __future__ import annotations

import csv
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from sim.tools.denoise_signals import LOW_BAND_HZ
from sim.tools.denoise_study import (
    DYNAMIC_AMP_DPS,
    DYNAMIC_HZ,
    N_REPEATS,
    SEED_TABLE1,
    SEED_TEXT_KALMAN_STD_DPS,
    U0,
    StudyResult,
    run_study,
)

__all__ = [
    "write_outputs",
    "denoise_main",
]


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


def _size(f: Path) -> int:
    try:
        return os.stat(f).st_size
    except OSError:
        return 0  # read_record refuses it


def denoise_main(files: list[Path], column: str, sample_hz: float, units: str, denoisers: list[str], out: Path) -> int:
    """Run the study (module docstring), print its tables, write ``out`` atomically; returns 0.

    Raises
    ------
    ScenarioError
        Unknown denoiser or bad parameter (``--denoisers``); a file, column, rate or unit that
        :func:`sim.tools.gyro_record.read_record` refuses; an ``out`` that
        :func:`sim.core.outdir.check_out_dir` refuses.
    """
    from rich.console import Console

    from sim.core.atomic import atomic_dir
    from sim.core.limits import OUTPUT_BYTES, check_free_space
    from sim.core.outdir import check_out_dir
    from sim.tools.gyro_record import check_records_memory

    out = Path(out)
    check_out_dir(out, files, command="denoise")  # before any work
    check_records_memory([Path(f) for f in files])  # every record, before the first is read
    need = OUTPUT_BYTES["denoise"] + sum(_size(f) for f in files)  # its tables grow with the records
    check_free_space(need, out, out, "--out", "the output", "free some space or choose another --out")
    res = run_study([Path(f) for f in files], column, sample_hz, units, list(denoisers))
    with atomic_dir(out, "denoise") as tmp:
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
