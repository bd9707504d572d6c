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
from sim.core.atomic import atomic_dir
from sim.core.outdir import MARKER, ensure_output_dir, safe_component
from tests.paths import DATA, ROOT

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


def _with_name(cwd: Path, name: str, file: str = "n.yaml") -> Path:
    doc = yaml.safe_load((cwd / "s.yaml").read_text())
    doc["name"] = name
    (cwd / file).write_text(yaml.safe_dump(doc))  # escaped: a raw NEL would read as a line break
    return cwd / file


def _unchanged(cwd: Path) -> None:
    assert sorted(os.listdir(cwd / "out")) == ["other"]
    assert sorted(os.listdir(cwd / "out" / "other")) == [MARKER, "metrics.json"]


@pytest.mark.parametrize(
    "name",
    ["", "  ", "../../x", "/tmp/x", ".hidden", "a/b", "x" * 300, "tab\there"]
    + ["del\x7f", "nel\x85", "ls\u2028", "ps\u2029", "zw\u200b", "rlo\u202e"],  # Cc, Zl, Zp, Cf
)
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


def test_view_passes_its_file_safely_and_fails_in_one_line(cwd: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``view -- --version`` shows the file named --version (never rerun's option); without
    a display, or when the viewer fails, one line and exit 2, none of rerun's log."""
    from sim.output.recording import write_recording
    from tests.e2e.test_viewer import _tiny_trace

    write_recording(cwd / "--version", {"run": _tiny_trace()})
    args = cwd / "args.txt"
    fake = cwd / "fake-rerun"
    fake.write_text(f'#!/bin/sh\necho "$@" > {args}\necho "INFO log line" >&2\necho "Error: no X server" >&2\nexit 1\n')
    fake.chmod(0o755)
    monkeypatch.setenv("RERUN_CLI_PATH", str(fake))
    monkeypatch.delenv("RUST_LOG", raising=False)  # its log is captured, not shown
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(var, raising=False)
    _one_line_2(
        _losim("view", "--", "--version"), "view: --web: not given, and no display", "--web serves the web viewer"
    )
    assert not args.exists()
    monkeypatch.setenv("DISPLAY", ":99")
    _one_line_2(_losim("view", "--", "--version"), "view: PATH: the rerun viewer stopped with exit code 1: no X server")
    first = args.read_text().split()[0]
    assert first.startswith("/") and first.endswith(".rrd")  # a path, not the option --version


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


def _sweep_folder(cwd: Path, name: str = "swp") -> dict[str, bytes]:
    """``out/<name>`` as ``losim sweep`` leaves it (marked by the sweep, a store, a report)."""
    d = ensure_output_dir(cwd / "out" / name, name=name)
    (d / "points.jsonl").write_text('{"point_id": "abc", "status": "ok"}\n')
    (d / "best_denoiser.png").write_bytes(b"\x89PNG")
    return {n: (d / n).read_bytes() for n in os.listdir(d)}


def _gyro_csv(path: Path) -> Path:
    import numpy as np

    x = 0.05 * np.random.default_rng(3).standard_normal(3000)
    path.write_text("gx_dps\n" + "".join(f"{v:.6g}\n" for v in x))
    return path


def _sweep_file(cwd: Path, name: str) -> Path:
    f = cwd / f"{name}.yaml"
    f.write_text(f"scenario: s.yaml\nname: {name}\ngrid:\n  controller.closed_loop.natural_hz: [15, 20]\nseeds: 2\n")
    return f


def test_a_folder_another_command_wrote_is_never_replaced(cwd: Path) -> None:
    """A run of a scenario named like a sweep (both write out/<name>), a scenario named
    x-compare, --out naming another command's folder: refused, the folder kept byte for byte."""
    before = _sweep_folder(cwd)
    with atomic_dir(cwd / "out" / "x-compare", "compare") as d:
        (d / "summary.json").write_text("{}")
    csv = _gyro_csv(cwd / "g.csv")
    sweep = "holds the results of sweep 'swp'"
    cases = [
        (("run", str(_with_name(cwd, "swp")), *CHEAP), "out/swp: holds the results of sweep 'swp'"),
        (("run", "s.yaml", *CHEAP, "--out", "out/swp"), sweep),
        (("analyze", "s.yaml", "--out", "out/swp"), sweep),
        (("compare", "s.yaml", "--seeds", "2", *CHEAP, "--out", "out/swp"), sweep),
        (("fit-gyro", str(csv), "--column", "gx_dps", "--sample-hz", "100", "--out", "out/swp"), sweep),
        (("denoise", "--out", "out/swp"), sweep),
        (("sweep", str(_sweep_file(cwd, "other")), "--out", "out/swp"), "(this is sweep 'other')"),
        (
            ("run", str(_with_name(cwd, "x-compare", "xc.yaml")), *CHEAP),
            "written by losim compare; losim run replaces only",
        ),
        (("analyze", "s.yaml", "--out", "out/other"), "written by losim run; losim analyze replaces only"),
        (("sweep", str(_sweep_file(cwd, "sw3")), "--out", "out/other"), "written by losim run; losim sweep adds to"),
    ]
    for args, why in cases:
        _one_line_2(_losim(*args), why, "choose another --out, or delete that folder")
    stored = _sweep_file(cwd, "sw4")  # a store inside a run's folder would go with it
    stored.write_text(stored.read_text() + "store: out/other/points.jsonl\n")
    _one_line_2(_losim("sweep", str(stored), "--out", "sw4"), "store: ", "written by losim run")
    assert {n: (cwd / "out" / "swp" / n).read_bytes() for n in os.listdir(cwd / "out" / "swp")} == before
    assert sorted(os.listdir(cwd / "out")) == ["other", "swp", "x-compare"] and not (cwd / "sw4").exists()
    assert sorted(os.listdir(cwd / "out" / "other")) == [MARKER, "metrics.json"]


def test_a_folder_with_a_summary_but_no_marker_is_the_users(cwd: Path) -> None:
    mine = cwd / "U"
    mine.mkdir()
    (mine / "summary.json").write_text("{}")
    (mine / "notes.txt").write_text("notes")
    _one_line_2(_losim("run", "s.yaml", *CHEAP, "--out", "U"), "losim did not write")
    assert sorted(os.listdir(mine)) == ["notes.txt", "summary.json"]


def test_files_the_scenario_loads_are_never_in_the_folder(cwd: Path) -> None:
    """A profile CSV or an MJCF model inside the output folder (from the scenario, a --set,
    or a --configs configuration) would be deleted with it: refused, naming the key."""
    other = cwd / "out" / "other"
    (other / "profile.csv").write_text("t_s,roll_dps\n0,0\n1,0.1\n2,0\n")
    (other / "m.xml").write_text("<mujoco/>")
    for command in ("analyze", "compare"):
        with atomic_dir(cwd / "out" / command, command) as d:
            (d / "m.xml").write_text("<mujoco/>")
    (cwd / "cfg.yaml").write_text("ref: []\nb: [gimbal.model_file=out/compare/m.xml]\n")
    prof = ["--set", "disturbance.base_rate.profile_csv={file: out/other/profile.csv, columns: {roll: roll_dps}}"]
    key_p, key_m = "disturbance.base_rate.profile_csv.file of s.yaml", "gimbal.model_file of s.yaml"
    cases = [
        (("run", "s.yaml", *CHEAP, *prof, "--out", "out/other"), "other/profile.csv", key_p),
        (("run", "s.yaml", *CHEAP, *prof, "--set", "name=other"), "other/profile.csv", key_p),  # default folder
        (
            ("run", "s.yaml", *CHEAP, "--set", "gimbal.model_file=out/other/m.xml", "--out", "out/other"),
            "other/m.xml",
            key_m,
        ),
        (
            ("analyze", "s.yaml", "--set", "gimbal.model_file=out/analyze/m.xml", "--out", "out/analyze"),
            "analyze/m.xml",
            key_m,
        ),
        (
            ("compare", "s.yaml", "--seeds", "2", *CHEAP, "--configs", "cfg.yaml", "--out", "out/compare"),
            "compare/m.xml",
            key_m + ", configuration b",
        ),
    ]
    for args, f, key in cases:
        _one_line_2(_losim(*args), f"{f} ({key}), which replacing the folder would delete")
    assert sorted(os.listdir(other)) == sorted([MARKER, "metrics.json", "m.xml", "profile.csv"])
    for command in ("analyze", "compare"):
        assert sorted(os.listdir(cwd / "out" / command)) == [MARKER, "m.xml"]


def test_unusable_output_paths_are_refused_before_any_work(cwd: Path) -> None:
    """Loops of links, a link to nothing or to a file, a file on the path, /proc: one line,
    exit 2, for every command that writes a folder (they used to end in exit 3)."""
    (cwd / "loopA").symlink_to("loopB")
    (cwd / "loopB").symlink_to("loopA")
    (cwd / "dangling").symlink_to(cwd / "nowhere")
    (cwd / "file").write_text("")
    (cwd / "tofile").symlink_to(cwd / "file")
    csv = _gyro_csv(cwd / "g.csv")
    commands = {
        "run": ("run", "s.yaml", *CHEAP),
        "compare": ("compare", "s.yaml", "--seeds", "2", *CHEAP),
        "analyze": ("analyze", "s.yaml"),
        "sweep": ("sweep", str(_sweep_file(cwd, "sw"))),
        "fit-gyro": ("fit-gyro", str(csv), "--column", "gx_dps", "--sample-hz", "100"),
        "denoise": ("denoise",),
    }
    outs = {
        "loopA": "loopA is a loop of symbolic links",
        "loopA/x": "loopA is a loop of symbolic links",
        "dangling/x": "dangling is a symbolic link to",
        "tofile": "not a folder",
        "file/x": "file is a file, not a folder",
        "/proc/losim-x": "/proc is not a folder where files can be created",
        "x" * 300: "longer than",
    }
    for args in commands.values():
        for out, why in outs.items():
            _one_line_2(_losim(*args, "--out", out), "--out:", why)
    shutil.rmtree(cwd / "out")
    (cwd / "out").symlink_to("out")  # ln -s out out: the default folder out/<name>
    for name in ("run", "compare", "analyze"):
        _one_line_2(_losim(*commands[name]), "cannot be written", "out is a loop of symbolic links")
    assert not [n for n in os.listdir(cwd) if n.startswith(".")]  # no probe, no temporary folder left


def test_names_are_checked_in_configs_and_out(cwd: Path) -> None:
    (cwd / "cfg.yaml").write_text('ref: []\n"b\\u2028c": []\n')
    _one_line_2(_losim("compare", "s.yaml", "--seeds", "2", *CHEAP, "--configs", "cfg.yaml"), "line separator U+2028")
    _one_line_2(_losim("run", "s.yaml", *CHEAP, "--out", "a\nb"), "--out", "control character U+000A")
    _unchanged(cwd)


def _limited(cwd: Path, fsize: int, *args: str):
    """``losim ARGS`` in a child whose files may not grow past ``fsize`` bytes (RLIMIT_FSIZE):
    a write that does not fit, for real, as on a disk that fills while the command runs."""
    import resource
    import subprocess
    import sys

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("RUST_LOG", None)
    return subprocess.run(
        [sys.executable, "-m", "sim.cli", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        preexec_fn=limit,
        timeout=300,
    )


@pytest.mark.parametrize("command", ["run", "fit-gyro"])
def test_a_write_that_does_not_fit_is_one_line_and_keeps_the_old_folder(cwd: Path, command: str) -> None:
    """run: rerun's file writer fails (its RuntimeError, and its log, once on stderr);
    fit-gyro: a PNG fails: exit 2, one line naming the folder, the old folder as it was."""
    if command == "run":  # the recording (about 0.8 MB) does not fit in 256 KiB
        args = ("run", "s.yaml", "--set", "duration_s=1.6", "--out", "out/other")
        fsize = 256 * 2**10
    else:  # an older fit-gyro folder; the new plots (50 KB) do not fit in 16 KiB
        shutil.rmtree(cwd / "out" / "other")
        with atomic_dir(cwd / "out" / "other", "fit-gyro") as d:
            (d / "g_gx_dps.yaml").write_text("old preset\n")
        _gyro_csv(cwd / "g.csv")
        args = ("fit-gyro", "g.csv", "--column", "gx_dps", "--sample-hz", "100", "--out", "out/other")
        fsize = 16 * 2**10
    old = {n: (cwd / "out" / "other" / n).read_bytes() for n in os.listdir(cwd / "out" / "other")}
    r = _limited(cwd, fsize, *args)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "file-size limit" in r.stderr and "out/other" in r.stderr, r.stderr
    assert {n: (cwd / "out" / "other" / n).read_bytes() for n in os.listdir(cwd / "out" / "other")} == old
    assert sorted(os.listdir(cwd / "out")) == ["other"]  # no temporary folder, no lock file left
