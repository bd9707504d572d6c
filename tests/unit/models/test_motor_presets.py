"""Tests of models/motor.py: motor presets, their resolution and their SI sanity."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

import models.motor as motor
from models.base.errors import ScenarioError
from models.base.yamlio import load_yaml, read_yaml
from models.motor import REQUIRED_FIELDS, MotorConfig, list_motor_presets, resolve_motor

KEY = "gimbal.azimuth.motor"
PRESETS = list_motor_presets()


def test_presets_are_shipped():
    assert len(PRESETS) >= 2
    assert all((motor._PRESET_DIR / f"{name}.yaml").is_file() for name in PRESETS)


@pytest.mark.parametrize("name", PRESETS)
def test_every_preset_loads_and_resolves(name):
    raw = read_yaml(motor._PRESET_DIR / f"{name}.yaml")
    assert set(raw) <= set(MotorConfig.model_fields) - {"preset"}
    m = resolve_motor(MotorConfig(preset=name), KEY, "s.yaml")
    assert m.preset == name
    for field in REQUIRED_FIELDS:
        value = getattr(m, field)
        assert value is not None and math.isfinite(value) and value >= 0, field
        assert value == raw[field]  # nothing altered on the way
    assert m.source and "data sheet" in m.source.lower()


@pytest.mark.parametrize("name", PRESETS)
def test_preset_is_si_sane(name):
    m = resolve_motor(MotorConfig(preset=name), KEY)
    kt, ke = m.torque_constant_nm_per_a, m.back_emf_v_s_per_rad
    # In SI units Kt (N·m/A) and Ke (V·s/rad) are the same number.
    assert kt == pytest.approx(ke, rel=0.10)
    # Orders of magnitude of a gimbal-size motor: a value left in oz-in/A, V/krpm, mH or
    # oz-in-s^2 lands outside these bands.
    assert 1e-3 < kt < 5.0
    assert 1e-2 < m.resistance_ohm < 200.0
    assert m.inductance_h < 0.1
    assert m.rotor_inertia_kgm2 < 1e-2
    assert 0.1 < m.peak_current_a < 200.0
    # Electrical time constant L/R between 10 µs and 100 ms.
    assert 1e-5 < m.inductance_h / m.resistance_ohm < 0.1
    # Peak torque Kt * Ipk of a 2-5 kg gimbal axis: 0.05 .. 20 N·m.
    assert 0.05 < kt * m.peak_current_a < 20.0


def test_explicit_keys_override_the_preset():
    name = PRESETS[0]
    base = resolve_motor(MotorConfig(preset=name), KEY)
    m = resolve_motor(MotorConfig(preset=name, resistance_ohm=1.5, inductance_h=1e-3), KEY)
    assert m.resistance_ohm == 1.5 and m.inductance_h == 1e-3
    assert m.torque_constant_nm_per_a == base.torque_constant_nm_per_a
    assert m.peak_current_a == base.peak_current_a
    assert "overridden in the scenario: inductance_h, resistance_ohm" in m.source
    assert m.source.startswith(base.source.rstrip(". "))
    # An explicit source replaces the preset's.
    m2 = resolve_motor(MotorConfig(preset=name, source="bench test 2026-11"), KEY)
    assert m2.source == "bench test 2026-11"


def test_override_from_parsed_yaml_uses_fields_set():
    data = load_yaml(f"preset: {PRESETS[0]}\npeak_current_a: 5.0\n")
    m = resolve_motor(MotorConfig.model_validate(data), KEY)
    assert m.peak_current_a == 5.0


def test_missing_field_error_names_the_key():
    cfg = MotorConfig(
        resistance_ohm=1.0,
        torque_constant_nm_per_a=0.1,
        back_emf_v_s_per_rad=0.1,
        rotor_inertia_kgm2=0.0,
        peak_current_a=3.0,
    )
    with pytest.raises(ScenarioError) as info:
        resolve_motor(cfg, KEY, "scen.yaml")
    err = info.value
    assert err.key == f"{KEY}.inductance_h"
    assert err.file == "scen.yaml"
    assert "required (no preset gives it" in str(err) and f"{KEY}.inductance_h" in str(err)


def test_everything_explicit_needs_no_preset():
    values = dict(
        resistance_ohm=1.0,
        inductance_h=0.0,
        torque_constant_nm_per_a=0.1,
        back_emf_v_s_per_rad=0.1,
        rotor_inertia_kgm2=0.0,
        peak_current_a=3.0,
    )
    m = resolve_motor(MotorConfig(**values), KEY)
    assert m.model_dump(include=set(values)) == values and m.preset is None


def test_explicit_null_unsets_a_preset_value():
    cfg = MotorConfig.model_validate({"preset": PRESETS[0], "rotor_inertia_kgm2": None})
    with pytest.raises(ScenarioError, match=rf"{KEY}\.rotor_inertia_kgm2"):
        resolve_motor(cfg, KEY)


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(ScenarioError) as info:
        resolve_motor(MotorConfig(preset="qt-9999"), KEY, "s.yaml")
    assert info.value.key == f"{KEY}.preset"
    assert all(name in str(info.value) for name in PRESETS)
    with pytest.raises(ScenarioError, match="unknown motor preset"):
        resolve_motor(MotorConfig(preset="../motors/" + PRESETS[0]), KEY)


def test_invalid_preset_file_is_reported(tmp_path, monkeypatch):
    monkeypatch.setattr(motor, "_PRESET_DIR", tmp_path)
    (tmp_path / "bad.yaml").write_text("source: x\nresistance_ohm: -1\n")
    (tmp_path / "typo.yaml").write_text("resistanse_ohm: 1\n")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    for name, where in [("bad", "resistance_ohm"), ("typo", "resistanse_ohm"), ("list", "")]:
        with pytest.raises(ScenarioError) as info:
            resolve_motor(MotorConfig(preset=name), KEY)
        assert info.value.file == str(tmp_path / f"{name}.yaml")
        assert info.value.key == where


@pytest.mark.parametrize(
    "data",
    [
        {"resistance_ohm": -1.0},
        {"resistance_ohm": 0.0},
        {"inductance_h": -1e-3},
        {"torque_constant_nm_per_a": math.inf},
        {"peak_current_a": 0},
        {"resistance": 1.0},
        {"preset": PRESETS[0], "kt": 0.1},
    ],
)
def test_invalid_motor_section_is_refused(data):
    with pytest.raises(ValidationError):
        MotorConfig.model_validate(data)
