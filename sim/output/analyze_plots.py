"""``losim analyze``'s PNGs: Bode plots of the loop, sensitivity, isolation, jitter budget."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from controllers.freq import unwrapped_phase_deg
from controllers.predict import SOURCES
from sim.core.trace import AXES
from sim.studies.analyze import AnalyzeResult

__all__ = ["plot_bode", "plot_sensitivity", "plot_isolation", "plot_budget"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_bode(res: AnalyzeResult, path: Path) -> None:
    """Open loop ``L`` (magnitude, phase) and closed loop ``T``: model lines, identified dots."""
    plt = _plt()
    fig, axs = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    f = res.bode_f_hz
    for c, axis in enumerate(AXES):
        b = res.bode[axis]
        r = res.reports[axis]
        ax0, ax1, ax2 = axs[0, c], axs[1, c], axs[2, c]
        ax0.semilogx(f, 20 * np.log10(np.abs(b["L"])), label="L model")
        if "L_simulated" in b:
            ax0.semilogx(f, 20 * np.log10(np.abs(b["L_simulated"])), ":", label="L as simulated (MuJoCo integrator)")
        ax1.semilogx(f, unwrapped_phase_deg(b["L"]), label="arg L model")
        if "L_simulated" in b:
            ax1.semilogx(f, unwrapped_phase_deg(b["L_simulated"]), ":", label="as simulated")
        ax2.semilogx(f, 20 * np.log10(np.abs(b["T"])), label="T model (command → rate)")
        if res.identified is not None:
            fi = res.identified.f_hz[axis]
            li = res.identified.loop[axis]
            ax0.semilogx(fi, 20 * np.log10(np.abs(li)), ".", label="L identified (sim)")
            ax1.semilogx(fi, unwrapped_phase_deg(li), ".", label="identified (sim)")
            ax2.semilogx(fi, 20 * np.log10(np.abs(res.identified.closed[axis])), ".", label="T identified (sim)")
        ax0.axhline(0, color="k", lw=0.5)
        ax1.axhline(-180, color="k", lw=0.5)
        ax2.axhline(-3.01, color="k", lw=0.5, ls=":")
        ax0.axvline(r.crossover_hz, color="g", lw=0.7, ls="--")
        ax0.set_title(f"{axis}: PM {r.phase_margin_deg:.1f}°, GM {r.gain_margin_db:.1f} dB, fc {r.crossover_hz:.2f} Hz")
        ax2.set_title(f"bandwidth {r.bandwidth_hz:.2f} Hz, peak {r.resonance_peak_db:.2f} dB", fontsize=9)
        ax0.set_ylabel("|L| dB")
        ax1.set_ylabel("arg L deg")
        ax2.set_ylabel("|T| dB")
        ax2.set_xlabel("frequency Hz")
        ax1.set_ylim(-400, 0)
        ax2.set_ylim(-40, 15)
        for a in (ax0, ax1, ax2):
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize=7)
    fig.suptitle(f"{res.scenario}: loop frequency response")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sensitivity(res: AnalyzeResult, path: Path) -> None:
    """Sensitivity ``|S|``, complementary ``|T|`` and the noise transfer (gyro error → rate)."""
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    f = res.bode_f_hz
    for c, axis in enumerate(AXES):
        b = res.bode[axis]
        a = axs[c]
        a.semilogx(f, 20 * np.log10(np.abs(b["S"])), label="|S| = |1/(1+L)|")
        a.semilogx(f, 20 * np.log10(np.abs(b["T"])), label="|T| command → rate")
        a.semilogx(f, 20 * np.log10(np.abs(b["N"])), "--", label="|N| gyro error → rate")
        a.axhline(0, color="k", lw=0.5)
        a.set_title(axis)
        a.set_xlabel("frequency Hz")
        a.set_ylim(-60, 15)
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    axs[0].set_ylabel("dB")
    fig.suptitle(f"{res.scenario}: sensitivity")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_isolation(res: AnalyzeResult, path: Path) -> None:
    """Predicted isolation curves with the simulator's measured points over them."""
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for c, axis in enumerate(AXES):
        a = axs[c]
        for b, db in res.iso_db[axis].items():
            line = a.semilogx(res.iso_f_hz, db, label=f"{b[2:]} → LOS rate (model)")[0]
            if res.measured is not None and b in res.measured[axis]:
                fm, hm = res.measured[axis][b]
                a.semilogx(
                    fm,
                    20 * np.log10(np.abs(hm)),
                    "o",
                    ms=4,
                    color=line.get_color(),
                    mfc="none",
                    label=f"{b[2:]} measured (sim)",
                )
        a.axvline(res.reports[axis].bandwidth_hz, color="k", lw=0.7, ls=":", label="loop bandwidth")
        a.set_title(f"{axis} (payload-frame LOS rate)")
        a.set_xlabel("frequency Hz")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7)
    axs[0].set_ylabel("isolation dB (LOS rate / base rate)")
    fig.suptitle(f"{res.scenario}: disturbance isolation")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_budget(res: AnalyzeResult, path: Path) -> None:
    """Jitter budget (variance shares per source) and the cumulative PSD of the LOS error."""
    plt = _plt()
    fig, axs = plt.subplots(1, 3, figsize=(14, 4.3))
    p = res.prediction
    srcs = [s for s in SOURCES if any(s in p.axes[a].budget for a in AXES)]
    x = np.arange(len(AXES))
    for j, (key, title) in enumerate(
        (("jitter_urad2", "jitter RMS²"), ("exposure_jitter_urad2", "exposure jitter RMS²"))
    ):
        a = axs[j]
        bottom = np.zeros(len(AXES))
        for s in srcs:
            v = np.array([p.axes[ax].budget.get(s, {}).get(key, 0.0) for ax in AXES])
            a.bar(x, v, bottom=bottom, label=s)
            bottom += v
        a.set_xticks(x, list(AXES))
        a.set_ylabel("µrad²")
        a.set_title(f"{title} by source")
        a.legend(fontsize=7)
    a = axs[2]
    for ax in AXES:
        ap = p.axes[ax]
        a.semilogx(ap.cum_f_hz, np.sqrt(ap.cum_jitter_urad2), label=f"{ax} jitter")
        a.semilogx(ap.cum_f_hz, np.sqrt(ap.cum_exposure_urad2), "--", label=f"{ax} exposure")
    a.set_xlim(1e-3, res.iso_f_hz[-1])
    a.set_xlabel("frequency Hz")
    a.set_ylabel("sqrt(cumulative weighted PSD) µrad")
    a.set_title("cumulative LOS error")
    a.grid(True, which="both", alpha=0.3)
    a.legend(fontsize=7)
    fig.suptitle(f"{res.scenario}: jitter budget")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
