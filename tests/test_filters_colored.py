"""Tests of ``kalman-colored`` (filters/kalman_colored*.py, lti_run.py): the PBH refusals, consistency with
the Riccati solution on exactly-modelled data (and its failure on a wrong model), the LTI form
against filterpy, the loop identity ``H_g F P + H_u z^-1 = P``, the runner hook, the MuJoCo loop."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from scipy.signal import lfilter as scipy_lfilter

from controllers.blocks.standard import standard_loop
from controllers.freq import freq_resp
from filters.base import LTIDenoiser
from filters.kalman_ar2 import kalman_ar2_from_ar
from filters.kalman_colored import KalmanColoredDenoiser
from filters.kalman_colored_checks import consistency_check, detectability, simulate_model
from filters.kalman_colored_model import ColoredPlantParams, KalmanColoredParams, build_model
from filters.kalman_colored_plant import PlantContext, params_from_plant
from filters.lti_run import run_lti
from filters.registry import DenoiserConfig, DenoiserSpecError, make_denoiser
from models.gyro import GyroConfig, resolve_gyro

SEED = resolve_gyro(GyroConfig(preset="seed_gyro")).noise  # AR(2) + floor at 250 Hz

# the seed loop's elevation axis (scenarios/paper_rate_noise.yaml): voltage amplifier, L > 0
VOLT = ColoredPlantParams(
    inertia_kgm2=0.0161,
    amplifier="voltage",
    resistance_ohm=2.0,
    inductance_h=0.0138048313,
    torque_constant_nm_per_a=0.5,
    back_emf_v_s_per_rad=0.5,
)
CURRENT = ColoredPlantParams(inertia_kgm2=0.02, amplifier="current")
AR = {
    "noise_model": "ar",
    "ar_coefficients": SEED.coefficients,
    "ar_driving_std_dps": SEED.driving_std_dps,
    "model_sample_hz": 250.0,
    "white_std_dps": SEED.white_floor_std_dps,
}


def colored(plant: ColoredPlantParams = VOLT, **kw) -> KalmanColoredParams:
    base = {"plants": [plant], "disturbance_torque_nm_rthz": 1e-4, **AR}
    return KalmanColoredParams(**{**base, **kw})


# --------------------------------------------------------------------------- detectability


@pytest.mark.parametrize(
    ("plant", "kw", "match"),
    [
        (CURRENT, {"bias_random_walk_dph_rth": 1.0}, r"states rate, .*bias.*bias and a pure-inertia rate"),
        (
            CURRENT.model_copy(update={"viscous_nms_per_rad": 0.01}),
            {"bias_random_walk_dph_rth": 1.0, "disturbance_torque_rw_nm_s_rthz": 1e-3},
            "a constant disturbance torque and a gyro bias",
        ),
        (
            VOLT.model_copy(update={"cable_stiffness_nm_per_rad": 0.02}),
            {"disturbance_torque_rw_nm_s_rthz": 1e-3},
            "against a cable spring",
        ),
    ],
)
def test_an_undetectable_model_is_refused_with_the_reason(plant, kw, match) -> None:
    p = colored(plant, **kw)
    assert not detectability(build_model(p, 250.0)).ok
    with pytest.raises(ValueError, match=match):
        KalmanColoredDenoiser(p, 250.0, 1)
    # and through the registry: one clear key
    with pytest.raises(DenoiserSpecError, match="not detectable") as ei:
        make_denoiser(DenoiserConfig(name="kalman-colored", params=p.model_dump()), 250.0, 1)
    assert ei.value.key == "denoiser.params"


@pytest.mark.parametrize(
    ("plant", "kw"),
    [
        (CURRENT.model_copy(update={"viscous_nms_per_rad": 0.01}), {"bias_random_walk_dph_rth": 1.0}),  # friction
        (VOLT, {"bias_random_walk_dph_rth": 1.0}),  # back-EMF makes the rate a stable mode
        (CURRENT, {"disturbance_torque_rw_nm_s_rthz": 1e-3}),  # torque random walk without a bias
        (CURRENT, {}),
    ],
)
def test_detectable_models_are_accepted(plant, kw) -> None:
    p = colored(plant, **kw)
    assert detectability(build_model(p, 250.0)).ok
    KalmanColoredDenoiser(p, 250.0, 1)


def test_the_bias_state_costs_the_dc_and_a_torque_random_walk_restores_it() -> None:
    """A bias state makes the gyro path blind at DC (H_g(1) = 0); a torque random walk makes it 1."""
    fr = CURRENT.model_copy(update={"viscous_nms_per_rad": 0.01})
    assert KalmanColoredDenoiser(colored(fr, bias_random_walk_dph_rth=1.0), 250.0, 1).dc_gain() < 1e-3
    assert KalmanColoredDenoiser(colored(fr, disturbance_torque_rw_nm_s_rthz=1e-3), 250.0, 1).dc_gain() == (
        pytest.approx(1.0, abs=1e-9)
    )
    mid = KalmanColoredDenoiser(colored(fr), 250.0, 1).dc_gain()
    assert 0.0 < mid < 1.0


# ----------------------------------------------------------------------------- consistency


CASES = {
    "voltage + current state + seed AR(2)": (colored(), 250.0),
    "current, friction, Gauss-Markov, bias": (
        colored(
            CURRENT.model_copy(update={"viscous_nms_per_rad": 0.01}),
            noise_model="gauss_markov",
            gm_std_dps=0.05,
            gm_tau_s=0.5,
            ar_coefficients=None,
            ar_driving_std_dps=None,
            model_sample_hz=None,
            bias_random_walk_dph_rth=50.0,
            white_std_dps=0.3,
        ),
        1000.0,
    ),
    "cable + gyro biquad + torque-free": (
        colored(
            VOLT.model_copy(update={"cable_stiffness_nm_per_rad": 0.05, "viscous_nms_per_rad": 0.002}),
            gyro_lp=[0.33438751, 0.59750776, 0.0731677, -0.04821275, 0.05327572],
            **{**AR, "model_sample_hz": None},
        ),
        250.0,
    ),
    "two-mass mode": (
        colored(
            CURRENT.model_copy(
                update={
                    "inertia_kgm2": 0.022,
                    "motor_side_kgm2": 0.002,
                    "load_kgm2": 0.02,
                    "mode_stiffness_nm_per_rad": 300.0,
                    "mode_damping_nms_per_rad": 0.05,
                    "viscous_nms_per_rad": 0.005,
                }
            ),
            disturbance_torque_nm_rthz=1e-3,
        ),
        250.0,
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_error_covariance_matches_the_riccati_solution_within_10_percent(case) -> None:
    """The issue's consistency check: noise exactly as modelled, a known drive, 10 %."""
    p, fs = CASES[case]
    den = KalmanColoredDenoiser(p, fs, 1)
    n = 150_000
    t = np.arange(n) / fs
    u = 0.02 * np.sin(2 * np.pi * 0.7 * t) + 0.01 * np.sign(np.sin(2 * np.pi * 0.13 * t))
    c = consistency_check(den, n_samples=n, seed=4, u=u)
    assert c.within(0.10), f"{case}: measured / Riccati = {c.ratio:.3f}"


def test_a_wrong_model_fails_the_consistency_check() -> None:
    """The check can fail: a filter that believes R is 4x smaller than it is claims too little."""
    truth = colored()
    wrong = KalmanColoredDenoiser(colored(white_std_dps=SEED.white_floor_std_dps / 2), 250.0, 1)
    c = consistency_check(wrong, truth, n_samples=100_000, seed=1)
    assert not c.within(0.10)
    assert c.ratio > 1.1
    assert consistency_check(KalmanColoredDenoiser(truth, 250.0, 1), truth, n_samples=100_000, seed=1).within(0.05)


def test_the_colored_filter_beats_kalman_ar2_below_5_hz_on_the_modelled_plant() -> None:
    """docs/denoisers.md: rate-estimate error below 5 Hz, disturbance 1e-4 N·m/rtHz, no drive."""
    from sim.tools.denoise_signals import low_band

    fs = 250.0
    kc = KalmanColoredDenoiser(colored(), fs, 1)
    ar2 = kalman_ar2_from_ar(SEED, fs, 1)
    z, rate = simulate_model(kc.models[0], 100_000, np.random.default_rng(3))
    w = slice(2000, None)
    err = {
        name: math.degrees(np.sqrt(np.mean(low_band(run_lti(d, z) - rate, fs)[w] ** 2)))
        for name, d in (("colored", kc), ("ar2", ar2))
    }
    raw = math.degrees(np.sqrt(np.mean(low_band(z - rate, fs)[w] ** 2)))
    assert err["colored"] == pytest.approx(0.048, rel=0.1)
    assert err["ar2"] == pytest.approx(0.070, rel=0.1)
    assert raw == pytest.approx(0.085, rel=0.1)


# ------------------------------------------------------------------------------- LTI form


def test_the_lti_form_is_filterpys_kalman_filter_with_the_drive() -> None:
    """Oracle: filterpy's predict(u) / update(z) from the steady-state prior, sample by sample."""
    fs = 250.0
    den = KalmanColoredDenoiser(colored(bias_random_walk_dph_rth=20.0), fs, 1)
    m = den.models[0]
    rng = np.random.default_rng(5)
    n = 400
    u = 0.05 * rng.standard_normal(n)
    z, _ = simulate_model(m, n, rng, u)
    u_prev = np.concatenate([[0.0], u[:-1]])
    y = den.process(z[:, None, None], u_prev[:, None, None])[:, 0, 0]
    kf = KalmanFilter(dim_x=m.n, dim_z=1, dim_u=1)
    kf.F, kf.B, kf.H, kf.Q, kf.R = m.phi, m.gamma[:, None], m.h[None, :], m.q, np.array([[m.r]])
    kf.x = np.zeros((m.n, 1))
    kf.P = den.p_prior[0].copy()
    ref = np.empty(n)
    for k in range(n):
        if k > 0:
            kf.predict(u=np.array([[u_prev[k]]]))
        else:
            kf.P = den.p_prior[0].copy()  # the first sample is updated from x = 0, P = steady prior
        kf.update(z[k])
        ref[k] = (m.c_rate @ kf.x)[0]
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
    np.testing.assert_allclose(kf.K[:, 0], den.gain[0], rtol=1e-6, atol=1e-12)
    # the compiled record runner is the same recursion
    np.testing.assert_allclose(run_lti(den, z, u_prev), y, rtol=0, atol=1e-12 * np.max(np.abs(y)))


def test_it_is_an_lti_denoiser_with_both_inputs_and_two_transfer_functions() -> None:
    den = make_denoiser(DenoiserConfig(name="kalman-colored", params=colored().model_dump()), 250.0)
    assert isinstance(den, LTIDenoiser) and den.needs_input and not den.offline
    assert den.B.shape == (2, den.order, 2) and np.any(den.B[:, :, 1]) and np.any(den.D[:, 1])
    hg, hu = den.transfer_function(0), den.input_transfer_function(0)
    assert hg.dt == hu.dt == pytest.approx(1 / 250.0)
    info = den.describe()
    assert info["states"] == ["rate", "current", "ar1", "ar2"]
    assert info["rate_error_std_dps"] == pytest.approx(math.degrees(den.rate_error_std(0)))


@pytest.mark.parametrize("lp", [None, (0.33438751, 0.59750776, 0.0731677, -0.04821275, 0.05327572)])
def test_with_an_exact_model_the_loop_sees_the_plant_itself(lp) -> None:
    """H_g F P + H_u z^-1 = P: the feedback path the PI sees is the plant, the noise goes through H_g."""
    from models.gimbal import AxisPlant, MotorParams

    plant = AxisPlant(0.016, 0.002, 0.0, 0.02, 0.94)
    motor = MotorParams(0.252, 0.00025, 0.0306, 0.0307, 0.0)
    p = KalmanColoredParams(
        plants=[ColoredPlantParams.from_loop_parts(plant, motor, "voltage")],
        disturbance_torque_nm_rthz=1e-3,
        noise_model="gauss_markov",
        gm_std_dps=0.02,
        gm_tau_s=1.0,
        white_std_dps=0.9,
        gyro_lp=None if lp is None else list(lp),
    )
    den = KalmanColoredDenoiser(p, 1000.0, 1)
    loop = standard_loop(plant, motor, "voltage", 1000.0, gyro_lp=lp, denoiser=den)
    pd = loop.plant_d()
    sensed = pd[1, 0]
    if lp is not None:
        sensed = control.tf2ss(control.tf(lp[:3], [1.0, *lp[3:]], 1e-3)) * sensed
    w = 2 * np.pi * np.array([0.1, 1.0, 5.0, 20.0, 100.0])
    # the identity itself, from the two transfer functions (no shortcut)
    delay = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], 1e-3)
    raw = control.tf2ss(den.transfer_function()) * sensed + control.tf2ss(den.input_transfer_function()) * delay
    np.testing.assert_allclose(freq_resp(raw, w) / freq_resp(pd[0, 0], w), 1.0, atol=1e-5)
    hg = freq_resp(control.tf2ss(den.transfer_function()), w)
    assert np.max(np.abs(hg - 1.0)) > 0.5  # while the gyro path alone is far from 1
    # the loop's one interconnect (the drive input is one more connection) gives the plant
    fb = loop.system(("u",), ("yf",), without=("pi",))
    np.testing.assert_allclose(freq_resp(fb, w) / freq_resp(pd[0, 0], w), 1.0, atol=1e-5)
    # a filter built on another plant: the sum, no longer the plant
    other = KalmanColoredDenoiser(
        p.model_copy(update={"plants": [p.plants[0].model_copy(update={"inertia_kgm2": 0.024})]}), 1000.0, 1
    )
    fb = standard_loop(plant, motor, "voltage", 1000.0, gyro_lp=lp, denoiser=other).system(
        ("u",), ("yf",), without=("pi",)
    )
    ratio = freq_resp(fb, w) / freq_resp(pd[0, 0], w)
    assert np.max(np.abs(ratio - 1.0)) > 0.01
    np.testing.assert_allclose(
        freq_resp(fb, w),
        freq_resp(control.tf2ss(other.transfer_function()) * sensed, w)
        + freq_resp(control.tf2ss(other.input_transfer_function()) * delay, w),
        rtol=1e-4,
    )


def test_minimal_ss_removes_cancelled_modes() -> None:
    from filters.kalman_colored_plant import minimal_ss

    a = control.ss([[0.9]], [[1.0]], [[1.0]], [[0.0]], 1e-3)
    b = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 1e-3)
    s = a + b - b  # three states, the transfer of a
    m = minimal_ss(s)
    assert s.nstates == 3 and m.nstates == 1
    np.testing.assert_allclose(np.linalg.eigvals(m.A), [0.9], atol=1e-9)


# ----------------------------------------------------------------------------- the hook


def _built(sets: list[str]):
    from sim.core.resolve import resolve
    from sim.core.scenario import load_scenario

    path = "scenarios/paper_rate_noise.yaml"
    return resolve(load_scenario(path, sets), path)


def test_params_from_plant_takes_the_loop_and_the_gyro() -> None:
    built = _built(["gyro={preset: seed_gyro_1khz}", "duration_s=3"])
    ctx = PlantContext.from_built(built)
    p = KalmanColoredDenoiser.params_from_plant(built.gyro, 1000.0, ctx)
    assert len(p.plants) == 2 and p.plants[1].inertia_kgm2 == pytest.approx(built.loops["elevation"].plant.inertia_kgm2)
    assert p.noise_model == "ar" and p.ar_coefficients == built.gyro.noise.coefficients
    assert p.white_std_dps == pytest.approx(built.gyro.noise.white_floor_std_dps)
    den = KalmanColoredDenoiser(p, 1000.0)
    assert den.order == 4
    with pytest.raises(ValueError, match="defined at 250 Hz, the loop runs at 1000 Hz"):
        params_from_plant(resolve_gyro(GyroConfig(preset="seed_gyro")), 1000.0, ctx)
    lat = resolve_gyro(GyroConfig(preset="seed_gyro_1khz", latency_s=0.001))
    with pytest.raises(ValueError, match="latency"):
        params_from_plant(lat, 1000.0, ctx)


def test_params_from_plant_for_an_ieee_gyro() -> None:
    """ADIS16405 in the quickstart loop: R from ND through the 330 Hz low-pass and the LSB, GM for B."""
    from sim.core.resolve import resolve
    from sim.core.scenario import load_scenario

    path = "scenarios/quickstart.yaml"
    built = resolve(load_scenario(path, ["duration_s=3"]), path)
    p = params_from_plant(built.gyro, 1000.0, PlantContext.from_built(built))
    nd, fn, zeta = 0.05, 330.0, 0.7071
    assert p.white_std_dps == pytest.approx(math.sqrt(nd**2 * math.pi * fn / (4 * zeta) + 0.05**2 / 12))
    assert p.noise_model == "gauss_markov" and p.gyro_lp is not None
    den = KalmanColoredDenoiser(p, 1000.0)
    assert den.models[0].names == ("rate", "angle", "current", "lp1", "lp2", "gm")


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


def test_the_disturbance_density_is_one_sided() -> None:
    """White torque of one-sided density S on J w' = -b w + tau: var(w) = S / (4 J b) (docs/conventions.md §2)."""
    import scipy.linalg

    j, b, s = 0.02, 0.01, 1e-3
    p = colored(
        CURRENT.model_copy(update={"viscous_nms_per_rad": b}),
        disturbance_torque_nm_rthz=s,
        noise_model="none",
        model_sample_hz=None,
    )
    m = build_model(p, 1000.0)
    var = scipy.linalg.solve_discrete_lyapunov(m.phi[:1, :1], m.q[:1, :1])[0, 0]
    assert var == pytest.approx(s * s / (4 * j * b), rel=1e-6)
    bias = build_model(colored(bias_random_walk_dph_rth=60.0), 250.0)
    assert bias.q[-1, -1] == pytest.approx(math.radians(60.0 / 3600 / 60) ** 2 / 250.0)


def test_the_gauss_markov_stand_in_peaks_at_the_flicker_floor() -> None:
    """allantools (data_type='freq') on a simulated Gauss-Markov record: peak 0.664 B near 1.89 tau_c."""
    import allantools

    from filters.kalman_colored_plant import gauss_markov_for_bias_instability

    b_dph, tau_c, fs = 40.0, 0.5, 100.0
    s = gauss_markov_for_bias_instability(b_dph, tau_c)
    ph = math.exp(-1 / (tau_c * fs))
    w = np.random.default_rng(2).standard_normal(2_000_000) * s * math.sqrt(1 - ph * ph)
    x = scipy_lfilter([1.0], [1.0, -ph], w)
    taus = tau_c * np.array([0.5, 1.0, 1.89, 4.0, 8.0])
    t, ad, _, _ = allantools.oadev(x, rate=fs, data_type="freq", taus=taus)
    assert ad.max() == pytest.approx(0.664 * b_dph / 3600, rel=0.05)
    assert t[int(np.argmax(ad))] == pytest.approx(1.89 * tau_c, rel=0.01)
