"""PNGs of a comparison: LOS-error PSD per denoiser and box plots of jitter."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from models.base.ticks import window_ticks  # noqa: E402
from sim.core.trace import AXES  # noqa: E402

__all__ = ["MIN_PSD_SAMPLES", "plot_psd", "plot_boxes"]

#: Fewest samples after the warm-up for a Welch PSD worth plotting.
MIN_PSD_SAMPLES: int = 64


def plot_psd(cr, path: Path) -> None:
    """Welch PSD of the LOS error (after warm-up), averaged over the seeds that finished, per
    denoiser (accumulated while the runs went: ``SimResult.psd``, ``sim.core.metrics_stream``)."""
    fig, axs = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    scn = cr.scenario
    skipped: list[str] = []
    fs = scn.control_hz
    for den, run in cr.runs.items():
        res = run.result
        k0 = window_ticks(scn.metrics.warmup_s, fs)  # where the metrics start
        psd = res.psd
        if psd is None or psd.n_runs == 0 or res.n_done - k0 < MIN_PSD_SAMPLES:
            skipped.append(den)
            continue
        p = psd.total / psd.n_runs
        for a in range(len(AXES)):
            axs[a].loglog(psd.f[1:], p[1:, a], label=den)
    for a, axis in enumerate(AXES):
        axs[a].set_title(f"LOS error PSD, {axis}")
        axs[a].set_xlabel("frequency, Hz")
        axs[a].grid(True, which="both", alpha=0.3)
    if skipped:  # said on the plot, not left as an empty axis
        why = f"no PSD for {', '.join(skipped)}: every run diverged, or under {MIN_PSD_SAMPLES} samples after warm-up"
        fig.text(0.5, 0.01, why, ha="center", fontsize=8, color="tab:red")
    axs[0].set_ylabel("µrad²/Hz")
    axs[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_boxes(cr, path: Path) -> None:
    """Box plots of the per-seed LOS jitter RMS per denoiser and axis."""
    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    names = list(cr.runs)
    for a, axis in enumerate(AXES):
        data = [cr.values(d, axis, "jitter_rms_urad") for d in names]
        data = [v[np.isfinite(v)] for v in data]
        axs[a].boxplot(data, tick_labels=names)
        axs[a].set_title(f"LOS jitter RMS, {axis} ({len(cr.seeds)} seeds)")
        axs[a].set_ylabel("µrad")
        axs[a].tick_params(axis="x", rotation=30)
        axs[a].grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
