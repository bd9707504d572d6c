"""A batch's outcome is settled once, by the runner, not by reading a property.

``api.Run.status`` used to be computed through a side effect of computing the metrics
(a finished run whose metrics overflow ends diverged): its value depended on whether
the metrics had been read before.  Now the runner accumulates the metrics as the run goes
and settles the outcome when the run ends (``sim.core.runner``), ``sim.core.results.settle``
only hands out the metric arrays, a ``Run``'s ``status`` is a plain read, and the metrics,
the recording and the plots read the same final status.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim import api
from sim.core import runner
from sim.core.metrics_stream import MetricsAccumulator
from sim.core.results import run_metrics, settle
from tests.paths import DATA

MINIMAL = DATA / "scenarios" / "minimal.yaml"


@pytest.fixture(scope="module")
def built():
    return api.resolve(MINIMAL, ["output.recording=false"])


class _Overflowing(MetricsAccumulator):
    """Run 0's true rate scaled by 1e200 as the metrics accumulate it (its signals stay
    finite, its rate error squares to inf)."""

    def add(self, k0, los, rate_true, cmd, gyro_err):
        rate_true = rate_true.copy()
        rate_true[:, 0] *= 1e200
        super().add(k0, los, rate_true, cmd, gyro_err)


def _overflowing(built, monkeypatch):
    monkeypatch.setattr(runner, "MetricsAccumulator", _Overflowing)
    return runner.simulate(built, [1, 2])


def test_a_run_is_settled_by_the_runner_and_its_status_is_a_plain_read(built, monkeypatch) -> None:
    res = _overflowing(built, monkeypatch)
    assert res.status[0] == res.n_done - 1 and res.status[1] == -1  # settled before anything is read
    status = res.status.copy()
    run = api.Run(res)
    assert run.status == ("diverged", "ok")  # before any metric was read
    assert run.diverged_at_s[0] == pytest.approx((res.n_done - 1) / built.scenario.control_hz)
    assert run.diverged_at_s[1] is None and not run.ok
    assert [m.status for m in run.metrics] == list(run.status)  # reading the metrics changes nothing
    assert run.metrics[0].reason.startswith("metrics not finite: ")
    np.testing.assert_array_equal(res.status, status)


def test_settle_hands_out_the_runners_metrics_and_run_metrics_agrees(built, monkeypatch) -> None:
    res = _overflowing(built, monkeypatch)
    met = settle(res)
    assert met is res.metrics and settle(res) is met  # kept, not recomputed
    status, reasons = res.status.copy(), dict(res.reasons)
    out = run_metrics(res, predict=False)
    np.testing.assert_array_equal(res.status, status)
    assert res.reasons == reasons
    assert [r["status"] for r in out] == ["diverged", "ok"]
    assert out[1]["axes"]["azimuth"]["jitter_rms_urad"] == float(met["jitter_rms_urad"][1, 0])


def test_a_batch_stopped_before_a_window_settles_without_metrics(built) -> None:
    """A batch whose every run diverged before the warm-up and one window ended holds no
    metrics (the runner leaves ``metrics`` None): the run is diverged, not an error."""
    res = runner.simulate(built, [1])
    res.n_done = 10
    res.status[0] = 9
    res.metrics = None
    assert settle(res) is None
    assert api.Run(res).status == ("diverged",)
