"""A batch's outcome is settled once (``sim.core.results.settle``), not by reading a property.

``api.Run.status`` used to be computed through a side effect of computing the metrics
(a finished run whose metrics overflow ends diverged): its value depended on whether
the metrics had been read before.  Now a ``Run`` settles its result when it is made, its
``status`` is a plain read, and the metrics, the recording and the plots read the same
final status.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim import api
from sim.core.results import run_metrics, settle
from sim.core.runner import simulate
from tests.paths import DATA

MINIMAL = DATA / "scenarios" / "minimal.yaml"


@pytest.fixture(scope="module")
def built():
    return api.resolve(MINIMAL, ["output.recording=false"])


def _overflowing(built):
    res = simulate(built, [1, 2])
    res.signal("w_true")[:, 0] *= 1e200  # run 0 only: its signals stay finite, its rate error squares to inf
    return res


def test_a_run_is_settled_when_made_and_its_status_is_a_plain_read(built) -> None:
    res = _overflowing(built)
    assert list(res.status) == [-1, -1] and not res.settled  # the runner's word: both finished
    run = api.Run(res)
    assert res.settled
    status = res.status.copy()
    assert run.status == ("diverged", "ok")  # before any metric was read
    assert run.diverged_at_s[0] == pytest.approx((res.n_done - 1) / built.scenario.control_hz)
    assert run.diverged_at_s[1] is None and not run.ok
    assert [m.status for m in run.metrics] == list(run.status)  # reading the metrics changes nothing
    assert run.metrics[0].reason.startswith("metrics not finite: ")
    np.testing.assert_array_equal(res.status, status)


def test_settle_computes_once_and_run_metrics_agrees(built) -> None:
    res = _overflowing(built)
    met = settle(res)
    status, reasons = res.status.copy(), dict(res.reasons)
    assert settle(res) is met  # kept, not recomputed
    out = run_metrics(res, predict=False)
    np.testing.assert_array_equal(res.status, status)
    assert res.reasons == reasons
    assert [r["status"] for r in out] == ["diverged", "ok"]
    assert out[1]["axes"]["azimuth"]["jitter_rms_urad"] == float(met["jitter_rms_urad"][1, 0])


def test_a_batch_stopped_before_a_window_settles_without_metrics(built) -> None:
    """A batch whose every run diverged stops early (``n_done``): no window, no metrics."""
    from dataclasses import replace

    res = replace(simulate(built, [1]), n_done=10)
    res.status[0] = 9
    assert settle(res) is None and res.settled
    assert api.Run(res).status == ("diverged",)
