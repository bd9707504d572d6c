"""The shared number bound (``models.base.schema``): every float 0 or 1e-12..1e12 in
magnitude and every integer at most 1e12, wherever it sits (tuples, lists, dict values at
any depth, a plug-in's parameters that are not a StrictModel), the refusal naming the
element; the adversary's 1e300 inside a tuple was an OverflowError (exit 3)."""

from __future__ import annotations

import pytest
from pydantic import BaseModel

from models.base.errors import ScenarioError
from models.base.schema import insane_number
from sim.core.scenario import load_scenario
from tests.paths import DATA

MINIMAL = DATA / "scenarios" / "minimal.yaml"
BIG_INT = 10**50


class PlainParams(BaseModel):
    """A plug-in's parameters as a plain pydantic model (not a StrictModel)."""

    corner_hz: float = 1e300
    taps: int = 3


def test_insane_number_finds_the_element_and_names_it() -> None:
    assert insane_number((0.0, 1e300, 0.0)) == ("1", 1e300)
    assert insane_number({"a": [1.0, {"b": 1e-300}]}) == ("a.1.b", 1e-300)
    assert insane_number({"order": BIG_INT}) == ("order", BIG_INT)
    assert insane_number(PlainParams()) == ("corner_hz", 1e300)  # its default, too
    assert insane_number(PlainParams(corner_hz=5.0, taps=BIG_INT)) == ("taps", BIG_INT)
    # inside the bound: 0, the ends of the range, booleans, strings
    assert insane_number([0.0, 1e-12, -1e12, 10**12, True, "1e300", None]) is None


@pytest.mark.parametrize(
    ("sets", "key"),
    [
        (["gimbal.imbalance_m=[0, 1e300, 0]"], "gimbal.imbalance_m.1"),
        ([f"seed={BIG_INT}"], "seed"),
        ([f"output.record_seed_index={BIG_INT}"], "output.record_seed_index"),
        (["gyro.noise={model: ar, coefficients: [0.5, 1e300], driving_std_dps: 1e-3, sample_hz: 100}"],
         "gyro.noise.coefficients.1"),
        (["denoiser={name: lowpass, params: {cutoff_hz: 1e-300}}"], "denoiser.params.cutoff_hz"),
        ([f"denoiser={{name: lowpass, params: {{order: {BIG_INT}}}}}"], "denoiser.params.order"),
        (["blocks={prefilter: {cutoff_hz: [1e-300]}}"], "blocks.prefilter.cutoff_hz.0"),
        (["disturbance.base_rate.random=[{axis: roll, psd: [[1, 0.01], [10, 1e13]]}]"],
         "disturbance.base_rate.random.0.psd.1.1"),
    ],
)  # fmt: skip
def test_every_field_type_is_bounded(sets: list[str], key: str) -> None:
    with pytest.raises(ScenarioError, match="outside the sane range") as err:
        load_scenario(MINIMAL, sets)
    assert err.value.key == key
    assert len(err.value.one_line()) < 400  # a 51-digit integer is quoted %g-style
