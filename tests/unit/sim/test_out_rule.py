"""``--out`` (``sim.cli_options.out_dir``) and the output-folder checks
(``sim.core.outdir.check_replaceable``) refuse the current folder and its parents by one
rule (``sim.core.outdir.encloses_here``): the same folders, each said its own way."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import typer

from models.base.errors import ScenarioError
from sim.cli_options import out_dir
from sim.core.outdir import check_replaceable, encloses_here


@pytest.fixture
def here(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    cwd = tmp_path / "a" / "b"
    cwd.mkdir(parents=True)
    (tmp_path / "link").symlink_to(cwd)
    monkeypatch.chdir(cwd)
    return cwd


@pytest.mark.parametrize("out", [".", "..", "../..", "/", "./", "x/..", "LINK"])
def test_the_current_folder_and_its_parents_are_refused_by_both(here: Path, out: str) -> None:
    if out == "LINK":
        out = str(here.parent.parent / "link")  # a link to the current folder is the current folder
    assert encloses_here(out) is not None
    with pytest.raises(typer.BadParameter):
        out_dir(Path(out))
    with pytest.raises(ScenarioError, match="losim replaces its output folder whole"):
        check_replaceable(out, "run", "--out")


@pytest.mark.parametrize("out", ["out", "out/x", "../c", "/tmp/losim-not-a-parent"])
def test_other_folders_pass_the_rule(here: Path, out: str) -> None:
    assert encloses_here(out) is None
    assert out_dir(Path(out)) == Path(out)
    assert encloses_here(os.path.join(str(here), out)) is None


def test_the_root_is_named_as_such(here: Path) -> None:
    assert encloses_here("/") == "the root folder"
    with pytest.raises(typer.BadParameter, match="is the root folder"):
        out_dir(Path("/"))


def test_every_writer_is_described_in_words() -> None:
    """A folder holding nothing but its marker was described as ``losim `` (nothing after)."""
    from sim.core.outdir import COMMANDS, Writer

    assert Writer("").describe() == "losim (a folder holding nothing but its marker)"
    assert Writer("?").describe().startswith("an older losim")
    assert Writer("sweep", "x").describe() == "losim sweep (sweep 'x')"
    assert all(Writer(c).describe() == f"losim {c}" for c in COMMANDS)
