"""Strict YAML and a strict schema, end to end through every reader of YAML: a YAML 1.1
coercion is a string that the schema refuses with the file and the key; every shipped file
still reads exactly as before."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from filters.registry import DenoiserConfig, DenoiserSpecError, make_denoiser
from filters.spec import parse_denoiser_spec, spec_overrides
from models.base.errors import ScenarioError
from models.base.yamlio import read_yaml
from models.gyro import GyroConfig, resolve_gyro
from models.motor import MotorConfig
from sim.core.scenario import load_scenario, validate
from sim.studies.compare import load_configs
from sim.studies.sweep import load_sweep, plan
from tests.paths import DATA, ROOT

MINIMAL = DATA / "scenarios" / "minimal.yaml"
REFUSED = {"malformed.yaml", "python_tag.yaml", "billion_laughs.yaml", "duplicate_key.yaml"}
SHIPPED = sorted(
    p
    for d in ("scenarios", "models/presets", "tests/data")
    for p in (ROOT / d).rglob("*.yaml")
    if p.name not in REFUSED and "golden" not in p.parts
)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_file_reads_exactly_as_before(path: Path) -> None:
    """The strict reading of every scenario, preset, configs and sweep file that losim ships
    equals PyYAML's (values and types), and the file still validates as what it is."""
    new = read_yaml(path)
    old = yaml.safe_load(path.read_text(encoding="utf-8"))
    assert new == old and repr(new) == repr(old)
    rel = path.relative_to(ROOT).parts
    if rel[:2] == ("models", "presets"):
        (GyroConfig if rel[2] == "gyros" else MotorConfig).model_validate(new)
    elif "sweeps" in rel:
        assert plan(path)[2]
    elif "configs" in rel:
        assert load_configs(path)
    elif isinstance(new, dict) and "name" in new:
        load_scenario(path)


def _scenario(tmp_path: Path, line: str) -> Path:
    f = tmp_path / "s.yaml"
    f.write_text(MINIMAL.read_text() + line + "\n")
    return f


COERCIONS = ["1:30", "0x10", "0o17", "012", "1_000", "yes", "on", "True", ".inf", ".nan", "2024-01-01", '"12"']


@pytest.mark.parametrize("text", COERCIONS)
def test_a_yaml11_number_is_a_string_the_schema_refuses(tmp_path: Path, text: str) -> None:
    f = tmp_path / "s.yaml"
    f.write_text(MINIMAL.read_text().replace("duration_s: 2.5", f"duration_s: {text}"))
    with pytest.raises(ScenarioError) as exc:
        load_scenario(f)
    assert (exc.value.file, exc.value.key) == (str(f), "duration_s")
    assert exc.value.message.startswith("Input should be a valid number (got '"), exc.value.message
    assert "numbers are decimal" in exc.value.message


@pytest.mark.parametrize("text", ["yes", "no", "on", "True", "FALSE", "1", "0", '"true"', "y"])
def test_a_boolean_is_only_true_or_false(tmp_path: Path, text: str) -> None:
    f = tmp_path / "s.yaml"
    f.write_text(MINIMAL.read_text().replace("recording: true", f"recording: {text}"))
    with pytest.raises(ScenarioError, match=r"Input should be a valid boolean \(got ") as exc:
        load_scenario(f)
    assert exc.value.key == "output.recording"


@pytest.mark.parametrize(
    ("item", "key", "message"),
    [
        ("duration_s=0x10", "duration_s", "valid number (got '0x10')"),
        ("duration_s=true", "duration_s", "valid number (got True)"),
        ("seed=1.5", "seed", "valid integer (got 1.5)"),
        ("seed=yes", "seed", "valid integer (got 'yes'); integers are decimal"),
        ("gimbal.imbalance_m=[0, 1:30, 0]", "gimbal.imbalance_m.1", "valid number (got '1:30')"),
        ("gyro.bias_dps=[true, 0]", "gyro.bias_dps.0", "valid number (got True)"),
        ("name=12", "name", "valid string (got 12)"),
        ("duration_s=1e400", "duration_s", "'1e400' is beyond the range of a float"),
        ("duration_s={a: 1, a: 2}", "duration_s.a", "--set value: duplicate key (columns 2 and 8"),
        ("name=!!binary aGk=", "name", "--set value: YAML tag not allowed"),
    ],
)
def test_set_values_are_strict(item: str, key: str, message: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        load_scenario(MINIMAL, [item])
    assert (exc.value.file, exc.value.key) == (str(MINIMAL), key)
    assert message in exc.value.message, exc.value.message


def test_numbers_that_belong_are_accepted() -> None:
    """int where a float belongs, a list where a tuple belongs, exponent and leading-dot floats."""
    s = load_scenario(MINIMAL, ["duration_s=3", "gimbal.imbalance_m=[1e-3, .5, 0]", "gyro.bias_dps=[0, -2]"])
    assert s.duration_s == 3.0 and s.gimbal.imbalance_m == (1e-3, 0.5, 0.0) and s.gyro.bias_dps == (0.0, -2.0)


@pytest.mark.parametrize("value", ["yes", "0x10", "80", True])
def test_denoiser_parameters_are_strict(value: object) -> None:
    with pytest.raises(DenoiserSpecError, match=r"valid number \(got ") as exc:
        make_denoiser(DenoiserConfig(name="lowpass", params={"cutoff_hz": value}), 1000.0)
    assert exc.value.key == "denoiser.params.cutoff_hz"


def test_a_denoiser_spec_value_in_hex_is_refused() -> None:
    name, params = parse_denoiser_spec("lowpass:cutoff_hz=0x10")
    assert params == {"cutoff_hz": "0x10"}
    scn = load_scenario(MINIMAL, [f"denoiser.name={name}", *spec_overrides(params)])
    with pytest.raises(DenoiserSpecError, match=r"valid number \(got '0x10'\)"):
        make_denoiser(scn.denoiser, scn.control_hz)


def test_a_huge_value_is_never_dumped_into_the_message(tmp_path: Path) -> None:
    base = read_yaml(MINIMAL)
    deep: list = []
    for _ in range(60):
        deep = [deep]
    for bad in ("x" * 10_000_000, deep, list(range(100_000)), {"k": "v" * 1_000_000}):
        with pytest.raises(ScenarioError) as exc:
            validate({**base, "duration_s": bad}, "s.yaml")
        assert exc.value.key.startswith("duration_s") and len(exc.value.one_line()) < 300
    scn = load_scenario(MINIMAL, ["gyro.preset=" + "p" * 500_000])  # checked when resolved
    with pytest.raises(ScenarioError, match="unknown preset 'ppp") as exc:
        resolve_gyro(scn.gyro, MINIMAL)
    assert exc.value.key == "gyro.preset" and len(exc.value.one_line()) < 700
    with pytest.raises(ScenarioError) as exc:
        load_scenario(_scenario(tmp_path, "colour: " + "c" * 900_000))
    assert len(exc.value.one_line()) < 700
    for item in ("gyro.noise={model: " + "m" * 100_000 + "}", "motor.amplifier.mode=" + "v" * 100_000):
        with pytest.raises(ScenarioError, match=r"must be one of|should be 'voltage'") as exc:
            load_scenario(MINIMAL, [item])  # pydantic's own message quotes the tag whole
        assert len(exc.value.one_line()) < 300, exc.value.one_line()[:400]
    with pytest.raises(ScenarioError) as exc:
        load_scenario("s" * 100_000 + ".yaml")
    assert len(exc.value.one_line()) < 400


def test_a_sweep_file_is_read_strictly(tmp_path: Path) -> None:
    f = tmp_path / "sweep.yaml"
    body = f"scenario: {MINIMAL}\ngrid: {{duration_s: [3]}}\n"
    f.write_text(body + "seeds: 2\nseeds: 3\n")
    with pytest.raises(ScenarioError, match=r"sweep\.yaml: seeds: duplicate key \(lines 3 and 4"):
        load_sweep(f)
    f.write_text(body.replace("[3]", "&a [3, 4]") + "set: *a\n")  # an alias of numbers where strings belong
    with pytest.raises(ScenarioError, match=r"sweep\.yaml: set\.0: Input should be a valid string"):
        load_sweep(f)
    f.write_text(body + "seeds: 0x10\n")
    with pytest.raises(ScenarioError, match=r"seeds: Input should be a valid integer"):
        load_sweep(f)
    f.write_text((DATA / "scenarios" / "billion_laughs.yaml").read_text())
    with pytest.raises(ScenarioError, match="once its aliases are expanded"):
        load_sweep(f)


def test_sweep_grid_values_reach_the_scenario_as_written(tmp_path: Path) -> None:
    """A boolean grid value is ``true`` in its --set item (not Python's ``True``, a string)."""
    f = tmp_path / "sweep.yaml"
    from models.base.yamlio import dump_value

    for v in (True, False):  # (a sweep forces output.recording off: the --set text alone)
        assert dump_value(v) == str(v).lower()
        assert load_scenario(MINIMAL, [f"output.recording={dump_value(v)}"]).output.recording is v
    f.write_text(f"scenario: {MINIMAL}\ngrid: {{duration_s: [3, 4.5]}}\n")
    got = {load_scenario(MINIMAL, list(p.overrides)).duration_s for p in plan(f)[2]}
    assert got == {3.0, 4.5}
    f.write_text(f"scenario: {MINIMAL}\ngrid: {{name: ['1e3', '12', x y, 'true']}}\n")
    names = [load_scenario(MINIMAL, list(p.overrides)).name for p in plan(f)[2]]
    assert names == ["1e3", "12", "x y", "true"]  # strings stay strings
    f.write_text(f"scenario: {MINIMAL}\ngrid: {{name: ['a', null]}}\n")
    with pytest.raises(ScenarioError, match=r"name.*Input should be a valid string \(got None\)"):
        plan(f)


@pytest.mark.parametrize(
    ("text", "key", "message"),
    [
        ("ref: []\nref: [duration_s=3]\n", "ref", "duplicate key (lines 1 and 2"),
        ("ref: &a [duration_s=3]\nfast: *a\nslow: !!python/object:x {}\n", "slow", "YAML tag not allowed"),
        ("ref: []\n<<: {a: []}\n", "<<", "merge keys"),
        ("ref: []\nfast: [control_hz=0x10]\n", None, None),  # read: the value is the string '0x10'
    ],
)
def test_a_configs_file_is_read_strictly(tmp_path: Path, text: str, key: str | None, message: str | None) -> None:
    f = tmp_path / "cfg.yaml"
    f.write_text(text)
    if key is None:
        assert load_configs(f)["fast"] == ["control_hz=0x10"]
        with pytest.raises(ScenarioError, match=r"control_hz: Input should be a valid number \(got '0x10'\)"):
            load_scenario(MINIMAL, load_configs(f)["fast"])
        return
    with pytest.raises(ScenarioError) as exc:
        load_configs(f)
    assert (exc.value.file, exc.value.key) == (str(f), key) and message in exc.value.message
