"""Denoisers in the MuJoCo loop (the closed-loop halves of tests/unit/filters/): a non-finite
sample ends only that run, diverged; kalman-colored with the drive lowers the rate error."""

from __future__ import annotations

import control
import numpy as np
import pytest

import sim.core.runner as runner
from filters.base import LTIDenoiser
from filters.kalman_colored import KalmanColoredDenoiser
from filters.kalman_colored_plant import PlantContext, params_from_plant
from models.gyro_stream import GyroErrorStream
from sim.core.resolve import resolve
from sim.core.runner import simulate
from sim.core.scenario import load_scenario
from tests.unit.filters.test_filters_colored import _built
from tests.unit.filters.test_filters_misc import CASES, FS, make, registry_name

QUICK = "scenarios/quickstart.yaml"
LOOP_SETS = [
    "duration_s=0.2",
    "metrics.warmup_s=0",
    "metrics.window_s=0.1",
    "gyro.startup_calibration_s=0",
    # the kernel's quantiser turns NaN into -range (math.floor of NaN): keep it off here
    "gyro.quantization_dps=0",
]


def _yaml(case: str) -> str:
    items = ", ".join(f"{k}: {v}" for k, v in CASES[case].items()).replace("True", "true").replace("False", "false")
    return f"denoiser={{name: {registry_name(case)}, params: {{{items}}}}}"


@pytest.mark.parametrize("case", ["notch", "kalman-ar2", "kalman-ar2-tv", "wavelet-causal"])
def test_in_the_loop_a_non_finite_sample_ends_that_run_diverged(case: str, monkeypatch) -> None:
    scn = load_scenario(QUICK, LOOP_SETS + [_yaml(case)])
    b = resolve(scn, QUICK)
    if isinstance(make(case), LTIDenoiser):
        # the linear model of the loop includes the denoiser's transfer function
        tf = make(case).transfer_function()
        z = np.exp(2j * np.pi * 20.0 / FS)
        face = control.ss2tf(b.loops["azimuth"].block("denoiser").linear(0))
        assert complex(face(z)) == pytest.approx(complex(tf(z)))
    clean = simulate(b, [1, 2])

    class Bad(GyroErrorStream):  # run 1's azimuth gyro error is NaN at tick 50
        def next(self, c):
            k0 = self.k
            g = super().next(c)
            if k0 <= 50 < k0 + c:
                g[50 - k0, 1, 0] = np.nan
            return g

    monkeypatch.setattr(runner, "GyroErrorStream", Bad)
    res = simulate(b, [1, 2])
    assert clean.status.tolist() == [-1, -1]
    assert res.status.tolist() == [-1, 50]
    assert "non-finite at t = 0.0500 s" in res.reasons[1]
    np.testing.assert_array_equal(res.rec[:, 0], clean.rec[:, 0])
    assert np.isfinite(res.signal("yf")[:, 0]).all()


# ----------------------------------------------------------------------------- AR fit


def test_it_runs_in_the_mujoco_loop_with_the_drive() -> None:
    """No disturbance in the seed's loop: the model is exact, the PI sees the estimate, the rate error falls."""
    from sim.core.results import run_metrics
    from sim.core.runner import simulate

    built = _built(["gyro={preset: seed_gyro_1khz}", "duration_s=3", "output.recording=false"])
    p = params_from_plant(built.gyro, 1000.0, PlantContext.from_built(built), disturbance_torque_nm_rthz=1e-4)
    out = {}
    for name, den in (("none", None), ("kalman-colored", KalmanColoredDenoiser(p, 1000.0))):
        m = run_metrics(simulate(built, [1], denoiser=den))[0]
        assert m["status"] == "ok"
        out[name] = m["axes"]["elevation"]["rate_error_rms_dps"]
    assert out["kalman-colored"] < 0.5 * out["none"]
