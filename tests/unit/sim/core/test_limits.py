"""The stated limits (``sim.core.limits``, docs/errors.md "Limits") and the progress line."""

from __future__ import annotations

import io

import pytest

from models.base.errors import ScenarioError
from sim.core.limits import (
    MAX_LATENCY_TICKS,
    check_batch,
    check_batch_early,
    check_run,
    estimate_run_bytes,
)
from sim.core.resolve import resolve
from sim.core.scenario import load_scenario
from sim.output.progress import RunProgress
from tests.paths import DATA

MINIMAL = DATA / "scenarios" / "minimal.yaml"


def _built(*sets: str):
    return resolve(load_scenario(MINIMAL, list(sets)), MINIMAL)


@pytest.fixture(scope="module")
def built():
    return _built()


def test_kept_arrays_grow_with_ticks_and_runs(built) -> None:
    """keep=True (the library's default) holds every tick of every run."""
    one = estimate_run_bytes(built, 1, True, keep=True)
    four = estimate_run_bytes(built, 4, True, keep=True)
    assert one.n_ticks == built.n_ticks and four.n_runs == 4
    assert four.parts["duration_s"] == pytest.approx(4 * one.parts["duration_s"], rel=0.05)
    long = estimate_run_bytes(_built("duration_s=25"), 1, True, keep=True)
    assert long.parts["duration_s"] == pytest.approx(10 * one.parts["duration_s"], rel=0.01)


def test_a_streamed_run_grows_only_with_its_random_base_motion(built) -> None:
    """Streamed (the command line): flat in ticks and seeds without a random base-motion
    component (minimal.yaml has sines only); with one, its records grow with the ticks of a
    group, not with the seeds past a group."""
    runs = (1, 64, 1000)
    est = {(d, n): estimate_run_bytes(_built(f"duration_s={d}"), n, True).total for d in (2.5, 250) for n in runs}
    for n in runs:  # flat in ticks
        assert est[(250, n)] - est[(2.5, n)] < 2**20
    assert est[(250, 1000)] - est[(250, 64)] < 8 * 2**20  # past a group, a few KiB per seed
    rnd = "disturbance.base_rate.random=[{axis: pitch, psd: [[1, 0.05], [10, 0.05]]}]"
    short, long = (estimate_run_bytes(_built(rnd, f"duration_s={d}"), 1, True) for d in (2.5, 2500))
    # 8 bytes per tick held, 24 more while it is synthesised (its spectrum and inverse FFT)
    assert long.parts["duration_s"] - short.parts["duration_s"] == pytest.approx(32 * 2_497_500, rel=0.01)
    many = estimate_run_bytes(_built(rnd, "duration_s=2500"), 1000, True)
    assert many.total < 64 * long.total


def test_refusal_names_the_key_the_estimate_and_the_machine(built) -> None:
    with pytest.raises(ScenarioError) as ei:
        check_run(built, 1, True, available=2**20, keep=True)
    e = ei.value
    assert e.key == "duration_s"
    assert "needs about" in e.message and "this machine has 1 MiB available" in e.message
    cal = _built("gyro.startup_calibration_s=1e6")
    with pytest.raises(ScenarioError) as ei:
        check_run(cal, 1, True, available=2**30)
    assert ei.value.key == "gyro.startup_calibration_s"
    with pytest.raises(ScenarioError, match="fewer seeds"):
        check_run(built, 1000, True, available=2**28, keep=True)


def test_the_early_check_gives_the_resolved_numbers(built) -> None:
    """``check_batch_early`` (before resolving: ``losim run`` and ``validate`` refuse a batch
    too big for the machine without the design's imports) estimates what ``check_batch`` of
    the resolved scenario does, byte for byte; the record's columns are the kernel's."""
    from sim.core.trace import N_REC_BASE

    assert built.layout.n_rec_base == N_REC_BASE
    scn = load_scenario(MINIMAL, ["gyro.startup_calibration_s=3", "gyro.bandwidth_hz=300", "physics_hz=4000"])
    resolved = resolve(scn, MINIMAL)
    for n, full in ((1, True), (7, False)):
        assert check_batch_early(scn, MINIMAL, n, full) == check_batch(resolved, n, full)
    rnd = "disturbance.base_rate.random=[{axis: pitch, psd: [[1, 0.05], [10, 0.05]]}]"
    huge = load_scenario(MINIMAL, ["duration_s=1e7", rnd])  # its record is synthesised whole: 80 GB
    with pytest.raises(ScenarioError, match="needs about") as ei:
        check_batch_early(huge, MINIMAL, 1, True)
    assert ei.value.key == "duration_s" and ei.value.file == str(MINIMAL)


def test_a_feasible_run_passes(built) -> None:
    est = check_run(built, 2, True, available=2**40)
    assert est.total < 2**30


def test_latency_cap_is_refused_before_the_design() -> None:
    ok = MAX_LATENCY_TICKS / 1000.0
    try:  # at the cap: designed (the spec may still be out of reach of a PI, not the cap)
        _built(f"gyro.latency_s={ok}")
    except ScenarioError as exc:
        assert exc.key != "gyro.latency_s", exc
    with pytest.raises(ScenarioError, match=f"at most {MAX_LATENCY_TICKS}") as ei:
        _built(f"gyro.latency_s={ok + 0.001}")
    assert ei.value.key == "gyro.latency_s"


def test_progress_is_silent_for_short_runs_and_plain_off_a_terminal() -> None:
    buf = io.StringIO()
    p = RunProgress("run", 1000.0, stream=buf, quiet_s=3600.0, every_s=0.0)
    p(100, 1000)
    assert buf.getvalue() == ""
    p = RunProgress("run", 1000.0, stream=buf, quiet_s=0.0, every_s=0.0)
    p(250, 1000)
    p(1000, 1000)  # the end: nothing more
    lines = buf.getvalue().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("losim run: 25% (0.25 of 1 s simulated), ")
    assert lines[0].endswith(", time left not yet known")  # (no pace known at once: never "about 0 s left")


def test_recording_that_cannot_fit_on_disk_is_refused(tmp_path) -> None:
    import shutil

    from sim.core.limits import check_disk

    free = shutil.disk_usage(tmp_path).free
    ticks_s = 1000.0  # minimal.yaml's control_hz
    dur = 2 * free / 640 / ticks_s  # twice the free space in recording bytes
    big = _built(f"duration_s={dur:.6g}", f"output.recording_max_mb={4 * free / 1e6:.6g}")
    with pytest.raises(ScenarioError, match=r"the recording needs about .* free") as ei:
        check_disk(big, tmp_path / "out")
    assert ei.value.key == "output.recording"
    assert not (tmp_path / "out").exists()
    assert check_disk(_built("output.recording=false", f"duration_s={dur:.6g}"), tmp_path / "out") == 2**20
    # the recording's size cap (100 MB by default) bounds it whatever the run's length
    capped = check_disk(_built(f"duration_s={dur:.6g}", "output.recording_max_mb=50"), tmp_path / "out")
    assert capped == 50_000_000 + 2**20
