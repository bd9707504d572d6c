"""The generated-kernel file cache (``sim.core.kernel._write_source``): a stale, truncated or
corrupt file is replaced, an unwritable directory is skipped, concurrent writers agree."""

from __future__ import annotations

import dataclasses
import threading
from pathlib import Path

import pytest

from sim.core import kernel

SRC = "# generated\nX = 1\n" + "# padding\n" * 200
ROOT = Path(__file__).resolve().parents[4]
NAME = "losim_kernel_0123456789abcdef.py"


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    d = tmp_path / "k"
    monkeypatch.setenv("LOSIM_KERNEL_DIR", str(d))
    return d


@pytest.mark.parametrize(
    "stale",
    [SRC[: len(SRC) // 2].encode(), b"\xff\xfe\x00 not text", b"", b"X = 2\n"],
    ids=["truncated", "not-utf8", "empty", "other"],
)
def test_a_stale_or_corrupt_file_is_replaced(cache: Path, stale: bytes) -> None:
    cache.mkdir()
    (cache / NAME).write_bytes(stale)
    path = kernel._write_source(SRC, NAME)
    assert path == cache / NAME
    assert path.read_text(encoding="utf-8") == SRC
    assert [p.name for p in cache.iterdir()] == [NAME]  # no temporary left behind


def test_an_up_to_date_file_is_not_rewritten(cache: Path) -> None:
    cache.mkdir()
    (cache / NAME).write_text(SRC, encoding="utf-8")
    before = (cache / NAME).stat().st_mtime_ns
    kernel._write_source(SRC, NAME)
    assert (cache / NAME).stat().st_mtime_ns == before  # numba's cache keys on the mtime


def test_an_unwritable_directory_is_skipped(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("LOSIM_KERNEL_DIR", str(blocker / "sub"))  # cannot be created, even by root
    nxt = tmp_path / "next"
    monkeypatch.setattr(kernel, "_cache_dirs", lambda: [blocker / "sub", nxt])
    path = kernel._write_source(SRC, NAME)
    assert path == nxt / NAME and path.read_text(encoding="utf-8") == SRC


def test_no_writable_directory_is_a_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setattr(kernel, "_cache_dirs", lambda: [blocker / "a", blocker / "b"])
    with pytest.raises(OSError, match="no writable directory for the generated kernel"):
        kernel._write_source(SRC, NAME)


def test_concurrent_writers_leave_the_whole_text(cache: Path) -> None:
    cache.mkdir()
    (cache / NAME).write_text("stale", encoding="utf-8")
    errors: list[BaseException] = []

    def write() -> None:
        try:
            for _ in range(20):
                assert kernel._write_source(SRC, NAME).read_text(encoding="utf-8") == SRC
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=write) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert [p.name for p in cache.iterdir()] == [NAME]


def _blocks():
    from sim.core.resolve import resolve
    from sim.core.scenario import load_scenario

    return resolve(load_scenario(ROOT / "scenarios" / "quickstart.yaml"), None).blocks


def _with_states(blk, states):
    return dataclasses.replace(blk, kernel=dataclasses.replace(blk.kernel, states=states))


def test_the_source_depends_on_the_slot_counts() -> None:
    """The same blocks with different slot counts generate different sources, hence
    different file names (the hash is of the whole source)."""
    blocks = _blocks()
    i = next(i for i, b in enumerate(blocks) if b.name == "pi")
    more = (*blocks[:i], _with_states(blocks[i], (*blocks[i].kernel.states, "extra")), *blocks[i + 1 :])
    assert kernel.generate(kernel.layout(blocks)) != kernel.generate(kernel.layout(more))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda bs: (*bs, bs[-1]), "block names must be unique"),
        (lambda bs: tuple(b for b in bs if b.name != "amplifier"), "'drive'"),
        (
            lambda bs: tuple(
                dataclasses.replace(b, inputs=(*b.inputs, "nosuch_prev")) if b.name == "pi" else b for b in bs
            ),
            "'nosuch_prev' is the previous tick of 'nosuch', which no block produces",
        ),
        (
            lambda bs: tuple(
                dataclasses.replace(b, kernel=dataclasses.replace(b.kernel, inputs=("r", "drive")))
                if b.name == "pi"
                else b
                for b in bs
            ),
            "input 'drive' is not produced before it",
        ),
        (
            lambda bs: tuple(
                dataclasses.replace(b, kernel=dataclasses.replace(b.kernel, inputs=("r", "typo")))
                if b.name == "pi"
                else b
                for b in bs
            ),
            "input 'typo' is not produced before it",
        ),
    ],
    ids=["duplicate-name", "no-drive", "prev-of-nothing", "read-ahead", "unknown"],
)
def test_layout_refuses_what_it_cannot_wire(edit, message) -> None:
    with pytest.raises(ValueError, match=message):
        kernel.layout(edit(_blocks()))
