"""The design check's two levels: a lightly damped structural mode (220 Hz, 3 %, under a
25-40 Hz loop) goes through with a warning naming the mode's closed-loop damping and step
share (``--strict`` / ``controller.strict`` / ``api.resolve(strict=True)`` refuse it); what a
PI cannot do (negative gains, a spec beyond control_hz / 10, a slow real pole) stays refused."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from models.base.errors import ScenarioError
from sim import api
from sim.core.loop_checks import loop_warnings
from tests.paths import ROOT

QUICK = ROOT / "scenarios" / "quickstart.yaml"
MODE = [
    "gimbal.structural_mode={axis: azimuth, frequency_hz: 220, damping: 0.03}",
    "motor.amplifier.mode=current",
    "motor.amplifier.current_limit_a=2.0",
]


@pytest.mark.parametrize("natural_hz", [25, 40])
def test_a_lightly_damped_mode_is_warned_about_not_refused(natural_hz: int) -> None:
    r = api.resolve(QUICK, [*MODE, f"controller.closed_loop.natural_hz={natural_hz}"])
    (w,) = r.reports["azimuth"].warnings  # one per mode, not one per conjugate pole
    m = re.search(r"mode at ([\d.]+) Hz \(closed-loop damping ([\d.]+), ([\d.]+)% of the step response\)", w)
    assert m, w
    f, zeta, share = (float(x) for x in m.groups())
    assert 190 < f < 225 and 0 < zeta < 0.2 and 5 <= share < 25
    assert "natural_hz" in w and "notch" in w
    assert w in loop_warnings(r.loops, r.reports)["azimuth"]
    assert r.reports["azimuth"].as_dict()["warnings"] == [w]
    assert r.reports["elevation"].warnings == []


def test_strict_keeps_the_refusal() -> None:
    sets = [*MODE, "controller.closed_loop.natural_hz=40"]
    for kw in ({"strict": True}, {}):
        extra = [] if kw else ["controller.strict=true"]
        with pytest.raises(ScenarioError, match=r"neither 3x faster .* nor cancelled \(step share"):
            api.resolve(QUICK, [*sets, *extra], **kw)


def test_validate_strict_on_the_command_line(tmp_path) -> None:
    argv = [sys.executable, "-c", "from sim.cli import app; app()", "validate", str(QUICK)]
    for s in [*MODE, "controller.closed_loop.natural_hz=40"]:
        argv += ["--set", s]
    ok = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert ok.returncode == 0 and "WARNING: azimuth: a lightly damped closed-loop mode" in ok.stdout
    bad = subprocess.run([*argv, "--strict"], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "controller.closed_loop" in bad.stderr


@pytest.mark.parametrize(
    "sets, match",
    [
        (["controller.closed_loop.natural_hz=150"], "needs control_hz >= 1500"),
        # a slow real pole with most of the step: the spec is not what the loop does
        (["controller.closed_loop.natural_hz=40"], r"s=-[\d.]+\+0j rad/s, neither 3x faster"),
    ],
)
def test_what_a_pi_cannot_do_stays_refused(sets: list[str], match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        api.resolve(QUICK, sets)


def test_negative_gains_stay_refused() -> None:
    with pytest.raises(ScenarioError, match="needs negative PI gains"):
        api.resolve(ROOT / "scenarios" / "paper_rate_noise.yaml", ["controller.closed_loop.natural_hz=25"])
