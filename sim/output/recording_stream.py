"""A rerun recording written as the runs go, its size bounded: full rate, then a min/max envelope.

:class:`RecordingWriter` opens one ``.rrd`` (a temporary file beside its destination,
renamed onto it by :meth:`RecordingWriter.close`) and hands out one sink per trace
(:meth:`RecordingWriter.sink`, the ``sim.core.runner.TraceSink`` of the recorded run):
each chunk of ticks is sent as columns (``rr.send_columns``) while the run goes, so the
recording never sits whole in memory.  The entity layout is :mod:`sim.output.recording_paths`.

Size (:func:`decimation`): a trace whose every tick fits in its share of the cap
(``output.recording_max_mb``, default 100 MB, split evenly between the traces of the file)
is recorded at every tick.  A longer one is recorded at every tick for its first
``output.recording_full_rate_s`` (default 60 s, at most half its share), then as a min/max
envelope: each block of ``block`` ticks gives every series two samples, its minimum and its
maximum at the ticks they occurred, in time order, so a peak stays visible at any zoom;
``block`` is the smallest that keeps the file under the cap.  The 3D poses are at most
``max_points_3d`` ticks spread evenly over the run (the first and last kept).
"""

from __future__ import annotations

import errno
import json
import math
import os
import tempfile
import uuid
import weakref
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr

from sim.core.trace import AXES, BASE_AXES, RunTrace
from sim.output.recording_blueprint import blueprint_for, eye_for
from sim.output.recording_paths import MOTOR_SERIES, RATE_SERIES, entity_prefix, time_column
from sim.output.recording_scene import _decimation_index, log_scene

__all__ = [
    "DEFAULT_MAX_MB",
    "DEFAULT_FULL_RATE_S",
    "RRD_BYTES_PER_ROW",
    "Decimation",
    "decimation",
    "RecordingWriter",
    "temp_recording",
    "place_recording",
]

#: Default size cap of a recording, MB (10^6 bytes): ``output.recording_max_mb``.
DEFAULT_MAX_MB = 100.0
#: Default stretch recorded at every tick before the envelope, s: ``output.recording_full_rate_s``.
DEFAULT_FULL_RATE_S = 60.0
#: Bytes of the file per recorded row of one trace (17 series; measured 330-420 at full rate
#: and in the envelope, rounded up so that the cap holds).
RRD_BYTES_PER_ROW = 420
#: Rows of a trace sent at once (fewer, larger chunks in the file).
SEND_ROWS = 8192

_SERIES_STYLE: dict[str, tuple[tuple[int, ...], float]] = {
    # leaf name -> (RGB or RGBA, line width in UI points).  The raw gyro is translucent: at
    # 1 kHz its noise would otherwise paint over the true and denoised rates.
    "true": ((40, 40, 40), 1.5),
    "gyro_raw": ((230, 120, 120, 140), 0.75),
    "denoised": ((30, 110, 220), 1.5),
    "command": ((40, 170, 70), 1.5),
    "voltage": ((200, 110, 20), 1.0),
    "current": ((120, 60, 190), 1.0),
    "azimuth": ((30, 110, 220), 1.0),
    "elevation": ((220, 60, 60), 1.0),
    "x": ((220, 60, 60), 1.0),
    "y": ((40, 170, 70), 1.0),
    "z": ((30, 110, 220), 1.0),
}

# Vehicle axes x, y, z are roll, pitch and yaw (see models.disturbance).
_BASE_AXIS_NAMES: dict[str, str] = {"x": "x (roll)", "y": "y (pitch)", "z": "z (yaw)"}
_POSE_FIELDS = ("base_pos_m", "base_quat_wxyz", "yoke_quat_wxyz", "payload_pos_m", "payload_quat_wxyz")


@dataclass(frozen=True)
class Decimation:
    """How a trace of ``n_ticks`` is recorded: every tick below ``full_ticks``, then blocks
    of ``block`` ticks as their min/max envelope (``block == 1``: every tick throughout)."""

    n_ticks: int
    full_ticks: int
    block: int

    @property
    def rows(self) -> int:
        """Rows of each series in the file."""
        if self.block == 1:
            return self.n_ticks
        return self.full_ticks + 2 * -(-(self.n_ticks - self.full_ticks) // self.block)


def decimation(n_ticks: int, max_bytes: float, full_rate_ticks: int) -> Decimation:
    """The :class:`Decimation` of a trace of ``n_ticks`` in ``max_bytes`` of file
    (:data:`RRD_BYTES_PER_ROW` per row): every tick if they fit; else every tick for the first
    ``min(full_rate_ticks, half the rows that fit)``, then the smallest block that fits."""
    budget = max(4, int(max_bytes // RRD_BYTES_PER_ROW))
    if n_ticks <= budget:
        return Decimation(n_ticks, n_ticks, 1)
    full = max(0, min(int(full_rate_ticks), budget // 2))
    block = max(2, math.ceil(2 * (n_ticks - full) / (budget - full)))
    return Decimation(n_ticks, full, block)


def _style(leaf: str, unit: str | None, label: str | None = None) -> rr.SeriesLines:
    """Static line style of a series; the legend shows ``label`` (default ``leaf``), with
    ``[unit]`` appended when given (for views whose series have different units)."""
    color, width = _SERIES_STYLE.get(leaf, ((128, 128, 128), 1.0))
    name = label or leaf
    if unit:
        name = f"{name} [{unit}]"
    return rr.SeriesLines(colors=[color], widths=[width], names=[name])


def _series(prefix: str) -> list[tuple[str, str, int, rr.SeriesLines]]:
    """Every plotted series of a trace: ``(entity path, RunTrace attribute, column, style)``.

    Legend names carry a unit only in the motor views (volts and amps share a plot); the
    other views have one unit, given in the view's title.
    """
    out = []
    for j, axis in enumerate(AXES):
        for leaf, attr in RATE_SERIES.items():
            out.append((f"{prefix}/plots/rate/{axis}/{leaf}", attr, j, _style(leaf, None)))
    for j, axis in enumerate(AXES):
        out.append((f"{prefix}/plots/los_error/{axis}", "los_error_urad", j, _style(axis, None)))
    for j, axis in enumerate(AXES):
        for leaf, attr in MOTOR_SERIES.items():
            unit = "V" if leaf == "voltage" else "A"
            out.append((f"{prefix}/plots/motor/{axis}/{leaf}", attr, j, _style(leaf, unit)))
    for j, axis in enumerate(BASE_AXES):
        label = _BASE_AXIS_NAMES.get(axis, axis)
        out.append((f"{prefix}/plots/base_rate/{axis}", "base_rate_dps", j, _style(axis, None, label)))
    return out


@dataclass
class _Out:
    """Rows waiting to be sent: per series, times (s) and values."""

    t: list[list[np.ndarray]]
    v: list[list[np.ndarray]]
    rows: int = 0


class TraceStream:
    """One trace of a :class:`RecordingWriter`: :meth:`add` its rows as they come, then :meth:`end`."""

    def __init__(self, writer: RecordingWriter, key: str, n_ticks: int, dec: Decimation, meta: dict) -> None:
        self.w, self.key, self.dec, self.meta = writer, key, dec, meta
        self.prefix = entity_prefix(key)
        self.series = _series(self.prefix)
        s = len(self.series)
        self._out = _Out([[] for _ in range(s)], [[] for _ in range(s)])
        self._block_t = np.zeros(0)  # the open envelope block
        self._block_v = np.zeros((0, s))
        self._pose_idx = _decimation_index(n_ticks, writer.max_points_3d)
        self._poses: dict[str, list[np.ndarray]] = {f: [] for f in ("time_s", *_POSE_FIELDS)}
        self._last: RunTrace | None = None
        self.name = key
        self.rows_in = 0
        self.styled = False
        self.done = False

    def add(self, rows: RunTrace, k0: int) -> None:
        """The rows of ticks ``k0 ..`` (a :class:`RunTrace` of those ticks)."""
        c = len(rows.time_s)
        if c == 0:
            return
        self.name = rows.name
        self.rows_in += c
        t = np.asarray(rows.time_s, dtype=np.float64)
        v = np.column_stack([np.asarray(getattr(rows, a))[:, j] for _, a, j, _ in self.series]).astype(np.float64)
        nf = max(0, min(c, self.dec.full_ticks - k0))
        if nf:
            self._push(t[:nf, None].repeat(v.shape[1], 1), v[:nf])
        if nf < c:
            self._envelope(t[nf:], v[nf:])
        sel = self._pose_idx[(self._pose_idx >= k0) & (self._pose_idx < k0 + c)] - k0
        if sel.size:
            self._poses["time_s"].append(t[sel])
            for f in _POSE_FIELDS:
                self._poses[f].append(np.asarray(getattr(rows, f))[sel])
        self._last = RunTrace(**{f: getattr(rows, f)[-1:] for f in ("time_s", *_TWO, "base_rate_dps", *_POSE_FIELDS)})
        if self._out.rows >= SEND_ROWS:
            self._flush()

    def _envelope(self, t: np.ndarray, v: np.ndarray, final: bool = False) -> None:
        bt = np.concatenate([self._block_t, t])
        bv = np.concatenate([self._block_v, v])
        b = self.dec.block
        nb = bt.size // b if not final else -(-bt.size // b)
        if nb:
            m = min(nb * b, bt.size)
            tail = nb * b - m  # a final partial block is padded with its last row
            tt = np.concatenate([bt[:m], np.repeat(bt[m - 1 :], tail)]).reshape(nb, b)
            vv = np.concatenate([bv[:m], np.repeat(bv[m - 1 :], tail, axis=0)]).reshape(nb, b, -1)
            i_lo, i_hi = np.argmin(vv, axis=1), np.argmax(vv, axis=1)  # (nb, series)
            first, second = np.minimum(i_lo, i_hi), np.maximum(i_lo, i_hi)
            rows = np.arange(nb)[:, None]
            ts = np.stack([tt[rows, first], tt[rows, second]], axis=1).reshape(2 * nb, -1)
            cols = np.arange(vv.shape[2])[None, :]
            vs = np.stack([vv[rows, first, cols], vv[rows, second, cols]], axis=1).reshape(2 * nb, -1)
            self._push(ts, vs)
            bt, bv = bt[m:], bv[m:]
        self._block_t, self._block_v = bt.copy(), bv.copy()

    def _push(self, t: np.ndarray, v: np.ndarray) -> None:
        for s in range(v.shape[1]):
            self._out.t[s].append(t[:, s])
            self._out.v[s].append(v[:, s])
        self._out.rows += v.shape[0]

    def _flush(self) -> None:
        if self._out.rows == 0:
            return
        rec = self.w.rec
        for s, (path, _, _, style) in enumerate(self.series):
            if not self.styled:
                rec.log(path, style, static=True)
            rec.send_columns(
                path,
                indexes=[time_column(np.concatenate(self._out.t[s]))],
                columns=rr.Scalars.columns(scalars=np.ascontiguousarray(np.concatenate(self._out.v[s]))),
            )
            self._out.t[s].clear()
            self._out.v[s].clear()
        self.styled = True
        self._out.rows = 0

    def end(self, n_rec: int | None = None) -> None:
        """Every row was added: send the rest, the 3D scene (poses, bodies, LOS arrow) and the
        info document.  A trace without rows is left out of the file."""
        if self.done:
            return
        self.done = True
        if self._block_t.size:
            self._envelope(np.zeros(0), np.zeros((0, len(self.series))), final=True)
        if self.rows_in == 0:
            return
        self._flush()
        poses = {f: np.concatenate(p) if p else np.zeros((0,)) for f, p in self._poses.items()}
        last = self._last
        if last is not None and (poses["time_s"].size == 0 or poses["time_s"][-1] < last.time_s[-1]):
            for f in poses:
                poses[f] = np.concatenate([poses[f], getattr(last, f)]) if poses[f].size else getattr(last, f)
        scene = RunTrace(
            time_s=poses["time_s"],
            **{f: np.zeros((poses["time_s"].size, 2)) for f in _TWO},
            base_rate_dps=np.zeros((poses["time_s"].size, 3)),
            **{f: poses[f] for f in _POSE_FIELDS},
            name=self.name,
            meta=self.meta,
        )
        self.w._log_scene(self.prefix, scene)
        meta = json.dumps(self.meta, indent=2, sort_keys=True, default=str)
        text = f"# {self.key}\n\nname: `{self.name}`\n\n```json\n{meta}\n```\n"
        self.w.rec.log(f"{self.prefix}/info", rr.TextDocument(text, media_type="text/markdown"), static=True)
        self.w._eyes[self.key] = eye_for(scene)


_TWO = ("rate_true_dps", "gyro_raw_dps", "gyro_denoised_dps", "command_dps", "los_error_urad")
_TWO += ("motor_voltage_v", "motor_current_a")


@dataclass
class RecordingWriter:
    """One ``.rrd`` written as the runs go (see the module docstring).

    ``max_bytes`` is the cap of the whole file, shared evenly by ``n_traces`` traces;
    ``full_rate_ticks`` the ticks recorded at every tick before the envelope (at most half a
    trace's share).  Use it as a context manager (an exception removes the temporary file)
    or call :meth:`close` / :meth:`abort`.
    """

    path: Path
    max_bytes: float = DEFAULT_MAX_MB * 1e6
    full_rate_ticks: int = 60_000
    n_traces: int = 1
    max_points_3d: int = 2000
    application_id: str = "losim"
    recording_id: str | None = None
    temporary: bool = False  # path is a placeholder of ours: removed too when nothing is written
    _traces: dict[str, TraceStream] = field(default_factory=dict)
    _eyes: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.max_points_3d < 2:
            raise ValueError(f"max_points_3d must be >= 2, got {self.max_points_3d}")
        self.path = Path(self.path)
        self.tmp = self.path.with_name(f".{self.path.name}.{uuid.uuid4().hex}.tmp")
        self.rec = rr.RecordingStream(self.application_id, recording_id=self.recording_id)
        self.rec.save(self.tmp)
        self._open = True

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, kind, *exc) -> None:
        if kind is not None:
            self.abort()

    def sink(self, key: str, n_ticks: int, meta: dict | None = None) -> TraceStream:
        """The sink of the trace ``key`` of ``n_ticks`` ticks (planned: a run that ends early
        records fewer)."""
        prefix = entity_prefix(key)
        if any(t.prefix == prefix for t in self._traces.values()):
            raise ValueError(f"trace key {key!r} maps to an entity prefix already used")
        dec = decimation(n_ticks, self.max_bytes / max(1, self.n_traces), self.full_rate_ticks)
        self._traces[key] = TraceStream(self, key, n_ticks, dec, dict(meta or {}))
        return self._traces[key]

    def _log_scene(self, prefix: str, scene: RunTrace) -> None:
        log_scene(self.rec, prefix, scene, max(2, len(scene.time_s)))

    def close(self) -> Path | None:
        """End every trace, store the blueprint (one column per trace that has rows), write the
        file and rename it onto ``path``; None (and no file) when no trace has rows."""
        try:
            for t in self._traces.values():
                t.end()
            keys = [k for k in self._traces if k in self._eyes]
            if keys:
                self.rec.send_blueprint(blueprint_for(keys, {k: self._eyes[k] for k in keys}))
            self.rec.flush()
            self.rec.disconnect()
            self._open = False
            if not keys:
                self.tmp.unlink(missing_ok=True)
                if self.temporary:
                    self.path.unlink(missing_ok=True)
                return None
            with open(self.tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(self.tmp, self.path)
        except BaseException as exc:
            refused = _write_refused(self.tmp) if isinstance(exc, RuntimeError) else None
            self.abort()
            if refused is not None:  # rerun's file writer reports a full disk as a RuntimeError
                raise OSError(refused, os.strerror(refused), str(self.path)) from exc
            raise
        return self.path

    def abort(self) -> None:
        """Drop the recording: disconnect and remove the temporary file."""
        try:
            if self._open:
                self.rec.disconnect()
                self._open = False
        finally:
            self.tmp.unlink(missing_ok=True)
            if self.temporary:
                self.path.unlink(missing_ok=True)


def _write_refused(tmp: Path) -> int | None:
    """Why the rerun file writer failed on ``tmp``, if the file system refused the write:
    ``ENOSPC`` (less than 1 MiB, or no inode, left where it goes), ``EFBIG`` (the file reached
    the process's ``RLIMIT_FSIZE``); None if neither (another error)."""
    try:
        st = os.statvfs(tmp.parent)
        size = os.stat(tmp).st_size if tmp.exists() else 0
    except OSError:
        return None
    blocks = st.f_bfree if os.geteuid() == 0 else st.f_bavail  # root may use the reserved blocks
    if blocks * st.f_frsize < 2**20 or (st.f_files and st.f_favail == 0):
        return errno.ENOSPC
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    except (ImportError, OSError, ValueError):  # pragma: no cover - not POSIX
        return None
    if soft != resource.RLIM_INFINITY and size + 2**20 >= soft:
        return errno.EFBIG
    return None


def temp_recording(scn, n_traces: int) -> RecordingWriter:
    """A :class:`RecordingWriter` for ``n_traces`` runs of the scenario ``scn`` (its
    ``output.recording_max_mb`` and ``recording_full_rate_s``) into a temporary file
    (``$TMPDIR``), which :func:`place_recording` puts into an output folder; the caller
    deletes it (:func:`forget_on_collect`)."""
    fd, name = tempfile.mkstemp(prefix="losim-recording-", suffix=".rrd")
    os.close(fd)
    out = scn.output
    return RecordingWriter(
        Path(name),
        max_bytes=out.recording_max_mb * 1e6,
        full_rate_ticks=int(round(out.recording_full_rate_s * scn.control_hz)),
        n_traces=n_traces,
        temporary=True,
    )


def forget_on_collect(owner: object, path: Path | None) -> None:
    """Delete the temporary recording ``path`` when ``owner`` is collected (or at exit)."""
    if path is not None:
        weakref.finalize(owner, _unlink, path)


def _unlink(path: Path) -> None:
    path.unlink(missing_ok=True)


def place_recording(src: Path, dst: Path) -> None:
    """Put the recording ``src`` at ``dst`` (a hard link when both are on one file system,
    else a copy); ``src`` stays."""
    import shutil

    try:
        os.link(src, dst)
    except OSError:
        shutil.copyfile(src, dst)
