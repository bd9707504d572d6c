"""Extreme values of every numeric key: refused naming the key, or run to a contract end.

For every numeric leaf of every shipped scenario (its YAML walked after loading, list items
included) and every numeric field a preset supplies (``gyro.<field>`` for each field of
:class:`models.gyro.GyroConfig`, ``motor.azimuth.<field>`` for each of
:class:`models.motor.MotorConfig`), the value is set to each of :data:`EXTREMES` and
``losim validate`` must end 0 or 2 (one ``losim:`` line naming the key), never 3: a
refusal within :data:`VALIDATE_S`, a pass within :data:`VALIDATE_OK_S`.  The cases that
validate are run (2.5 s, no recording) and must end 0,
1 (diverged, with its reason) or 2: :func:`tests.fuzz.contract.violations` judges them all.

``make test`` runs a fixed sample (:func:`sample`: every leaf with one of 1e308, 5e-324,
-1 in turn, and a fixed share of the runs); ``make fuzz`` (``LOSIM_FUZZ_EXAMPLES`` set) runs
the whole product.  The cases go through the warm forked server of the fuzz tier.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
import yaml

from models.gyro import GyroConfig
from models.motor import MotorConfig
from tests.fuzz.contract import Expect, violations
from tests.fuzz.runner import Losim
from tests.paths import ROOT

pytestmark = pytest.mark.fuzz

EXTREMES = ("1e308", "-1e308", "5e-324", "1e30", "1e-30", "0", "-1")
#: Seconds a refusal may take (the contract, docs/errors.md: one line within 5 s), a validate
#: that passes (it designs the gains and evaluates the loop's report: python-control and a
#: frequency grid, 4-5 s on a loaded 2-core machine; the bound catches a hang, not a slow
#: machine), and a short run.
_SCALE = float(os.environ.get("LOSIM_FUZZ_TIME_SCALE", "1"))
VALIDATE_S, VALIDATE_OK_S, RUN_S = 5.0 * _SCALE, 20.0 * _SCALE, 60.0
FULL = bool(int(os.environ.get("LOSIM_FUZZ_EXAMPLES", "0") or 0))
SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))
SHORT = ["--set", "duration_s=2.5", "--set", "metrics.warmup_s=0.5", "--set", "output.recording=false"]


def _numbers(doc, prefix: str = ""):
    """Dotted keys of the numeric leaves of a parsed YAML document."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _numbers(v, f"{prefix}{k}.")
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _numbers(v, f"{prefix}{i}.")
    elif isinstance(doc, (int, float)) and not isinstance(doc, bool):
        yield prefix[:-1]


def _model_numbers(model, prefix: str) -> list[str]:
    """``prefix.<field>`` (``.0`` for a tuple) of a model's numeric fields, by their defaults."""
    out = []
    for name, f in model.model_fields.items():
        d = f.default
        if isinstance(d, (int, float)) and not isinstance(d, bool):
            out.append(f"{prefix}.{name}")
        elif isinstance(d, tuple) and d and isinstance(d[0], (int, float)):
            out.append(f"{prefix}.{name}.0")
        elif d is None and "float" in str(f.annotation) and "Noise" not in str(f.annotation):
            out.append(f"{prefix}.{name}")
    return out


def leaves() -> list[tuple[str, str]]:
    """(scenario file name, dotted key) of every leaf tried."""
    out = []
    extra = _model_numbers(GyroConfig, "gyro") + _model_numbers(MotorConfig, "motor.azimuth")
    for path in SCENARIOS:
        keys = list(_numbers(yaml.safe_load(path.read_text())))
        out += [(path.name, k) for k in dict.fromkeys(keys + extra)]
    return out


def cases() -> list[tuple[str, str, str]]:
    """(scenario, key, value): the whole product under make fuzz, else every leaf with one
    extreme of 1e308, 5e-324, -1 in turn (a fixed sample)."""
    if FULL:
        return [(s, k, v) for s, k in leaves() for v in EXTREMES]
    pick = ("1e308", "5e-324", "-1")
    return [(s, k, pick[i % 3]) for i, (s, k) in enumerate(leaves())]


@pytest.fixture(scope="module")
def losim(tmp_path_factory) -> Losim:
    server = Losim(tmp_path_factory.mktemp("extreme-home"))
    yield server
    server.close()


def _case(root: Path, n: int, scenario: str) -> Path:
    d = root / "a" / f"case{n}"
    d.mkdir(parents=True)
    shutil.copy(ROOT / "scenarios" / scenario, d / "scenario.yaml")
    return d


def test_the_sample_covers_every_leaf() -> None:
    """Each shipped scenario contributes its leaves and the preset-supplied ones."""
    got = leaves()
    assert {s for s, _ in got} == {p.name for p in SCENARIOS}
    keys = {k for _, k in got}
    assert {"gyro.white_hold_s", "gyro.bandwidth_damping", "control_hz", "duration_s"} <= keys
    assert any(k.startswith("gimbal.imbalance_m") for k in keys)


def test_extreme_values_validate_or_are_refused_and_run(losim: Losim, tmp_path: Path) -> None:
    """validate: 0 or 2 naming the key, never 3 (a refusal within VALIDATE_S, a pass within
    VALIDATE_OK_S); a case that validates
    (every one under make fuzz, every 16th in make test) runs 2.5 s to 0, 1 or 2."""
    failures: list[str] = []
    validated = 0
    for n, (scenario, key, value) in enumerate(cases()):
        d = _case(tmp_path, n, scenario)
        inputs = frozenset({"scenario.yaml"})
        o = losim.run(["validate", "scenario.yaml", "--set", f"{key}={value}"], d, VALIDATE_OK_S * 2)
        broken = violations(o, Expect("validate", d, None, inputs, VALIDATE_OK_S, sandbox=tmp_path / "a"))
        if o.code == 2 and o.elapsed > VALIDATE_S:
            broken.append(f"refused after {o.elapsed:.1f} s > {VALIDATE_S:g} s")
        if o.code == 2 and not broken and "scenario.yaml: " not in o.stderr:
            broken.append("the refusal names neither the file nor a key")
        if not broken and o.code == 0:
            validated += 1
            if FULL or validated % 16 == 1:
                argv = ["run", "scenario.yaml", "--set", f"{key}={value}", *SHORT, "--out", "out"]
                o = losim.run(argv, d, RUN_S)
                e = Expect("run", d, d / "out", inputs, RUN_S, {"recording": False}, sandbox=tmp_path / "a")
                broken = violations(o, e)
        if broken:
            failures.append(f"{scenario} {key}={value}: {'; '.join(broken)}\n{o.summary()}")
            print(failures[-1], flush=True)  # seen at once with -s (the full product takes long)
        shutil.rmtree(d, ignore_errors=True)
    assert not failures, f"{len(failures)} failing cases; the first:\n" + "\n".join(failures[:5])
