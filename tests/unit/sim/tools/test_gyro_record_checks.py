"""``fit-gyro`` and ``denoise`` refuse a column that is not a gyro's rate at rest
(``sim.tools.gyro_record_checks``): the time column, a ramp or counter, a constant, values
no gyro measures; a real-looking record passes, and nothing is written for a refused one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from models.base.errors import ScenarioError
from sim.tools import fitgyro
from sim.tools.gyro_record import MIN_SAMPLES, read_record
from sim.tools.gyro_record_checks import MAX_RATE_DPS

FS = 100.0
N = 2000


def _csv(path: Path, cols: dict[str, np.ndarray]) -> Path:
    names = list(cols)
    rows = np.column_stack([cols[c] for c in names])
    lines = ["# fixture", ",".join(names)] + [",".join(repr(float(v)) for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def record(tmp_path: Path) -> Path:
    rng = np.random.default_rng(3)
    k = np.arange(N)
    x = 0.2 + 0.05 * rng.standard_normal(N)
    big = x.copy()
    big[10] = 1e300
    return _csv(
        tmp_path / "rec.csv",
        {
            "t_s": k / FS,
            "gx_dps": x,
            "counter": k.astype(float),
            "falling_dps": 5.0 - 1e-3 * k,
            "flat_dps": np.full(N, 0.125),
            "stepped_dps": np.where(k < N // 2, 0.0, 0.05),  # never decreases: a step, not noise
            "big_dps": big,
            "huge_rps": np.full(N, 1e307) + k,  # overflows to inf in deg/s
            "big_rps": x * 20000.0,  # ~4000 rad/s: beyond any gyro
        },
    )


def test_a_noise_record_passes(record: Path) -> None:
    rec = read_record(record, "gx_dps", FS, "dps")
    assert rec.n_used == N and rec.timing is not None


@pytest.mark.parametrize(
    ("column", "units", "match"),
    [
        ("t_s", "dps", r"'t_s' is the time column, not a rate"),
        ("counter", "dps", r"never decreases: it increases from 0 to 1999 over 2000 rows, like a time stamp"),
        ("falling_dps", "dps", r"never increases: it decreases from 5 to 3\.001"),
        ("flat_dps", "dps", r"is constant \(0\.125 deg/s in all 2000 samples analysed\)"),
        ("stepped_dps", "dps", r"never decreases"),
        (
            "big_dps",
            "dps",
            rf"line 13 \(data row 11\): 1e\+300 deg/s .* beyond any gyro's range \(\|rate\| <= {MAX_RATE_DPS:g}",
        ),
        ("huge_rps", "rps", r"data row 1\): inf deg/s"),
        ("big_rps", "rps", r"or --units is wrong"),
    ],
)
def test_not_a_rate_at_rest_is_refused(record: Path, column: str, units: str, match: str) -> None:
    with pytest.raises(ScenarioError, match=match) as err:
        read_record(record, column, FS, units)
    assert err.value.key == "--column" and err.value.file == str(record)


def test_the_rest_flag_is_not_a_rate(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    f = _csv(tmp_path / "b.csv", {"gz_dps": rng.standard_normal(3 * N), "movement": np.zeros(3 * N)})
    with pytest.raises(ScenarioError, match=r"'movement' is the rest flag"):
        read_record(f, "movement", FS, "dps")


def test_too_few_samples_states_the_minimum(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    f = _csv(tmp_path / "s.csv", {"gz_dps": rng.standard_normal(MIN_SAMPLES - 1)})
    with pytest.raises(ScenarioError, match=rf"{MIN_SAMPLES - 1} samples, the fit needs at least {MIN_SAMPLES}"):
        read_record(f, "gz_dps", FS, "dps")


def test_fit_gyro_on_the_time_ramp_writes_nothing(record: Path) -> None:
    out = record.parent / "out"
    for column in ("t_s", "counter"):
        with pytest.raises(ScenarioError):
            fitgyro.fit_gyro_main(record, column, FS, "dps", out)
    assert not out.exists()
    assert sorted(p.name for p in record.parent.iterdir()) == ["rec.csv"]


def test_a_column_too_quiet_to_fit_is_refused(tmp_path: Path) -> None:
    """Noise of 1e-200 deg/s (its squares underflow: the fit crashed with 'infs or NaNs' and
    'math domain error'), subnormal values, and an all-NaN column: exit 2 naming the column."""
    rng = np.random.default_rng(5)
    k = np.arange(N)
    for scale, tag in ((1e-200, r"deg/s\)"), (1e-310, r"deg/s \(subnormal values\)\)"), (1e-10, r"deg/s\)")):
        f = _csv(tmp_path / "quiet.csv", {"t_s": k / FS, "gx_dps": scale * (1 + 0.5 * rng.standard_normal(N))})
        says = rf"noise of .* deg/s .*{tag}, below 1e-09 deg/s: too small to fit"
        with pytest.raises(ScenarioError, match=says) as e:
            read_record(f, "gx_dps", FS, "dps")
        assert e.value.key == "--column" and "'gx_dps'" in e.value.message
    nan = _csv(tmp_path / "nan.csv", {"t_s": k / FS, "gx_dps": np.full(N, np.nan)})
    with pytest.raises(ScenarioError, match=r"every value of column 'gx_dps' \(2000 data rows\) is not finite"):
        read_record(nan, "gx_dps", FS, "dps")


def test_the_sample_rate_is_bounded_and_a_failing_fit_is_one_line(tmp_path: Path) -> None:
    f = _csv(tmp_path / "x.csv", {"gx_dps": 0.1 * np.random.default_rng(6).standard_normal(N)})
    for hz in (1e300, 1e-300):
        with pytest.raises(ScenarioError, match="outside the sane range") as e:
            read_record(f, "gx_dps", hz, "dps")
        assert e.value.key == "--sample-hz"
    from sim.tools.denoise_signals import fit_ar2_floor
    from sim.tools.gyro_record_checks import fit_failures

    rec = read_record(f, "gx_dps", 1e12, "dps")  # within the bound; the AR(2) fit cannot start there
    with pytest.raises(ScenarioError, match=r"at --sample-hz 1e\+12 cannot be fitted \(ValueError: math domain") as e:
        with fit_failures(f, "gx_dps", 1e12):
            fit_ar2_floor(rec.segments[0], 1e12)
    assert e.value.key == "--column"


def test_denoise_needs_a_rate_above_its_study_frequencies(tmp_path: Path) -> None:
    from sim.tools.denoise_study import MIN_SAMPLE_HZ, run_study

    f = _csv(tmp_path / "x.csv", {"gx_dps": 0.1 * np.random.default_rng(7).standard_normal(N)})
    assert MIN_SAMPLE_HZ == 40.0
    with pytest.raises(ScenarioError, match=r"40 Hz is not above 40 Hz") as e:
        run_study([f], "gx_dps", 40.0, "dps", ["none"])
    assert (e.value.file, e.value.key) == ("denoise", "--sample-hz")


@pytest.mark.parametrize("value", ["1_000", "\u0661\u0662", "\uff11"])  # Python's float() reads each of these
def test_only_plain_decimal_numbers_are_read(tmp_path: Path, value: str) -> None:
    rng = np.random.default_rng(6)
    rows = [repr(float(v)) for v in rng.standard_normal(MIN_SAMPLES + 10)]
    rows[5] = value
    f = tmp_path / "r.csv"
    f.write_text("gz_dps\n" + "\n".join(rows) + "\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=rf"line 7 \(data row 6\): '{value}' in column 'gz_dps' is not a number"):
        read_record(f, "gz_dps", FS, "dps")


def test_a_column_name_given_twice_is_refused(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    x = rng.standard_normal(MIN_SAMPLES + 10)
    f = tmp_path / "d.csv"
    f.write_text("t_s,gz,gz\n" + "".join(f"{i / FS!r},{float(v)!r},{float(v)!r}\n" for i, v in enumerate(x)))
    with pytest.raises(ScenarioError, match="the column name 'gz' is given twice"):
        read_record(f, "gz", FS, "dps")
