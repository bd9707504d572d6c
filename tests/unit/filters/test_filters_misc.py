"""Tests every registered denoiser alike: bad input, DC gain, causality, the loop; plus the
notch, the registry entries, ``frequency_response`` and the AR fit (models/characterisation/ar_fit.py)."""

from __future__ import annotations

import math
import pickle

import control
import numpy as np
import pytest
import scipy.signal

from filters.base import LTIDenoiser
from filters.notch import NotchDenoiser, NotchParams
from filters.registry import REGISTRY, DenoiserConfig, DenoiserSpecError, make_denoiser
from filters.wavelet_causal import frequency_response
from models.base.errors import DivergenceError
from models.characterisation.ar_fit import fit_ar, select_order

FS = 1000.0
#: Parameters for every registered denoiser (those without defaults need some).
CASES: dict[str, dict] = {
    "none": {},
    "lowpass": {"cutoff_hz": 100.0},
    "notch": {"frequency_hz": 150.0, "width_hz": 30.0},
    "kalman-ar2": {"coefficients": [1.98, -0.9801], "process_std_dps": 0.05, "measurement_std_dps": 0.05},
    "kalman-ar2-tv": {
        "coefficients": [1.98, -0.9801],
        "process_std_dps": 0.05,
        "measurement_std_dps": 0.05,
        "steady_state": False,
    },
    "wavelet": {"level": 4},
    "wavelet-causal": {},
    "wavelet-causal-db4": {"wavelet": "db4", "levels": 3, "mode": "hard"},
    "kalman-colored": {
        "plants": [{"inertia_kgm2": 0.02, "viscous_nms_per_rad": 0.2, "amplifier": "current"}],
        "disturbance_torque_nm_rthz": 1e-3,
        "noise_model": "gauss_markov",
        "gm_std_dps": 0.05,
        "gm_tau_s": 0.02,
        "white_std_dps": 0.5,
    },
}


def registry_name(case: str) -> str:
    return case if case in REGISTRY else case.rsplit("-", 1)[0]


def make(case: str, n_axes: int = 2):
    cls = REGISTRY[registry_name(case)]
    return cls(cls.Params(**CASES[case]), FS, n_axes)


def test_every_registered_denoiser_is_covered() -> None:
    assert {registry_name(c) for c in CASES} == set(REGISTRY)


@pytest.mark.parametrize("case", list(CASES))
def test_non_finite_sample_names_the_first_bad_index(case: str) -> None:
    den = make(case)
    xs = np.random.default_rng(0).standard_normal((200, 3, 2)) * 0.01
    xs[90, 0, 1] = np.inf
    xs[37, 2, 0] = np.nan
    with pytest.raises(DivergenceError, match=r"index 37\b") as exc:
        den.process(xs)
    assert exc.value.index == 37


@pytest.mark.parametrize("case", list(CASES))
def test_constant_input_converges_to_the_stated_dc_gain(case: str) -> None:
    den = make(case)
    c = np.array([math.radians(2.0), -math.radians(0.5)])
    xs = np.broadcast_to(c, (4000, 2, 2)).copy()
    ys = den.process(xs)
    np.testing.assert_allclose(ys[-1], den.dc_gain() * xs[-1], rtol=1e-9, atol=1e-15)
    d = den.describe()
    assert d["name"] == den.name and math.isfinite(d["latency_s"]) and d["dc_gain"] == pytest.approx(den.dc_gain())
    assert den.latency_s >= 0.0


@pytest.mark.parametrize("case", list(CASES))
def test_a_huge_input_gives_a_finite_output(case: str) -> None:
    den = make(case)
    rng = np.random.default_rng(1)
    big = math.radians(1e6)
    xs = big * np.sign(rng.standard_normal((1000, 2, 2)))
    xs[:300] = big
    ys = den.process(xs)
    assert np.isfinite(ys).all()
    assert np.abs(ys).max() < 100 * big


@pytest.mark.parametrize("case", [c for c in CASES if not REGISTRY[registry_name(c)].offline])
def test_causal_process_equals_the_step_loop(case: str) -> None:
    den = make(case)
    xs = np.random.default_rng(2).standard_normal((600, 3, 2)) * 0.02
    ys = den.process(xs)
    den.reset(3, 2)
    steps = np.array([den.step(x) for x in xs])
    np.testing.assert_array_equal(ys, steps)
    # causal: the future does not change the past
    xs2 = xs.copy()
    xs2[400:] += 1.0
    np.testing.assert_array_equal(den.process(xs2)[:400], ys[:400])


@pytest.mark.parametrize("case", list(CASES))
def test_a_denoiser_survives_pickling(case: str) -> None:
    den = make(case)
    xs = np.random.default_rng(7).standard_normal((300, 2, 2)) * 0.02
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(den)).process(xs), den.process(xs))


@pytest.mark.parametrize("case", [c for c in CASES if not REGISTRY[registry_name(c)].offline])
def test_a_bad_run_does_not_touch_the_others_of_its_batch(case: str) -> None:
    den = make(case)
    xs = np.random.default_rng(3).standard_normal((300, 3, 2)) * 0.02
    den.reset(3, 2)
    clean = np.array([den.step(x) for x in xs])
    xs[100, 1, 0] = np.nan
    den.reset(3, 2)
    dirty = np.array([den.step(x) for x in xs])
    np.testing.assert_array_equal(dirty[:, [0, 2]], clean[:, [0, 2]])
    assert not np.isfinite(dirty[100, 1, 0])


@pytest.mark.parametrize("case", [c for c in CASES if isinstance(make(c), LTIDenoiser)])
def test_lti_transfer_function_is_its_state_space(case: str) -> None:
    den = make(case)
    x = np.zeros((64, 1, 2))
    x[0] = 1.0
    imp = den.process(x)[:, 0, 0]
    tf = den.transfer_function()
    num, dnm = (np.asarray(v, dtype=float).ravel() for v in control.tfdata(tf)[:2])
    num = np.concatenate([np.zeros(dnm.size - num.size), num])
    ref = scipy.signal.lfilter(num, dnm, x[:, 0, 0])
    np.testing.assert_allclose(imp, ref, atol=1e-12)
    fr = frequency_response(den, [1.0, 5.0, 20.0])
    assert fr.method == "transfer function"


def test_measured_response_agrees_with_the_transfer_function() -> None:
    den = make("notch")
    exact = frequency_response(den, [5.0, 20.0, 120.0])

    class Opaque:  # the same filter seen only through process
        sample_hz = FS
        n_axes = 2

        def process(self, xs):
            return den.process(xs)

    meas = frequency_response(Opaque(), [5.0, 20.0, 120.0])
    assert meas.method == "measured"
    np.testing.assert_allclose(meas.gain, exact.gain, rtol=1e-6)
    np.testing.assert_allclose(meas.phase_lag_deg, exact.phase_lag_deg, atol=1e-4)


# ----------------------------------------------------------------------------- notch


def test_notch_kills_its_frequency_and_keeps_dc() -> None:
    den = NotchDenoiser(NotchParams(frequency_hz=120.0, width_hz=20.0), FS)
    fr = frequency_response(den, [0.0, 120.0, 110.0, 130.0])
    assert fr.gain[0] == pytest.approx(1.0, abs=1e-12)
    assert fr.gain[1] < 1e-9
    # -3 dB edges at f0 -+ width/2 (bilinear design: the edges are exact in z)
    np.testing.assert_allclose(fr.gain[2:], 1 / math.sqrt(2), rtol=0.02)
    assert den.describe()["quality"] == pytest.approx(6.0)


@pytest.mark.parametrize(
    "params, match",
    [({"frequency_hz": 600.0, "width_hz": 10.0}, "Nyquist"), ({"frequency_hz": 20.0, "width_hz": 50.0}, "too wide")],
)
def test_notch_refuses_impossible_settings(params: dict, match: str) -> None:
    with pytest.raises(DenoiserSpecError, match=match):
        make_denoiser(DenoiserConfig(name="notch", params=params), FS)


# ------------------------------------------------------------------------ registry


def test_the_offline_wavelet_is_refused_in_the_loop() -> None:
    with pytest.raises(DenoiserSpecError, match="offline"):
        make_denoiser(DenoiserConfig(name="wavelet"), FS)
    for name in ("kalman-ar2", "notch", "wavelet-causal"):
        assert name in REGISTRY


# ------------------------------------------------------------------------ in the loop


def _ar2(a: tuple[float, float], sw: float, n: int, seed: int) -> np.ndarray:
    w = np.random.default_rng(seed).normal(0.0, sw, n + 500)
    return scipy.signal.lfilter([1.0], [1.0, -a[0], -a[1]], w)[500:]


def test_ar2_fit_recovers_known_coefficients_and_eq16_variance() -> None:
    a, sw = (1.5, -0.75), 0.3
    x = _ar2(a, sw, 40_000, 4)
    fit = fit_ar(x, 2)
    # asymptotic std of the coefficient estimates: sqrt((1 - a2^2) / N) ~ 0.0033
    np.testing.assert_allclose(fit.coefficients, a, atol=0.015)
    assert fit.driving_std == pytest.approx(sw, rel=0.02)
    assert fit.n_residuals == x.size - 2
    # eq. 16 literally
    c1, c2 = fit.coefficients
    xc = x - x.mean()
    r = xc[2:] - c1 * xc[1:-1] - c2 * xc[:-2]
    assert fit.residual_variance == pytest.approx(float(r @ r) / (x.size - 2), rel=1e-10)
    assert np.all(np.abs(fit.roots) < 1)


def test_order_selection_finds_two() -> None:
    x = _ar2((1.2, -0.5), 1.0, 20_000, 5)
    sel = select_order(x, 6, criterion="bic")
    assert sel.best_order == 2, {p: f.bic for p, f in sel.fits.items()}
    assert {f.n_residuals for f in sel.fits.values()} == {x.size - 6}
    # AIC is not consistent (it may overfit) but never underfits a clear AR(2)
    assert select_order(x, 6, criterion="aic").best_order >= 2
    with pytest.raises(ValueError, match="unknown criterion"):
        select_order(x, 3, criterion="hqc")


def test_ar_fit_refuses_bad_records() -> None:
    x = _ar2((1.2, -0.5), 1.0, 100, 6)
    x[17] = np.nan
    with pytest.raises(DivergenceError, match="index 17"):
        fit_ar(x)
    with pytest.raises(ValueError, match="too short"):
        fit_ar(np.ones(4), 2)
    with pytest.raises(ValueError, match="1-D"):
        fit_ar(np.ones((10, 2)))
