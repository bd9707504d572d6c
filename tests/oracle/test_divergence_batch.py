"""A run that ends early in a batch leaves the other runs exactly as if they ran alone."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

import sim.core.batch_loop as batch_loop
import sim.core.runner as runner
from models.base_motion import BaseMotionStream
from models.gyro_stream import GyroErrorStream
from sim.core.cbatch import STEP, CBatch
from sim.core.resolve import resolve
from sim.core.runner import simulate
from sim.core.scenario import load_scenario

QS = "scenarios/quickstart.yaml"


@pytest.fixture(scope="module")
def built():
    return resolve(load_scenario(QS, ["duration_s=2.5", "output.recording=false"]), QS)


class _Poisoned(GyroErrorStream):
    """The gyro error of run 0 of a batch of several is NaN at tick 300 (elevation)."""

    def next(self, c):
        k0 = self.k
        e = super().next(c)
        if self.n_runs > 1 and k0 <= 300 < k0 + c:
            e[300 - k0, 0, 1] = np.nan
        return e


def test_non_finite_gyro_in_one_run(built, monkeypatch) -> None:
    monkeypatch.setattr(runner, "GyroErrorStream", _Poisoned)
    both = simulate(built, [5, 6])
    alone = simulate(built, [6])
    assert both.status[0] == 300 and "non-finite" in both.reasons[0]
    assert both.status[1] == -1
    assert np.array_equal(both.rec[:, 1], alone.rec[:, 0])


class _FailingBatch(CBatch):
    """A real batch whose simulation 0 raises in MuJoCo at its ``fail_at``-th step call (as
    MuJoCo does: the failed simulation keeps its state, the others complete).  The compiled
    loop calls ``step_fn`` through its C pointer: here a ctypes callback around the real
    ``mjb_step``."""

    fail_at = 300

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self._calls = 0

        def step(ptr, ids, nid, nstep, stage):
            self._calls += 1
            sel = np.arange(self.nsim, dtype=np.int32)
            if ids:
                sel = np.ctypeslib.as_array(ctypes.cast(ids, ctypes.POINTER(ctypes.c_int)), shape=(nid,)).copy()
            if self._calls == self.fail_at and 0 in sel:
                rest = np.ascontiguousarray(sel[sel != 0])
                STEP(ptr, rest.ctypes.data, len(rest), nstep, stage)
                self.status[0] = 1
                return 1
            return STEP(ptr, ids, nid, nstep, stage)

        self.step_fn = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, *[ctypes.c_int] * 3)(step)

    def error(self, i):
        return "injected instability"


def test_mujoco_failure_in_one_run(built, monkeypatch) -> None:
    alone = simulate(built, [6])
    monkeypatch.setattr(batch_loop, "CBatch", _FailingBatch)
    both = simulate(built, [5, 6])
    assert both.status[0] == _FailingBatch.fail_at - 1
    assert both.reasons[0].startswith("MuJoCo: injected")
    assert both.status[1] == -1
    # the surviving run was controlled and recorded on every tick, as alone
    assert np.array_equal(both.rec[:, 1], alone.rec[:, 0])


@pytest.mark.parametrize(
    ("rate", "warning", "lo", "hi"),
    [(1e300, "mjWARN_BADCTRL", 400, 400), (1e9, "mjWARN_BADQACC", 384, 400)],
    ids=["bad-ctrl", "bad-qacc-reset"],
)
def test_mujoco_instability_ends_the_run_diverged(built, monkeypatch, tmp_path, capfd, rate, warning, lo, hi) -> None:
    """A base rate of ``rate`` from tick 400 in run 0 only: MuJoCo does not raise, it warns
    and zeroes the controls (1e300: beyond mjMAXVAL) or resets that simulation to its
    initial state (1e9: a huge acceleration) and goes on.  The run must end diverged, at
    the tick (bad control) or within the check interval before it (reset), with MuJoCo's
    warning named, not go on from zeros as "ok"; the other run is untouched.  MuJoCo's own
    handler (text on stdout, MUJOCO_LOG.TXT in the working folder) stays silent."""

    class Blown(BaseMotionStream):
        def chunk(self, k0, k1):
            bm = super().chunk(k0, k1)
            if len(self.seeds) > 1 and k1 > 400:
                bm.rate_rad_s[max(400, k0) - k0 :, 0, 1] = rate
            return bm

    alone = simulate(built, [6])
    monkeypatch.setattr(runner, "BaseMotionStream", Blown)
    monkeypatch.chdir(tmp_path)
    both = simulate(built, [5, 6])
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert "WARNING" not in capfd.readouterr().out
    assert lo <= both.status[0] <= hi, both.status
    assert both.reasons[0].startswith("MuJoCo: NaN, Inf or huge value"), both.reasons
    assert warning in both.reasons[0]
    assert both.status[1] == -1
    assert np.array_equal(both.rec[:, 1], alone.rec[:, 0])


_WARN_IN_THREADS = """
import numpy as np
import sim.core.runner as runner
from sim.core.resolve import resolve
from sim.core.scenario import load_scenario
b = resolve(load_scenario("scenarios/quickstart.yaml", ["duration_s=2.5", "output.recording=false"]),
            "scenarios/quickstart.yaml")
class Blown(runner.BaseMotionStream):
    def chunk(self, k0, k1):
        bm = super().chunk(k0, k1)
        if k1 > 400:
            bm.rate_rad_s[max(400, k0) - k0 :, :, 1] = 1e9
        return bm
runner.BaseMotionStream = Blown
for _ in range(4):
    res = runner.simulate(b, [5, 6, 7, 8], nthread=2)
    assert (res.status >= 0).all(), res.status
print("done")
"""


def test_mujoco_warnings_on_the_batch_threads_do_not_hang() -> None:
    """Every run of a 2-thread batch blows up, so MuJoCo warns from its worker thread too,
    through the Python warning handler of ``sim.core.quiet``: the compiled tick loop must
    not hold the GIL while it steps (it did: a deadlock, one time in a few).  In a child
    process, bounded generously: a hang fails instead of stopping the suite."""
    import os
    import subprocess
    import sys

    from tests.paths import ROOT

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    res = subprocess.run(
        [sys.executable, "-c", _WARN_IN_THREADS], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0 and "done" in res.stdout, (res.stdout, res.stderr[-2000:])
