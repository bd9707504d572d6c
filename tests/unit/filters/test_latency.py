"""Every denoiser's reported ``latency_s`` is its measured low-frequency group delay.

The measurement is independent of the denoiser's own model: a small sine (0.5 deg/s) in
white noise (0.05 deg/s, the noise the loop's gyro adds) goes sample by sample through
``step`` (through ``process`` for an offline denoiser), and the phase lag of the output's
least-squares phasor divided by ``omega`` is the delay at that frequency.  At 2 Hz
(``omega * latency`` at most 0.1 rad for these cases) phase delay and DC group delay agree to
a few per cent; the tolerance is 0.1 ms + 10 %.  A nonlinear denoiser is measured at the small
amplitude, where its delay is largest (``wavelet-causal``: 1.5 ms, not the 0 it once reported).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.unit.filters.test_filters_misc import CASES, FS, make

F_HZ = 2.0
TOL_ABS_S = 1e-4
TOL_REL = 0.10


def measured_delay_s(den, f_hz: float, runs: int = 4, seed: int = 3) -> float:
    """Phase lag / omega of ``den`` at ``f_hz`` for a 0.5 deg/s sine in 0.05 deg/s white noise."""
    n0 = int(FS)
    n = n0 + int(round(FS / f_hz)) * max(2, int(round(4 * f_hz)))
    t = np.arange(n) / FS
    rng = np.random.default_rng(seed)
    xs = math.radians(0.5) * np.sin(2 * np.pi * f_hz * t)[:, None, None]
    xs = xs + math.radians(0.05) * rng.standard_normal((n, runs, 2))
    if getattr(den, "offline", False):
        ys = den.process(xs)
    else:
        den.reset(runs, 2)
        ys = np.array([den.step(x) for x in xs])
    tt = t[n0:]
    y = ys[n0:].reshape(tt.size, -1).mean(axis=1)
    basis = np.column_stack([np.sin(2 * np.pi * f_hz * tt), np.cos(2 * np.pi * f_hz * tt), np.ones_like(tt)])
    (s, c, _), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return -math.atan2(c, s) / (2 * np.pi * f_hz)


@pytest.mark.parametrize("case", list(CASES))
def test_reported_latency_is_the_measured_group_delay(case: str) -> None:
    den = make(case)
    meas = measured_delay_s(den, F_HZ)
    assert abs(meas - den.latency_s) <= TOL_ABS_S + TOL_REL * abs(meas), (case, den.latency_s, meas)


def test_wavelet_causal_reports_its_small_signal_delay_and_none_without_thresholds() -> None:
    den = make("wavelet-causal")
    assert den.latency_s == pytest.approx(den.small_signal_latency_s) == pytest.approx(1.5e-3)
    cls = type(den)
    zero = cls(cls.Params(thresholds_dps=[0.0, 0.0]), FS, 2)
    assert zero.latency_s == 0.0 and abs(measured_delay_s(zero, F_HZ)) < TOL_ABS_S
    # only the finer band clipped: the path x - d_1 is the first low-pass, 0.5 sample for Haar
    one = cls(cls.Params(thresholds_dps=[1.0, 0.0]), FS, 2)
    assert one.latency_s == pytest.approx(0.5 / FS)
    assert abs(measured_delay_s(one, F_HZ) - one.latency_s) <= TOL_ABS_S + TOL_REL * one.latency_s
