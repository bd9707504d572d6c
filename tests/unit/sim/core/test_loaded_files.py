"""Every file a scenario loads is read and checked when the scenario is resolved
(``sim.core.loaded_files``), so ``losim validate`` refuses what ``losim run`` would, through
the same code; and every text file goes through one reader (``models.base.textfile``)."""

from __future__ import annotations

import gzip

import numpy as np
import pytest

from models.base.errors import ScenarioError
from sim import api
from sim.core.loaded_files import MAX_MODEL_ARENA_BYTES, MAX_MODEL_BODIES
from sim.tools.gyro_record import read_record
from tests.paths import DATA

MINIMAL = DATA / "scenarios" / "minimal.yaml"
KEY = "disturbance.base_rate.profile_csv"


def _profile(path) -> str:
    return f"{KEY}={{file: {path}, columns: {{roll: roll_dps}}}}"


def _model(path) -> str:
    return f"gimbal.model_file={path}"


def _refused(sets: list[str], match: str) -> ScenarioError:
    with pytest.raises(ScenarioError, match=match) as err:
        api.resolve(MINIMAL, sets)
    return err.value


def test_the_profile_csv_is_read_and_checked_at_resolve(tmp_path) -> None:
    rows = "time_s,roll_dps\n0,1\n3,2\n"
    (tmp_path / "ok.csv").write_bytes(b"\xef\xbb\xbf" + rows.encode())  # a BOM is dropped
    (tmp_path / "ok.gz").write_bytes(gzip.compress(rows.encode()))  # gzip, by its magic bytes
    for name in ("ok.csv", "ok.gz"):
        api.resolve(MINIMAL, [_profile(tmp_path / name)])
    (tmp_path / "short.csv").write_text("time_s,roll_dps\n0,1\n1,2\n")
    e = _refused([_profile(tmp_path / "short.csv")], r"covers 1 s but the run needs 2\.499 s")
    assert e.file == str(tmp_path / "short.csv") and e.key == f"{KEY}.file"
    (tmp_path / "fast.csv").write_text("time_s,roll_dps\n0,1\n3,6000\n")
    e = _refused([_profile(tmp_path / "fast.csv")], r"reaches 6000 deg/s, beyond metrics\.divergence_rate_dps")
    assert e.key == f"{KEY}.columns.roll"
    (tmp_path / "huge.csv").write_text("time_s,roll_dps\n0,1\n3,1e13\n")
    _refused([_profile(tmp_path / "huge.csv")], r"line 3, column 'roll_dps': 1e\+13 is outside the sane range")
    (tmp_path / "quoted.csv").write_text('"time_s","roll_dps"\n# a comment\n0,1\n\n3,"2"\n')
    api.resolve(MINIMAL, [_profile(tmp_path / "quoted.csv")])  # quotes, a comment and a blank line
    for body, match in (("0,1\n3\n", r"line 3: 1 fields, column 'roll_dps' is field 2"),
                        ("0,1\n3,0x10\n", r"line 3, column 'roll_dps': '0x10' is not a number"),
                        ("0,1\n3,nan\n", r"line 3, column 'roll_dps': 'nan' is not finite"),
                        ("0,1\n0,2\n", r"not strictly increasing: line 3 has 0 s after 0 s on line 2")):  # fmt: skip
        (tmp_path / "bad.csv").write_text("time_s,roll_dps\n" + body)
        _refused([_profile(tmp_path / "bad.csv")], match)
    (tmp_path / "gone.csv").write_bytes(gzip.compress(b"time_s,pitch_dps\n0,1\n3,2\n"))
    _refused([_profile(tmp_path / "gone.csv")], r"column 'roll_dps' not found")


def test_the_model_file_is_bounded_text_that_compiles(tmp_path) -> None:
    bodies = "<body><geom size='.1'/></body>" * (MAX_MODEL_BODIES + 1)
    cases = {
        "latin1.xml": ("<mujoco>\n<!-- caf\u00e9 -->\n</mujoco>".encode("latin-1"), r"not UTF-8 text \(byte 0xe9"),
        "broken.xml": (b"<mujoco><worldbody>", r"MJCF does not compile \(19 bytes\): XML parse error"),
        "include.xml": (b'<mujoco><include file="other.xml"/></mujoco>', r"<include file=\.\.\.>: .*self-contained"),
        "mesh.xml": (b'<mujoco><asset><mesh name="m" file="big.stl"/></asset></mujoco>', r"<mesh file=\.\.\.>"),
        "bodies.xml": (
            f"<mujoco><worldbody>{bodies}</worldbody></mujoco>".encode(),
            rf"{MAX_MODEL_BODIES + 1} bodies .*at most {MAX_MODEL_BODIES} bodies",
        ),
        "arena.xml": (b'<mujoco><size memory="4G"/><worldbody/></mujoco>', r"asks for 4 GiB per run; at most 256 MiB"),
        "no_sensors.xml": (b"<mujoco><worldbody/></mujoco>", r"the model must have the sensors"),
    }
    assert MAX_MODEL_ARENA_BYTES == 256 * 2**20
    for name, (data, match) in cases.items():
        (tmp_path / name).write_bytes(data)
        e = _refused([_model(tmp_path / name)], match)
        assert e.key == "gimbal.model_file" and e.file == str(tmp_path / name), name
    big = tmp_path / "big.xml"
    with open(big, "wb") as fh:  # 3 GB took 48 s to fail inside MuJoCo; sparse here
        fh.truncate(3 * 10**9)
    _refused([_model(big)], r"2\.794 GiB; at most 1 MiB of MJCF model text")
    _refused([_model(tmp_path)], r"is a folder, not an MJCF model file")
    e = _refused([_model("no_such.xml")], r"no such MJCF file")
    assert e.file == str(MINIMAL)  # the scenario names the missing file


def test_the_gyro_records_read_a_bom_as_the_profile_does(tmp_path) -> None:
    """One reader: the BOM is dropped from the first column's name (it was kept by the
    gyro-record reader, which then did not find the column)."""
    x = 0.1 * np.random.default_rng(1).standard_normal(2000)
    text = "gyro_x_dps\n" + "".join(f"{float(v)!r}\n" for v in x)
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbf" + text.encode())
    rec = read_record(tmp_path / "bom.csv", "gyro_x_dps", 100.0, "dps")
    assert rec.n_rows == 2000 and rec.column == "gyro_x_dps"


def test_a_model_file_must_hold_what_the_runner_looks_up_by_name(tmp_path) -> None:
    """A model that compiles but renames a joint or drops the base servos was exit 3
    (KeyError in the runner, after the design); now it is refused at resolve."""
    xml = api.resolve(MINIMAL, []).xml
    (tmp_path / "same.xml").write_text(xml)
    api.resolve(MINIMAL, [_model(tmp_path / "same.xml")])  # the generated model itself passes
    renamed = xml.replace('name="base_x"', 'name="base_x0"').replace('joint="base_x"', 'joint="base_x0"')
    (tmp_path / "renamed.xml").write_text(renamed)
    e = _refused([_model(tmp_path / "renamed.xml")], r"the model lacks joint 'base_x': it must define")
    assert e.key == "gimbal.model_file" and e.file == str(tmp_path / "renamed.xml")
    _refused([_model(tmp_path / "same.xml"), "physics_hz=4000"], r"timestep=0\.0005> is not 1/physics_hz")
