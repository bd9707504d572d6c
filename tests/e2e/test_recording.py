"""Tests of sim.output.recording*: write a synthetic RunTrace to .rrd and read it back."""

from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.blueprint.components import ContainerKind
from rerun.chunk import RrdReader

import sim.output.recording_stream as recording_stream
from sim.core.trace import AXES, RunTrace
from sim.output.recording import read_recording_summary, write_recording
from sim.output.recording_paths import TIMELINE, entity_paths, entity_prefix

HZ = 1000.0
N = 5000  # 5 s at 1 kHz


@pytest.fixture(autouse=True)
def _rerun_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Keep anything rerun might write out of the real home folder."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg_config"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg_data"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg_cache"))


def _quat_z(angle: np.ndarray) -> np.ndarray:
    """(n, 4) wxyz quaternions of rotations by ``angle`` about z."""
    return np.stack([np.cos(angle / 2), np.zeros_like(angle), np.zeros_like(angle), np.sin(angle / 2)], 1)


def make_trace(n: int = N, seed: float = 0.0, name: str = "run") -> RunTrace:
    """A synthetic trace of sines; every channel distinct so mix-ups show."""
    t = np.arange(n) / HZ

    def pair(f: float, a: float) -> np.ndarray:
        return np.stack([a * np.sin(2 * np.pi * f * t + seed), a * np.cos(2 * np.pi * f * t + seed)], 1)

    rng = np.random.default_rng(1)
    rate_true = pair(1.0, 10.0)
    yaw = 0.3 * np.sin(2 * np.pi * 0.2 * t)
    return RunTrace(
        time_s=t,
        rate_true_dps=rate_true,
        gyro_raw_dps=rate_true + rng.normal(0.0, 0.5, (n, 2)),
        gyro_denoised_dps=pair(1.0, 9.9) + 1e-3 * seed,
        command_dps=pair(0.5, 5.0),
        los_error_urad=pair(3.0, 50.0),
        motor_voltage_v=pair(2.0, 12.0),
        motor_current_a=pair(2.0, 1.5),
        base_rate_dps=np.stack([np.sin(t), 2 * np.sin(t), 3 * np.sin(t)], 1),
        base_pos_m=np.stack([t, 0 * t, 0 * t], 1),
        base_quat_wxyz=_quat_z(yaw),
        yoke_quat_wxyz=_quat_z(2 * yaw),
        payload_pos_m=np.stack([t, 0 * t, 0.5 + 0 * t], 1),
        payload_quat_wxyz=_quat_z(3 * yaw),
        name=name,
        meta={"seed": seed},
    )


def _entity_batches(path: Path, entity: str, *, static: bool = False) -> list[pa.RecordBatch]:
    return [
        c.to_record_batch()
        for c in RrdReader(path).stream().to_chunks()
        if str(c.entity_path) == entity and c.is_static == static
    ]


def _column(path: Path, entity: str, column: str) -> tuple[np.ndarray, np.ndarray]:
    """Time (ns) and values of one component column of a temporal entity, sorted by time."""
    batches = _entity_batches(path, entity)
    assert batches, f"no temporal data for {entity}"
    times = np.concatenate([b.column(TIMELINE).cast(pa.int64()).to_numpy() for b in batches])
    # Each row holds a list of values: one scalar per row for a scalar series.
    rows = [np.asarray(b.column(column).to_pylist(), dtype=np.float64) for b in batches]
    assert all(r.ndim == 2 and r.shape[1] == 1 for r in rows), "expected one value per row"
    values = np.concatenate(rows)[:, 0]
    order = np.argsort(times, kind="stable")
    return times[order], values[order]


@pytest.fixture(scope="module")
def single(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunTrace]:
    path = tmp_path_factory.mktemp("rec") / "single.rrd"
    trace = make_trace()
    out = write_recording(path, {"kalman": trace}, recording_id="test-single")
    assert out == path
    return path, trace


def test_every_entity_present_with_expected_counts(single: tuple[Path, RunTrace]) -> None:
    path, _ = single
    summary = read_recording_summary(path)
    expected = entity_paths("kalman")
    assert len(expected) == 2 * 4 + 2 + 2 * 2 + 3 + 3
    for entity, kind in expected.items():
        assert entity in summary, entity
        assert summary[entity] == (N if kind == "scalar" else 2000), entity
    for static in (
        "/kalman/world",
        "/kalman/world/base/body",
        "/kalman/world/yoke/body",
        "/kalman/world/payload/body",
        "/kalman/world/payload/los",
        "/kalman/info",
    ):
        assert summary.get(static) == 1, static
    assert all(e.startswith("/kalman/") for e in summary)


def test_file_is_complete(single: tuple[Path, RunTrace]) -> None:
    path, _ = single
    # LazyStore needs the footer/manifest, which is written only when the stream is closed.
    store = RrdReader(path).store()
    assert store is not None
    (rec,) = RrdReader(path).recordings()
    assert rec.application_id == "losim"
    assert rec.recording_id == "test-single"
    assert not [p for p in path.parent.iterdir() if p.name != path.name]


def test_time_range_and_values_round_trip(single: tuple[Path, RunTrace]) -> None:
    path, trace = single
    for j, axis in enumerate(AXES):
        entity = f"/kalman/plots/rate/{axis}/denoised"
        times, values = _column(path, entity, "Scalars:scalars")
        assert times.size == N
        assert times[0] == 0
        assert times[-1] == round(trace.time_s[-1] * 1e9)
        np.testing.assert_array_equal(times, np.round(trace.time_s * 1e9).astype(np.int64))
        # Scalars are stored as float64: exact.
        np.testing.assert_array_equal(values, trace.gyro_denoised_dps[:, j])
    _, los = _column(path, "/kalman/plots/los_error/elevation", "Scalars:scalars")
    np.testing.assert_array_equal(los, trace.los_error_urad[:, 1])
    _, bz = _column(path, "/kalman/plots/base_rate/z", "Scalars:scalars")
    np.testing.assert_array_equal(bz, trace.base_rate_dps[:, 2])


def test_transforms_are_xyzw_and_decimated(single: tuple[Path, RunTrace]) -> None:
    path, trace = single
    (batch,) = _entity_batches(path, "/kalman/world/payload")
    times = batch.column(TIMELINE).cast(pa.int64()).to_numpy()
    assert times.size == 2000
    assert times[0] == 0 and times[-1] == round(trace.time_s[-1] * 1e9)
    idx = np.round(times / 1e6).astype(int)  # 1 kHz: ns -> tick index
    quat = np.asarray(batch.column("Transform3D:quaternion").to_pylist(), dtype=np.float64)
    quat = quat.reshape(-1, 4)
    wxyz = trace.payload_quat_wxyz[idx]
    # rerun stores xyzw: x, y = 0, z = sin(a/2), w = cos(a/2)
    np.testing.assert_allclose(quat, wxyz[:, [1, 2, 3, 0]], atol=1e-6)
    trans = np.asarray(batch.column("Transform3D:translation").to_pylist(), dtype=np.float64)
    np.testing.assert_allclose(trans.reshape(-1, 3), trace.payload_pos_m[idx], atol=1e-6)


def test_los_arrow_is_static_child_of_payload(single: tuple[Path, RunTrace]) -> None:
    path, _ = single
    assert not _entity_batches(path, "/kalman/world/payload/los")
    (batch,) = _entity_batches(path, "/kalman/world/payload/los", static=True)
    (vec,) = batch.column("Arrows3D:vectors").to_pylist()
    v = np.asarray(vec, dtype=np.float64).reshape(3)
    assert v[0] > 0 and v[1] == 0 and v[2] == 0


def _blueprint_views(path: Path) -> list[tuple[str, str]]:
    reader = RrdReader(path)
    (bp,) = reader.blueprints()
    views = []
    for chunk in reader.stream(store=bp).to_chunks():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in batch.schema.names:
            for cls, origin in zip(
                batch.column("ViewBlueprint:class_identifier").to_pylist(),
                batch.column("ViewBlueprint:space_origin").to_pylist(),
                strict=True,
            ):
                views.append((cls[0], origin[0]))
    return views


def test_blueprint_present(single: tuple[Path, RunTrace]) -> None:
    path, _ = single
    views = _blueprint_views(path)
    origins = {o for _, o in views}
    assert ("3D", "/kalman/world") in views
    for axis in AXES:
        assert f"/kalman/plots/rate/{axis}" in origins
        assert f"/kalman/plots/motor/{axis}" in origins
    assert "/kalman/plots/los_error" in origins
    assert "/kalman/plots/base_rate" in origins
    assert sum(cls == "TimeSeries" for cls, _ in views) == 6


def test_two_traces_side_by_side(tmp_path: Path) -> None:
    path = tmp_path / "two.rrd"
    traces = {"kalman": make_trace(1000, 0.0), "wavelet": make_trace(1000, 1.0)}
    write_recording(path, traces, max_points_3d=100)
    summary = read_recording_summary(path)
    for key in traces:
        for entity, kind in entity_paths(key).items():
            assert summary[entity] == (1000 if kind == "scalar" else 100), entity
    _, a = _column(path, "/kalman/plots/rate/azimuth/denoised", "Scalars:scalars")
    _, b = _column(path, "/wavelet/plots/rate/azimuth/denoised", "Scalars:scalars")
    np.testing.assert_array_equal(a, traces["kalman"].gyro_denoised_dps[:, 0])
    np.testing.assert_array_equal(b, traces["wavelet"].gyro_denoised_dps[:, 0])
    assert not np.array_equal(a, b)
    views = _blueprint_views(path)
    assert ("3D", "/kalman/world") in views and ("3D", "/wavelet/world") in views
    # The two columns sit side by side: the root container is Horizontal, holding one
    # Vertical column per trace, in the mapping's order.
    root, containers = _blueprint_containers(path)
    root_kind, root_contents, _ = containers[root]
    assert root_kind == ContainerKind.Horizontal.value
    assert len(root_contents) == 2
    columns = [containers[c.removeprefix("container/")] for c in root_contents]
    assert [kind for kind, _, _ in columns] == [ContainerKind.Vertical.value] * 2
    assert [name for _, _, name in columns] == ["kalman", "wavelet"]


def _blueprint_containers(path: Path) -> tuple[str, dict[str, tuple[int, list[str], str]]]:
    """Root container id, and container id -> (kind, contents, display name)."""
    reader = RrdReader(path)
    (bp,) = reader.blueprints()
    root = ""
    containers: dict[str, tuple[int, list[str], str]] = {}
    for chunk in reader.stream(store=bp).to_chunks():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "ViewportBlueprint:root_container" in names:
            (raw,) = batch.column("ViewportBlueprint:root_container").to_pylist()[-1]
            root = str(uuid.UUID(bytes=bytes(raw)))
        if "ContainerBlueprint:container_kind" in names:
            cid = str(chunk.entity_path).removeprefix("/container/")
            (kind,) = batch.column("ContainerBlueprint:container_kind").to_pylist()[-1]
            contents = batch.column("ContainerBlueprint:contents").to_pylist()[-1]
            name = ""
            if "ContainerBlueprint:display_name" in names:
                (name,) = batch.column("ContainerBlueprint:display_name").to_pylist()[-1]
            containers[cid] = (kind, contents, name)
    assert root in containers
    return root, containers


def test_failure_leaves_no_partial_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "out.rrd"
    path.write_bytes(b"previous recording")

    def boom(*args: object, **kwargs: object) -> None:
        raise RuntimeError("simulated failure mid-write")

    monkeypatch.setattr(recording_stream, "log_scene", boom)
    with pytest.raises(RuntimeError, match="mid-write"):
        write_recording(path, {"a": make_trace(500)})
    assert path.read_bytes() == b"previous recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.rrd"]

    fresh = tmp_path / "fresh.rrd"
    with pytest.raises(RuntimeError):
        write_recording(fresh, {"a": make_trace(500)})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.rrd"]


def test_invalid_input_rejected(tmp_path: Path) -> None:
    path = tmp_path / "bad.rrd"
    bad = make_trace(100)
    bad.los_error_urad = bad.los_error_urad[:-1]
    with pytest.raises(ValueError, match="los_error_urad"):
        write_recording(path, {"a": bad})
    with pytest.raises(ValueError):
        write_recording(path, {})
    with pytest.raises(ValueError):
        write_recording(path, {"": make_trace(10)})
    assert not list(tmp_path.iterdir())


def test_odd_key_stays_one_path_level(tmp_path: Path) -> None:
    path = tmp_path / "odd.rrd"
    key = "lms 2/fast"
    write_recording(path, {key: make_trace(200)})
    prefix = entity_prefix(key)
    summary = read_recording_summary(path)
    assert summary[f"{prefix}/plots/los_error/azimuth"] == 200
    assert all(e.startswith(prefix + "/") for e in summary)


def test_summary_of_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        read_recording_summary(tmp_path / "nope.rrd")


def test_a_long_trace_is_capped_full_rate_then_an_envelope_that_keeps_its_peaks(tmp_path: Path) -> None:
    """A trace too long for the cap: every tick of its first ``full_rate_ticks``, then two
    samples per block (the block's min and max, at their ticks, in time order), the file under
    the cap; a spike in the decimated stretch is in the file at its tick and value."""
    from sim.output.recording_stream import decimation

    n, cap, full = 120_000, 10e6, 10_000
    trace = make_trace(n)
    spike = 77_777
    trace.los_error_urad[spike, 0] = 1e4
    trace.los_error_urad[spike + 3, 1] = -1e4
    path = write_recording(tmp_path / "long.rrd", {"a": trace}, max_bytes=cap, full_rate_ticks=full)
    assert path.stat().st_size <= cap
    dec = decimation(n, cap, full)
    assert dec.full_ticks == full and dec.block > 2
    summary = read_recording_summary(path)
    assert summary["/a/plots/los_error/azimuth"] == dec.rows < n / 4
    assert summary["/a/world/payload"] == 2000  # the 3D poses: evenly spread over the whole run
    times, values = _column(path, "/a/plots/los_error/azimuth", "Scalars:scalars")
    ns = np.round(trace.time_s * 1e9).astype(np.int64)
    assert np.array_equal(times[:full], ns[:full])
    assert np.array_equal(values[:full], trace.los_error_urad[:full, 0])
    # past it, each block gives its min and max, at their ticks
    blocks = (trace.los_error_urad[full:, 0][: (n - full) // dec.block * dec.block]).reshape(-1, dec.block)
    env = values[full : full + 2 * blocks.shape[0]].reshape(-1, 2)
    assert np.array_equal(env.min(axis=1), blocks.min(axis=1))
    assert np.array_equal(env.max(axis=1), blocks.max(axis=1))
    assert values.max() == 1e4 and times[np.argmax(values)] == ns[spike]
    _, el = _column(path, "/a/plots/los_error/elevation", "Scalars:scalars")
    assert el.min() == -1e4
    assert np.all(np.diff(times) > 0)


def test_a_trace_that_fits_is_recorded_at_every_tick(tmp_path: Path) -> None:
    from sim.output.recording_stream import RRD_BYTES_PER_ROW, decimation

    n = 20_000
    cap = n * RRD_BYTES_PER_ROW
    assert decimation(n, cap, 0).block == 1
    path = write_recording(tmp_path / "fits.rrd", {"a": make_trace(n)}, max_bytes=cap, full_rate_ticks=0)
    assert read_recording_summary(path)["/a/plots/rate/azimuth/true"] == n
    assert path.stat().st_size <= cap
