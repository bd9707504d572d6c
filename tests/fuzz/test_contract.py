"""The fuzz's own parts, checked without running losim: the oracle flags each way of
breaking the contract (so a green fuzz means something), the strict-YAML rules see what
they should, and the YAML writer writes what the tree says."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml

from tests.fuzz import yamltext as Y
from tests.fuzz.contract import Expect, violations
from tests.fuzz.runner import Outcome
from tests.fuzz.strategies import SCENARIOS
from tests.fuzz.strict import problems, set_problems, strict_violations


def outcome(code: int, stderr: str = "", stdout: str = "", **kw) -> Outcome:
    return Outcome(argv=["run", "s.yaml"], cwd="/x", code=code, stdout=stdout, stderr=stderr, elapsed=1.0, **kw)


def good_metrics(status: str = "ok", **axis) -> dict:
    m = {"jitter_rms_urad": 1.0, "peak_urad": 2.0, "rate_error_rms_dps": 0.1} | axis
    doc = {"scenario": "s", "seed": 1, "status": status, "axes": {"azimuth": m, "elevation": dict(m)}}
    if status == "diverged":
        doc |= {"time_s": 0.5, "reason": "true rate beyond 1000 deg/s"}
    return doc


@pytest.fixture
def case(tmp_path: Path) -> Path:
    (tmp_path / "s.yaml").write_text("name: s\n")
    return tmp_path


def expect(case: Path, command: str = "run", out: bool = True) -> Expect:
    return Expect(command, case, case / "out" if out else None, frozenset({"s.yaml"}), 20.0)


def write_out(case: Path, doc: dict) -> None:
    (case / "out").mkdir()
    (case / "out" / "metrics.json").write_text(json.dumps(doc))


def test_a_clean_refusal_and_a_clean_run_pass(case: Path) -> None:
    assert violations(outcome(2, "losim: s.yaml: duration_s: must be > 0\n"), expect(case)) == []
    write_out(case, good_metrics())
    assert violations(outcome(0), expect(case)) == []
    (case / "out" / "metrics.json").write_text(json.dumps(good_metrics("diverged")))
    assert violations(outcome(1), expect(case)) == []


@pytest.mark.parametrize(
    ("o", "rule"),
    [
        (outcome(3, "losim: internal error: KeyError 'x' (trace in /tmp/t.txt)\n"), "internal error (exit 3)"),
        (outcome(1, "Traceback (most recent call last):\n  File ...\nKeyError: 'x'\n"), "traceback printed"),
        (outcome(1, exception={"type": "builtins.KeyError", "message": "x", "frames": []}), "traceback: "),
        (outcome(2, "Usage: losim run\n╭─ Error ─╮\n│ bad │\n╰──╯\n"), "exit 2 with 4 lines"),
        (outcome(2, "Error: bad\n"), "without the 'losim: ' line"),
        (outcome(2, "losim: s.yaml: name: got " + "[lol] " * 300 + "\n"), "more than a short excerpt"),
        (outcome(-9), "killed by signal 9"),
        (outcome(4), "exit code 4"),
        (outcome(1, timed_out=True, hang='  File "/r/controllers/pi.py", line 9 in design\n'), "timeout"),
        (outcome(0, orphans=["python worker"]), "orphan processes"),
        (outcome(0, stdout="FUZZ-PWNED\n"), "python tag was executed"),
    ],
)
def test_each_way_of_breaking_the_contract_is_named(case: Path, o: Outcome, rule: str) -> None:
    assert any(rule in v for v in violations(o, expect(case))), violations(o, expect(case))


def test_exit_2_must_leave_nothing(case: Path) -> None:
    (case / "out").mkdir()
    (case / ".out.tmp123").mkdir()
    (case / "stray.txt").write_text("x")
    got = violations(outcome(2, "losim: s.yaml: bad\n"), expect(case))
    assert any("output folder was created" in v for v in got)
    assert any("hidden folders" in v for v in got)
    assert any("stray.txt" in v for v in got)


@pytest.mark.parametrize(
    ("code", "doc", "rule"),
    [
        (0, good_metrics(jitter_rms_urad=None), "null and no reason"),
        (0, good_metrics(peak_urad=math.inf), "= inf"),
        (0, {"scenario": "s", "status": "ok", "axes": {}}, "no metrics for azimuth"),
        (1, good_metrics(), "exit 1 but metrics.json status is 'ok'"),
        (1, good_metrics("diverged") | {"reason": ""}, "without a reason"),
        (0, good_metrics("diverged"), "exit 0 but metrics.json status"),
    ],
)
def test_nonsense_results_are_named(case: Path, code: int, doc: dict, rule: str) -> None:
    write_out(case, json.loads(json.dumps(doc).replace("Infinity", "1e999")))
    got = violations(outcome(code), expect(case))
    assert any(rule in v for v in got), got


def test_exit_1_is_only_for_simulating_commands(case: Path) -> None:
    got = violations(outcome(1), expect(case, "validate", out=False))
    assert any("cannot diverge" in v for v in got)
    got = violations(
        outcome(0, stdout="s.yaml: ok (s, 10 ticks)\nWARNING: Nan, Inf or huge value in QACC"),
        expect(case, "validate", False),
    )
    assert any("MuJoCo reported" in v for v in got)


def test_strict_rules() -> None:
    text = (
        "duration_s: 0x10\nseed: 1:30\ngimbal: {gravity: yes, imbalance_m: [1, '2', 3]}\n"
        "name: a\nname: b\ndescription: yes\n"
    )
    found = problems(text)
    assert any("duration_s" in p and "0x10" in p for p in found)
    assert any(p.startswith("seed:") for p in found)
    assert any("gimbal.gravity" in p for p in found)
    assert any("gimbal.imbalance_m.1" in p for p in found)
    assert any("duplicate key name (lines 4 and 5)" in p for p in found)
    assert not any(p.startswith("description") for p in found)  # a string where a string belongs
    assert set_problems("controller.closed_loop.natural_hz=1_000") and not set_problems("duration_s=2.5e1")
    assert (
        set_problems("duration_s=true")
        and set_problems("gimbal.gravity=1")
        and not set_problems("gimbal.gravity=false")
    )
    assert strict_violations(2, text.encode()) == []  # refused: nothing accepted


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_the_writer_round_trips_the_shipped_scenarios(path: Path) -> None:
    doc = yaml.safe_load(path.read_text())
    assert yaml.safe_load(Y.emit(Y.from_python(doc))) == doc
    assert problems(path.read_text()) == []  # the shipped files are strict YAML


def test_bomb_and_alias() -> None:
    leaves = yaml.safe_load("x: " + Y.bomb(4, 3).text)["x"][-1]
    flat = leaves
    for _ in range(3):
        flat = [y for x in flat for y in x]
    assert len(flat) == 3**4 and set(flat) == {"lol"}
    doc = Y.from_python({"a": 1, "b": {"c": 2}})
    Y.anchor_alias(doc, (0,), (1, 0), "n")
    assert yaml.safe_load(Y.emit(doc)) == {"a": 1, "b": {"c": 1}}


def test_a_write_outside_the_working_folder_is_named(tmp_path: Path) -> None:
    case = tmp_path / "a" / "b" / "case0"
    case.mkdir(parents=True)
    (tmp_path / "a" / "x").write_text("escaped ../../x")
    e = Expect("validate", case, None, frozenset(), 20.0, sandbox=tmp_path)
    got = violations(outcome(0, stdout="s.yaml: ok (s, 1 ticks)\n"), e)
    assert any("a/x" in v for v in got), got


def test_a_sweep_with_its_default_store_passes_and_one_without_it_is_named(case: Path) -> None:
    """The oracle looks for the store where the sweep writes it by default
    (``sim.studies.sweep_store.DEFAULT_STORE``, ``points.jsonl``; it looked for ``points.csv``
    and so flagged every good sweep, or none when the store was missing)."""
    e = Expect("sweep", case, case / "out", frozenset({"s.yaml"}), 20.0)
    (case / "out").mkdir()
    (case / "out" / "best_denoiser.png").write_bytes(b"png")
    assert any("without the store" in v for v in violations(outcome(0), e))
    (case / "out" / "points.jsonl").write_text("{}\n")
    assert violations(outcome(0), e) == []
