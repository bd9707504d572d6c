"""``--set`` on keys that a preset provides."""

from __future__ import annotations

import pytest

from models.base.errors import ScenarioError
from sim.core.scenario import load_scenario

QS = "scenarios/quickstart.yaml"


def test_set_one_noise_term_of_a_preset() -> None:
    s = load_scenario(QS, ["gyro.noise.noise_density_dps_rthz=0.02"])
    assert s.gyro.noise.model == "ieee"
    assert s.gyro.noise.noise_density_dps_rthz == 0.02
    assert s.gyro.noise.bias_instability_dph == pytest.approx(37.95)  # kept from adis16405


def test_set_a_term_of_the_wrong_noise_model_is_refused() -> None:
    with pytest.raises(ScenarioError, match=r"gyro\.noise"):
        load_scenario(QS, ["gyro.noise.coefficients=[0.5]"])
