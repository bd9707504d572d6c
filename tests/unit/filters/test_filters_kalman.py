"""Tests of ``kalman-ar2`` (filters/kalman_ar2.py): seed §4 model, Riccati gain against
filterpy, the time-varying filter against filterpy, units, and the rate refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from pydantic import ValidationError

from filters.base import LTIDenoiser
from filters.kalman_ar2 import (
    KalmanAR2Denoiser,
    KalmanAR2Params,
    KalmanAR2Steady,
    KalmanAR2TimeVarying,
    ar2_model,
    kalman_ar2_from_ar,
    steady_state_gain,
)
from filters.registry import DenoiserConfig, DenoiserSpecError, make_denoiser
from models.gyro import GyroConfig, resolve_gyro
from models.noise import ar_stationary_cov

SEED = resolve_gyro(GyroConfig(preset="seed_gyro")).noise  # AR(2) + floor at 250 Hz


def params(**kw) -> KalmanAR2Params:
    base = {"coefficients": [1.901954, -0.904357], "process_std_dps": 0.0017575, "measurement_std_dps": 0.156}
    return KalmanAR2Params(**{**base, **kw})


def filterpy_filter(den) -> KalmanFilter:
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.F, kf.H, kf.Q, kf.R = den.phi.copy(), den.c.copy(), den.hqh.copy(), den.rm.copy()
    kf.P = den.p0.copy()
    return kf


def test_the_model_is_the_seeds_phi_h_c() -> None:
    phi, c, hqh, r = ar2_model(0.3, -0.2, 4.0, 9.0)
    np.testing.assert_array_equal(phi, [[0.3, -0.2], [1.0, 0.0]])
    np.testing.assert_array_equal(c, [[1.0, 0.0]])
    np.testing.assert_array_equal(hqh, [[4.0, 0.0], [0.0, 0.0]])  # H Q H^T with H = [[1, 0], [0, 0]]
    np.testing.assert_array_equal(r, [[9.0]])


def test_the_registry_builds_the_right_form() -> None:
    cfg = {"coefficients": [1.98, -0.9801], "process_std_dps": 0.05, "measurement_std_dps": 0.05}
    ss = make_denoiser(DenoiserConfig(name="kalman-ar2", params=cfg), 1000.0)
    tv = make_denoiser(DenoiserConfig(name="kalman-ar2", params={**cfg, "steady_state": False}), 1000.0)
    assert isinstance(ss, KalmanAR2Steady) and isinstance(ss, LTIDenoiser) and isinstance(ss, KalmanAR2Denoiser)
    assert isinstance(tv, KalmanAR2TimeVarying) and not isinstance(tv, LTIDenoiser)
    assert tv.transfer_function() is None and ss.transfer_function() is not None
    assert ss.name == tv.name == "kalman-ar2"


def test_riccati_gain_equals_filterpys_converged_gain() -> None:
    den = KalmanAR2Denoiser(params(), 250.0)
    kf = filterpy_filter(den)
    for _ in range(8000):
        kf.predict()
        kf.update(0.0)  # P and K do not depend on the data
    np.testing.assert_allclose(kf.K[:, 0], den.k_ss, rtol=0, atol=1e-9)
    # and the DARE itself: P = Phi (P - P C^T S^-1 C P) Phi^T + H Q H^T
    p, c = den.p_ss, den.c
    s = c @ p @ c.T + den.rm
    rhs = den.phi @ (p - p @ c.T @ np.linalg.inv(s) @ c @ p) @ den.phi.T + den.hqh
    np.testing.assert_allclose(p, rhs, rtol=1e-10)


def test_the_seed_gyro_numbers_of_the_preset() -> None:
    """docs/gyro-presets.md: gain (0.0682, 0.0656), output std 0.0712 deg/s, DC gain 0.80 at 250 Hz."""
    den = kalman_ar2_from_ar(SEED, 250.0)
    np.testing.assert_allclose(den.k_ss, [0.0682, 0.0656], atol=5e-5)
    sx2 = ar_stationary_cov(SEED.coefficients, SEED.driving_std_dps)[0, 0]
    p_post = (np.eye(2) - np.outer(den.k_ss, den.c[0])) @ den.p_ss
    out_std_dps = math.sqrt(sx2 - math.degrees(math.degrees(p_post[0, 0])))  # p in rad^2
    assert out_std_dps == pytest.approx(0.0712, abs=2e-4)
    assert den.dc_gain() == pytest.approx(0.80, abs=0.005)
    assert den.latency_s > 0.02  # the price of the seed's filter: 26 ms at 250 Hz


def test_steady_form_is_the_constant_gain_predictor_corrector() -> None:
    den = KalmanAR2Denoiser(params(), 250.0)
    z = np.radians(np.random.default_rng(0).normal(0.0, 0.17, (500, 1, 2)))
    y = den.process(z)
    k, phi = den.k_ss, den.phi
    x = np.zeros(2)
    ref = np.empty(500)
    for i in range(500):
        xp = phi @ x
        x = xp + k * (z[i, 0, 1] - xp[0])
        ref[i] = x[0]  # the filtered estimate C X_hat(k|k), eq. 18
    np.testing.assert_allclose(y[:, 0, 1], ref, rtol=1e-12, atol=1e-18)


def test_time_varying_numpy_step_equals_filterpy_predict_update() -> None:
    den = KalmanAR2Denoiser(params(steady_state=False), 250.0)
    z = np.radians(np.random.default_rng(1).normal(0.0, 0.17, (300, 2, 2)))
    ours = den.process(z)
    ref = den.process(z, engine="filterpy")
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12)
    # and by hand, sample by sample, with filterpy's own objects
    kf = filterpy_filter(den)
    den.reset(2, 2)
    for i in range(50):
        y = den.step(z[i])
        kf.predict()
        kf.update(z[i, 1, 0])
        assert abs(y[1, 0] - kf.x[0, 0]) < 1e-12
        np.testing.assert_allclose(den.gain[0], kf.K[:, 0], atol=1e-12)
    with pytest.raises(ValueError, match="unknown engine"):
        den.process(z, engine="scipy")


def test_time_varying_filter_converges_to_the_steady_one() -> None:
    p = params(coefficients=[1.98, -0.9801], process_std_dps=0.05, measurement_std_dps=0.05)
    tv = KalmanAR2Denoiser(p.model_copy(update={"steady_state": False}), 1000.0)
    ss = KalmanAR2Denoiser(p, 1000.0)
    z = np.radians(np.random.default_rng(2).normal(0.0, 0.1, (3000, 1, 2)))
    ytv, yss = tv.process(z), ss.process(z)
    np.testing.assert_allclose(tv.gain[0], ss.k_ss, atol=1e-12)
    np.testing.assert_allclose(ytv[-100:], yss[-100:], atol=1e-12)
    assert tv.dc_gain() == pytest.approx(ss.dc_gain())
    assert tv.latency_s == pytest.approx(ss.latency_s)


def test_units_are_converted_once_to_rad_per_s() -> None:
    den = KalmanAR2Denoiser(params(), 250.0)
    assert den.q == pytest.approx(math.radians(0.0017575) ** 2)
    assert den.r == pytest.approx(math.radians(0.156) ** 2)
    np.testing.assert_allclose(den.p0, ar_stationary_cov([1.901954, -0.904357], math.radians(0.0017575)))


def test_an_ar_model_of_another_rate_is_refused() -> None:
    with pytest.raises(ValueError, match="250 Hz.*1000 Hz"):
        kalman_ar2_from_ar(SEED, 1000.0)
    with pytest.raises(DenoiserSpecError, match="refit it at the loop rate"):
        make_denoiser(
            DenoiserConfig(name="kalman-ar2", params={**params().model_dump(), "model_sample_hz": 250.0}), 1000.0
        )
    assert isinstance(kalman_ar2_from_ar(SEED, 250.0, steady_state=False), KalmanAR2TimeVarying)


@pytest.mark.parametrize(
    "bad",
    [
        {"coefficients": [1.0, 0.1]},  # not stationary
        {"coefficients": [0.5]},  # not AR(2)
        {"measurement_std_dps": 0.0},  # R = 0
        {"process_std_dps": -1.0},
    ],
)
def test_bad_parameters_are_refused(bad: dict) -> None:
    with pytest.raises(ValidationError):
        params(**bad)


def test_steady_state_gain_helper_matches_a_scalar_iteration() -> None:
    phi, c, hqh, r = ar2_model(0.5, 0.2, 1.0, 2.0)
    p = np.eye(2)
    for _ in range(500):
        k = p @ c.T / (c @ p @ c.T + r)
        p = phi @ ((np.eye(2) - k @ c) @ p) @ phi.T + hqh
    pss, kss = steady_state_gain(phi, c, hqh, r)
    np.testing.assert_allclose(pss, p, rtol=1e-12)
    np.testing.assert_allclose(kss, (p @ c.T / (c @ p @ c.T + r))[:, 0], rtol=1e-12)
