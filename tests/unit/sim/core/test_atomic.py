"""Output folders: the safe default name, the rules for ``--out``, the atomic swap and the
clean-up of leftovers that never touches a live writer's temporary folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from models.base.errors import ScenarioError
from sim.core import atomic
from sim.core.atomic import TMP_TAG, atomic_dir, atomic_write_bytes, clean_leftovers
from sim.core.outdir import MARKER, check_out_dir, default_out, ensure_output_dir, safe_component


def _hidden(parent: Path) -> list[str]:
    return sorted(n for n in os.listdir(parent) if n.startswith("."))


@pytest.mark.parametrize(
    "name", ["", " ", ".", "..", "../../x", "/etc", "a/b", "a\\b", ".hidden", "-rf", "x" * 300, "é", "a\nb", "~"]
)
def test_safe_component_is_one_plain_name(name: str) -> None:
    s = safe_component(name)
    assert s and s not in (".", "..") and not s.startswith((".", "-"))
    assert len(s) <= 80 and all(c.isascii() and (c.isalnum() or c in "._-") for c in s)
    assert default_out(name).parent == Path("out") and default_out(name).name == s


def test_safe_component_keeps_plain_names_and_separates_changed_ones() -> None:
    assert safe_component("quickstart") == "quickstart"
    assert default_out("quickstart", "-compare") == Path("out/quickstart-compare")
    changed = {safe_component(n) for n in ["a b", "a_b", "a/b", "a\\b", "a:b", "x" * 300, "x" * 301]}
    assert len(changed) == 7  # no two names share a folder
    assert safe_component("a b").startswith("a_b-")


def test_check_out_dir_rules(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("x")
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    scn = tmp_path / "ours" / "s.yaml"
    scn.parent.mkdir()
    (scn.parent / MARKER).write_text("")
    scn.write_text("name: x\n")
    refused = {
        tmp_path / "file": "not a folder",
        tmp_path: "current folder",
        tmp_path.parent: "current folder",
        Path("/"): "root folder",
        Path("."): "current folder",
        foreign: "did not write",
        scn.parent: "holds the input",
        tmp_path / "file" / "sub": "is a file",
        tmp_path / ("n" * 300): "longer than",
    }
    for out, why in refused.items():
        with pytest.raises(ScenarioError, match=why) as err:
            check_out_dir(out, [scn])
        assert err.value.key == "--out" and err.value.file == str(out)
    assert (foreign / "notes.txt").read_text() == "keep me"
    assert sorted(os.listdir(tmp_path)) == ["file", "mine", "ours"]  # nothing created
    empty = tmp_path / "empty"
    empty.mkdir()
    for ok in (tmp_path / "new" / "deeper", empty, scn.parent / "sub"):
        check_out_dir(ok, [scn])
    with pytest.raises(ScenarioError, match="did not write") as err:
        check_out_dir(foreign, key="")
    assert err.value.key == ""


def test_atomic_dir_replaces_whole_and_marks(tmp_path: Path) -> None:
    out = tmp_path / "o"
    with atomic_dir(out) as d:
        (d / "a").write_text("1")
    assert sorted(os.listdir(out)) == [MARKER, "a"]
    assert (out.stat().st_mode & 0o777) == 0o777 & ~_umask()  # not mkdtemp's 0700
    with atomic_dir(out) as d:
        (d / "b").write_text("2")
    assert sorted(os.listdir(out)) == [MARKER, "b"]
    with pytest.raises(RuntimeError), atomic_dir(out) as d:
        (d / "c").write_text("3")
        raise RuntimeError("boom")
    assert sorted(os.listdir(out)) == [MARKER, "b"]
    assert os.listdir(tmp_path) == ["o"]  # no hidden entry left


def test_atomic_dir_refuses_a_foreign_folder(tmp_path: Path) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "precious").write_text("x")
    with pytest.raises(ScenarioError, match="did not write"), atomic_dir(out):
        pass
    assert os.listdir(out) == ["precious"] and os.listdir(tmp_path) == ["o"]


def test_atomic_dir_follows_a_symlink(tmp_path: Path) -> None:
    real = tmp_path / "real"
    with atomic_dir(real) as d:
        (d / "a").write_text("1")
    (tmp_path / "link").symlink_to(real)
    with atomic_dir(tmp_path / "link") as d:
        (d / "b").write_text("2")
    assert (tmp_path / "link").is_symlink() and sorted(os.listdir(real)) == [MARKER, "b"]


def test_long_target_name_gets_short_hidden_names(tmp_path: Path) -> None:
    out = tmp_path / ("n" * 250)
    with atomic_dir(out) as d:
        assert len(d.name) < 120
        (d / "a").write_text("1")
    assert sorted(os.listdir(out)) == [MARKER, "a"]


def test_clean_leftovers_spares_live_writers(tmp_path: Path) -> None:
    out = tmp_path / "o"
    prefix = atomic._prefix(out)
    fd, live = atomic._take_lock(tmp_path, prefix)  # a writer that is still running
    live.mkdir()
    dead = tmp_path / f"{prefix}1-deadbeef"  # a killed writer: folder, old folder, lock file
    dead.mkdir()
    (dead / "x").write_text("partial")
    Path(f"{dead}.old").mkdir()
    Path(f"{dead}.lock").write_text("")
    orphan = tmp_path / f"{prefix}2-cafecafe"  # a killed cleaner: no lock file any more
    orphan.mkdir()
    stray = tmp_path / f"{prefix}3-0badf00d.lock"  # a lock file whose folder is gone
    stray.write_text("")
    removed = clean_leftovers(out)
    assert sorted(p.name for p in removed) == sorted(
        [dead.name, f"{dead.name}.old", f"{dead.name}.lock", orphan.name, stray.name]
    )
    assert _hidden(tmp_path) == sorted([live.name, f"{live.name}.lock"])
    with atomic_dir(out) as d:  # the next writer cleans again: the live folder stays
        (d / "a").write_text("1")
    assert _hidden(tmp_path) == sorted([live.name, f"{live.name}.lock"])
    os.close(fd)  # the writer dies: its lock is free
    clean_leftovers(out)
    assert _hidden(tmp_path) == []
    assert os.listdir(tmp_path) == ["o"]


def test_exchange_without_renameat2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The two-rename fallback (systems without renameat2) still ends complete and clean."""
    out = tmp_path / "o"
    with atomic_dir(out) as d:
        (d / "a").write_text("1")
    monkeypatch.setattr(atomic, "_RENAMEAT2", None)
    with atomic_dir(out) as d:
        (d / "b").write_text("2")
    assert sorted(os.listdir(out)) == [MARKER, "b"] and os.listdir(tmp_path) == ["o"]


def test_atomic_write_bytes(tmp_path: Path) -> None:
    p = tmp_path / "f.png"
    atomic_write_bytes(p, b"one")
    atomic_write_bytes(p, b"two")
    leftover = tmp_path / f".f.png{TMP_TAG}1-deadbeef"  # a killed writer's
    leftover.write_bytes(b"half")
    Path(f"{leftover}.lock").write_text("")
    atomic_write_bytes(p, b"three")
    assert p.read_bytes() == b"three" and os.listdir(tmp_path) == ["f.png"]


def test_ensure_output_dir_marks_and_checks(tmp_path: Path) -> None:
    out = ensure_output_dir(tmp_path / "sweep")
    assert (out / MARKER).is_file()
    (out / "points.csv").write_text("x\n")
    ensure_output_dir(out)  # a marked folder may be added to again
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "f").write_text("")
    with pytest.raises(ScenarioError, match="did not write"):
        ensure_output_dir(tmp_path / "other")


def _umask() -> int:
    mask = os.umask(0o22)
    os.umask(mask)
    return mask


def test_a_folder_an_older_losim_wrote_is_still_replaced(tmp_path: Path) -> None:
    """Before the marker: a summary file beside nothing but files is losim's folder; a
    summary file beside a sub-folder, or other files alone, is not."""
    old = tmp_path / "old"
    old.mkdir()
    (old / "metrics.json").write_text("{}")
    (old / "recording.rrd").write_bytes(b"RRF2")
    with atomic_dir(old) as tmp:
        (tmp / "metrics.json").write_text('{"new": true}')
    assert sorted(os.listdir(old)) == [MARKER, "metrics.json"]
    for name, extra in (("sub", "folder"), ("notes", None)):
        other = tmp_path / name
        other.mkdir()
        (other / ("metrics.json" if extra else "notes.txt")).write_text("{}")
        if extra:
            (other / "data").mkdir()
        with pytest.raises(ScenarioError, match="did not write"), atomic_dir(other):
            pass
