"""A gyro record is read whole, at about ten times its text's size: ``fit-gyro`` and
``denoise`` refuse one whose reading would not fit in the memory available, before a byte of
it is read (``sim.tools.gyro_record.check_records_memory``); the size of gzip data is taken
from its trailer."""

from __future__ import annotations

import gzip
from pathlib import Path

import pytest

from models.base.errors import ScenarioError
from models.base.textfile import text_size_estimate
from sim.tools.gyro_record import MAX_RECORD_BYTES, RECORD_MEMORY_FACTOR, check_records_memory

TEXT = ("# fixture\nt_s,gz_dps\n" + "".join(f"{i / 100},{0.01 * (i % 7)}\n" for i in range(20_000))).encode()


@pytest.fixture
def plain(tmp_path: Path) -> Path:
    (tmp_path / "rec.csv").write_bytes(TEXT)
    return tmp_path / "rec.csv"


@pytest.fixture
def packed(tmp_path: Path) -> Path:
    (tmp_path / "rec.csv.gz").write_bytes(gzip.compress(TEXT))
    return tmp_path / "rec.csv.gz"


def test_the_text_size_of_gzip_data_is_its_trailers(plain: Path, packed: Path) -> None:
    assert text_size_estimate(plain) == len(TEXT)
    assert packed.stat().st_size < len(TEXT) == text_size_estimate(packed)


@pytest.mark.parametrize("which", ["plain", "packed"])
def test_a_record_that_does_not_fit_in_memory_is_refused(request, which: str) -> None:
    rec = request.getfixturevalue(which)
    need = RECORD_MEMORY_FACTOR * len(TEXT)
    check_records_memory([rec], available=int(need / 0.8) + 1)  # fits: nothing raised
    with pytest.raises(ScenarioError) as exc:
        check_records_memory([rec], available=int(need / 0.8) - 1)
    assert exc.value.file == str(rec) and "about 10 times that in memory" in exc.value.message
    assert "a command may plan to use 80% of it" in exc.value.message


def test_several_records_count_the_largest_read_and_the_others_kept(tmp_path: Path, plain: Path) -> None:
    small = tmp_path / "small.csv"
    small.write_bytes(TEXT[: len(TEXT) // 2])
    need = RECORD_MEMORY_FACTOR * len(TEXT) + len(TEXT) // 2
    check_records_memory([small, plain], available=int(need / 0.8) + 1)
    with pytest.raises(ScenarioError) as exc:
        check_records_memory([small, plain], available=int(need / 0.8) - 1)
    assert exc.value.file == str(plain) and "reading 2 records" in exc.value.message


def test_a_gzip_trailer_beyond_the_cap_is_refused_without_decompressing(tmp_path: Path) -> None:
    data = bytearray(gzip.compress(TEXT))
    data[-4:] = (MAX_RECORD_BYTES + 1).to_bytes(4, "little")  # what a larger text's trailer says
    rec = tmp_path / "big.csv.gz"
    rec.write_bytes(bytes(data))
    with pytest.raises(
        ScenarioError,
        match=r"more than 1 GiB once decompressed \(its gzip trailer records 1073741825 bytes\); at most 1 GiB of CSV",
    ):
        check_records_memory([rec])


def test_a_pipe_is_refused_before_it_is_opened(tmp_path: Path) -> None:
    import os

    os.mkfifo(tmp_path / "p")
    with pytest.raises(ScenarioError, match="is a FIFO"):
        check_records_memory([tmp_path / "p"])
