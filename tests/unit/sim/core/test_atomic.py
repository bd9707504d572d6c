"""Output folders: the safe default name, the rules for ``--out``, the atomic swap and the
clean-up of leftovers that never touches a live writer's temporary folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from models.base.errors import ScenarioError
from sim.core import atomic
from sim.core.atomic import TMP_TAG, atomic_dir, atomic_write_bytes, clean_leftovers
from sim.core.outdir import (
    COMMANDS,
    MARKER,
    check_out_dir,
    default_out,
    ensure_output_dir,
    marker_text,
    read_marker,
    safe_component,
)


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
    (scn.parent / MARKER).write_text(marker_text("run"))
    scn.write_text("name: x\n")
    (tmp_path / "loopA").symlink_to("loopB")
    (tmp_path / "loopB").symlink_to("loopA")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "tofile").symlink_to(tmp_path / "file")
    refused = {
        tmp_path / "file": "not a folder",
        tmp_path / "tofile": "not a folder",
        tmp_path: "current folder",
        tmp_path.parent: "current folder",
        Path("/"): "root folder",
        Path("."): "current folder",
        foreign: "did not write",
        scn.parent: "holds the input",
        scn.parent / "sub": "is inside",
        tmp_path / "file" / "sub": "is a file",
        tmp_path / ("n" * 300): "longer than",
        tmp_path / "loopA": "loop of symbolic links",
        tmp_path / "loopA" / "x": "loop of symbolic links",
        tmp_path / "dangling" / "x": "symbolic link to .*nowhere, which does not exist",
        Path("/proc/losim-x"): "/proc is not a folder where files can be created",
    }
    for out, why in refused.items():
        with pytest.raises(ScenarioError, match=why) as err:
            check_out_dir(out, [scn], command="run")
        assert err.value.key == "--out" and err.value.file == str(out)
    assert (foreign / "notes.txt").read_text() == "keep me"
    assert sorted(os.listdir(tmp_path)) == ["dangling", "file", "loopA", "loopB", "mine", "ours", "tofile"]
    empty = tmp_path / "empty"
    empty.mkdir()
    for ok in (tmp_path / "new" / "deeper", empty):
        check_out_dir(ok, [scn], command="run")
    with pytest.raises(ScenarioError, match="did not write") as err:
        check_out_dir(foreign, key="", command="run")
    assert err.value.key == ""
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".")]  # the probes are gone


def test_a_folder_is_replaced_only_by_the_command_that_wrote_it(tmp_path: Path) -> None:
    """A run never replaces a sweep's folder (its store), nor compare a run's, ..."""
    for writer in COMMANDS:
        out = tmp_path / writer
        if writer == "sweep":
            ensure_output_dir(out, name="s1")
            (out / "points.jsonl").write_text('{"point_id": "p"}\n')
        else:
            with atomic_dir(out, writer) as d:
                (d / "a").write_text("1")
        assert read_marker(out).command == writer
        for other in COMMANDS:
            if other == writer:
                continue
            verb = "adds to" if other == "sweep" else "replaces"
            why = "sweep 's1'" if writer == "sweep" else f"written by losim {writer}; losim {other} {verb} only"
            with pytest.raises(ScenarioError, match=why):
                check_out_dir(out, command=other, name="s1" if other == "sweep" else None)
            if other != "sweep":
                with pytest.raises(ScenarioError, match=why), atomic_dir(out, other):
                    pass
        if writer != "sweep":
            check_out_dir(out, command=writer)
        assert sorted(os.listdir(out)) == sorted([MARKER, "points.jsonl" if writer == "sweep" else "a"])
    sweep = tmp_path / "sweep"
    with pytest.raises(ScenarioError, match="only that sweep adds to .this is sweep 's2'"):
        ensure_output_dir(sweep, name="s2")
    ensure_output_dir(sweep, name="s1")  # its own resume
    assert (sweep / "points.jsonl").read_text() == '{"point_id": "p"}\n'


def test_a_folder_without_the_marker_is_never_replaced(tmp_path: Path) -> None:
    """No guessing from the files: summary.json + notes.txt is the user's folder."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "summary.json").write_text("{}")
    (mine / "notes.txt").write_text("notes")
    for command in COMMANDS:
        with pytest.raises(ScenarioError, match="did not write"):
            check_out_dir(mine, command=command)
    with pytest.raises(ScenarioError, match="did not write"), atomic_dir(mine, "compare"):
        pass
    assert sorted(os.listdir(mine)) == ["notes.txt", "summary.json"]


def test_a_marker_without_its_command_line_is_read_from_the_folder(tmp_path: Path) -> None:
    """An older marker (no ``command:`` line): a store makes a sweep's folder, metrics.json a
    run's, anything else an unknown writer's; a sweep completes its marker."""
    cases = {"points.jsonl": "sweep", "metrics.json": "run", "compare.csv": "compare", "g_fit.json": "fit-gyro"}
    for name, command in cases.items():
        d = tmp_path / command
        d.mkdir()
        (d / MARKER).write_text("This folder was written by losim.\n")
        (d / name).write_text("{}")
        assert read_marker(d).command == command and read_marker(d).legacy
    with pytest.raises(ScenarioError, match="sweep"):
        check_out_dir(tmp_path / "sweep", command="run")
    ensure_output_dir(tmp_path / "sweep", name="s")
    assert read_marker(tmp_path / "sweep") == read_marker(tmp_path / "sweep").__class__("sweep", "s")
    unknown = tmp_path / "unknown"
    unknown.mkdir()
    (unknown / MARKER).write_text("")
    (unknown / "x.txt").write_text("")
    with pytest.raises(ScenarioError, match="older losim"):
        check_out_dir(unknown, command="run")
    (unknown / "x.txt").unlink()
    check_out_dir(unknown, command="denoise")  # only the marker: nothing to lose


def test_files_the_scenario_loads_are_inputs_too(tmp_path: Path) -> None:
    out = tmp_path / "o"
    with atomic_dir(out, "run") as d:
        (d / "profile.csv").write_text("t_s,roll_dps\n")
    outside = tmp_path / "m.xml"
    outside.write_text("<mujoco/>")
    (out / "link.xml").symlink_to(outside)  # deleted with the folder, though its target is not
    for f in (out / "profile.csv", out / "link.xml"):
        with pytest.raises(ScenarioError, match=f"holds {f} .gimbal.model_file of s.yaml., which replacing"):
            check_out_dir(out, [("gimbal.model_file of s.yaml", f)], command="run")
    check_out_dir(out, [("gimbal.model_file of s.yaml", outside)], command="run")


def test_a_write_that_does_not_fit_leaves_the_old_folder(tmp_path: Path) -> None:
    """A real EFBIG (RLIMIT_FSIZE, like a disk that fills meanwhile): the temporary folder is
    removed, the old folder stays, the error names the folder."""
    import errno
    import resource

    out = tmp_path / "o"
    with atomic_dir(out, "run") as d:
        (d / "metrics.json").write_text("old")
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    with pytest.raises(OSError) as err, atomic_dir(out, "run") as d:
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, hard))
        try:
            (d / "metrics.json").write_bytes(b"x" * 65536)
        finally:
            resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    assert err.value.errno == errno.EFBIG and err.value.filename == str(out)
    assert (out / "metrics.json").read_text() == "old" and os.listdir(tmp_path) == ["o"]


def test_atomic_dir_replaces_whole_and_marks(tmp_path: Path) -> None:
    out = tmp_path / "o"
    with atomic_dir(out, "run") as d:
        (d / "a").write_text("1")
    assert sorted(os.listdir(out)) == [MARKER, "a"]
    assert (out.stat().st_mode & 0o777) == 0o777 & ~_umask()  # not mkdtemp's 0700
    with atomic_dir(out, "run") as d:
        (d / "b").write_text("2")
    assert sorted(os.listdir(out)) == [MARKER, "b"]
    with pytest.raises(RuntimeError), atomic_dir(out, "run") as d:
        (d / "c").write_text("3")
        raise RuntimeError("boom")
    assert sorted(os.listdir(out)) == [MARKER, "b"]
    assert os.listdir(tmp_path) == ["o"]  # no hidden entry left


def test_atomic_dir_refuses_a_foreign_folder(tmp_path: Path) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "precious").write_text("x")
    with pytest.raises(ScenarioError, match="did not write"), atomic_dir(out, "run"):
        pass
    assert os.listdir(out) == ["precious"] and os.listdir(tmp_path) == ["o"]


def test_atomic_dir_follows_a_symlink(tmp_path: Path) -> None:
    real = tmp_path / "real"
    with atomic_dir(real, "run") as d:
        (d / "a").write_text("1")
    (tmp_path / "link").symlink_to(real)
    with atomic_dir(tmp_path / "link", "run") as d:
        (d / "b").write_text("2")
    assert (tmp_path / "link").is_symlink() and sorted(os.listdir(real)) == [MARKER, "b"]


def test_long_target_name_gets_short_hidden_names(tmp_path: Path) -> None:
    out = tmp_path / ("n" * 250)
    with atomic_dir(out, "run") as d:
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
    with atomic_dir(out, "run") as d:  # the next writer cleans again: the live folder stays
        (d / "a").write_text("1")
    assert _hidden(tmp_path) == sorted([live.name, f"{live.name}.lock"])
    os.close(fd)  # the writer dies: its lock is free
    clean_leftovers(out)
    assert _hidden(tmp_path) == []
    assert os.listdir(tmp_path) == ["o"]


def test_exchange_without_renameat2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The two-rename fallback (systems without renameat2) still ends complete and clean."""
    out = tmp_path / "o"
    with atomic_dir(out, "run") as d:
        (d / "a").write_text("1")
    monkeypatch.setattr(atomic, "_RENAMEAT2", None)
    with atomic_dir(out, "run") as d:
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
    out = ensure_output_dir(tmp_path / "sweep", name="sw")
    assert read_marker(out).command == "sweep" and read_marker(out).name == "sw"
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
