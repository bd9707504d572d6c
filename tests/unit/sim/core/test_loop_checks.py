"""A run whose linear loop is unstable or nearly so says so (the table's ``loop`` row and
``WARNING`` lines, ``loop_warnings`` in metrics.json), an unstable linear model predicts
nothing, and a prediction whose linearisation is poor (Coulomb friction dominant, a nearly
unstable loop) is marked ``(lin? ...)`` and ``predicted_confidence: low`` with its reason."""

from __future__ import annotations

import math

import pytest
from rich.console import Console

from models.base.errors import ScenarioError
from sim import api
from sim.core.loop_checks import linear_model_stable, loop_warnings, low_confidence_reasons
from sim.core.resolve import resolve_pinned
from sim.output.run_tables import footnotes, metrics_table
from tests.paths import ROOT

QUICK = ROOT / "scenarios" / "quickstart.yaml"
SHORT = ["duration_s=3", "output.recording=false"]


def gains(kp_az: float, kp_el: float = 21.0) -> list[str]:
    return [
        "controller.closed_loop=null",
        f"controller.gains={{azimuth: {{kp: {kp_az}, ki: 4645}}, elevation: {{kp: {kp_el}, ki: 1836}}}}",
    ]


def render(table) -> str:
    con = Console(width=200, record=True)
    con.print(table)
    return con.export_text()


@pytest.fixture(scope="module")
def near_unstable():
    """PM 3 deg, GM 0.5 dB on the azimuth; the elevation is the designed-like loop."""
    return api.simulate(api.resolve(QUICK, [*SHORT, *gains(320.0)]), 1, full_record=False)


@pytest.fixture(scope="module")
def unstable():
    """kp 420 on the azimuth: a closed-loop pole at |z| = 1.05 (PM -11 deg), run as
    ``controller.allow_unstable`` asks."""
    sets = [*SHORT, *gains(420.0), "controller.allow_unstable=true"]
    return api.simulate(api.resolve(QUICK, sets), 1, full_record=False)


def test_an_unstable_loop_is_refused_up_front_naming_the_key_and_the_pole() -> None:
    with pytest.raises(ScenarioError) as err:
        api.resolve(QUICK, [*SHORT, *gains(420.0)])
    e = err.value
    assert e.key == "controller.gains"
    assert "azimuth loop is UNSTABLE with kp=420" in e.message
    assert "s=+51.5" in e.message and "129.1 Hz" in e.message  # the pole, its frequency
    assert "controller.allow_unstable: true" in e.message  # how to proceed


def test_pinned_gains_that_make_a_loop_unstable_are_refused_as_the_configuration() -> None:
    ref = api.resolve(QUICK, SHORT)
    scn = api.load(QUICK, [*SHORT, "denoiser={name: lowpass, params: {cutoff_hz: 2}}"])
    with pytest.raises(ScenarioError, match="pinned here.*UNSTABLE|UNSTABLE.*pinned here") as err:
        resolve_pinned(scn, QUICK, ref)
    assert err.value.key == "controller.gains"
    low2 = [*SHORT, "denoiser={name: lowpass, params: {cutoff_hz: 2}}", "controller.allow_unstable=true"]
    b = resolve_pinned(api.load(QUICK, low2), QUICK, ref)  # allowed: resolved, and unstable
    assert not linear_model_stable(b.loops["azimuth"], b.reports["azimuth"])


def test_a_designed_loop_has_no_warning() -> None:
    r = api.resolve(QUICK, SHORT)
    assert loop_warnings(r.loops, r.reports) == {"azimuth": [], "elevation": []}
    assert all(linear_model_stable(r.loops[a], r.reports[a]) for a in r.loops)  # the cable's neutral pole passes


def test_a_nearly_unstable_loop_is_warned_about_in_the_table_and_the_json(near_unstable) -> None:
    run = near_unstable
    rep = run.resolved.reports["azimuth"]
    assert rep.phase_margin_deg < 30 and rep.gain_margin_db < 6
    doc = run.metrics_dict()
    assert doc["status"] == "ok"
    assert len(doc["loop_warnings"]) == 1 and "azimuth" in doc["loop_warnings"][0]
    assert "nearly unstable" in doc["loop_warnings"][0] and "PM 3.0°" in doc["loop_warnings"][0]
    w = loop_warnings(run.resolved.loops, run.resolved.reports)
    text = render(metrics_table("q", run.metrics_list(), w))
    loop_row = next(line for line in text.splitlines() if line.startswith("│ loop"))
    assert "near-unstable" in loop_row and loop_row.count("ok") == 1
    lines = footnotes(run.metrics_list(), w)
    assert any(line.startswith("[bold red]WARNING[/]: azimuth: the loop is nearly unstable") for line in lines)
    # still a linear model that is stable: a prediction, but of low confidence, and the jitter
    # the model misses is what the warning is about
    m = run.metrics_list()[0]
    az = m["axes"]["azimuth"]
    assert "predicted" in az and az["jitter_rms_urad"] > 3 * az["predicted"]["jitter_rms_urad"]
    assert any("nearly unstable" in r for r in m["predicted_confidence"]["azimuth"]["reasons"])


def test_an_unstable_linear_model_predicts_nothing(unstable) -> None:
    run = unstable
    assert not linear_model_stable(run.resolved.loops["azimuth"], run.resolved.reports["azimuth"])
    m = run.metrics_list()[0]
    assert "predicted" not in m["axes"]["azimuth"]
    assert "predicted" in m["axes"]["elevation"]
    assert "azimuth" not in m.get("predicted_confidence", {})
    assert run.metrics[0].azimuth.predicted is None
    doc = run.metrics_dict()
    assert any("UNSTABLE" in w for w in doc["loop_warnings"])
    # allowed, never "ok": the status says so, with the pole, in metrics.json and the table
    assert doc["status"] == "unstable_linear" and run.status == ("unstable_linear",) and not run.ok
    assert "azimuth: pole at s=+51.5" in doc["reason"] and "allow_unstable" in doc["reason"]
    assert not run.metrics[0].ok and run.metrics[0].status == "unstable_linear"
    rep = run.resolved.reports["azimuth"]
    assert math.isnan(rep.bandwidth_hz)  # no closed-loop bandwidth of an unstable loop
    text = render(metrics_table("q", run.metrics_list(), loop_warnings(run.resolved.loops, run.resolved.reports)))
    jit = next(line for line in text.splitlines() if line.startswith("│ jitter RMS"))
    assert jit.count("(lin") == 1  # the elevation's only
    assert "UNSTABLE" in next(line for line in text.splitlines() if line.startswith("│ loop"))
    assert "UNSTABLE (linear)" in next(line for line in text.splitlines() if line.startswith("│ status"))


def test_coulomb_dominant_predictions_are_marked_low_confidence() -> None:
    run = api.simulate(
        api.resolve(ROOT / "scenarios" / "vehicle_vibration.yaml", ["duration_s=4.5", "output.recording=false"]),
        1,
        full_record=False,
    )
    m = run.metrics_list()[0]
    el = m["predicted_confidence"]["elevation"]
    assert el["level"] == "low" and "Coulomb friction dominates" in el["reasons"][0]
    text = render(metrics_table("v", run.metrics_list(), {"azimuth": [], "elevation": []}))
    assert "(lin? " in text and "(lin " not in text
    assert any(line.startswith("(lin? …) elevation: low confidence: Coulomb") for line in footnotes(run.metrics_list()))
    assert run.metrics[0].predicted_confidence == m["predicted_confidence"]
    assert run.metrics[0].as_dict()["predicted_confidence"] == m["predicted_confidence"]


def test_without_coulomb_friction_the_predictions_are_of_normal_confidence() -> None:
    run = api.simulate(api.resolve(ROOT / "scenarios" / "paper_rate_noise.yaml", SHORT), 1, full_record=False)
    m = run.metrics_list()[0]
    assert "predicted_confidence" not in m and m["axes"]["azimuth"]["predicted"]
    text = render(metrics_table("p", run.metrics_list(), {"azimuth": [], "elevation": []}))
    assert "(lin " in text and "(lin?" not in text


def test_the_friction_ratio_is_against_viscous_plus_back_emf() -> None:
    r = api.resolve(QUICK, SHORT)
    loop, rep = r.loops["elevation"], r.reports["elevation"]
    m = loop.motor
    bemf = (
        m.torque_constant_nm_per_a * m.back_emf_v_s_per_rad / m.resistance_ohm if loop.amplifier == "voltage" else 0.0
    )
    lin = loop.plant.viscous_nms_per_rad + bemf
    assert low_confidence_reasons(loop, rep, 2.9 * lin) == []
    assert len(low_confidence_reasons(loop, rep, 3.1 * lin)) == 1
    assert math.isfinite(lin) and lin > 0


def test_a_negative_gain_margin_of_a_conditionally_stable_loop_counts_by_its_size() -> None:
    """A current-driven inertia under a PI has -180 deg at low frequency: python-control's GM
    is then a reduction margin (-12 dB: 12 dB of gain reduction to instability), no warning."""
    r = api.resolve(QUICK, [*SHORT, "motor.amplifier.mode=current", "motor.amplifier.current_limit_a=2.0"])
    assert r.reports["azimuth"].gain_margin_db < -6
    assert loop_warnings(r.loops, r.reports) == {"azimuth": [], "elevation": []}


def test_analyze_marks_low_confidence_and_the_loop_warnings() -> None:
    from sim.output.analyze_report import print_tables, result_dict
    from sim.studies.analyze import analyze

    res = analyze(QUICK, [*SHORT, *gains(320.0)], simulate_checks=False)
    doc = result_dict(res)
    assert doc["prediction"]["axes"]["elevation"]["confidence"]["level"] == "low"
    assert any(
        "Coulomb friction dominates" in r for r in doc["prediction"]["axes"]["elevation"]["confidence"]["reasons"]
    )
    assert len(doc["loop_warnings"]) == 1 and "azimuth: the loop is nearly unstable" in doc["loop_warnings"][0]
    con = Console(width=200, record=True)
    print_tables(res, con)
    text = con.export_text()
    assert "WARNING: azimuth: the loop is nearly unstable" in text and "low confidence (elevation)" in text
