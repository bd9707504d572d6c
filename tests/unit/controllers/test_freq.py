"""controllers.freq against independent oracles: closed forms, python-control's own
evaluation, synthetic sines of known amplitude and phase."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from controllers.freq import (
    BANDWIDTH_LEVEL,
    bandwidth_peak,
    freq_resp,
    freq_resp_batch,
    margins,
    margins_from_data,
    phasors,
    sine_grid,
    unwrapped_phase_deg,
)

T = 1e-3  # sampling period of the discrete examples, s


def _first_order(a: float) -> control.StateSpace:
    """``H(z) = (1 - a) / (z - a)``: unit DC gain."""
    return control.tf2ss(control.tf([1 - a], [1, -a], T))


def _delayed_integrator(k: float, d: int) -> control.StateSpace:
    """Loop ``L(z) = k T z^-d / (z - 1)``."""
    return control.tf2ss(control.tf([k * T], np.r_[1.0, -1.0, np.zeros(d)], T))


# ------------------------------------------------------------------ frequency response


def test_freq_resp_of_a_first_order_system_is_its_closed_form() -> None:
    a = 0.9
    f = np.geomspace(0.1, 499.0, 300)
    z = np.exp(2j * np.pi * f * T)
    want = (1 - a) / (z - a)
    np.testing.assert_allclose(freq_resp(_first_order(a), 2 * np.pi * f), want, rtol=1e-12)
    np.testing.assert_allclose(freq_resp_batch(_first_order(a), f)[:, 0, 0], want, rtol=1e-12)


def test_freq_resp_of_a_delay_chain() -> None:
    """A pure delay ``z^-3``: a defective (nilpotent) ``A``."""
    sys = control.ss(np.diag([1.0, 1.0], -1), [[1.0], [0], [0]], [[0, 0, 1.0]], [[0.0]], T)
    f = np.linspace(1.0, 490.0, 50)
    want = np.exp(-3j * 2 * np.pi * f * T)
    np.testing.assert_allclose(freq_resp(sys, 2 * np.pi * f), want, rtol=1e-12)
    np.testing.assert_allclose(freq_resp_batch(sys, f)[:, 0, 0], want, rtol=1e-12)


def test_freq_resp_batch_matches_python_control_on_a_mimo_system() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 6))
    a *= 0.95 / max(abs(np.linalg.eigvals(a)))
    sys = control.ss(a, rng.normal(size=(6, 3)), rng.normal(size=(2, 6)), rng.normal(size=(2, 3)), T)
    f = np.geomspace(0.5, 450.0, 40)
    want = np.moveaxis(np.asarray(sys(np.exp(2j * np.pi * f * T))), -1, 0)
    np.testing.assert_allclose(freq_resp_batch(sys, f, chunk=7), want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(freq_resp(sys[1, 2], 2 * np.pi * f, chunk=7), want[:, 1, 2], rtol=1e-9, atol=1e-12)


def test_freq_resp_of_a_static_gain() -> None:
    sys = control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[2.5]], T)
    assert np.all(freq_resp(sys, [1.0, 10.0]) == 2.5)
    assert np.all(freq_resp_batch(sys, np.array([1.0, 10.0])) == 2.5)


# ------------------------------------------------------------------------ measured data


def test_phasors_of_known_sines_with_offset_and_trend() -> None:
    fs, n = 1000.0, 4000
    t = 3.0 + np.arange(n) / fs  # a record that does not start at 0
    freqs = sine_grid(1.0, 100.0, 8, 1.0 / (n / fs))
    amp = np.linspace(0.5, 2.0, freqs.size)
    ph = np.linspace(-2.5, 2.5, freqs.size)
    x = sum(A * np.sin(2 * np.pi * f * t + p) for A, p, f in zip(amp, ph, freqs, strict=True))
    x = x + 0.3 + 0.05 * t
    got = phasors(x, t, freqs)
    np.testing.assert_allclose(np.abs(got), amp, rtol=1e-9)
    np.testing.assert_allclose(np.angle(got), ph, atol=1e-9)
    # one fit per column
    both = phasors(np.column_stack([x, 2 * x]), t, freqs)
    assert both.shape == (freqs.size, 2)
    np.testing.assert_allclose(both[:, 1], 2 * got, rtol=1e-9)
    # without the trend term: exact for an offset alone
    y = 1.2 * np.cos(2 * np.pi * 5.0 * t) - 0.7
    assert phasors(y, t, [5.0], trend=False)[0] == pytest.approx(1.2j, abs=1e-10)


def test_sine_grid_lines_have_whole_periods() -> None:
    df = 1.0 / 8.0
    f = sine_grid(0.5, 450.0, 140, df)
    assert np.all(np.diff(f) > 0) and f[0] > 0
    np.testing.assert_allclose(f / df, np.round(f / df), atol=1e-9)
    assert sine_grid(0.01, 1.0, 5, 1.0).tolist() == [1.0]  # 0 dropped, duplicates merged


# ------------------------------------------------------------------------------ margins


def _closed_form_margins(k: float, d: int) -> dict[str, float]:
    """``L = k T z^-d / (z - 1)``, ``theta = w T``: ``|L| = k T / (2 sin(theta/2))``,
    ``arg L = -(pi/2 + theta/2 + d theta)``."""
    th_c = 2 * math.asin(k * T / 2)
    th_180 = math.pi / (2 * d + 1)
    return {
        "crossover_hz": th_c / (2 * math.pi * T),
        "phase_margin_deg": math.degrees(math.pi / 2 - (d + 0.5) * th_c),
        "gain_margin_db": 20 * math.log10(2 * math.sin(th_180 / 2) / (k * T)),
        "phase_crossover_hz": th_180 / (2 * math.pi * T),
    }


@pytest.mark.parametrize("k,d", [(100.0, 2), (300.0, 1), (40.0, 5)])
def test_margins_of_a_delayed_integrator_are_its_closed_form(k: float, d: int) -> None:
    want = _closed_form_margins(k, d)
    loop = _delayed_integrator(k, d)
    got = margins(loop)
    for key, v in want.items():
        assert got[key] == pytest.approx(v, rel=1e-7), key
    gm, pm, wpc, wgc = control.margin(loop)
    assert got["phase_margin_deg"] == pm and got["crossover_hz"] == wgc / (2 * math.pi)
    # the same figures from the response on a grid (measured data)
    f = np.geomspace(0.1, 499.0, 600)
    data = margins_from_data(f, freq_resp(loop, 2 * np.pi * f))
    assert data["crossover_hz"] == pytest.approx(want["crossover_hz"], rel=1e-5)
    assert data["phase_margin_deg"] == pytest.approx(want["phase_margin_deg"], abs=1e-3)
    assert data["gain_margin_db"] == pytest.approx(want["gain_margin_db"], abs=1e-3)
    assert data["phase_crossover_hz"] == pytest.approx(want["phase_crossover_hz"], rel=1e-4)
    # the order of the grid does not matter
    rev = margins_from_data(f[::-1], freq_resp(loop, 2 * np.pi * f[::-1]))
    assert rev == pytest.approx(data)


def test_margins_of_an_integrator_have_no_phase_crossover() -> None:
    wc = 2 * math.pi * 20.0
    got = margins(control.tf([wc], [1.0, 0.0]))
    assert got["crossover_hz"] == pytest.approx(20.0, rel=1e-12)
    assert got["phase_margin_deg"] == pytest.approx(90.0, abs=1e-9)
    assert got["gain_margin_db"] == math.inf and math.isnan(got["phase_crossover_hz"])
    f = np.geomspace(1.0, 1000.0, 200)
    data = margins_from_data(f, wc / (2j * np.pi * f))
    assert data["crossover_hz"] == pytest.approx(20.0, rel=1e-6)
    assert data["phase_margin_deg"] == pytest.approx(90.0, abs=1e-6)
    assert data["gain_margin_db"] == math.inf


# ------------------------------------------------------------------ bandwidth and peak


def test_bandwidth_of_a_first_order_loop() -> None:
    fb = 25.0
    f = np.geomspace(0.1, 1000.0, 2000)
    got = bandwidth_peak(f, 1.0 / (1.0 + 1j * f / fb))
    assert got["bandwidth_hz"] == pytest.approx(fb, rel=1e-5)
    assert got["resonance_peak_db"] == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize("zeta", [0.2, 0.4, 0.6])
def test_bandwidth_and_peak_of_a_second_order_loop(zeta: float) -> None:
    fn = 10.0
    f = np.geomspace(0.1, 1000.0, 40000)
    s = 1j * f / fn
    got = bandwidth_peak(f, 1.0 / (s * s + 2 * zeta * s + 1.0))
    z2 = zeta * zeta
    want_bw = fn * math.sqrt(1 - 2 * z2 + math.sqrt(4 * z2 * z2 - 4 * z2 + 2))
    want_pk = -20 * math.log10(2 * zeta * math.sqrt(1 - z2))
    assert got["bandwidth_hz"] == pytest.approx(want_bw, rel=1e-6)
    assert got["resonance_peak_db"] == pytest.approx(want_pk, abs=1e-5)


def test_bandwidth_of_a_discrete_first_order_system() -> None:
    """``|(1-a)/(e^{j th} - a)| = 1/sqrt(2)`` at ``cos th = (1 + a^2 - 2 (1-a)^2) / (2a)``."""
    a = 0.8
    th = math.acos((1 + a * a - 2 * (1 - a) ** 2) / (2 * a))
    w = np.logspace(-1, math.log10(math.pi / T * 0.999), 4000)
    got = bandwidth_peak(w / (2 * math.pi), freq_resp(_first_order(a), w))
    assert got["bandwidth_hz"] == pytest.approx(th / (2 * math.pi * T), rel=1e-5)


def test_bandwidth_edge_cases() -> None:
    f = np.array([1.0, 2.0, 4.0, 8.0])
    # never falls below -3 dB on the grid
    assert math.isnan(bandwidth_peak(f, np.array([1.0, 1.2, 0.9, 0.8]))["bandwidth_hz"])
    # the peak itself below the level: the peak's frequency
    assert bandwidth_peak(f, np.array([0.1, 0.5, 0.3, 0.2]))["bandwidth_hz"] == 2.0
    # a fall from the peak straight through the level: interpolated in (log f, dB)
    got = bandwidth_peak(f, np.array([1.0, 1.0, 1.0, 0.5]))["bandwidth_hz"]
    s = 20 * math.log10(BANDWIDTH_LEVEL) / (20 * math.log10(0.5))
    assert got == pytest.approx(4.0 * 2.0**s, rel=1e-12)


def test_unwrapped_phase_of_an_integrator_with_delay() -> None:
    f = np.geomspace(0.1, 100.0, 500)
    tau = 0.01
    ph = unwrapped_phase_deg(np.exp(-2j * np.pi * f * tau) / (2j * np.pi * f))
    np.testing.assert_allclose(ph, -90.0 - 360.0 * f * tau, atol=1e-9)
