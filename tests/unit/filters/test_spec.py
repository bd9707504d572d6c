"""The denoiser spec's splitting: ``:`` and ``,`` inside brackets, braces or quotes belong to a
value (list- and mapping-valued parameters on the command line), and the formatter's round trip."""

from __future__ import annotations

import pytest

from filters.spec import SpecError, format_denoiser_spec, parse_denoiser_spec, spec_overrides, split_denoiser_specs


@pytest.mark.parametrize(
    "text, specs",
    [
        ("none,wavelet-causal:thresholds_dps=[0.1,0.05]", ["none", "wavelet-causal:thresholds_dps=[0.1,0.05]"]),
        ("a:x=[[1,2],[3]],b", ["a:x=[[1,2],[3]]", "b"]),
        ("a:m={k: 1, j: [2, 3]},b:y=2", ["a:m={k: 1, j: [2, 3]}", "b:y=2"]),
        ('a:s="x,y",b', ['a:s="x,y"', "b"]),
        ("a:s='x,y',b", ["a:s='x,y'", "b"]),
        ("a:s='it''s, so',b", ["a:s='it''s, so'", "b"]),
        ("a:s=it's,b", ["a:s=it's", "b"]),  # an apostrophe inside a plain scalar opens no quote
        (",,,", []),
    ],
)
def test_split_keeps_brackets_braces_and_quotes_whole(text: str, specs: list[str]) -> None:
    assert split_denoiser_specs(text) == specs


@pytest.mark.parametrize(
    "spec, name, params",
    [
        (
            "wavelet-causal:thresholds_dps=[0.1,0.05]:levels=2",
            "wavelet-causal",
            {"thresholds_dps": [0.1, 0.05], "levels": 2},
        ),
        (
            "kalman-colored:plants=[{inertia_kgm2: 0.02, amplifier: voltage}]:noise_model=none",
            "kalman-colored",
            {"plants": [{"inertia_kgm2": 0.02, "amplifier": "voltage"}], "noise_model": "none"},
        ),
        ('x:label="a:b,c":n=1', "x", {"label": "a:b,c", "n": 1}),
        ("x:label='12:30'", "x", {"label": "12:30"}),
        ('x:label="say \\"hi\\": ok"', "x", {"label": 'say "hi": ok'}),
    ],
)
def test_a_colon_inside_a_value_is_the_value_s(spec: str, name: str, params: dict) -> None:
    assert parse_denoiser_spec(spec) == (name, params)


@pytest.mark.parametrize(
    "spec, match",
    [
        ("x:l=[1,2", r"unclosed bracket '\['"),
        ("x:l=[1}", r"'}' closes a bracket of another kind"),
        ("x:l=1]", r"']' without its opening bracket"),
        ('x:s="ab', r'unclosed quote "'),
        ("x:t=1:30", r"parameter '30' is not key=value \(quote a value that holds ':' or ','\)"),
    ],
)
def test_unbalanced_specs_are_refused(spec: str, match: str) -> None:
    with pytest.raises(SpecError, match=match):
        split_denoiser_specs(spec)
        parse_denoiser_spec(spec)


PARAMS = {
    "thresholds_dps": [0.1, 0.05],
    "plants": [{"inertia_kgm2": 0.02, "amplifier": "voltage", "label": "a, b: c"}],
    "label": "a:b,c",
    "quote": 'it\'s "x"',
    "number_as_text": "80",
    "empty": "",
    "line": "a\nb",
    "none": None,
    "flag": True,
    "small": 1e-5,
}


def test_format_round_trips_through_parse_and_split() -> None:
    """format -> parse gives the same parameters (types too); a list of formatted specs
    joined by commas splits back into them."""
    spec = format_denoiser_spec("x", PARAMS)
    assert "\n" not in spec
    name, got = parse_denoiser_spec(spec)
    assert name == "x" and got == PARAMS
    assert all(type(got[k]) is type(v) for k, v in PARAMS.items())
    other = format_denoiser_spec("lowpass", {"cutoff_hz": 80})
    assert split_denoiser_specs(f"{spec},{other},none") == [spec, other, "none"]


def test_a_spec_s_parameters_reach_the_scenario_as_they_were_given() -> None:
    """parse -> spec_overrides -> --set parsing: the values compare's configurations get."""
    from sim.core.scenario import parse_set

    _, params = parse_denoiser_spec(format_denoiser_spec("x", PARAMS))
    for item in spec_overrides(params):
        path, value = parse_set(item)
        assert path[:2] == ["denoiser", "params"]
        assert value == PARAMS[path[2]] and type(value) is type(PARAMS[path[2]])


def test_compare_gives_a_list_valued_parameter_to_the_denoiser() -> None:
    """``--denoisers`` with a list value: one configuration per spec, whose overrides load
    and build the denoiser with that list (the compare path, without its simulation)."""
    from filters.registry import make_denoiser
    from sim.core.scenario import load_scenario
    from sim.studies.compare import denoiser_configs
    from tests.paths import DATA

    text = "none,wavelet-causal:thresholds_dps=[0.1,0.05]:levels=2,lowpass:cutoff_hz=80"
    configs = denoiser_configs(split_denoiser_specs(text))
    assert list(configs) == ["none", "wavelet-causal:thresholds_dps=[0.1,0.05]:levels=2", "lowpass:cutoff_hz=80"]
    scn = load_scenario(
        DATA / "scenarios" / "minimal.yaml", configs["wavelet-causal:thresholds_dps=[0.1,0.05]:levels=2"]
    )
    den = make_denoiser(scn.denoiser, scn.control_hz)
    assert den.params.thresholds_dps == [0.1, 0.05] and den.params.levels == 2
