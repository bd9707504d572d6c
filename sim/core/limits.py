"""The stated limits of a run, checked up front (``docs/errors.md``, "Limits").

Two kinds:

* **caps** on what one stage can do in bounded time: the gyro latency in control ticks
  (:data:`MAX_LATENCY_TICKS`, :func:`check_latency`: the linear model carries one delay
  state per tick of latency, and the gain design, margins and prediction cost grows with the
  cube of its states: 0.2 s at 1 kHz took 13 s, 5 s never finished).  :data:`MAX_TICKS` is
  defined here but checked by the schema (:mod:`sim.core.scenario_checks`), before any tick
  is counted;
* **memory**: :func:`estimate_run_bytes` is the one place that says what a batch needs
  (the runner streams: what grows with the run's length is listed there), and
  :func:`check_run` refuses a run whose estimate exceeds :data:`MEMORY_FRACTION` of the
  memory the machine has available (``MemAvailable`` of ``/proc/meminfo``, else the
  physical memory).

Each refusal is a :class:`~models.base.errors.ScenarioError` naming the file, the key that
makes the run big, the estimate or the cap, and what the machine has.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from models.base.errors import ScenarioError

__all__ = [
    "MAX_TICKS",
    "MAX_LATENCY_TICKS",
    "MEMORY_FRACTION",
    "MemoryEstimate",
    "available_memory_bytes",
    "check_latency",
    "estimate_run_bytes",
    "warmup_samples",
    "check_run",
    "check_batch",
    "check_disk",
]

#: Ticks of a run (and of the gyro's start-up calibration), at most: 2^40 (35 years at 1 kHz).
MAX_TICKS = 2**40
#: Gyro latency in control ticks (``gyro.latency_s * control_hz``), at most.
MAX_LATENCY_TICKS = 64
#: Share of the available memory one run may plan to use.
MEMORY_FRACTION = 0.8

# bytes, measured on quickstart-like scenarios (tracemalloc and peak RSS), rounded up:
_FIXED = 128 * 2**20  # the prediction's grids, the kernel's buffers, the recording's writer
_PER_SIM = 2 * 2**20  # one simulation of a MuJoCo batch (its arena is touched only in part)
_PER_RUN = 4096  # a run's metrics, status and reason, kept for the summary
_PER_NOISE_SAMPLE = 128  # the synthesis of a gyro output sample before t = 0 (one run and axis at a time)
_RRD_PER_TICK = 640  # recording.rrd of one run on disk at every tick (measured 350-520 B per tick)


def _gib(x: float) -> str:
    return f"{x / 2**30:.3g} GiB" if x >= 2**30 else f"{x / 2**20:.3g} MiB"


def available_memory_bytes() -> int:
    """What the machine can give a new allocation: ``MemAvailable`` (Linux), else the
    physical memory (``os.sysconf``)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not a POSIX system
        return 2**63


def check_latency(scn, latency_s: float, file: Path | None) -> None:
    """Refuse (:class:`ScenarioError`) a gyro latency of more than :data:`MAX_LATENCY_TICKS`
    control ticks, before the linear model is built; ``latency_s`` from the resolved gyro (a
    preset may set it)."""
    fc = float(scn.control_hz)
    lat = latency_s * fc
    if lat > MAX_LATENCY_TICKS + 1e-9:
        raise ScenarioError(
            file,
            "gyro.latency_s",
            f"{latency_s:g} s is {lat:.4g} control ticks; at most {MAX_LATENCY_TICKS} "
            f"({MAX_LATENCY_TICKS / fc:g} s at control_hz {fc:g}): the linear model (gain design, margins, "
            f"prediction) has one delay state per tick and its cost grows with the cube of its states",
        )


@dataclass(frozen=True)
class MemoryEstimate:
    """What a batch needs, bytes: ``total`` and ``parts`` by the scenario key that drives it."""

    total: int
    parts: dict[str, int]
    n_ticks: int
    n_runs: int


def estimate_run_bytes(built, n_runs: int, full_record: bool, keep: bool = False) -> MemoryEstimate:
    """The peak memory of :func:`sim.core.runner.simulate` (and the recording written while it
    runs), for ``n_runs`` runs of the resolved scenario ``built`` (``sim.core.resolve.Resolved``).

    The run streams (``docs/architecture.md``, "Streaming"): the seeds go in groups of
    :func:`sim.core.runner.plan`'s size, the ticks in chunks, so what is held grows with the
    run's length only through the random base-motion records of a group (8 bytes per tick,
    component and seed, and their FFT synthesis), the open windows of the metrics
    (``metrics.window_s``) and the gyro error's history before ``t = 0`` (start-up
    calibration, latency, low-pass warm-up); ``keep=True`` (the library's default) holds
    the whole arrays besides: the record ``(ticks, runs, columns)``, the gyro error and the
    command.
    """
    from sim.core.resolve import N_SENSOR
    from sim.core.runner import CHUNK_BYTES, plan

    scn = built.scenario
    n = int(scn.n_ticks)
    fc = float(scn.control_hz)
    group, chunk = plan(built, n_runs, full_record and keep)
    d = scn.disturbance
    n_random = len(d.base_rate.random) + len(d.linear_vibration.random)
    # the records, and their synthesis: one spectrum (16 B) and its inverse (8 B) per sample
    base = group * n * 8 * n_random + (min(group, 4) * max(n, 8 * 4096) * 24 if n_random else 0)
    kept = n * (16 + n_runs * 8 * (built.layout.n_rec_base + (N_SENSOR if full_record else 0) + 2)) if keep else 0
    mt = scn.metrics
    m, me = (max(2, round(x * fc)) for x in (mt.window_s, mt.exposure_s))
    windows = group * 16 * (2 * m + me + 4096) * 4  # the open windows, and their work arrays
    fo = float(built.gyro.output_hz or fc)
    hist = group * 2 * 8 + _PER_NOISE_SAMPLE  # kept per run and axis; synthesised one at a time
    cal = math.ceil(built.gyro.startup_calibration_s * fo) * hist
    lat = math.ceil(built.gyro.latency_s * fo) * hist
    warm = warmup_samples(built.gyro, fo) * hist
    parts = {
        "duration_s": base + kept,
        "metrics.window_s": windows,
        "gyro.startup_calibration_s": cal,
        "gyro.latency_s": lat,
        "gyro.bandwidth_hz": warm,
    }
    fixed = _FIXED + 2 * CHUNK_BYTES + group * _PER_SIM + n_runs * _PER_RUN
    return MemoryEstimate(fixed + sum(parts.values()), parts, n, n_runs)


def warmup_samples(gyro, output_hz: float) -> int:
    """Output samples of the gyro low-pass's warm-up before t = 0 (40 time constants of its
    slowest pole, as :func:`models.gyro_signal.gyro_error` synthesises them); 0 without one."""
    from models.gyro_signal import warmup_samples as _warm

    return _warm(gyro.bandwidth_hz, gyro.bandwidth_damping, output_hz)


def check_run(
    built, n_runs: int, full_record: bool, available: int | None = None, keep: bool = False
) -> MemoryEstimate:
    """Refuse (:class:`ScenarioError`) a batch whose :func:`estimate_run_bytes` exceeds
    :data:`MEMORY_FRACTION` of ``available`` (default :func:`available_memory_bytes`)."""
    est = estimate_run_bytes(built, n_runs, full_record, keep)
    have = available_memory_bytes() if available is None else int(available)
    allowed = MEMORY_FRACTION * have
    if est.total > allowed:
        key = max(est.parts, key=est.parts.__getitem__)
        what = f"{est.n_ticks:,} ticks x {n_runs} run{'s' if n_runs != 1 else ''}"
        raise ScenarioError(
            built.file,
            key,
            f"the run needs about {_gib(est.total)} of memory ({what}); this machine has {_gib(have)} available "
            f"and a run may plan to use {MEMORY_FRACTION:.0%} of it ({_gib(allowed)}): shorten the run"
            + (" or use fewer seeds" if n_runs > 1 else "")
            + " (docs/errors.md, Limits)",
        )
    return est


def check_batch(built, n_runs: int, full_record: bool) -> MemoryEstimate:
    """Everything that refuses a batch of ``n_runs`` runs of ``built`` before it is simulated:
    ``output.record_seed_index`` inside the batch
    (:func:`sim.core.scenario_checks.check_record_index`), then the memory
    (:func:`check_run`).  The check of ``losim run`` and ``losim validate``
    (:func:`sim.core.runner.simulate` checks the memory alone, :func:`sim.api.simulate` both);
    return the memory estimate."""
    from sim.core.scenario_checks import check_record_index

    check_record_index(built.scenario, n_runs, built.file)
    return check_run(built, n_runs, full_record)


def check_disk(built, out: Path) -> int:
    """Refuse (:class:`ScenarioError`, key ``--out``) a run whose ``recording.rrd`` would
    not fit in the free space of the folder ``out`` goes to (its nearest existing
    ancestor), before the run; return the estimate, bytes."""
    import shutil

    from sim.core.outdir import existing_ancestor

    scn = built.scenario
    cap = scn.output.recording_max_mb * 1e6  # the recording's cap (sim.output.recording_stream)
    need = int(min(int(scn.n_ticks) * _RRD_PER_TICK, cap) if scn.output.recording else 0) + 2**20
    anc = existing_ancestor(out)
    try:
        free = shutil.disk_usage(anc).free
    except OSError:
        return need
    if need > MEMORY_FRACTION * free:
        raise ScenarioError(
            built.file,
            "output.recording" if scn.output.recording else "--out",
            f"the recording needs about {_gib(need)} on disk and {anc} has {_gib(free)} free; "
            "shorten the run or set output.recording: false (docs/errors.md, Limits)",
        )
    return need
