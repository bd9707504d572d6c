"""The strict YAML reader (models/base/yamlio.py): bounded cost, decimal numbers, true/false,
null, everything else a string, no duplicate keys, no tags, short messages."""

from __future__ import annotations

import time
import tracemalloc

import pytest

from models.base.errors import ScenarioError
from models.base.yamlio import MAX_BYTES, MAX_DEPTH, MAX_NODES, dump_value, load_yaml, read_yaml
from tests.paths import DATA

LAUGHS = DATA / "scenarios" / "billion_laughs.yaml"


def _refused(text: str, key: str | None = None) -> ScenarioError:
    with pytest.raises(ScenarioError) as exc:
        load_yaml(text, "f.yaml")
    err = exc.value
    assert err.file == "f.yaml"
    if key is not None:
        assert err.key == key, err
    assert "\n" not in err.one_line() and len(err.one_line()) < 400, err
    return err


def test_billion_laughs_is_refused_at_once_and_cheaply() -> None:
    """1 kB of nested anchors that would expand to 10^9 strings (the issue's file took 59 s
    and 1.75 GB): refused while it is parsed, before anything is expanded."""
    tracemalloc.start()
    t0 = time.monotonic()
    with pytest.raises(ScenarioError) as exc:
        read_yaml(LAUGHS)
    elapsed = time.monotonic() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert elapsed < 5.0  # generous: a hang or an expansion takes minutes
    assert peak < 50e6, peak
    line = exc.value.one_line()
    assert line.startswith(f"{LAUGHS}: l4.7: more than {MAX_NODES:,} values once its aliases are expanded"), line
    assert len(line) < 300 and "lol" not in line


def test_aliases_within_the_budget_are_independent_copies() -> None:
    data = load_yaml("a: &x {k: [1, 2]}\nb: *x\n")
    assert data == {"a": {"k": [1, 2]}, "b": {"k": [1, 2]}}
    data["b"]["k"].append(3)  # a --set on one must not change the other
    assert data["a"]["k"] == [1, 2]


def test_an_alias_inside_its_own_anchor_is_refused() -> None:
    err = _refused("a: &x [1, *x]\n", "a.1")
    assert "recursive" in err.message


def test_an_oversize_file_is_refused_before_it_is_parsed(tmp_path) -> None:
    f = tmp_path / "big.yaml"
    f.write_text("name: " + "x" * MAX_BYTES + "\n")
    with pytest.raises(ScenarioError, match=r"larger than 1,000,000 bytes: losim reads YAML of at most 1 MB$") as exc:
        read_yaml(f)
    assert exc.value.file == str(f) and exc.value.key == ""
    with pytest.raises(ScenarioError, match="larger than 1,000,000 bytes"):
        load_yaml("- " * (MAX_BYTES // 2 + 1))
    # the limit is in bytes, for text too: 400 000 characters of 3 bytes each are 1.2 MB
    with pytest.raises(ScenarioError, match=r"larger than 1,000,000 bytes \(1,200,007 bytes\)"):
        load_yaml("name: " + "\u20ac" * 400_000 + "\n")


def test_many_values_without_aliases_are_refused_too() -> None:
    err = _refused("[" + "1," * MAX_NODES + "]")
    assert f"more than {MAX_NODES:,} values" in err.message


@pytest.mark.parametrize("depth", [MAX_DEPTH + 1, 10_000, 400_000])
def test_deep_nesting_is_refused_without_recursion_error(depth: int) -> None:
    t0 = time.monotonic()
    err = _refused("a: " + "[" * depth + "]" * depth)
    assert time.monotonic() - t0 < 5.0
    assert "nested deeper than 64" in err.message or "maximum nesting depth" in err.message, err


def test_nesting_up_to_the_bound_is_read() -> None:
    value = load_yaml("[" * MAX_DEPTH + "]" * MAX_DEPTH)
    for _ in range(MAX_DEPTH - 1):
        value = value[0]
    assert value == []
    assert load_yaml("\n".join(" " * i + "- a:" for i in range(0, 2 * 20, 2)))  # block style too


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("12", 12),
        ("-3", -3),
        ("+4", 4),
        ("0", 0),
        ("1.5", 1.5),
        ("-0.25", -0.25),
        (".5", 0.5),
        ("5.", 5.0),
        ("1e-3", 1e-3),
        ("2.5E+6", 2.5e6),
        ("1e3", 1000.0),
        ("true", True),
        ("false", False),
        ("null", None),
        ("~", None),
        ("", None),
    ],
)
def test_decimal_numbers_booleans_and_null(text: str, value: object) -> None:
    got = load_yaml(f"v: {text}\n")["v"]
    assert got == value and type(got) is type(value)


YAML11 = ["1:30", "0x10", "0o17", "017", "1_000", "yes", "no", "on", "off", "y", "True", "FALSE", "Null", "NULL"]
YAML11 += [".inf", "-.inf", ".nan", ".NaN", "2024-01-01", "2001-12-14t21:59:43.10-05:00", "0b101", "+.5e", "1e"]


@pytest.mark.parametrize("text", YAML11)
def test_every_other_plain_scalar_is_a_string(text: str) -> None:
    assert load_yaml(f"v: {text}\n") == {"v": text}


@pytest.mark.parametrize("text", ["1e400", "-1e400", "1" * 400 + ".0"])
def test_a_float_beyond_the_range_is_refused(text: str) -> None:
    err = _refused(f"v: {text}\n", "v")
    assert "beyond the range of a float" in err.message


def test_an_integer_of_too_many_digits_is_refused() -> None:
    assert load_yaml("v: " + "9" * 100) == {"v": int("9" * 100)}
    err = _refused("v: " + "9" * 5000, "v")  # int() itself refuses 4300+ digits with a ValueError
    assert "more than 100 digits" in err.message


@pytest.mark.parametrize(
    ("text", "key", "where"),
    [
        ("a: 1\nb: 2\na: 3\n", "a", "lines 1 and 3"),
        ("gyro:\n  preset: x\n  latency_s: 0\n  preset: y\n", "gyro.preset", "lines 2 and 4"),
        ("{a: 1, a: 2}", "a", "columns 2 and 8"),
        ("x: 1\ny: {a: 1, b: 2, a: 3}\n", "y.a", "line 2, columns 5 and 17"),
        ("- {k: 1}\n- {k: 1, k: 2}\n", "1.k", "line 2, columns 4 and 10"),
        ('"a": 1\na: 2\n', "a", "lines 1 and 2"),  # the same key, quoted or not
        ("1: x\n1.0: y\n", "1.0", "lines 1 and 2"),  # equal numbers
    ],
)
def test_duplicate_keys_are_refused_with_both_places(text: str, key: str, where: str) -> None:
    err = _refused(text, key)
    assert err.message == f"duplicate key ({where}; YAML would keep the last)"


@pytest.mark.parametrize(
    ("text", "tag"),
    [
        ('a: !!python/object/apply:os.system ["echo hi"]\n', "!!python/object/apply:os.system"),
        ("a: !!python/name:os.system\n", "!!python/name:os.system"),
        ("a: !!binary aGk=\n", "!!binary"),
        ("a: !!timestamp 2024-01-01\n", "!!timestamp"),
        ("a: !!set {x: null}\n", "!!set"),
        ("a: !!str 12\n", "!!str"),
        ("a: !!float 1\n", "!!float"),
        ("a: !foo x\n", "!foo"),
        ("a: ! x\n", "!"),
        ("%TAG !e! tag:example.com,2000:\n---\na: !e!x 1\n", "tag:example.com,2000:x"),
    ],
)
def test_tags_are_refused(text: str, tag: str) -> None:
    err = _refused(text, "a")
    head = "YAML tag not allowed (only plain data is accepted; quote a value to make it a string)"
    assert err.message.startswith(f"{head}: {tag} (at "), err


def test_merge_keys_non_scalar_keys_and_several_documents_are_refused() -> None:
    assert "merge keys" in _refused("base: &b {x: 1}\nc:\n  <<: *b\n", "c.<<").message
    assert "must be a scalar" in _refused("? [1, 2]\n: x\n", "").message
    assert "more than one YAML document" in _refused("a: 1\n---\nb: 2\n", "").message
    assert load_yaml("'<<': 1") == {"<<": 1}  # a quoted '<<' is an ordinary key


def test_malformed_yaml_names_the_place() -> None:
    assert _refused("a: [1, 2\nb: 3\n", "").message.startswith("malformed YAML at line 2")
    assert _refused("[1", "").message.startswith("malformed YAML at the end")
    with pytest.raises(ScenarioError, match=r"^f\.yaml: duration_s: malformed YAML at column 1"):
        load_yaml("]", "f.yaml", key="duration_s")  # a --set value: its key is named


def test_a_message_quotes_only_a_short_excerpt(tmp_path) -> None:
    long_anchor = "a" * 5000
    err = _refused(f"x: *{long_anchor}\n", "x")
    assert "aaaa..." in err.message and len(err.message) < 200
    f = tmp_path / "bytes.yaml"
    f.write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(ScenarioError, match=r"not UTF-8 text \(byte 6\)"):
        read_yaml(f)


VALUES = [1e-5, "1e-5", 12, "12", True, "true", "True", None, "null", "", "0x10", "yes", "1:30", "a, b", "a: b"]
VALUES += [[1, 2.5, "db4"], {"k": [0.1, "x"]}, -0.0, 1e300, "2024-01-01", "'quoted'", "#", "- x"]


@pytest.mark.parametrize("value", VALUES, ids=repr)
def test_dump_value_reads_back_as_the_value(value: object) -> None:
    text = dump_value(value)
    assert "\n" not in text
    back = load_yaml(text)
    assert back == value and type(back) is type(value)
