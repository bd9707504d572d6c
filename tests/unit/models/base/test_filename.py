"""One rule for the names losim makes from a text (``models.base.filename.file_name``):
the default output folder, the temporary names beside it, a fitted gyro preset."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from models.base.filename import HASH_DIGITS, file_name
from sim.core.atomic import short_stem
from sim.core.outdir import safe_component
from sim.tools.fitgyro import preset_name

UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
HASHED = re.compile(rf".*-[0-9a-f]{{{HASH_DIGITS}}}")


def test_a_safe_short_text_is_kept() -> None:
    assert file_name("quickstart", 80, UNSAFE) == "quickstart"
    assert file_name("naïve name", 80) == "naïve name"  # no cleaning asked: kept


@pytest.mark.parametrize("text", ["a b", "a/b", "../x", ".hidden", "-rf", "", "..", "x" * 81, "é" * 50])
def test_a_changed_text_ends_with_its_hash(text: str) -> None:
    name = file_name(text, 80, UNSAFE)
    assert HASHED.fullmatch(name), name
    assert UNSAFE.search(name) is None and not name.startswith((".", "-"))
    assert len(name.encode()) <= 80


def test_different_texts_never_share_a_name() -> None:
    texts = ["a b", "a_b", "a/b", "a\\b", "a:b", "x" * 300, "x" * 301, "", ".", ".."]
    names = {file_name(t, 80, UNSAFE) for t in texts}
    assert len(names) == len(texts)
    assert file_name("a_b", 80, UNSAFE) == "a_b"  # the one left as it is


@pytest.mark.parametrize("limit", [20, 60, 255])
def test_the_limit_is_in_bytes_and_the_cut_stays_utf8(limit: int) -> None:
    for text in ("é" * 400, "日本語" * 100, "a" * 1000, "x\udcffy" * 100):
        name = file_name(text, limit)
        enc = name.encode("utf-8", "surrogatepass")
        assert len(enc) <= limit, (text[:10], name)
        assert HASHED.fullmatch(name)
    assert file_name("x\udcff", 60) == "x\udcff"  # a file name that is not UTF-8, short: as it is


def test_the_three_callers_follow_it() -> None:
    assert safe_component("quickstart") == "quickstart"
    assert safe_component("a b") == file_name("a b", 80, UNSAFE)
    long = "run-" + "x" * 300
    assert short_stem(long) == file_name(long, 60) and len(short_stem(long).encode()) <= 60
    assert short_stem("quickstart") == "quickstart"
    assert preset_name(Path("data/mpu6050_static_10min.csv.gz"), "gyro_z_dps") == "mpu6050_static_10min_gyro_z_dps"
    # a column that had to be cleaned no longer shares its preset with the clean one
    assert preset_name(Path("r.csv"), "gyro z") != preset_name(Path("r.csv"), "gyro_z") == "r_gyro_z"
    assert HASHED.fullmatch(preset_name(Path("r.csv"), "gyro.z"))  # a preset name holds no '.'
    assert len(preset_name(Path("r" * 200 + ".csv"), "c")) <= 80
