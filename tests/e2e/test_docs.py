"""docs/scenario-reference.md is generated from the schema and must not go stale."""

from __future__ import annotations

from sim.tools import docgen


def test_reference_is_up_to_date() -> None:
    committed = docgen.DEFAULT_OUT.read_text() if docgen.DEFAULT_OUT.is_file() else ""
    assert committed == docgen.generate(), (
        f"{docgen.DEFAULT_OUT} is stale: regenerate it with `.venv/bin/python -m sim.tools.docgen`"
    )


def test_every_field_has_a_description() -> None:
    missing = [
        f"{fd.path} ({fd.model.__name__})" for fd in docgen.iter_fields() if not (fd.info.description or "").strip()
    ]
    assert not missing, "fields without a description: " + ", ".join(missing)


def test_reference_covers_the_schema_shapes() -> None:
    """Dict-valued keys, list elements, sibling sections and union variants all get a path."""
    paths = {sec.path: sec for sec in docgen.sections()}
    assert "gimbal.friction.<axis>" in paths
    assert "disturbance.base_rate.sines.<i>" in paths
    assert paths["motor.<axis>"].also == ("motor.azimuth", "motor.elevation")
    variants = {sec.variant for sec in docgen.sections() if sec.path == "gyro.noise"}
    assert variants == {"model: ieee", "model: ar"}
    keys = {fd.path for fd in docgen.iter_fields()}
    assert {"duration_s", "gyro.noise.noise_density_dps_rthz", "gyro.noise.coefficients"} <= keys
    assert any(p.startswith("denoiser.params.") for p in keys)


def test_check_mode(tmp_path) -> None:
    out = tmp_path / "ref.md"
    assert docgen.main(["--out", str(out), "--check"]) == 1
    assert docgen.main(["--out", str(out)]) == 0
    assert docgen.main(["--out", str(out), "--check"]) == 0
