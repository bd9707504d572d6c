"""Hypothesis strategies of the fuzz tests: hostile YAML text, ``--set`` items, denoiser
specs and gyro CSV records, all built from the shipped inputs.

Every strategy draws a :class:`Case` part: the bytes of the input file (or the argv items)
plus ``notes``, a short account of each mutation (for the failure report).  The values are
what an adversary tries: extreme floats, huge integers, the wrong type, strings that are
empty, long, unicode or path-like, nested garbage, YAML tags, anchors and aliases (a small
bomb among them), duplicate keys and YAML 1.1 coercion bait.  With ``short=True`` (the
strategies of ``losim run``) numbers are only extremes, so that a mutation cannot turn a
short run into a long but legitimate one.

Safety: the cases run as root.  No string here is an absolute path that could be written
to (only ``/``, ``/dev/null`` and ``/dev/zero``), and relative ones climb at most two
folders: the harness runs each case deeper than that inside its temporary folder.
"""

from __future__ import annotations

import math
import re
from functools import cache

import yaml
from hypothesis import strategies as st

from tests.fuzz import yamltext as Y
from tests.paths import ROOT

SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml")) + [ROOT / "tests/data/scenarios/minimal.yaml"]
AXIS_NAMES = ("azimuth", "elevation", "yaw", "pitch", "roll", "x", "z")

EXTREME = [
    1e308, -1e308, 1e-308, 5e-324, -1e-308, 1.7976931348623157e308,
    math.nan, math.inf, -math.inf, 0.0, -0.0, 0, -1, 1, 2,
    2**31, 2**53 + 1, 2**63, 2**64 + 1, -(2**63) - 1, 10**30, 10**400, -(10**400),
]  # fmt: skip
#: Extremes that a positive number key accepts (they get past the schema, into the design and the run).
POSITIVE_EXTREME = [1e308, 1.7976931348623157e308, 1e300, 1e-300, 1e-308, 5e-324, 2**53 + 1, 2**63, 10**30]
STRINGS = [
    "", " ", "x" * 300, "x" * 20_000, "ü∂ĳ漢字🚀", "\u202e\u200b", "../../x", "..", ".", "a/b",
    "/", "/dev/null", "/dev/zero", "~", "%s%n%x", "${HOME}", "\t", "a\nb", "none", "null",
    "lowpass", "azimuth", "yaw", "ieee", "voltage", "true", "0x10", "1e5", "-", "'", "\\",
]  # fmt: skip
TAGS = [
    '!!python/object/apply:builtins.print ["FUZZ-PWNED"]',
    "!!python/object/apply:os.getcwd []",
    "!!python/object:collections.OrderedDict {}",
    "!!python/name:os.system",
    "!!python/tuple [1, 2]",
    "!!binary aGVsbG8=",
    "!foo bar",
    "!foo {a: 1}",
    "!<tag:example.com,2000:x> 1",
    '!!float "1e3"',
    '!!int "0x10"',
    "!!str 5",
    '!!bool "yes"',
    '!!null ""',
    "!!timestamp 2001-12-14",
    "!!set {a, b}",
    "!!omap [{a: 1}, {b: 2}]",
    "!!pairs [{a: 1}]",
    "!!map {a: 1}",
    "!!seq [1]",
    "!!float .nan",
]
COERCION = [
    "yes", "no", "on", "off", "y", "n", "Yes", "NO", "True", "TRUE", "~", "Null", "NULL",
    "0x10", "0o17", "017", "0b101", "1:30", "1:30:00", "-1:30", "190:20:30", "1_000", "+12",
    "1e3", "1E3", "6.8523015e+5", "685.230_15e+03", "+.inf", ".inf", "-.inf", ".nan", ".NaN",
    ".5", "1.", "2001-12-14", "2001-12-14t21:59:43.10-05:00", "-0", "=", "0xFFFFFFFFFFFFFFFFFFFF",
    "1e400", "-1e400", "1" + "0" * 400, "*undefined_alias",
]  # fmt: skip
BOMBS = [(3, 3), (5, 5), (6, 6), (4, 10), (7, 5), (8, 5)]  # (levels, fanout): at most 390625 leaves
#: Fragments that are not valid YAML on their own (for --set values and spec values).
BROKEN = ["[", "]", "{", "{a: ", "'", '"', "[1,2", "- a", "a: b: c", "&a", "*", "!", "|", ">", "%YAML 1.1",
          "---", "...", "#", "? a", "@x", "`x`", "\x07", "\udcff"]  # fmt: skip


def uniform(seq) -> st.SearchStrategy:
    """An element of ``seq``, about uniformly (``sampled_from`` leans on the first ones)."""
    seq = list(seq)
    return st.integers(0, 2**32 - 1).map(lambda i: seq[i % len(seq)])


_safe_text = st.text(alphabet=st.characters(blacklist_characters="/\\\x00", blacklist_categories=("Cs",)), max_size=12)


def scalars(short: bool = False) -> st.SearchStrategy:
    """Scalar values: extremes, booleans, null, strings (and moderate numbers unless short)."""
    base = uniform(EXTREME) | uniform([True, False, None]) | uniform(STRINGS) | _safe_text
    if not short:
        base = base | st.integers(-5, 5000) | st.floats(-1e4, 1e4, allow_nan=False)
    return base


#: Bait that lax loaders read as 90 .. 5400: in a run, a long run rather than a short one.
_LONG_BAIT = ("1:30", "1:30:00", "1_000", "1e3", "1E3")


def raw_fragments(short: bool = False) -> st.SearchStrategy:
    frags = [f for f in TAGS + COERCION if not (short and f in _LONG_BAIT)]
    return uniform(frags).map(Y.Raw) | uniform(BOMBS).map(lambda lf: Y.bomb(*lf))


def values(short: bool = False) -> st.SearchStrategy:
    """Any value a mutation may write: a scalar, a YAML fragment, or nested garbage."""
    sc = scalars(short)
    nested = st.recursive(
        sc, lambda c: st.lists(c, max_size=4) | st.dictionaries(_safe_text, c, max_size=3), max_leaves=8
    )
    return st.one_of(sc, raw_fragments(short), nested)


@cache
def schema_keys() -> list[str]:
    """The dotted keys of docs/scenario-reference.md (``<i>`` -> 0, ``<axis>`` -> azimuth)."""
    text = (ROOT / "docs/scenario-reference.md").read_text()
    keys = sorted(set(re.findall(r"^\| `([a-z_<>.0-9]+)`", text, flags=re.M)))
    return [k.replace("<i>", "0").replace("<axis>", "azimuth") for k in keys]


@cache
def base_tree(path: str) -> Y.YMap:
    return Y.from_python(yaml.safe_load(open(path, encoding="utf-8")))


def short_run_tree(path: str, recording: bool = False) -> Y.YMap:
    """The scenario made short: 2 s, warm-up 0.5 s, window 1 s, no recording, 0.5 s calibration."""
    doc = Y.clone(base_tree(path))
    Y.insert(doc, ["duration_s"], 2.0)
    Y.insert(doc, ["metrics", "warmup_s"], 0.5)
    Y.insert(doc, ["metrics", "window_s"], 1.0)
    Y.insert(doc, ["output", "recording"], recording)
    if "startup_calibration_s" in Y.emit(doc):
        Y.insert(doc, ["gyro", "startup_calibration_s"], 0.5)
    return doc


_TEXT_OPS = ("truncate", "tab", "drop-line", "dup-line", "bom", "bad-utf8", "nul", "crlf", "multi-doc",
             "directive", "huge-comment", "not-a-mapping", "empty")  # fmt: skip


def _text_mutation(draw, text: str, notes: list[str]) -> bytes:
    op = draw(uniform(_TEXT_OPS))
    lines = text.splitlines(keepends=True)
    i = draw(st.integers(0, max(len(lines) - 1, 0)))
    notes.append(f"text: {op} (line {i + 1})")
    if op == "truncate":
        return text[: draw(st.integers(0, len(text)))].encode()
    if op == "tab":
        lines[i] = "\t" + lines[i]
    elif op == "drop-line":
        del lines[i]
    elif op == "dup-line":
        lines.insert(i, lines[i])
    elif op == "bom":
        return b"\xef\xbb\xbf" + text.encode()
    elif op == "bad-utf8":
        return text.encode().replace(b"\n", b"\n\xff\xfe\x80", 1)
    elif op == "nul":
        lines[i] = lines[i].rstrip("\n") + "\x00\n"
    elif op == "crlf":
        return text.replace("\n", "\r\n").encode()
    elif op == "multi-doc":
        return (text + "---\nname: second\n").encode()
    elif op == "directive":
        head = draw(uniform(["%YAML 1.1", "%YAML 1.2", "%YAML 2.0", "%TAG ! tag:x,2000:"]))
        return (head + "\n---\n" + text).encode()
    elif op == "huge-comment":
        return (text + "# " + "x" * 3_000_000 + "\n").encode()
    elif op == "not-a-mapping":
        return draw(uniform(["- a\n- b\n", "just a string\n", "42\n", "null\n", "[1, 2\n"])).encode()
    elif op == "empty":
        return draw(uniform([b"", b"\n", b"# only a comment\n", b"---\n", b"..."]))
    return "".join(lines).encode()


NUMBER_BAIT = ["0x10", "0o17", "017", "0b101", "1:30", "1_000", "1e3", "+12", ".5", "1.", "1e400", "-1e400",
               "'2'", '"2.5"', "!!str 5", '"1e308"', "'nan'", "' 2 '", "2 m", "1,5"]  # fmt: skip
BOOL_BAIT = ["yes", "no", "on", "off", "y", "n", "True", "FALSE", "'true'", '"false"', "1", "0", "2", "!!str true",
             "null", "~", "'yes'", "1.0"]  # fmt: skip


@st.composite
def perturbation(draw, current, short: bool):
    """A value of the same kind as ``current`` (a number for a number...), pushed to its limits."""
    if isinstance(current, bool):
        return Y.Raw(draw(uniform(BOOL_BAIT)))
    if isinstance(current, (int, float)):
        nums = uniform(EXTREME) | uniform(POSITIVE_EXTREME)
        if not short:
            nums = nums | st.integers(-5, 5000) | st.floats(-1e4, 1e4)
        bait = [b for b in NUMBER_BAIT if b not in _LONG_BAIT] if short else NUMBER_BAIT
        return draw(nums | uniform(bait).map(Y.Raw) | st.just(-current if current else 1e-9))
    if isinstance(current, str):
        return draw(uniform(STRINGS) | _safe_text)
    if isinstance(current, list):
        how = draw(uniform(["empty", "append", "long", "shorten", "nest"]))
        if how == "empty":
            return []
        if how == "append":
            return [*current, draw(values(short))]
        if how == "long":
            return [current[0] if current else 0] * draw(uniform([4, 100, 10_000]))
        if how == "shorten":
            return current[:-1]
        return [current]
    return draw(values(short))


#: Edits and their weights: every kind (the parser and the schema), or mostly values of the
#: right type pushed to extremes (what gets past the schema into the design and the run).
OPS_ANY = ["perturb"] * 4 + ["replace", "replace", "delete", "add-key", "add-key", "duplicate", "alias", "raw"]
OPS_DEEP = ["perturb"] * 6 + ["add-key"] * 3 + ["replace", "delete", "duplicate", "alias"]


def mutate_tree(draw, doc: Y.YMap, short: bool, notes: list[str], extra=None, ops=None) -> Y.YMap:
    """Apply 1..4 random edits to ``doc`` (in place; mostly one) and note them."""
    from tests.fuzz.strict import kind_of

    vals = values(short) if extra is None else st.one_of(values(short), extra)
    ops = ops or OPS_ANY
    for _ in range(1 if draw(st.integers(0, 9)) < 6 else draw(uniform([2, 3, 4]))):
        ps = Y.paths(doc)
        op = draw(uniform(ops if ps else ["add-key"]))
        if op == "add-key":
            keys = draw(uniform(schema_keys()) | _safe_text.filter(bool)).split(".")
            kind = kind_of(".".join(keys))
            typed = {"num": 1.0, "bool": True}.get(kind) if kind and draw(st.integers(0, 3)) else None
            v = draw(vals if typed is None else perturbation(typed, short))
            Y.insert(doc, keys, v)
            notes.append(f"set {'.'.join(keys)} = {Y.flow(v)[:120]}")
            continue
        if op == "perturb":  # a value, not a section: what gets past the schema
            ps = [q for q in ps if not isinstance(Y.get(doc, q), (Y.YMap, Y.Anchored))] or ps
        p = draw(uniform(ps))
        where = Y.dotted(doc, p)
        if op == "delete":
            Y.delete(doc, p)
            notes.append(f"delete {where}")
        elif op in ("replace", "raw", "perturb"):
            cur = Y.get(doc, p)
            v = draw(raw_fragments(short) if op == "raw" else perturbation(cur, short) if op == "perturb" else vals)
            Y.replace(doc, p, v)
            notes.append(f"{where} = {Y.flow(v)[:120]}")
        elif op == "duplicate":
            v = draw(vals)
            Y.duplicate_key(doc, p, v)
            notes.append(f"{where} written twice, the second = {Y.flow(v)[:120]}")
        elif op == "alias":
            q = draw(uniform(ps))
            a, b = sorted((p, q))
            merge = draw(st.booleans())
            Y.anchor_alias(doc, a, b, f"a{len(notes)}", merge=merge)
            notes.append(f"{Y.dotted(doc, a)} anchored, {'merged into' if merge else 'aliased at'} {Y.dotted(doc, b)}")
    return doc


@st.composite
def yaml_text(draw, tree: Y.YMap, short: bool = False, extra=None, text_p: float = 0.15, ops=None):
    """``(bytes of a mutated copy of tree, notes of what was done)``."""
    notes: list[str] = []
    doc = mutate_tree(draw, Y.clone(tree), short, notes, extra, ops)
    text = Y.emit(doc)
    if draw(st.integers(0, 99)) >= 100 - round(100 * text_p):  # the simplest draw (0): no text edit
        return _text_mutation(draw, text, notes), notes
    return text.encode(), notes


@st.composite
def scenario_file(draw, short: bool = False) -> tuple[str, bytes, list[str]]:
    """``(base scenario name, mutated YAML bytes, notes)``."""
    path = draw(uniform(SCENARIOS))
    tree = short_run_tree(str(path), recording=draw(st.integers(0, 5)) == 0) if short else base_tree(str(path))
    ops = OPS_DEEP if short or draw(st.booleans()) else OPS_ANY
    data, notes = draw(yaml_text(tree, short, text_p=0.05 if short else 0.15, ops=ops))
    return path.name, data, notes


# --- --set items ---------------------------------------------------------------------------------


def _tree_keys(path: str) -> list[str]:
    doc = base_tree(path)
    return [Y.dotted(doc, p) for p in Y.paths(doc)]


GARBAGE_KEYS = [
    "", ".", "..", "a..b", "gyro.", ".gyro", "gyro.0", "disturbance.base_rate.sines.99.axis",
    "disturbance.base_rate.sines.-1.axis", "disturbance.base_rate.sines.99999999999999999999",
    "__class__", "gyro.__dict__", "metrics.warmup_s.x", "ü", "name.0", " duration_s", "duration_s ",
]  # fmt: skip


def set_value(short: bool = False) -> st.SearchStrategy:
    """The VALUE of a --set: YAML text of every kind, or broken YAML."""
    return st.one_of(
        uniform([f for f in TAGS + COERCION + BROKEN if not (short and f in _LONG_BAIT)]),
        values(short).map(Y.flow),
        _safe_text,
    )


@st.composite
def set_item(draw, scenario: str, short: bool = False) -> str:
    """One ``KEY=VALUE``: half of them a key of the scenario with a value of its type pushed
    to an extreme, the others any key (of the schema, or garbage) with any value, sometimes
    without ``=`` or with two."""
    if draw(st.booleans()):
        doc = base_tree(scenario)
        p = draw(uniform(Y.paths(doc)))
        return f"{Y.dotted(doc, p)}={Y.flow(draw(perturbation(Y.get(doc, p), short)))}"
    key = draw(uniform(_tree_keys(scenario)) | uniform(schema_keys()) | uniform(GARBAGE_KEYS))
    shape = draw(uniform(["kv"] * 8 + ["no-eq", "two-eq", "only-eq"]))
    if shape == "no-eq":
        return key
    if shape == "only-eq":
        return "="
    v = draw(set_value(short))
    return f"{key}={v}={v}" if shape == "two-eq" else f"{key}={v}"


# --- denoiser specs --------------------------------------------------------------------------------

DENOISER_PARAMS = {
    "none": [],
    "lowpass": ["cutoff_hz", "order"],
    "notch": ["frequency_hz", "width_hz"],
    "kalman-ar2": ["coefficients", "process_std_dps", "measurement_std_dps", "steady_state", "from_gyro"],
    "kalman-colored": ["from_plant", "noise_model", "gm_tau_s", "white_std_dps", "gyro_lp"],
    "wavelet-causal": ["wavelet", "levels", "threshold_k", "thresholds_dps", "mode"],
    "wavelet": ["wavelet", "level", "threshold"],
}
SPEC_GARBAGE = [",,,", ",", ":", "::", "=", "none:", "none:=", "none:a", "none:=1", ":cutoff_hz=1", "lowpass:cutoff_hz",
                "lowpass:cutoff_hz=80:cutoff_hz=90", "no-such-denoiser", " ", "none, none", "NONE", "lowpass;x",
                "wavelet-causal:thresholds_dps=[0.1,0.05]", "lowpass:cutoff_hz=[1,", "none,]", "ü"]  # fmt: skip


@st.composite
def denoiser_spec(draw) -> str:
    """A ``--denoisers`` value: 1..3 specs (registered names, parameters of every kind) or garbage."""
    items = []
    for _ in range(draw(st.integers(1, 3))):
        if draw(st.integers(0, 4)) == 0:
            items.append(draw(uniform(SPEC_GARBAGE)))
            continue
        name = draw(uniform(sorted(DENOISER_PARAMS)))
        parts = [name]
        for _ in range(draw(st.integers(0, 2))):
            known = DENOISER_PARAMS[name]
            if known and draw(st.booleans()):  # a parameter it has, a number pushed to an extreme
                parts.append(f"{draw(uniform(known))}={Y.flow(draw(perturbation(1.0, short=True)))}")
                continue
            key = draw(uniform(known or ["x"]) | _safe_text)
            parts.append(f"{key}={draw(set_value(short=True))}")
        items.append(":".join(parts))
    return draw(uniform([",", ", ", ",,", ";"])).join(items)
