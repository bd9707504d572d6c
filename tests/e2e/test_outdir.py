"""Where each command writes: the default folder stays one safe folder under ``out/``
whatever the scenario's name, and a folder that must not be replaced (``--out`` or
default) is refused before any work, with one line and exit code 2, nothing created.

The commands run in this process (typer's runner over the real app), in a temporary
current folder."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from sim.cli import app
from sim.core.outdir import MARKER, safe_component
from tests.paths import DATA

SCN = DATA / "scenarios" / "minimal.yaml"
CHEAP = ["--set", "duration_s=1.6", "--set", "output.recording=false"]


@pytest.fixture()
def cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / ".cfg"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / ".data"))
    shutil.copy(SCN, tmp_path / "s.yaml")
    other = tmp_path / "out" / "other"  # another command's result: must survive
    other.mkdir(parents=True)
    (other / MARKER).write_text("")
    (other / "metrics.json").write_text("{}")
    return tmp_path


def _losim(*args: str):
    return CliRunner().invoke(app, list(args))


def _one_line_2(r, *words: str) -> None:
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and len(r.output.strip().splitlines()) == 1, r.output
    assert r.output.startswith("losim: ") and all(w in r.output for w in words), r.output


def _with_name(cwd: Path, name: str) -> Path:
    doc = yaml.safe_load((cwd / "s.yaml").read_text())
    doc["name"] = name
    (cwd / "n.yaml").write_text(yaml.safe_dump(doc, allow_unicode=True))
    return cwd / "n.yaml"


def _unchanged(cwd: Path) -> None:
    assert sorted(os.listdir(cwd / "out")) == ["other"]
    assert sorted(os.listdir(cwd / "out" / "other")) == [MARKER, "metrics.json"]


@pytest.mark.parametrize("name", ["", "  ", "../../x", "/tmp/x", ".hidden", "a/b", "x" * 300, "tab\there"])
def test_names_that_would_escape_are_refused(cwd: Path, name: str) -> None:
    r = _losim("run", str(_with_name(cwd, name)), *CHEAP)
    _one_line_2(r, "name:", "default output folder")
    _unchanged(cwd)


def test_default_folder_is_one_safe_folder_under_out(cwd: Path) -> None:
    name = "my run: é ~ $HOME"
    r = _losim("run", str(_with_name(cwd, name)), *CHEAP)
    assert r.exit_code == 0, r.output
    made = safe_component(name)
    assert sorted(os.listdir(cwd / "out")) == sorted(["other", made])
    assert sorted(os.listdir(cwd / "out" / made)) == [MARKER, "metrics.json"]
    assert sorted(os.listdir(cwd / "out" / "other")) == [MARKER, "metrics.json"]
    assert sorted(p for p in os.listdir(cwd) if not p.startswith(".")) == ["n.yaml", "out", "s.yaml"]


def test_out_that_must_not_be_replaced_is_refused_before_the_run(cwd: Path) -> None:
    mine = cwd / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    (cwd / "file").write_text("")
    csv = cwd / "mine" / "g.csv"
    csv.write_text("gx_dps\n" + "0.1\n" * 2000)
    cases = {
        ("run", "s.yaml", *CHEAP, "--out", "mine"): "losim did not write",
        ("run", "s.yaml", *CHEAP, "--out", "."): "current folder",
        ("run", "s.yaml", *CHEAP, "--out", ".."): "current folder",
        ("run", "s.yaml", *CHEAP, "--out", "file"): "not a folder",
        ("run", "s.yaml", *CHEAP, "--out", str(cwd)): "current folder",
        ("compare", "s.yaml", "--seeds", "2", *CHEAP, "--out", "mine"): "losim did not write",
        ("analyze", "s.yaml", "--out", "mine"): "losim did not write",
        ("fit-gyro", str(csv), "--column", "gx_dps", "--sample-hz", "100", "--out", "mine"): "losim did not write",
        ("denoise", "--out", "mine"): "losim did not write",
    }
    for args, why in cases.items():
        _one_line_2(_losim(*args), "--out:", why)
    # a losim folder that holds the scenario: replacing it would delete the input
    (cwd / "out" / "other" / "s2.yaml").write_text((cwd / "s.yaml").read_text())
    _one_line_2(_losim("run", "out/other/s2.yaml", *CHEAP, "--out", "out/other"), "holds the input")
    assert sorted(os.listdir(mine)) == ["g.csv", "thesis.tex"]
    assert sorted(os.listdir(cwd / "out")) == ["other"]
    assert not [n for n in os.listdir(cwd) if ".losim-tmp." in n]


def test_a_losim_folder_or_an_empty_one_is_replaced(cwd: Path) -> None:
    (cwd / "empty").mkdir()
    for out in ("empty", "out/other"):
        r = _losim("run", "s.yaml", *CHEAP, "--out", out)
        assert r.exit_code == 0, r.output
        assert sorted(os.listdir(cwd / out)) == [MARKER, "metrics.json"]
    assert '"status": "ok"' in (cwd / "out" / "other" / "metrics.json").read_text()


def test_view_refuses_an_unreadable_recording(cwd: Path) -> None:
    (cwd / "e.rrd").write_bytes(b"")
    (cwd / "t.rrd").write_text("not a recording\n")
    (cwd / "d.rrd").mkdir()
    _one_line_2(_losim("view", "e.rrd", "--web"), "e.rrd: is empty")
    _one_line_2(_losim("view", "t.rrd", "--web"), "t.rrd: is not a rerun recording")
    _one_line_2(_losim("view", "d.rrd", "--web"), "d.rrd: is a folder")
    _one_line_2(_losim("view", "nope.rrd", "--web"), "nope.rrd: no such recording")


def test_fit_gyro_file_names_stay_short(cwd: Path) -> None:
    """A 300-character column name: the preset's files get a short name, the fit is not lost."""
    import numpy as np

    col = "g" * 300
    x = 0.05 * np.random.default_rng(3).standard_normal(3000)
    (cwd / "g.csv").write_text(f"{col}\n" + "".join(f"{v:.6g}\n" for v in x))
    r = _losim("fit-gyro", "g.csv", "--column", col, "--sample-hz", "100", "--out", "fit")
    assert r.exit_code == 0, r.output
    names = os.listdir(cwd / "fit")
    assert len(names) >= 5 and all(len(n) <= 100 for n in names), names
