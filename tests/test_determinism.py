"""Determinism: the same scenario and seed give the same numbers, bit for bit."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from sim.core.resolve import resolve
from sim.core.runner import simulate
from sim.core.scenario import load_scenario
from sim.tools.bench import _same_gains

QS = Path("scenarios/quickstart.yaml")
SHORT = ["duration_s=2.5", "output.recording=false"]


def _losim(*args: str, env_tmp: Path) -> subprocess.CompletedProcess:
    env = {"XDG_CONFIG_HOME": str(env_tmp / "cfg"), "XDG_DATA_HOME": str(env_tmp / "data"), "PATH": ""}
    exe = Path(sys.executable).with_name("losim")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, env=env, check=False)


def test_same_scenario_same_metrics_json(tmp_path: Path) -> None:
    outs = []
    for i in range(2):
        out = tmp_path / f"run{i}"
        p = _losim("run", str(QS), *sum((["--set", s] for s in SHORT), []), "--out", str(out), env_tmp=tmp_path)
        assert p.returncode == 0, p.stderr
        outs.append((out / "metrics.json").read_bytes())
    assert outs[0] == outs[1]


def test_changing_the_denoiser_keeps_the_gyro_noise() -> None:
    base = SHORT
    pinned = _same_gains(QS, base)
    res = {}
    for den in ("none", "lowpass"):
        b = resolve(load_scenario(QS, base + pinned + [f"denoiser.name={den}"]), QS)
        res[den] = simulate(b, [3])
    assert np.array_equal(res["none"].gyro_err, res["lowpass"].gyro_err)
    # ... while the loop itself did change
    assert not np.array_equal(res["none"].rec, res["lowpass"].rec)


def test_batch_equals_one_by_one() -> None:
    b = resolve(load_scenario(QS, SHORT), QS)
    both = simulate(b, [5, 6])
    for i, s in enumerate((5, 6)):
        one = simulate(b, [s])
        assert np.array_equal(both.rec[:, i], one.rec[:, 0])
        assert np.array_equal(both.gyro_err[:, i], one.gyro_err[:, 0])
