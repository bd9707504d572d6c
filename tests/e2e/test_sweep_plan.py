"""The plan of a sweep (``sim.studies.sweep_plan``, ``sweep_file``): every count capped before
anything grows with it, the points built fast and exactly as ``load_scenario`` builds them,
checked in an order that finds a bad value first, and shared resolutions that are the
resolutions of the points.  Validation only: no point is simulated here."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import pytest
import yaml

from models.base.errors import ScenarioError
from sim.core.scenario import load_scenario
from sim.studies.sweep_identity import identity_id, point_identity
from sim.studies.sweep_plan import PointFactory, check_order, plan
from tests.paths import ROOT

Q = ROOT / "scenarios" / "quickstart.yaml"
NZ = "controller.closed_loop.natural_hz"
SETS = ["duration_s=1.5", "disturbance={}", "metrics.warmup_s=0.5", "metrics.window_s=0.5"]


def _sweep(tmp: Path, grid: dict, denoisers: list[str] | None = None, **extra) -> Path:
    doc = {"scenario": str(Q), "name": "t", "set": list(SETS), "grid": grid}
    doc["denoisers"] = ["none"] if denoisers is None else denoisers
    doc.update({"seeds": 2, **extra})
    p = tmp / "sweep.yaml"
    p.write_text(yaml.safe_dump(doc, width=10**9, sort_keys=False))
    return p


def _cli(args: list[str]):
    from typer.testing import CliRunner

    from sim.cli import app

    return CliRunner().invoke(app, args)


@pytest.mark.parametrize(
    ("grid", "denoisers", "extra", "where"),
    [
        ({NZ: [15]}, None, {"seeds": 10**30}, "seeds: 1e+30 is outside the sane range: an integer is at most 1e+12"),
        ({NZ: [15]}, None, {"seeds": 10_001}, "seeds: must be 1 to 10000 (got 10001)"),
        ({NZ: [15]}, None, {"seeds": 1e9}, "seeds: Input should be a valid integer"),
        ({NZ: []}, None, {}, f"grid.{NZ}: needs at least one value"),
        ({NZ: list(range(10_001))}, None, {}, "grid: 10001 points (10001 values x 1 denoisers) is more than the limit"),
        ({NZ: [15]}, [f"lowpass:cutoff_hz={i + 10}" for i in range(10_001)], {}, "10001 points (1 values x 10001"),
        ({NZ: [15]}, None, {"set": ["noequals"]}, "set.0: 'noequals': --set takes KEY=VALUE"),
        ({NZ: [15]}, [], {}, "denoisers: needs at least one denoiser"),
    ],
)
def test_a_count_or_item_is_refused_before_any_point_is_built(tmp_path, grid, denoisers, extra, where) -> None:
    """The sweep file's own checks: one line naming the file and the key, nothing written."""
    sw = _sweep(tmp_path, grid, denoisers, **extra)
    r = _cli(["sweep", str(sw), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2, r.output
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1 and line.startswith(f"losim: {sw}: ") and where in line, line
    assert not (tmp_path / "out").exists()


def test_check_order_visits_every_point_once_single_values_first() -> None:
    dims, n_den = [3, 1, 4], 2
    order = list(check_order(dims, n_den))
    every = [(c, j) for c in itertools.product(*(range(n) for n in dims)) for j in range(n_den)]
    assert sorted(order) == sorted(every) and len(order) == len(every)
    early = order[: n_den + sum(n - 1 for n in dims)]
    assert early[:2] == [((0, 0, 0), 0), ((0, 0, 0), 1)]
    assert {c for c, _ in early[2:]} == {(1, 0, 0), (2, 0, 0), (0, 0, 1), (0, 0, 2), (0, 0, 3)}


def test_a_bad_value_of_a_cap_size_sweep_is_found_among_the_first_points(tmp_path: Path) -> None:
    """10 000 points whose last value of one key is bad: the refusal comes after the
    single-value points (about 200), not after the product (the run was 130 s for 200
    points when every point was resolved first)."""
    grid = {NZ: [10 + i / 10 for i in range(99)] + [150], "seed": list(range(100))}
    sw = _sweep(tmp_path, grid)
    seen: list[int] = []
    with pytest.raises(ScenarioError) as exc:
        plan(sw, progress=lambda k, n: seen.append(k))
    assert exc.value.key == f"grid.{NZ}" and "value 150: 150 Hz needs control_hz >= 1500" in exc.value.message
    assert "(at the point controller.closed_loop.natural_hz=150, seed=0, denoiser none)" in exc.value.message
    assert len(seen) < 200 and math.prod(len(v) for v in grid.values()) == 10_000


def test_a_combination_that_fails_is_named_with_its_point(tmp_path: Path) -> None:
    sw = _sweep(tmp_path, {"physics_hz": [4000, 3000], "control_hz": [1000, 800]})
    with pytest.raises(ScenarioError) as exc:
        plan(sw)
    assert exc.value.key == "grid.control_hz"
    assert "must be an integer multiple of control_hz (800)" in exc.value.message
    assert "at the point physics_hz=3000, control_hz=800, denoiser none" in exc.value.message


@pytest.mark.parametrize(
    "sets",
    [
        [],
        ["gyro.noise.noise_density_dps_rthz=0.03"],  # a partial noise completed from the preset
        ["disturbance.base_rate.sines.0.amplitude_dps=2", NZ + "=20"],  # a list element
        ["gyro={preset: adis16405, latency_s: 0.002}", "motor.azimuth.resistance_ohm=3"],
        ["denoiser.name=lowpass", "denoiser.params={cutoff_hz: 90}"],
    ],
)
def test_the_fast_points_are_the_scenarios_load_scenario_gives(sets: list[str]) -> None:
    fac = PointFactory(Q)
    for _ in range(2):  # the second time from the sections cached the first time
        fast = fac.scenario(sets)
        slow = load_scenario(Q, sets)
        assert fast.model_dump() == slow.model_dump()
        assert fast.model_fields_set == slow.model_fields_set
        assert fast.gyro.model_fields_set == slow.gyro.model_fields_set
        ids = [identity_id(point_identity(s, Q, 2, {}, memo={})) for s in (fast, slow)]
        assert ids[0] == ids[1]
    assert fac.data == yaml.safe_load(Q.read_text())  # the file's mapping is never changed


@pytest.mark.parametrize(
    "sets",
    [
        ["disturbance.base_rate.sines.9.amplitude_dps=2"],
        ["duration_s.x=1"],
        ["gyro.nokey=1"],
        [NZ + "=-3"],
        ["physics_hz=3500"],
    ],
)
def test_the_fast_points_refuse_what_load_scenario_refuses(sets: list[str]) -> None:
    fac = PointFactory(Q)
    fac.scenario([])  # sections cached
    with pytest.raises(ScenarioError) as fast:
        fac.scenario(sets)
    with pytest.raises(ScenarioError) as slow:
        load_scenario(Q, sets)
    assert fast.value.one_line() == slow.value.one_line()


def test_points_that_differ_only_in_the_run_share_a_resolution_that_is_theirs(tmp_path: Path) -> None:
    """duration_s, seed and the base motion do not enter the resolution: one design serves
    both points, and it is the design each would get on its own."""
    from sim.core.resolve import resolve
    from sim.studies.sweep import _groups

    sine = [{"axis": "yaw", "amplitude_dps": 1.0, "frequency_hz": 2.0}]
    sw = _sweep(tmp_path, {"duration_s": [1.5, 2.5], "disturbance.base_rate.sines": [[], sine], NZ: [15, 20]})
    _, _, pts = plan(sw)
    rkeys, mkeys = _groups(pts)
    assert len(set(rkeys.values())) == 2 and len(set(mkeys.values())) == 4  # by natural_hz; by motion
    a, b = (p for p in pts if p.cell[2] == 0 and p.cell[:2] in ((0, 0), (1, 1)))
    assert rkeys[a.point_id] == rkeys[b.point_id]
    shared = resolve(a.scenario, Q).replace(scenario=b.scenario)
    own = resolve(b.scenario, Q)
    assert shared.xml == own.xml and shared.n_ticks == own.n_ticks
    for axis in ("azimuth", "elevation"):
        assert (shared.loops[axis].kp, shared.loops[axis].ki) == (own.loops[axis].kp, own.loops[axis].ki)
        assert shared.reports[axis] == own.reports[axis]


def test_a_point_too_big_for_the_memory_is_refused_naming_its_key(tmp_path: Path) -> None:
    """A point of 1e7 s with a random base motion (its record is synthesised whole: 80 GB):
    refused before any worker starts, naming the point's key, nothing written.  (A streamed
    point without one is flat in its length and in its seeds.)"""
    rnd = "disturbance.base_rate.random=[{axis: pitch, psd: [[1, 0.05], [10, 0.05]]}]"
    sw = _sweep(tmp_path, {NZ: [15]}, seeds=10, set=[*SETS, "duration_s=1e7", rnd])
    r = _cli(["sweep", str(sw), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2, r.output
    line = r.stderr.strip()
    assert line.startswith(f"losim: {sw}: ") and "duration_s" in line and "the run needs about" in line, line
    assert len(line.splitlines()) == 1 and not (tmp_path / "out").exists()


def test_a_ray_address_where_nothing_answers_is_refused_before_the_plan(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    sw = _sweep(tmp_path, {NZ: [15]})
    r = _cli(["sweep", str(sw), "--executor", "ray", "--address", "127.0.0.1:1", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert r.stderr.strip().startswith(f"losim: {sw}: --address: no Ray cluster answers at 127.0.0.1:1"), r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


@pytest.mark.parametrize("kind", ["fifo", "folder", "device", "missing"])
def test_a_loaded_file_that_is_not_a_regular_file_is_refused_before_it_is_hashed(tmp_path: Path, kind: str) -> None:
    """A sweep's ``set`` naming a pipe as ``gimbal.model_file``: the point's identity hashes
    every loaded file, and a pipe blocked that read forever (``losim validate`` with the same
    ``--set`` refused it, exit 2).  Now the sweep refuses it as the read does, one line, exit
    2, nothing written; the wall time is bounded to catch the hang, not measured."""
    import os
    import subprocess
    import sys

    target = {"fifo": tmp_path / "pipe", "folder": tmp_path, "device": Path(os.devnull), "missing": tmp_path / "no"}[
        kind
    ]
    if kind == "fifo":
        os.mkfifo(target)
    sw = _sweep(tmp_path, {"seed": [1]}, set=[*SETS, f"gimbal.model_file={target}"])
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "sim.cli", "sweep", str(sw), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
        check=False,
    )
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip()
    want = {"missing": "no such", "folder": "is a folder", "fifo": "is a FIFO", "device": "is a character device"}[kind]
    assert len(line.splitlines()) == 1 and "gimbal.model_file: " in line and want in line, line
    assert not out.exists()
