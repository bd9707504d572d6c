"""Numbers in messages are plain (``models.base.errors.number``, ``excerpt``): numpy 2's
``repr`` of a scalar is ``np.float64(0.497)``, which a message must never show (fit-gyro's
"time does not increase" said so)."""

from __future__ import annotations

import numpy as np

from models.base.errors import excerpt, number


def test_number_is_plain_and_reads_back() -> None:
    assert number(np.float64(0.497)) == "0.497"
    assert number(np.float32(0.5)) == "0.5"
    assert number(np.int64(7)) == "7" and number(0.0) == "0"
    assert number(1000.0001) == "1000.0001"  # %g would say 1000: not the value
    for x in (1e-300, 1e12, 0.1 + 0.2, -2.5e-7, float("inf")):
        assert float(number(x)) == x
    assert "np." not in number(np.float64(3.0))


def test_an_excerpt_of_numpy_values_is_plain() -> None:
    assert excerpt([np.float64(0.5), np.int64(3)]) == "[0.5, 3]"
    assert excerpt(np.float64(2.0)) == "2.0"
    assert "np." not in excerpt({"a": (np.float64(1.5),)})


def test_the_time_column_message_shows_plain_numbers(tmp_path) -> None:
    """The reproducer: a time column that goes back."""
    import pytest

    from models.base.errors import ScenarioError
    from sim.tools.gyro_record import read_record

    rows = [f"{i * 0.001:.3f},{i % 5}" for i in range(2000)]
    rows[1200] = f"0.1,{1}"
    f = tmp_path / "back.csv"
    f.write_text("t_s,gz\n" + "\n".join(rows) + "\n")
    with pytest.raises(ScenarioError) as err:
        read_record(f, "gz", 1000.0, "dps")
    assert "time does not increase (1.199 -> 0.1)" in err.value.message, err.value.message
    assert "np." not in err.value.one_line()
