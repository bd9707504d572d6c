"""A run that ends early in a batch leaves the other runs exactly as if they ran alone."""

from __future__ import annotations

import numpy as np
import pytest
from mujoco import batch as mjbatch

import sim.core.batch_loop as batch_loop
import sim.core.runner as runner
from models.base_motion import BaseMotionStream
from models.gyro_stream import GyroErrorStream
from sim.core.resolve import resolve
from sim.core.runner import simulate
from sim.core.scenario import load_scenario

QS = "scenarios/quickstart.yaml"
_REAL_BATCH = mjbatch.Batch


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


class _FailingBatch:
    """A real Batch whose simulation 0 raises in MuJoCo at its ``fail_at``-th step call
    (as MuJoCo does: the failed simulation keeps its state, the others complete)."""

    fail_at = 300

    def __init__(self, *a, **kw):
        self._real = _REAL_BATCH(*a, **kw)
        self._calls = 0
        outer = self

        class _B:
            def step(self, ids, nstep, stage):
                outer._calls += 1
                if outer._calls == outer.fail_at and (ids is None or 0 in ids):
                    rest = np.arange(1, outer._real.nsim, dtype=np.int32) if ids is None else ids[ids != 0]
                    outer._real._b.step(rest, nstep, stage)
                    outer._failed = True
                    return 1
                return outer._real._b.step(ids, nstep, stage)

        self._b = _B()
        self._failed = False

    def _check(self, ids, nfail):
        if self._failed:
            self._failed = False
            raise mjbatch.SimulationError(np.array([0]), "injected instability", 2)

    def error(self, i):
        return "injected instability"

    def __getattr__(self, name):
        return getattr(self._real, name)


def test_mujoco_failure_in_one_run(built, monkeypatch) -> None:
    alone = simulate(built, [6])
    monkeypatch.setattr(batch_loop.mjbatch, "Batch", _FailingBatch)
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
