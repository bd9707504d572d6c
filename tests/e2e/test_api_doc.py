"""docs/api.md's example runs and prints sane values.

Its ``python`` code blocks are joined, in order, into one script that runs in a fresh
interpreter with the repository root as the working directory; the printed lines are
parsed and checked (designed loop, jitter per axis and seed, the prediction beside it,
the denoiser variant).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys

from tests.paths import ROOT

ROOT = ROOT
DOC = ROOT / "docs" / "api.md"


def code_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, re.S | re.M)


def test_doc_has_the_four_steps() -> None:
    text = DOC.read_text()
    for call in ("api.load(", "api.resolve(", "api.simulate(", "api.predict(", "with_denoiser(", "api.write("):
        assert call in text, call
    assert len(code_blocks(text)) >= 4
    readme = (ROOT / "README.md").read_text()
    assert "docs/api.md" in readme


def test_doc_example_runs() -> None:
    script = "\n".join(code_blocks(DOC.read_text()))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "ignore"}
    proc = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert "scenario quickstart: 3 s at 1000 Hz, denoiser none" in out

    design = re.findall(
        r"design (\w+): kp=(\S+) ki=(\S+) bandwidth_hz=(\S+) phase_margin_deg=(\S+) gain_margin_db=(\S+)", out
    )
    assert [d[0] for d in design] == ["azimuth", "elevation"]
    for _, kp, ki, bw, pm, gm in design:
        assert float(kp) > 0 and float(ki) > 0
        assert 10 < float(bw) < 200
        assert 30 < float(pm) < 90 and float(gm) > 6

    assert "seeds (7, 8), status ('ok', 'ok'), LOS error array (3000, 2, 2)" in out
    jit = re.findall(r"jitter seed=(\d+) (\w+): (\S+) urad \(predicted (\S+)\)", out)
    assert len(jit) == 4 and {(s, a) for s, a, _, _ in jit} == {
        (s, a) for s in ("7", "8") for a in ("azimuth", "elevation")
    }
    for _, _, sim, lin in jit:
        assert 20 < float(sim) < 2000 and 20 < float(lin) < 2000

    assert "prediction applies: True ()" in out
    cmp = re.findall(r"compare (\w+): simulated (\S+) urad, predicted (\S+) urad, ratio (\S+)", out)
    assert [c[0] for c in cmp] == ["azimuth", "elevation"]
    for _, _, _, ratio in cmp:
        assert 0.5 < float(ratio) < 2.0  # the linear model holds for the quickstart

    lp = re.findall(r"lowpass (\w+): kp=(\S+) jitter (\S+) (\S+) urad", out)
    assert len(lp) == 2
    kp_none = {d[0]: float(d[1]) for d in design}
    for axis, kp, j0, j1 in lp:
        assert float(kp) > 0 and float(kp) != kp_none[axis]  # redesigned with the low-pass in the loop
        assert 20 < float(j0) < 2000 and 20 < float(j1) < 2000
    assert "with_denoiser: kp kept True" in out
