"""``compare``'s own inputs refused before any run: a recorded seed index outside the batch."""

from __future__ import annotations

import pytest

from models.base.errors import ScenarioError
from sim.studies.compare import run_compare
from tests.paths import DATA

MINIMAL = DATA / "scenarios" / "minimal.yaml"


def test_record_seed_index_outside_the_batch_is_refused() -> None:
    with pytest.raises(ScenarioError, match=r"2 is not a run of the batch: 2 seeds are runs 0 to 1") as err:
        run_compare(MINIMAL, ["none"], 2, ["output.record_seed_index=2"])
    assert err.value.key == "output.record_seed_index" and err.value.file == str(MINIMAL)
