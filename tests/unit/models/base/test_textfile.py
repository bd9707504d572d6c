"""The one text reader (``models.base.textfile.read_text``): every loaded text file gets the
same size cap, gzip, BOM and UTF-8 rules, and each refusal is one ScenarioError naming the
file and the key."""

from __future__ import annotations

import gzip
import os

import pytest

from models.base.errors import ScenarioError
from models.base.textfile import read_text, size_text

KEY = "disturbance.base_rate.profile_csv.file"


def _refused(path, match: str, max_bytes: int = 1000) -> ScenarioError:
    with pytest.raises(ScenarioError, match=match) as err:
        read_text(path, KEY, max_bytes, "profile CSV")
    assert err.value.key == KEY and err.value.file == str(path)
    return err.value


def test_plain_bom_and_gzip_text_read_the_same(tmp_path) -> None:
    text = "time_s,roll_dps\n0,1\n3,2\n"
    (tmp_path / "a.csv").write_text(text, encoding="utf-8")
    (tmp_path / "b.csv").write_bytes(b"\xef\xbb\xbf" + text.encode())
    (tmp_path / "c.csv").write_bytes(gzip.compress(text.encode()))  # by its magic bytes, not its name
    (tmp_path / "d.csv.gz").write_bytes(gzip.compress(b"\xef\xbb\xbf" + text.encode()))
    for name in ("a.csv", "b.csv", "c.csv", "d.csv.gz"):
        assert read_text(tmp_path / name, KEY, 1000, "profile CSV") == text, name


def test_what_is_not_utf8_text_is_refused_with_the_offset(tmp_path) -> None:
    (tmp_path / "latin1.csv").write_bytes("time_s,caf\u00e9\n".encode("latin-1"))
    assert "byte 0xe9 at offset 10" in _refused(tmp_path / "latin1.csv", "not UTF-8 text").message
    (tmp_path / "u16.csv").write_text("time_s\n", encoding="utf-16")
    _refused(tmp_path / "u16.csv", "UTF-16 text; save it as UTF-8")
    (tmp_path / "bin.csv").write_bytes(b"time_s\n\x00\x01")
    _refused(tmp_path / "bin.csv", r"binary data.*NUL byte at offset 7")
    (tmp_path / "bad.gz").write_bytes(b"\x1f\x8b\x08garbage")
    _refused(tmp_path / "bad.gz", "corrupt gzip data")


def test_the_cap_is_checked_before_reading_and_after_gunzip(tmp_path) -> None:
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:  # sparse: 3 GiB on paper, nothing on disk
        fh.truncate(3 * 2**30)
    e = _refused(big, r": 3 GiB; at most 1000 bytes of profile CSV text is read$")
    assert len(e.one_line()) < 300
    bomb = tmp_path / "bomb.csv"
    bomb.write_bytes(gzip.compress(b"0" * 10_000))  # small on disk, beyond the cap inflated
    assert os.path.getsize(bomb) < 1000
    _refused(bomb, "more than 1000 bytes once decompressed")


def test_a_missing_path_and_a_folder(tmp_path) -> None:
    _refused(tmp_path / "nope.csv", "no such profile CSV file")
    _refused(tmp_path, "is a folder, not a profile CSV file")


def test_what_exists_but_is_not_a_regular_file_is_named_as_what_it_is(tmp_path) -> None:
    """A device, a FIFO, a socket, a link to nothing, a loop of links: each said as what it
    is (never "no such file" for what is there), from ``stat`` alone (a FIFO with no writer
    would block an open)."""
    import socket

    from models.base.textfile import not_regular

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    sock_path = tmp_path / "sock"
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(sock_path))
    (tmp_path / "dangling").symlink_to(tmp_path / "gone")
    (tmp_path / "loop_a").symlink_to(tmp_path / "loop_b")
    (tmp_path / "loop_b").symlink_to(tmp_path / "loop_a")
    (tmp_path / "ok.csv").write_text("t\n")
    (tmp_path / "link.csv").symlink_to(tmp_path / "ok.csv")
    try:
        assert not_regular(os.devnull, "configs") == "is a character device, not a configs file"
        assert not_regular(os.devnull, "MJCF model") == "is a character device, not an MJCF model file"
        assert not_regular(fifo, "configs") == "is a FIFO (a named pipe), not a configs file"
        assert not_regular(sock_path, "configs") == "is a socket, not a configs file"
        assert not_regular(tmp_path / "dangling", "x") == "is a symbolic link to nothing, not a x file"
        assert not_regular(tmp_path / "loop_a", "x") == "is a loop of symbolic links, not a x file"
        assert not_regular(tmp_path / "nope", "x") == "no such x file"
        assert not_regular(tmp_path / ("s" * 300), "x") == "no such x file (the name is too long)"
        assert not_regular(tmp_path / "ok.csv", "x") is None and not_regular(tmp_path / "link.csv", "x") is None
        _refused(fifo, "is a FIFO")
    finally:
        sock.close()


def test_size_text() -> None:
    assert size_text(512) == "512 bytes" and size_text(3 * 2**30) == "3 GiB" and size_text(1536) == "1.5 KiB"
