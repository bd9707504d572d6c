"""The stated limits of a run, checked up front (``docs/errors.md``, "Limits").

Four kinds:

* **counts**: :data:`MAX_SEEDS`, the runs of one batch (checked by the command-line
  options and the sweep file before anything is built from them);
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
  physical memory); :func:`check_in_memory` is the same refusal for other work whose
  memory is known (a gyro record read whole);
* **disk**: :func:`check_disk` and :func:`check_free_space` refuse an output folder whose
  estimated size (the recording, ``OUTPUT_BYTES`` for the other files) exceeds
  :data:`DISK_FRACTION` of the free space where it goes.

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
    "MAX_SEEDS",
    "MAX_TICKS",
    "MAX_LATENCY_TICKS",
    "MAX_SUBSTEPS",
    "MEMORY_FRACTION",
    "DISK_FRACTION",
    "PROCESS_BYTES",
    "MemoryEstimate",
    "available_memory_bytes",
    "check_latency",
    "estimate_run_bytes",
    "warmup_samples",
    "check_run",
    "check_batch",
    "check_batch_early",
    "check_disk",
    "check_free_space",
    "check_in_memory",
    "recording_bytes",
    "OUTPUT_BYTES",
]

#: Runs of one batch (``--seeds`` of run and compare, a sweep's ``seeds``, ``bench
#: --batch-runs``): the seeds of a batch run in one process, in groups of at most
#: ``sim.core.stream_plan.GROUP_MAX``, each group one MuJoCo batch.
MAX_SEEDS = 10_000
#: Ticks of a run (and of the gyro's start-up calibration), at most: 2^40 (35 years at 1 kHz).
MAX_TICKS = 2**40
#: Gyro latency in control ticks (``gyro.latency_s * control_hz``), at most.
MAX_LATENCY_TICKS = 64
#: Physics steps per control tick (``physics_hz / control_hz``), at most: 1 MHz physics at
#: 1 kHz control.  Every shipped scenario is within 1 % of its 16 kHz metrics at 1-8 kHz
#: (``docs/integration.md``); a tick of 1000 steps already costs ~3 ms of wall time, and a
#: physics_hz of 1e12 would take years for a second of simulated time.
MAX_SUBSTEPS = 1000
#: Share of the available memory one run may plan to use.
MEMORY_FRACTION = 0.8
#: Share of the free disk space where an output folder goes that the output may plan to use.
DISK_FRACTION = 0.8

#: The resident memory of a losim process before its first run, bytes: Python with NumPy,
#: SciPy, MuJoCo, numba, python-control, rerun and losim imported and a scenario resolved
#: (measured 227-233 MB for ``losim run`` and ``losim compare`` on this machine), rounded up.
PROCESS_BYTES = 240 * 2**20
# bytes, measured on quickstart-like scenarios (tracemalloc and peak RSS), rounded up:
#: What a run adds before its ticks count: the numba kernel's compile, MuJoCo's batch, the
#: prediction's grids, the metrics' and the recording's buffers (a 2.5 s quickstart run grew
#: by 182 MB from its resolve to its written output; peak RSS 415-437 MB in all).
_FIXED = 192 * 2**20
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


def check_in_memory(need: int, file, key: str, what: str, fix: str, available: int | None = None) -> int:
    """Refuse (:class:`ScenarioError` naming ``file`` and ``key``) work that needs about
    ``need`` bytes of memory (``what``: "the record, read whole") beyond
    :data:`MEMORY_FRACTION` of ``available`` (default :func:`available_memory_bytes`);
    ``fix`` says what to do.  Return ``need``."""
    have = available_memory_bytes() if available is None else int(available)
    allowed = MEMORY_FRACTION * have
    if need > allowed:
        raise ScenarioError(
            file,
            key,
            f"{what} needs about {_gib(need)} of memory and the machine has {_gib(have)} available; a command may "
            f"plan to use {MEMORY_FRACTION:.0%} of it ({_gib(allowed)}): {fix} (docs/errors.md, Limits)",
        )
    return need


def _own_rss_bytes() -> int:
    """This process's resident memory (``VmRSS`` of ``/proc/self/status``), bytes; 0 if unknown."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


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
    """What a batch needs, bytes: ``total`` (the process, :data:`PROCESS_BYTES`, the run's
    fixed cost and its parts) and ``parts`` by the scenario key that drives it."""

    total: int
    parts: dict[str, int]
    n_ticks: int
    n_runs: int

    @property
    def variable(self) -> int:
        """The parts that grow with the run (ticks, runs, calibration, latency), bytes."""
        return int(sum(self.parts.values()))


def estimate_run_bytes(built, n_runs: int, full_record: bool, keep: bool = False) -> MemoryEstimate:
    """The peak memory of :func:`sim.core.runner.simulate` (and the recording written while it
    runs), for ``n_runs`` runs of the resolved scenario ``built`` (``sim.core.resolve.Resolved``).

    The run streams (``docs/architecture.md``, "Streaming"): the seeds go in groups of
    :func:`sim.core.stream_plan.plan`'s size, the ticks in chunks, so what is held grows with the
    run's length only through the random base-motion records of a group (8 bytes per tick,
    component and seed, and their FFT synthesis), the open windows of the metrics
    (``metrics.window_s``) and the gyro error's history before ``t = 0`` (start-up
    calibration, latency, low-pass warm-up); ``keep=True`` (the library's default) holds
    the whole arrays besides: the record ``(ticks, runs, columns)``, the gyro error and the
    command.  ``built`` needs only its ``scenario`` and its ``gyro`` (merged with its
    preset): the estimate is the same before the scenario is resolved
    (:func:`check_batch_early`).
    """
    from sim.core.resolve import N_SENSOR
    from sim.core.stream_plan import CHUNK_BYTES, plan
    from sim.core.trace import N_REC_BASE

    scn = built.scenario
    n = int(scn.n_ticks)
    fc = float(scn.control_hz)
    group, chunk = plan(built, n_runs, full_record)  # the recorded group carries the sensor row
    d = scn.disturbance
    n_random = len(d.base_rate.random) + len(d.linear_vibration.random)
    # the records, and their synthesis: one spectrum (16 B) and its inverse (8 B) per sample
    base = group * n * 8 * n_random + (min(group, 4) * max(n, 8 * 4096) * 24 if n_random else 0)
    kept = n * (16 + n_runs * 8 * (N_REC_BASE + (N_SENSOR if full_record else 0) + 2)) if keep else 0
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
    fixed = PROCESS_BYTES + _FIXED + 2 * CHUNK_BYTES + group * _PER_SIM + n_runs * _PER_RUN
    return MemoryEstimate(fixed + sum(parts.values()), parts, n, n_runs)


def warmup_samples(gyro, output_hz: float) -> int:
    """Output samples of the gyro low-pass's warm-up before t = 0 (40 time constants of its
    slowest pole, as :func:`models.gyro_signal.gyro_error` synthesises them); 0 without one."""
    from models.gyro import warmup_samples as _warm

    return _warm(gyro.bandwidth_hz, gyro.bandwidth_damping, output_hz)


def check_run(
    built, n_runs: int, full_record: bool, available: int | None = None, keep: bool = False
) -> MemoryEstimate:
    """Refuse (:class:`ScenarioError`) a batch whose :func:`estimate_run_bytes` exceeds
    :data:`MEMORY_FRACTION` of ``available`` (default: :func:`available_memory_bytes` plus
    this process's own resident memory, which the estimate counts in :data:`PROCESS_BYTES`
    and ``MemAvailable`` no longer does)."""
    est = estimate_run_bytes(built, n_runs, full_record, keep)
    have = available_memory_bytes() + _own_rss_bytes() if available is None else int(available)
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


@dataclass(frozen=True)
class _Unresolved:
    """What :func:`check_batch` reads of a resolved scenario, before it is resolved."""

    scenario: object  # sim.core.scenario.Scenario
    gyro: object  # models.gyro.GyroConfig, merged with its preset
    file: Path | None


def check_batch_early(scn, file: Path | None, n_runs: int, full_record: bool) -> MemoryEstimate:
    """:func:`check_batch` of the scenario ``scn`` (read from ``file``) before it is resolved:
    the same refusal, the same numbers, without the gain design and the seconds of imports
    that resolving costs (MuJoCo, numba, python-control); only the gyro is merged with its
    preset (``models.gyro.resolve_gyro``).  ``losim run`` and ``losim validate`` call it
    first."""
    from models.gyro import resolve_gyro

    return check_batch(_Unresolved(scn, resolve_gyro(scn.gyro, file), file), n_runs, full_record)


#: Disk space of each command's output besides its recordings (measured: analyze 0.5 MB,
#: fit-gyro 0.25 MB, denoise 1 MB, compare's PNGs and tables 0.1 MB), bytes, rounded up.
OUTPUT_BYTES = {
    "run": 2**20,
    "compare": 2 * 2**20,
    "analyze": 4 * 2**20,
    "fit-gyro": 4 * 2**20,
    "denoise": 4 * 2**20,
    "sweep": 2 * 2**20,
}
#: A sweep's store, per point still to run (a record is 2-4 KB), bytes.
SWEEP_POINT_BYTES = 16 * 2**10


def recording_bytes(scn, n_traces: int = 1) -> int:
    """``recording.rrd`` of ``n_traces`` runs of the scenario ``scn`` on disk, bytes: every
    tick, up to ``output.recording_max_mb`` for the whole file (a longer run is recorded
    as an envelope beyond its first stretch); 0 with ``output.recording: false``."""
    if not scn.output.recording:
        return 0
    cap = scn.output.recording_max_mb * 1e6  # the file's cap (sim.output.recording_stream)
    return int(min(int(scn.n_ticks) * _RRD_PER_TICK * int(n_traces), cap))


def check_free_space(need: int, out: Path, file, key: str, what: str, fix: str) -> int:
    """Refuse (:class:`ScenarioError` naming ``file`` and ``key``) an output of ``need`` bytes
    (``what``: "the recording") that would not fit in :data:`DISK_FRACTION` of the free
    space where the folder ``out`` goes (its nearest existing ancestor); ``fix`` says what to
    do.  Return ``need``."""
    import shutil

    from sim.core.outdir import existing_ancestor

    anc = existing_ancestor(out)
    try:
        free = shutil.disk_usage(anc).free
    except OSError:
        return need
    if need > DISK_FRACTION * free:
        raise ScenarioError(
            file,
            key,
            f"{what} needs about {_gib(need)} on disk and {anc} has {_gib(free)} free; {fix} (docs/errors.md, Limits)",
        )
    return need


def check_disk(scn, out: Path, file=None, n_traces: int = 1, command: str = "run") -> int:
    """Refuse (:class:`ScenarioError`) an output folder of ``command`` for the scenario
    ``scn`` (a validated Scenario, or a resolved one: its ``.scenario``; read from ``file``)
    whose ``recording.rrd`` (``n_traces`` runs) and other files would not fit in the free
    space of the folder ``out`` goes to, before the run; return the estimate, bytes."""
    if hasattr(scn, "scenario"):  # sim.core.resolve.Resolved
        file = scn.file if file is None else file
        scn = scn.scenario
    rec = recording_bytes(scn, n_traces)
    need = rec + OUTPUT_BYTES[command]
    what = "the recording" if rec else "the output"
    fix = "shorten the run or set output.recording: false" if rec else "free some space or choose another --out"
    if rec:
        return check_free_space(need, out, file, "output.recording", what, fix)
    return check_free_space(need, out, out, "--out", what, fix)
