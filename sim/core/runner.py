"""Run the closed loop of a resolved scenario on MuJoCo batches, streaming (one code path for 1..N runs).

The tick order is stated once, in ``sim.core.kernel`` (and ``docs/conventions.md`` §6):
sample gyro -> denoise -> control law -> hold the drive -> advance physics.  The physics
is a persistent MuJoCo batch (``mjbatch.h``, through ``sim.core.cbatch``) stepped ``n_sub``
substeps per tick with ``stage=mjSTAGE_VEL``, so the sensor data read at tick ``k`` are
current at ``t_k`` (not one substep old, as after a bare ``mj_step``).  A single run is a
batch of one.  Without a Python block the compiled ``run`` of the kernel steps the ticks
between two checks, the batch included, with no Python between ticks; a Python denoiser
is stepped from Python between the kernel's ``sense`` and ``actuate``.

Streaming (``docs/architecture.md``, "Streaming"): the seeds run in groups
(:func:`sim.core.stream_plan.plan`: at most ``GROUP_MAX`` seeds, fewer when their random
base motion is long), each group one batch (``sim.core.batch_loop``), its ticks in chunks
of the plan's ``chunk`` ticks.  Each chunk feeds the metric accumulators
(``sim.core.metrics_stream``), optionally the LOS-error PSD, the recording of one run
(a :class:`TraceSink`) and, with ``keep=True``, the whole arrays.  A run draws only from
its own seed's streams, so the groups and the chunks change no number: the metrics are
those of the whole arrays (``sim.core.metrics.axis_metrics``; the variances to ~1e-15).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from filters.base import Denoiser
from models.base.axes import AXES
from models.base_motion import BaseMotionStream
from models.gyro_stream import GyroErrorStream
from sim.core.batch_loop import Chunk, Consumer, GroupInputs, command_rows, run_group
from sim.core.limits import check_run
from sim.core.metrics_stream import LosStream, MetricsAccumulator, WelchAccumulator
from sim.core.quiet import quiet_mujoco
from sim.core.resolve import N_SENSOR, SENSOR_OFFSETS, Resolved
from sim.core.scenario import Scenario
from sim.core.stream_plan import CHECK_TICKS, plan
from sim.core.trace import RunTrace

__all__ = ["SimResult", "LosPsd", "TraceSink", "simulate", "plan", "command_array", "trace_rows", "SENSOR_OFFSETS"]


def command_array(scn: Scenario) -> np.ndarray:
    """Rate command ``(n_ticks, 2)`` in rad/s at the ticks (payload-frame axes)."""
    return command_rows(scn, 0, scn.n_ticks)


@dataclass
class LosPsd:
    """Welch PSD of the LOS error after the warm-up, summed over the runs that finished:
    ``f (n_freq,)`` Hz, ``total (n_freq, 2)`` µrad²/Hz, ``n_runs``; the mean is ``total / n_runs``."""

    f: np.ndarray
    total: np.ndarray
    n_runs: int


class TraceSink(Protocol):
    """Where the recorded run's trace goes, chunk by chunk (``sim.output.recording_stream``)."""

    def add(self, rows: RunTrace, k0: int) -> None:
        """The rows of ticks ``k0 ..`` (a :class:`RunTrace` of those ticks)."""

    def end(self, n_rec: int) -> None:
        """The trace is complete: ``n_rec`` ticks were recorded."""


@dataclass
class SimResult:
    """The outcome of a batch run (SI).

    ``status`` is -1 for a run that finished, else the tick at which it diverged, with
    ``reasons``; ``n_done`` the ticks simulated (fewer only when every run ended early).
    ``metrics`` maps each metric of ``sim.core.metrics.axis_metrics`` to ``(runs, 2)``
    (None: the run was too short for the warm-up and a window).  With ``keep=True`` the
    whole arrays are kept too: ``rec`` ``(n_ticks, runs, n_rec)`` (the ``sim.core.kernel``
    column layout), ``gyro_err`` ``(n_ticks, runs, 2)``, ``cmd`` ``(n_ticks, 2)``; else they
    are None.  ``psd`` is the LOS-error PSD when asked for.
    """

    built: Resolved
    seeds: list[int]
    status: np.ndarray
    reasons: dict[int, str] = field(default_factory=dict)
    n_done: int = 0
    metrics: dict[str, np.ndarray] | None = None
    rec: np.ndarray | None = None
    gyro_err: np.ndarray | None = None
    cmd: np.ndarray | None = None
    psd: LosPsd | None = None
    #: The recording of the recorded run (a temporary file, ``sim.api.simulate``), and
    #: whether one was made (None with ``recorded``: the run ended within two ticks).
    recording: Path | None = None
    recorded: bool = False

    def _arrays(self) -> np.ndarray:
        if self.rec is None:
            raise ValueError(
                "this run kept no arrays (simulated with keep=False: metrics and recording only); "
                "simulate(..., keep=True) keeps them"
            )
        return self.rec

    def signal(self, name: str) -> np.ndarray:
        """A recorded signal ``(n_ticks, runs, 2)`` (SI), by name (``w_true``, ``g``, ``yf``, ``drive``)."""
        c = self.built.layout.record[name]
        return self._arrays()[:, :, c : c + 2]

    @property
    def quat(self) -> np.ndarray:
        """Payload quaternion ``(n_ticks, runs, 4)`` (w, x, y, z)."""
        c = self.built.layout.quat_col
        return self._arrays()[:, :, c : c + 4]

    @property
    def sensors(self) -> np.ndarray:
        """The whole sensor row ``(n_ticks, runs, N_SENSOR)`` of a full record."""
        return self._arrays()[:, :, self.built.layout.n_rec_base :]

    @property
    def time_s(self) -> np.ndarray:
        """Tick times, s."""
        return np.arange(self.built.scenario.n_ticks) / self.built.scenario.control_hz

    def trace(self, i: int, n: int | None = None) -> RunTrace:
        """The :class:`RunTrace` of run ``i``, its first ``n`` ticks (default ``n_done``;
        needs ``keep=True`` and ``full_record=True``)."""
        nd = self.n_done if n is None else n
        rec = self._arrays()
        if rec.shape[2] <= self.built.layout.n_rec_base:
            raise ValueError("trace() needs simulate(..., full_record=True)")
        los = LosStream(self.built.scenario.control_hz)(self.quat[:nd, i : i + 1], self.cmd[:nd])[:, 0]
        return trace_rows(self.built, rec[:nd, i], self.cmd[:nd], los, 0, _trace_name(self.built, self.seeds[i]))


def _trace_name(built: Resolved, seed: int) -> str:
    return f"{built.scenario.name}/{built.scenario.denoiser.name}/seed{seed}"


def trace_rows(built: Resolved, rec: np.ndarray, cmd: np.ndarray, los: np.ndarray, k0: int, name: str) -> RunTrace:
    """The :class:`RunTrace` of one run's full-record rows ``rec (c, n_rec)`` at the ticks
    ``k0 ..``, with the command ``(c, 2)`` and the LOS error ``(c, 2)`` rad of those ticks."""
    lay = built.layout
    c = rec.shape[0]
    s = rec[:, lay.n_rec_base :]
    o = SENSOR_OFFSETS
    d = np.degrees

    def sig(nm: str) -> np.ndarray:
        return rec[:, lay.record[nm] : lay.record[nm] + 2]

    w_true = sig("w_true")
    torque = s[:, o["motor_torque"] : o["motor_torque"] + 2]
    kk = np.array([built.motors[a].k for a in AXES])
    out = sig("drive")
    if built.scenario.motor.amplifier.mode == "voltage":
        volt = out
    else:  # the driver's voltage v = (R/K) tau + K w (dcmotor current mode)
        rr = np.array([built.motors[a].resistance_ohm for a in AXES])
        volt = rr / kk * out + kk * w_true
    return RunTrace(
        time_s=np.arange(k0, k0 + c) / built.scenario.control_hz,
        rate_true_dps=d(w_true),
        gyro_raw_dps=d(sig("g")),
        gyro_denoised_dps=d(sig("yf")),
        command_dps=d(cmd),
        los_error_urad=los * 1e6,
        motor_voltage_v=np.array(volt),
        motor_current_a=torque / kk,
        base_rate_dps=d(s[:, o["base_gyro"] : o["base_gyro"] + 3]),
        base_pos_m=s[:, o["base_pos"] : o["base_pos"] + 3].copy(),
        base_quat_wxyz=s[:, o["base_quat"] : o["base_quat"] + 4].copy(),
        yoke_quat_wxyz=s[:, o["yoke_quat"] : o["yoke_quat"] + 4].copy(),
        payload_pos_m=s[:, o["payload_pos"] : o["payload_pos"] + 3].copy(),
        payload_quat_wxyz=s[:, o["payload_quat"] : o["payload_quat"] + 4].copy(),
        name=name,
    )


def simulate(
    built: Resolved,
    seeds: Sequence[int],
    *,
    full_record: bool = False,
    denoiser: Denoiser | None = None,
    nthread: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    keep: bool = True,
    record: tuple[int, TraceSink] | None = None,
    psd: bool = False,
    chunk: int | None = None,
    group: int | None = None,
) -> SimResult:
    """Run the closed loop for one run per seed.

    Parameters
    ----------
    built
        From :func:`sim.core.resolve.resolve`.
    seeds
        One seed per run (run ``i`` draws only from streams of ``seeds[i]``).
    full_record
        Keep the whole sensor row (poses, base rate, motor torque) in ``rec`` for traces
        (with ``keep``).
    denoiser
        A denoiser instance (default: the scenario's).
    keep
        Keep the whole arrays (``rec``, ``gyro_err``, ``cmd``): memory grows with ticks x
        runs.  ``False`` streams: metrics, PSD and recording only, in bounded memory.
    record
        ``(i, sink)``: run ``i``'s trace goes to ``sink`` as the run goes (:class:`TraceSink`).
    psd
        Accumulate the LOS-error PSD (``SimResult.psd``).
    chunk, group
        Ticks per chunk and seeds per group (default :func:`plan`); they change no number.
    """
    # MuJoCo's own warning handler prints to stdout and appends to MUJOCO_LOG.TXT in the
    # working folder (outside the output folder); its warnings end the run through the
    # batch's counters instead (batch_loop._InstabilityWatch), so the text is dropped here
    with quiet_mujoco():
        return _simulate(built, seeds, full_record, denoiser, nthread, progress, keep, record, psd, chunk, group)


class _Keep(Consumer):
    """Copies each chunk into the whole arrays (``keep=True``), runs ``g0 ..`` of the batch."""

    def __init__(self, rec: np.ndarray, gerr: np.ndarray, cmd: np.ndarray, g0: int) -> None:
        self.rec, self.gerr, self.cmd, self.g0 = rec, gerr, cmd, g0

    def add(self, c: Chunk) -> None:
        r = slice(c.k0, c.k0 + c.n)
        g = slice(self.g0, self.g0 + c.rec.shape[1])
        self.rec[r, g] = c.rec[:, :, : self.rec.shape[2]]
        self.gerr[r, g] = c.gerr
        self.cmd[r] = c.cmd


class _Metrics(Consumer):
    def __init__(self, acc: MetricsAccumulator, w_col: int, welch: WelchAccumulator | None) -> None:
        self.acc, self.w_col, self.welch = acc, w_col, welch

    def add(self, c: Chunk) -> None:
        with np.errstate(all="ignore"):  # an overflow is reported as such (non-finite metrics), not warned
            self.acc.add(c.k0, c.los, c.rec[:, :, self.w_col : self.w_col + 2], c.cmd, c.gerr)
            if self.welch is not None:
                self.welch.add(c.k0, c.los)


class _Feed(Consumer):
    """Run ``i``'s rows to a :class:`TraceSink`, up to the tick it ended at; the last chunk is
    held back until :meth:`end` (the metrics may end the run at its last tick)."""

    def __init__(self, built: Resolved, i: int, sink: TraceSink, name: str) -> None:
        self.built, self.i, self.sink, self.name = built, i, sink, name
        self.pending: RunTrace | None = None
        self.k0 = 0

    def add(self, c: Chunk) -> None:
        st = int(c.status[self.i])
        stop = c.n if st < 0 else max(0, min(c.n, st - c.k0))
        if stop == 0:
            return
        rows = trace_rows(self.built, c.rec[:stop, self.i], c.cmd[:stop], c.los[:stop, self.i], c.k0, self.name)
        if self.pending is not None:
            self.sink.add(self.pending, self.k0)
        self.pending, self.k0 = rows, c.k0

    def end(self, n_rec: int) -> None:
        """The run's recording ends at ``n_rec`` ticks (nothing is recorded of a run that
        ended within its first two ticks, as before streaming)."""
        if self.pending is not None and n_rec > self.k0 and n_rec > 1:
            keep = n_rec - self.k0
            p = self.pending
            cut = {f: getattr(p, f)[:keep] for f in p.__dataclass_fields__ if f not in ("name", "meta")}
            self.sink.add(RunTrace(**cut, name=p.name, meta=p.meta), self.k0)
        self.pending = None
        self.sink.end(n_rec)


def _simulate(built, seeds, full_record, denoiser, nthread, progress, keep, record, psd, chunk, group) -> SimResult:
    scn = built.scenario
    seeds = [int(s) for s in seeds]
    n = len(seeds)
    n_ticks = scn.n_ticks
    if denoiser is not None:
        built = built.with_denoiser(denoiser)
    lay = built.layout
    # refused up front (the memory with its estimate); a batch may be part of a larger one
    # (compare's tasks), so output.record_seed_index is sim.api.simulate's to check
    check_run(built, n, full_record, keep=keep)
    # the group holding the recorded run carries the whole sensor row (the _Feed below)
    g_size, c_size = plan(built, n, full_record and (keep or record is not None))
    group, chunk = group or g_size, chunk or c_size
    if chunk < CHECK_TICKS or chunk % CHECK_TICKS or group < 1:
        raise ValueError(f"chunk: a positive multiple of {CHECK_TICKS} ticks, group >= 1; got {chunk}, {group}")
    nrec_full = lay.n_rec_base + N_SENSOR
    nrec_keep = lay.n_rec_base + (N_SENSOR if full_record else 0)
    kept = (np.zeros((n_ticks, n, nrec_keep)), np.zeros((n_ticks, n, 2)), np.zeros((n_ticks, 2))) if keep else None
    status = np.full(n, -1, dtype=np.int64)
    reasons: dict[int, str] = {}
    metrics: dict[str, np.ndarray] = {}
    psd_total: LosPsd | None = None
    mt = scn.metrics
    n_groups = -(-n // group)
    n_done = 0
    scen_dir = built.file.parent if built.file is not None else Path.cwd()
    batches: dict = {}  # one MuJoCo batch (sim.core.cbatch) per group size, reused by the next group
    for gi, g0 in enumerate(range(0, n, group)):
        gs = seeds[g0 : g0 + group]
        g = len(gs)
        acc = MetricsAccumulator(g, n_ticks, scn.control_hz, mt.warmup_s, mt.window_s, mt.exposure_s)
        welch = WelchAccumulator(g, n_ticks, scn.control_hz, mt.warmup_s) if psd else None
        cons: list[Consumer] = [_Metrics(acc, lay.record["w_true"], welch)]
        feed = None
        if record is not None and g0 <= record[0] < g0 + g:
            feed = _Feed(built, record[0] - g0, record[1], _trace_name(built, seeds[record[0]]))
            cons.append(feed)
        if kept is not None:
            cons.append(_Keep(*kept, g0))
        los = LosStream(scn.control_hz)
        inputs = GroupInputs(
            gyro=GyroErrorStream(built.gyro, gs, n_ticks, scn.physics_hz, scn.control_hz),
            base=BaseMotionStream(scn.disturbance, gs, n_ticks, scn.control_hz, scen_dir, built.file),
            los=lambda rec, cmd, los=los, qc=lay.quat_col: los(rec[:, :, qc : qc + 4], cmd),
            consumers=cons,
        )
        cb = None
        if progress is not None:

            def cb(k: int, gi: int = gi) -> None:
                progress((gi * n_ticks + k) // n_groups, n_ticks)

        full = feed is not None or (keep and full_record)
        st, rs, k_done = run_group(
            built,
            g,
            inputs,
            chunk=chunk,
            n_rec=nrec_full if full else lay.n_rec_base,
            denoiser=denoiser,
            nthread=nthread,
            progress=cb,
            batches=batches,
        )
        n_done = max(n_done, k_done)
        met = None
        if k_done / scn.control_hz > mt.warmup_s + mt.window_s:
            met = acc.finish()
            _non_finite_is_divergence(met, st, rs, k_done)
        if feed is not None:
            i = record[0] - g0
            feed.end(k_done if st[i] < 0 else min(k_done, int(st[i])))
        status[g0 : g0 + g] = st
        reasons.update({g0 + i: r for i, r in rs.items()})
        if met is not None:
            for k, v in met.items():
                metrics.setdefault(k, np.full((n, 2), np.nan))[g0 : g0 + g] = v
        if welch is not None and (p := welch.finish()) is not None:
            ok = st < 0
            if psd_total is None:
                psd_total = LosPsd(welch.f, np.zeros((p.shape[0], 2)), 0)
            psd_total.total += p[:, ok].sum(axis=1)
            psd_total.n_runs += int(ok.sum())
    res = SimResult(built, seeds, status, reasons, n_done, metrics or None, psd=psd_total)
    if kept is not None:
        res.rec, res.gyro_err, res.cmd = kept
    return res


def _non_finite_is_divergence(met: dict[str, np.ndarray], status: np.ndarray, reasons: dict[int, str], n_done: int):
    """A run that finished but whose metrics are not finite (its signals stayed finite, but
    their squares or sums overflow float64: a command or a disturbance of 1e300) is not
    "ok": it ends diverged here, at its last tick, with the metrics named (``status`` and
    ``reasons`` updated, so every reader of the run agrees)."""
    for i in range(status.size):
        if status[i] >= 0:
            continue
        bad = []
        for k, v in met.items():
            for a, axis in enumerate(AXES):
                x = float(v[i, a])
                if k == "rate_noise_ratio" and float(met["gyro_noise_var_dps2"][i, a]) == 0:
                    continue  # not defined without gyro noise: left out, not an overflow
                if not math.isfinite(x):
                    bad.append(f"{k} ({axis})")
        if bad:
            status[i] = max(n_done - 1, 0)
            reasons[i] = (
                f"metrics not finite: {', '.join(bad[:4])}{' ...' if len(bad) > 4 else ''}; the run's signals "
                f"overflow float64 in the metrics (a command, disturbance or gain far beyond the physical range)"
            )
