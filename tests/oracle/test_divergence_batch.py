"""A run that ends early in a batch leaves the other runs exactly as if they ran alone."""

from __future__ import annotations

import numpy as np
import pytest
from mujoco import batch as mjbatch

import sim.core.runner as runner
from sim.core.resolve import resolve
from sim.core.runner import simulate
from sim.core.scenario import load_scenario

QS = "scenarios/quickstart.yaml"
_REAL_BATCH = mjbatch.Batch


@pytest.fixture(scope="module")
def built():
    return resolve(load_scenario(QS, ["duration_s=2.5", "output.recording=false"]), QS)


def test_non_finite_gyro_in_one_run(built, monkeypatch) -> None:
    real = runner.gyro_error

    def poisoned(cfg, seeds, n_ticks, physics_hz, control_hz):
        e = real(cfg, seeds, n_ticks, physics_hz, control_hz)
        if len(seeds) > 1:
            e[300, 0, 1] = np.nan
        return e

    monkeypatch.setattr(runner, "gyro_error", poisoned)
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
    monkeypatch.setattr(runner.mjbatch, "Batch", _FailingBatch)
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
    real = runner.base_motion

    def blown(*a, **kw):
        bm = real(*a, **kw)
        if bm.rate_rad_s.shape[1] > 1:
            bm.rate_rad_s[400:, 0, 1] = rate
        return bm

    alone = simulate(built, [6])
    monkeypatch.setattr(runner, "base_motion", blown)
    monkeypatch.chdir(tmp_path)
    both = simulate(built, [5, 6])
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert "WARNING" not in capfd.readouterr().out
    assert lo <= both.status[0] <= hi, both.status
    assert both.reasons[0].startswith("MuJoCo: NaN, Inf or huge value"), both.reasons
    assert warning in both.reasons[0]
    assert both.status[1] == -1
    assert np.array_equal(both.rec[:, 1], alone.rec[:, 0])
