"""Fuzz: hostile inputs through the command line never break its contract.

Random mutations of the shipped scenarios (keys deleted, values replaced by other types,
extreme floats, huge integers, strings, nested garbage, YAML tags, anchors and aliases, a
small alias bomb, duplicate keys, YAML 1.1 coercion bait, broken text) go through ``losim
validate`` and short ``losim run`` s; random ``--set`` items through ``validate``; mutated
sweep files through ``losim sweep``; mutated configuration files and random ``--denoisers``
specs through ``losim compare``; random gyro CSV records through ``losim fit-gyro``.  Each
case must end as :func:`tests.fuzz.contract.violations` says: exit 0, 1 (diverged, with its
metrics) or 2 (one line, nothing written), never a traceback, never past its time bound,
no process left behind.

The cases run in forked children of a warm server (:mod:`tests.fuzz.server`: the imports
are paid once), and a few as real ``losim`` processes, which must say exactly what the
forked child said (the console-script path).

Hypothesis is derandomized (the same cases on every run) and does not shrink (a failing
case is reported with its mutations instead).  ``make test`` runs the default example
counts (about a minute on 2 quiet cores); ``make fuzz`` sets ``LOSIM_FUZZ_EXAMPLES`` (the
examples of the cheapest target; the others scale with it) and ``LOSIM_FUZZ_SEED`` (another
fixed sequence of cases: ``make fuzz FUZZ_SEED=2``).  See tests/fuzz/findings.py for
``LOSIM_FUZZ_FINDINGS`` / ``LOSIM_FUZZ_KEEP_GOING`` (collect every failure, not the first).
"""

from __future__ import annotations

import itertools
import os
import shutil
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

from tests.fuzz import csvtext
from tests.fuzz import strategies as S
from tests.fuzz import yamltext as Y
from tests.fuzz.contract import Expect, violations
from tests.fuzz.findings import KEEP_GOING, log, record
from tests.fuzz.runner import Losim, Outcome, run_process
from tests.fuzz.strict import problems, set_problems, strict_violations
from tests.paths import ROOT

pytestmark = pytest.mark.fuzz

#: Examples per target in ``make test`` (tuned to about a minute in all on 2 quiet cores).
DEFAULT = {"validate": 40, "sets": 30, "run": 5, "sweep": 3, "configs": 3, "denoisers": 4, "fit": 8, "process": 3}
_BASE = DEFAULT["validate"]
_WANT = int(os.environ.get("LOSIM_FUZZ_EXAMPLES", "0") or 0)
#: Time bound of one case, s (generous: a hang, not a slow machine); LOSIM_FUZZ_TIME_SCALE scales it.
_SCALE = float(os.environ.get("LOSIM_FUZZ_TIME_SCALE", "1"))
BOUND = {"validate": 20, "run": 40, "compare": 60, "sweep": 90, "fit-gyro": 40}
SHORT = ["--set", "duration_s=2", "--set", "metrics.warmup_s=0.5", "--set", "output.recording=false"]
MINIMAL = ROOT / "tests/data/scenarios/minimal.yaml"


def examples(target: str) -> int:
    n = DEFAULT[target]
    return max(n, round(n * _WANT / _BASE)) if _WANT and target != "process" else n


def fuzz_settings(target: str):
    """Derandomized settings (``LOSIM_FUZZ_SEED=N``: another fixed sequence of cases instead)."""
    phases = [Phase.explicit, Phase.generate] + ([Phase.shrink] if os.environ.get("LOSIM_FUZZ_SHRINK") else [])
    fixed = os.environ.get("LOSIM_FUZZ_SEED", "")
    config = settings(
        derandomize=not fixed,
        database=None,
        deadline=None,
        max_examples=examples(target),
        phases=phases,
        suppress_health_check=[
            HealthCheck.too_slow,
            HealthCheck.data_too_large,
            HealthCheck.filter_too_much,
            HealthCheck.large_base_example,
        ],
    )
    return (lambda f: seed(int(fixed))(config(f))) if fixed else config


@pytest.fixture(scope="module")
def losim(tmp_path_factory) -> Losim:
    server = Losim(tmp_path_factory.mktemp("fuzz-home"))
    yield server
    server.close()


class Cases:
    """Fresh working folders, three levels deep (a ``../../x`` stays inside the temp root)."""

    def __init__(self, root: Path) -> None:
        self.sandbox = root / "sandbox"
        self.root = self.sandbox / "a" / "b" / "c"
        self.n = itertools.count()
        self.failures: list[str] = []

    def new(self, files: dict[str, bytes]) -> Path:
        d = self.root / f"case{next(self.n)}"
        d.mkdir(parents=True)
        for name, data in files.items():
            (d / name).write_bytes(data)
        return d

    def judge(self, target: str, files: dict[str, bytes], notes: list[str], o: Outcome, e: Expect, strict=()) -> None:
        e.sandbox = self.sandbox
        broken = violations(o, e) + list(strict)
        log(target, notes, o, broken)
        if broken:
            record(target, files, notes, o, broken)
            msg = f"[{target}] {'; '.join(broken)}\n  mutations: {notes}\n{o.summary()}"
            self.failures.append(msg)
            if not KEEP_GOING:
                raise AssertionError(msg)
        shutil.rmtree(e.case_dir, ignore_errors=True)
        level = e.case_dir
        while level != self.sandbox:  # anything a case wrote outside its folder
            for p in level.parent.iterdir():
                if p != level:
                    shutil.rmtree(p, ignore_errors=True) if p.is_dir() and not p.is_symlink() else p.unlink()
            level = level.parent

    def done(self) -> None:
        assert not self.failures, f"{len(self.failures)} failing cases; the first:\n{self.failures[0]}"


@pytest.fixture
def cases(tmp_path) -> Cases:
    return Cases(tmp_path)


def _recording(data: bytes) -> bool:
    try:
        doc = yaml.safe_load(data)
        return bool(doc["output"]["recording"]) is True
    except Exception:  # noqa: BLE001 - a broken file records nothing
        return False


def test_validate_mutated_scenarios(losim: Losim, cases: Cases) -> None:
    """``losim validate`` on mutated scenarios (the parser and the schema)."""

    @fuzz_settings("validate")
    @given(case=S.scenario_file())
    def one(case):
        base, data, notes = case
        files = {"scenario.yaml": data}
        d = cases.new(files)
        o = losim.run(["validate", "scenario.yaml"], d, BOUND["validate"] * _SCALE)
        e = Expect("validate", d, None, frozenset(files), BOUND["validate"] * _SCALE)
        cases.judge("validate", files, [f"base {base}", *notes], o, e, strict_violations(o.code, data))

    one()
    cases.done()


def test_validate_set_items(losim: Losim, cases: Cases) -> None:
    """``losim validate --set KEY=VALUE ...``: keys of the scenario, of the schema and garbage."""

    @fuzz_settings("sets")
    @given(data=st.data())
    def one(data):
        path = data.draw(S.uniform(S.SCENARIOS))
        sets = [data.draw(S.set_item(str(path))) for _ in range(data.draw(S.uniform([1, 1, 1, 2, 3])))]
        files = {"scenario.yaml": path.read_bytes()}
        d = cases.new(files)
        argv = ["validate", "scenario.yaml"] + [x for s in sets for x in ("--set", s)]
        o = losim.run(argv, d, BOUND["validate"] * _SCALE)
        e = Expect("validate", d, None, frozenset(files), BOUND["validate"] * _SCALE)
        cases.judge("sets", files, [f"base {path.name}", *sets], o, e, strict_violations(o.code, None, sets))

    one()
    cases.done()


CLI_GARBAGE = [
    *[[]] * 32, ["--seeds", "0"], ["--seeds", "-5"], ["--seeds", "abc"], ["--seeds", "99999999999999999999"],
    ["--bogus"], ["--set"], ["--set", "="], ["--out"],
]  # fmt: skip


def test_short_runs_of_mutated_scenarios(losim: Losim, cases: Cases) -> None:
    """``losim run`` (2 s, extremes only) on mutated scenarios, with a --set or a bad option now and then."""

    @fuzz_settings("run")
    @given(case=S.scenario_file(short=True), data=st.data())
    def one(case, data):
        base, text, notes = case
        sets = data.draw(st.lists(S.set_item(str(MINIMAL), short=True), max_size=1))
        extra = data.draw(S.uniform(CLI_GARBAGE))
        files = {"scenario.yaml": text}
        d = cases.new(files)
        argv = ["run", "scenario.yaml", "--out", "out", *[x for s in sets for x in ("--set", s)], *extra]
        o = losim.run(argv, d, BOUND["run"] * _SCALE)
        e = Expect("run", d, d / "out", frozenset(files), BOUND["run"] * _SCALE, {"recording": _recording(text)})
        cases.judge("run", files, [f"base {base}", *notes, *sets, *extra], o, e, strict_violations(o.code, text, sets))

    one()
    cases.done()


SWEEP = {
    "scenario": "scenario.yaml",
    "name": "fz",
    "set": ["duration_s=2", "metrics.warmup_s=0.5", "output.recording=false", "disturbance={}"],
    "grid": {"controller.closed_loop.natural_hz": [20]},
    "denoisers": ["none"],
    "seeds": 1,
}


def test_mutated_sweep_files(losim: Losim, cases: Cases) -> None:
    """``losim sweep`` on mutated copies of a one-point sweep (``set`` and grid items as --set items)."""
    tree = Y.from_python(SWEEP)

    @fuzz_settings("sweep")
    @given(case=S.yaml_text(tree, short=True, extra=S.set_item(str(MINIMAL), short=True)))
    def one(case):
        text, notes = case
        files = {"sweep.yaml": text, "scenario.yaml": MINIMAL.read_bytes()}
        d = cases.new(files)
        o = losim.run(["sweep", "sweep.yaml", "--out", "out", "--workers", "1"], d, BOUND["sweep"] * _SCALE)
        store = _sweep_store(text, d)
        e = Expect(
            "sweep",
            d,
            d / "out",
            frozenset(files),
            BOUND["sweep"] * _SCALE,
            {"store": store, "allowed": [store] if store else []},
        )
        cases.judge("sweep", files, notes, o, e, _file_of_sets_violations(o.code, text))

    one()
    cases.done()


def _file_of_sets_violations(code: int, text: bytes) -> list[str]:
    """Strict-loader rules of a sweep or configs file: no duplicate key, and every KEY=VALUE
    string in it (a sweep's ``set``, a configuration's list) read as a --set is."""
    if code != 0:
        return []
    found = [p for p in problems(text) if p.startswith("duplicate key")]
    try:
        doc = yaml.safe_load(text)
    except Exception:  # noqa: BLE001
        doc = None
    items = []
    if isinstance(doc, dict):
        for v in doc.values():
            if isinstance(v, list):
                items += [x for x in v if isinstance(x, str)]
    for item in items:
        found += set_problems(item)
    return [f"accepted: {p}" for p in found]


def _sweep_store(text: bytes, d: Path) -> Path | None:
    try:
        store = yaml.safe_load(text).get("store")
        return (d / store).resolve() if isinstance(store, str) and store else None
    except Exception:  # noqa: BLE001
        return None


CONFIGS = {"reference": [], "lowpass": ["denoiser.name=lowpass"]}


def test_mutated_configs_files(losim: Losim, cases: Cases) -> None:
    """``losim compare --configs FILE`` on mutated configuration files."""
    tree = Y.from_python(CONFIGS)

    @fuzz_settings("configs")
    @given(case=S.yaml_text(tree, short=True, extra=S.set_item(str(MINIMAL), short=True)))
    def one(case):
        text, notes = case
        files = {"configs.yaml": text, "scenario.yaml": MINIMAL.read_bytes()}
        d = cases.new(files)
        argv = ["compare", "scenario.yaml", "--configs", "configs.yaml", "--seeds", "2", "--out", "out", *SHORT]
        o = losim.run(argv, d, BOUND["compare"] * _SCALE)
        e = Expect("compare", d, d / "out", frozenset(files), BOUND["compare"] * _SCALE)
        cases.judge("configs", files, notes, o, e, _file_of_sets_violations(o.code, text))

    one()
    cases.done()


def test_denoiser_specs(losim: Losim, cases: Cases) -> None:
    """``losim compare --denoisers SPEC`` with random specs."""

    @fuzz_settings("denoisers")
    @given(spec=S.denoiser_spec())
    def one(spec):
        files = {"scenario.yaml": MINIMAL.read_bytes()}
        d = cases.new(files)
        argv = ["compare", "scenario.yaml", "--denoisers", spec, "--seeds", "2", "--out", "out", *SHORT]
        o = losim.run(argv, d, BOUND["compare"] * _SCALE)
        cases.judge(
            "denoisers", files, [spec], o, Expect("compare", d, d / "out", frozenset(files), BOUND["compare"] * _SCALE)
        )

    one()
    cases.done()


def test_fit_gyro_records(losim: Losim, cases: Cases) -> None:
    """``losim fit-gyro`` on random gyro CSV records and options."""

    @fuzz_settings("fit")
    @given(rec=csvtext.gyro_csv())
    def one(rec):
        name, data, opts, notes = rec
        files = {name: data}
        d = cases.new(files)
        o = losim.run(["fit-gyro", name, *opts, "--out", "out"], d, BOUND["fit-gyro"] * _SCALE)
        cases.judge(
            "fit-gyro",
            files,
            [*notes, " ".join(opts)],
            o,
            Expect("fit-gyro", d, d / "out", frozenset(files), BOUND["fit-gyro"] * _SCALE),
        )

    one()
    cases.done()


def test_console_script_says_what_the_fork_says(losim: Losim, cases: Cases, tmp_path: Path) -> None:
    """A few cases through the real ``losim`` script: the contract holds there too, and the
    forked child gave the same exit code and stderr (so the in-process cases can be trusted)."""

    @fuzz_settings("process")
    @given(case=S.scenario_file(), sets=st.lists(S.set_item(str(MINIMAL)), max_size=2))
    def one(case, sets):
        base, data, notes = case
        files = {"scenario.yaml": data}
        argv = ["validate", "scenario.yaml"] + [x for s in sets for x in ("--set", s)]
        notes = [f"base {base}", *notes, *sets]
        strict = strict_violations
        d = cases.new(files)
        forked = losim.run(argv, d, 60 * _SCALE)
        cases.judge(
            "validate",
            files,
            notes,
            forked,
            Expect("validate", d, None, frozenset(files), 60 * _SCALE),
            strict(forked.code, data, sets),
        )
        d = cases.new(files)
        real = run_process(argv, d, tmp_path / "home", 60 * _SCALE)
        cases.judge(
            "process",
            files,
            notes,
            real,
            Expect("validate", d, None, frozenset(files), 60 * _SCALE),
            strict(real.code, data, sets),
        )
        assert (forked.code, forked.stderr) == (real.code, real.stderr), (
            f"{real.summary()}\nforked:\n{forked.summary()}"
        )

    one()
    cases.done()
