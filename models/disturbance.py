"""Base-motion disturbance generators: the vehicle's prescribed angular rate and vibration.

The vehicle (the gimbal's base) follows a prescribed motion: an angular rate about its
three axes (roll, pitch, yaw = about vehicle x, y, z) and, optionally, a linear vibration
along x, y, z.  The simulator drives the base joints with stiff velocity servos, so this
module produces velocity *commands*, one per control tick.

Sampling semantics
------------------
Every array is sampled at the control ticks ``t_k = k / control_hz`` (``k = 0 .. n-1``,
computed as ``k / control_hz``, never as a running sum) and the servo holds sample ``k``
over ``[t_k, t_{k+1})``.  The value is the continuous-time signal *at* ``t_k`` (a point
sample, not the mean over the tick), so the angle the held command integrates to lags the
continuous one by about half a tick (a phase lag of ``pi f / control_hz`` at frequency
``f``).  Content at or above ``control_hz / 2`` cannot be commanded at the control rate:
a sine there is refused, and the part of a PSD table above ``control_hz / 2`` is dropped
(not aliased).

Components
----------
Components on one axis add up.

* Sines: ``w(t) = A sin(2 pi f t + phi)`` (rate, ``A`` in deg/s).  For a vibration sine
  the acceleration is ``a(t) = A sin(2 pi f t + phi)`` (``A`` in m/s^2) and the velocity
  command is its exact zero-mean integral ``v(t) = -(A / (2 pi f)) cos(2 pi f t + phi)``,
  so the base oscillates about its start and does not wander off.
* Random: stationary, zero-mean, band-limited Gaussian noise with a given one-sided PSD
  ``S(f)`` (``(deg/s)^2/Hz`` for rates, ``g^2/Hz`` for accelerations, ``g = 9.80665 m/s^2``),
  so that ``var = integral_0^inf S(f) df``.  The table is interpolated log-log between its
  rows and is zero outside its band (see :func:`rate_psd_at`).
* CSV profile (rates only): a recorded or designed rate history, linearly interpolated at
  the ticks (see :class:`RateProfile`).

FFT synthesis of the random components
--------------------------------------
Each random component is synthesised on a circular record of ``N >= n`` samples at
``fs = control_hz`` (``N`` is at least ``8 fs / f_min`` so that the table's lowest band
edge ``f_min`` is resolved by at least 8 bins, capped at ``2**22``) and the first ``n``
samples are used.  Bin ``k`` (``f_k = k fs / N``, ``0 < f_k < fs / 2``) gets a complex
Gaussian coefficient

    X_k = (N / 2) sqrt(P_k) (a_k + j b_k),   a_k, b_k ~ N(0, 1) independent,

with ``P_k = integral of S(f) over [f_k - fs/(2N), f_k + fs/(2N)]`` (computed exactly for
the log-log table), and ``x = irfft(X)``.  Then ``E[x^2] = sum_k P_k``: the variance equals
the integral of the table (less the half bins at DC and at Nyquist, which are left empty:
the mean is zero by construction) and the expected periodogram equals ``S(f)``.  For
a vibration (``S`` in g^2/Hz, times ``g^2``) the velocity coefficients are the
acceleration's divided by ``j 2 pi f_k``, using the same ``a_k, b_k``:

    V_k = -j (N / 2) sqrt(P'_k) (a_k + j b_k),   P'_k = bin integral of S(f) / (2 pi f)^2

(``P'_k = P_k / (2 pi f_k)^2`` up to the curvature inside one bin).  There is no DC term,
so the velocity has zero mean and the base's position stays bounded.

Random streams
--------------
Run ``i`` draws only from streams of ``seeds[i]`` (:func:`models.rng.stream`), one stream
per component, named ``disturbance.rate.random.<axis>.<j>`` and
``disturbance.linear.random.<axis>.<j>`` where ``j`` counts the random components on that
axis in list order.  A batch and the same seeds one by one therefore give identical
arrays, and adding a component on one axis leaves every other axis's noise unchanged.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field, field_validator
from scipy.fft import next_fast_len

from models.base.errors import ScenarioError
from models.base.schema import NonNeg, Pos, StrictModel
from models.rng import stream

__all__ = [
    "AngAxis",
    "LinAxis",
    "ANG_AXES",
    "LIN_AXES",
    "STANDARD_GRAVITY",
    "RateSine",
    "RatePSD",
    "RateProfile",
    "AccelSine",
    "AccelPSD",
    "BaseRateConfig",
    "LinearVibrationConfig",
    "DisturbanceConfig",
    "BaseMotion",
    "base_motion",
    "rate_psd_at",
    "psd_integral",
]

AngAxis = Literal["roll", "pitch", "yaw"]
LinAxis = Literal["x", "y", "z"]
#: Order of the last dimension of :attr:`BaseMotion.rate_rad_s` (about vehicle x, y, z).
ANG_AXES: tuple[str, str, str] = ("roll", "pitch", "yaw")
#: Order of the last dimension of :attr:`BaseMotion.velocity_m_s`.
LIN_AXES: tuple[str, str, str] = ("x", "y", "z")
#: Standard gravity, m/s^2: the ``g`` of the acceleration PSD tables (g^2/Hz).
STANDARD_GRAVITY = 9.80665

_DEG = math.pi / 180.0
_KEY = "disturbance"
#: Longest circular record used for the FFT synthesis of one component (samples).
_MAX_FFT = 2**22
#: At most this many complex spectrum values are held at once (runs are chunked).
_CHUNK_ELEMENTS = 2**23


def _check_table(rows: list[tuple[float, float]]) -> list[tuple[float, float]]:
    freqs = [f for f, _ in rows]
    for i in range(1, len(freqs)):
        if not freqs[i] > freqs[i - 1]:
            raise ValueError(
                f"frequencies must be strictly increasing: row {i} has {freqs[i]} Hz "
                f"after {freqs[i - 1]} Hz"
            )
    return rows


class RateSine(StrictModel):
    """A sinusoidal angular rate ``w(t) = A sin(2 pi f t + phi)`` about one vehicle axis."""

    axis: AngAxis = Field(description="Vehicle axis: roll (x), pitch (y) or yaw (z).")
    amplitude_dps: NonNeg = Field(description="Rate amplitude A, deg/s (zero-to-peak).")
    frequency_hz: Pos = Field(description="Frequency f, Hz; must be below control_hz / 2.")
    phase_deg: float = Field(0.0, description="Phase phi at t = 0, deg.")


class RatePSD(StrictModel):
    """Band-limited Gaussian angular-rate noise about one axis, given by its one-sided PSD."""

    axis: AngAxis = Field(description="Vehicle axis: roll (x), pitch (y) or yaw (z).")
    psd: list[tuple[Pos, NonNeg]] = Field(
        min_length=2,
        description=(
            "Rows (frequency_hz, psd) of the one-sided rate PSD, psd in (deg/s)^2/Hz; at "
            "least 2 rows, frequencies strictly increasing; interpolated log-log between "
            "rows (a segment with a zero end is zero), zero outside the table's band. "
            "Variance = integral of the PSD over frequency."
        ),
    )

    @field_validator("psd")
    @classmethod
    def _rows_increasing(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        return _check_table(v)


class RateProfile(StrictModel):
    """A rate history read from a CSV file, linearly interpolated at the control ticks.

    The file has one header row naming the columns, then one row per sample; blank lines
    and lines whose first cell starts with ``#`` are skipped.  Time is in seconds and is
    taken relative to the first row (a log with absolute time stamps works as is).  Axes
    not named in ``columns`` get no profile.
    """

    file: str = Field(
        min_length=1,
        description="CSV file path; a relative path is taken from the scenario file's folder.",
    )
    time_column: str = Field("time_s", min_length=1, description="Name of the time column, s.")
    columns: dict[AngAxis, str] = Field(
        min_length=1,
        description="Column name of the rate about each axis given, e.g. {roll: p_dps}.",
    )
    units: Literal["dps", "rps"] = Field(
        "dps", description="Units of the rate columns: dps = deg/s, rps = rad/s."
    )
    repeat: bool = Field(
        False,
        description=(
            "Repeat the profile with period (last time - first time) when the run is longer "
            "than the profile; otherwise a profile shorter than the run is an error. For a "
            "seamless loop make the last row equal to the first."
        ),
    )


class AccelSine(StrictModel):
    """A sinusoidal linear acceleration ``a(t) = A sin(2 pi f t + phi)`` along one axis."""

    axis: LinAxis = Field(description="Vehicle axis: x, y or z.")
    amplitude_mps2: NonNeg = Field(description="Acceleration amplitude A, m/s^2 (zero-to-peak).")
    frequency_hz: Pos = Field(description="Frequency f, Hz; must be below control_hz / 2.")
    phase_deg: float = Field(0.0, description="Phase phi of the acceleration at t = 0, deg.")


class AccelPSD(StrictModel):
    """Band-limited Gaussian linear-acceleration noise along one axis (one-sided PSD)."""

    axis: LinAxis = Field(description="Vehicle axis: x, y or z.")
    psd: list[tuple[Pos, NonNeg]] = Field(
        min_length=2,
        description=(
            "Rows (frequency_hz, psd) of the one-sided acceleration PSD, psd in g^2/Hz "
            "(g = 9.80665 m/s^2); at least 2 rows, frequencies strictly increasing; "
            "interpolated log-log, zero outside the table's band."
        ),
    )

    @field_validator("psd")
    @classmethod
    def _rows_increasing(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        return _check_table(v)


class BaseRateConfig(StrictModel):
    """Prescribed angular rate of the vehicle: the sum of all components per axis."""

    sines: list[RateSine] = Field(default_factory=list, description="Sinusoidal rates.")
    random: list[RatePSD] = Field(
        default_factory=list, description="Random rates, each given by its one-sided PSD."
    )
    profile_csv: RateProfile | None = Field(None, description="A rate history from a CSV file.")


class LinearVibrationConfig(StrictModel):
    """Linear vibration of the vehicle, specified as acceleration, commanded as velocity."""

    sines: list[AccelSine] = Field(default_factory=list, description="Sinusoidal accelerations.")
    random: list[AccelPSD] = Field(
        default_factory=list,
        description="Random accelerations, each given by its one-sided PSD in g^2/Hz.",
    )


class DisturbanceConfig(StrictModel):
    """The ``disturbance`` section of a scenario: the motion of the vehicle."""

    base_rate: BaseRateConfig = Field(
        default_factory=BaseRateConfig, description="Angular rate of the vehicle."
    )
    linear_vibration: LinearVibrationConfig = Field(
        default_factory=LinearVibrationConfig, description="Linear vibration of the vehicle."
    )


@dataclass
class BaseMotion:
    """Velocity commands of the base servos at the control ticks ``t_k = k / control_hz``.

    Attributes
    ----------
    rate_rad_s : (n_ticks, n_runs, 3)
        Angular rate of the vehicle in its own frame, rad/s, ordered (roll, pitch, yaw).
    velocity_m_s : (n_ticks, n_runs, 3)
        Linear vibration velocity of the vehicle, m/s, ordered (x, y, z); zero mean.
    """

    rate_rad_s: np.ndarray
    velocity_m_s: np.ndarray


# --------------------------------------------------------------------------- PSD tables


def _table(component: RatePSD | AccelPSD) -> tuple[np.ndarray, np.ndarray]:
    rows = np.asarray(component.psd, dtype=float)
    return rows[:, 0], rows[:, 1]


def rate_psd_at(component: RatePSD | AccelPSD, f: ArrayLike) -> np.ndarray:
    """Evaluate a PSD table at frequencies ``f`` (Hz), in the table's own units.

    Between rows ``i`` and ``i+1`` the table is a power law (straight on log-log axes)::

        S(f) = S_i (f / f_i) ** alpha_i,   alpha_i = ln(S_{i+1} / S_i) / ln(f_{i+1} / f_i)

    A segment with a zero end is zero inside (only its endpoints keep their values), and
    ``S(f) = 0`` outside ``[f_0, f_last]``.

    Parameters
    ----------
    component
        A :class:`RatePSD` ((deg/s)^2/Hz) or :class:`AccelPSD` (g^2/Hz).
    f
        Frequencies, Hz (any shape).

    Returns
    -------
    numpy.ndarray
        ``S(f)``, same shape as ``f``.
    """
    fi, si = _table(component)
    f = np.asarray(f, dtype=float)
    out = np.zeros(f.shape)
    for i in range(len(fi) - 1):
        inside = (f >= fi[i]) & (f <= fi[i + 1])
        if not inside.any():
            continue
        if si[i] > 0 and si[i + 1] > 0:
            alpha = math.log(si[i + 1] / si[i]) / math.log(fi[i + 1] / fi[i])
            out[inside] = si[i] * (f[inside] / fi[i]) ** alpha
        else:
            out[inside] = 0.0
    # The rows themselves keep their values (also where a zero segment meets them).
    for fr, sr in zip(fi, si, strict=True):
        out[f == fr] = sr
    return out


def _segment_power(
    fi: np.ndarray, si: np.ndarray, lo: np.ndarray, hi: np.ndarray, beta: float
) -> np.ndarray:
    """Exact ``integral_lo^hi S(f) f**beta df`` of a log-log table, vectorised over bins."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    total = np.zeros(np.broadcast(lo, hi).shape)
    for i in range(len(fi) - 1):
        if not (si[i] > 0 and si[i + 1] > 0):
            continue
        a = np.clip(lo, fi[i], fi[i + 1])
        b = np.clip(hi, fi[i], fi[i + 1])
        m = b > a
        if not m.any():
            continue
        alpha = math.log(si[i + 1] / si[i]) / math.log(fi[i + 1] / fi[i])
        gamma = alpha + beta + 1.0
        # S_i f_i^-alpha * int f^(alpha+beta) df, written in ln(f/f_i) to stay accurate
        # for gamma -> 0 (where it becomes S_i f_i^(beta+1) ln(b/a)).
        u = np.log(b[m] / fi[i])
        v = np.log(a[m] / fi[i])
        if abs(gamma) < 1e-12:
            seg = u - v
        else:
            seg = np.exp(gamma * v) * np.expm1(gamma * (u - v)) / gamma
        total[m] += si[i] * fi[i] ** (beta + 1.0) * seg
    return total


def psd_integral(component: RatePSD | AccelPSD, f_lo: float = 0.0, f_hi: float = math.inf) -> float:
    """Integral of a PSD table over ``[f_lo, f_hi]`` (Hz), exact for the log-log table.

    Over the whole band this is the variance of the process, in the table's units times
    Hz: (deg/s)^2 for a :class:`RatePSD`, g^2 for an :class:`AccelPSD`.
    """
    fi, si = _table(component)
    return float(_segment_power(fi, si, np.array(f_lo), np.array(f_hi), 0.0))


def _fft_length(n_ticks: int, fs: float, f_min: float) -> int:
    n_res = math.ceil(8.0 * fs / f_min)
    return int(next_fast_len(max(n_ticks, min(n_res, _MAX_FFT)), real=True))


def _synthesize(
    component: RatePSD | AccelPSD,
    scale2: float,
    integrate: bool,
    seeds: Sequence[int],
    name: str,
    n_ticks: int,
    fs: float,
) -> np.ndarray:
    """One random component for every run, shape ``(n_runs, n_ticks)``, see module doc.

    ``scale2`` converts the table's units squared to SI squared; ``integrate`` synthesises
    the integral (velocity) of the process the table describes (acceleration).
    """
    fi, si = _table(component)
    n_runs = len(seeds)
    n_fft = _fft_length(n_ticks, fs, float(fi[0]))
    df = fs / n_fft
    n_pos = (n_fft - 1) // 2  # bins strictly between DC and Nyquist
    k = np.arange(1, n_pos + 1)
    fk = k * df
    if integrate:
        power = _segment_power(fi, si, fk - df / 2, fk + df / 2, -2.0) / (2 * math.pi) ** 2
    else:
        power = _segment_power(fi, si, fk - df / 2, fk + df / 2, 0.0)
    nz = np.flatnonzero(power > 0)
    out = np.zeros((n_runs, n_ticks))
    if nz.size == 0 or n_runs == 0:
        return out
    k0, k1 = int(nz[0]), int(nz[-1]) + 1  # the band that gets random coefficients
    amp = 0.5 * n_fft * np.sqrt(scale2 * power[k0:k1])
    if integrate:
        amp = amp * -1j  # 1/j: velocity lags acceleration by 90 degrees
    chunk = max(1, _CHUNK_ELEMENTS // (n_fft // 2 + 1))
    for start in range(0, n_runs, chunk):
        stop = min(n_runs, start + chunk)
        spec = np.zeros((stop - start, n_fft // 2 + 1), dtype=complex)
        for row, seed in enumerate(seeds[start:stop]):
            g = stream(seed, name).standard_normal((2, k1 - k0))
            spec[row, 1 + k0 : 1 + k1] = amp * (g[0] + 1j * g[1])
        out[start:stop] = np.fft.irfft(spec, n=n_fft, axis=-1)[:, :n_ticks]
    return out


# --------------------------------------------------------------------------- CSV profile


def _read_profile(
    prof: RateProfile,
    scenario_dir: Path,
    scenario_file: str | Path | None,
    key: str,
) -> tuple[Path, np.ndarray, dict[str, np.ndarray]]:
    """Read and check a profile CSV; returns (path, time_s, {axis: rate in the file's units})."""
    path = Path(prof.file)
    if not path.is_absolute():
        path = Path(scenario_dir) / path
    if not path.is_file():
        raise ScenarioError(
            scenario_file if scenario_file is not None else path,
            f"{key}.file",
            f"profile CSV {str(path)!r} not found (a relative path is taken from the "
            f"scenario's folder {str(scenario_dir)!r})",
        )
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            lines = [
                (n, row)
                for n, row in enumerate(csv.reader(fh), start=1)
                if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
            ]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ScenarioError(path, f"{key}.file", f"cannot read the CSV: {exc}") from exc
    if not lines:
        raise ScenarioError(path, f"{key}.file", "the CSV is empty (no header row)")
    header = [c.strip() for c in lines[0][1]]
    wanted = [(prof.time_column, f"{key}.time_column")] + [
        (col, f"{key}.columns.{axis}") for axis, col in prof.columns.items()
    ]
    index: dict[str, int] = {}
    for col, col_key in wanted:
        hits = [i for i, h in enumerate(header) if h == col]
        if not hits:
            raise ScenarioError(
                path,
                col_key,
                f"column {col!r} not found; columns present: {', '.join(map(repr, header))}",
            )
        if len(hits) > 1:
            raise ScenarioError(path, col_key, f"column {col!r} appears {len(hits)} times")
        index[col] = hits[0]
    data = lines[1:]
    if len(data) < 2:
        raise ScenarioError(path, f"{key}.file", f"needs at least 2 data rows, has {len(data)}")
    values = np.empty((len(data), len(wanted)))
    for r, (line_no, row) in enumerate(data):
        for c, (col, _) in enumerate(wanted):
            j = index[col]
            if j >= len(row):
                raise ScenarioError(
                    path,
                    f"{key}.file",
                    f"line {line_no}: {len(row)} fields, column {col!r} is field {j + 1}",
                )
            cell = row[j].strip()
            try:
                x = float(cell)
            except ValueError:
                raise ScenarioError(
                    path, f"{key}.file", f"line {line_no}, column {col!r}: {cell!r} is not a number"
                ) from None
            if not math.isfinite(x):
                raise ScenarioError(
                    path, f"{key}.file", f"line {line_no}, column {col!r}: {cell!r} is not finite"
                )
            values[r, c] = x
    t = values[:, 0]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ScenarioError(
            path,
            f"{key}.file",
            f"time column {prof.time_column!r} is not strictly increasing: line {data[i][0]} "
            f"has {t[i]:g} s after {t[i - 1]:g} s on line {data[i - 1][0]}",
        )
    rates = {axis: values[:, c + 1] for c, axis in enumerate(prof.columns)}
    return path, t - t[0], rates


def _profile_rates(
    prof: RateProfile,
    scenario_dir: Path,
    scenario_file: str | Path | None,
    key: str,
    t_ticks: np.ndarray,
) -> dict[str, np.ndarray]:
    """Profile rates at the ticks, rad/s, per axis (linear interpolation, optional repeat)."""
    path, t, rates = _read_profile(prof, scenario_dir, scenario_file, key)
    span = float(t[-1])
    needed = float(t_ticks[-1])
    if prof.repeat:
        tq = np.mod(t_ticks, span)
    else:
        if needed > span * (1.0 + 1e-12) + 1e-12:
            raise ScenarioError(
                path,
                f"{key}.file",
                f"the profile covers {span:g} s but the run needs {needed:g} s "
                f"({t_ticks.size} ticks); lengthen the profile or set {key}.repeat: true",
            )
        tq = np.minimum(t_ticks, span)
    scale = _DEG if prof.units == "dps" else 1.0
    return {axis: scale * np.interp(tq, t, r) for axis, r in rates.items()}


# --------------------------------------------------------------------------- generator


def base_motion(
    cfg: DisturbanceConfig,
    seeds: Sequence[int],
    n_ticks: int,
    control_hz: float,
    scenario_dir: Path,
    scenario_file: str | Path | None = None,
) -> BaseMotion:
    """Velocity commands of the base at the control ticks, for a batch of runs.

    Parameters
    ----------
    cfg
        The scenario's ``disturbance`` section.
    seeds
        One seed per run; run ``i`` uses only streams of ``seeds[i]``.
    n_ticks
        Number of control ticks ``n``; samples are at ``t_k = k / control_hz``.
    control_hz
        Control rate, Hz (the rate at which the base servo commands change).
    scenario_dir
        Folder against which a relative ``profile_csv.file`` is resolved.
    scenario_file
        The scenario file, named in errors about it (a missing CSV).

    Returns
    -------
    BaseMotion
        ``rate_rad_s`` and ``velocity_m_s``, each ``(n_ticks, len(seeds), 3)``.

    Raises
    ------
    ScenarioError
        A sine at or above ``control_hz / 2``, a PSD table entirely above it, or any
        problem with the profile CSV (missing file or column, a non-numeric or non-finite
        value, time not strictly increasing, a profile shorter than the run without
        ``repeat``).
    """
    if n_ticks < 1:
        raise ValueError(f"n_ticks must be >= 1, got {n_ticks}")
    if not (control_hz > 0 and math.isfinite(control_hz)):
        raise ValueError(f"control_hz must be a positive finite number, got {control_hz}")
    seeds = [int(s) for s in seeds]
    n_runs = len(seeds)
    fs = float(control_hz)
    nyquist = fs / 2.0
    t = np.arange(n_ticks) / fs
    rate = np.zeros((n_runs, 3, n_ticks))
    vel = np.zeros((n_runs, 3, n_ticks))
    br, lv = cfg.base_rate, cfg.linear_vibration

    def check_sine(f: float, where: str) -> None:
        if f >= nyquist:
            raise ScenarioError(
                scenario_file,
                f"{where}.frequency_hz",
                f"{f:g} Hz is not below half the control rate ({nyquist:g} Hz)",
            )

    def check_band(component: RatePSD | AccelPSD, where: str) -> None:
        if component.psd[0][0] >= nyquist:
            raise ScenarioError(
                scenario_file,
                f"{where}.psd",
                f"the table starts at {component.psd[0][0]:g} Hz, not below half the "
                f"control rate ({nyquist:g} Hz): nothing of it can be commanded",
            )

    for i, s in enumerate(br.sines):
        check_sine(s.frequency_hz, f"{_KEY}.base_rate.sines.{i}")
        ax = ANG_AXES.index(s.axis)
        rate[:, ax] += (s.amplitude_dps * _DEG) * np.sin(
            2 * math.pi * s.frequency_hz * t + s.phase_deg * _DEG
        )
    for i, s in enumerate(lv.sines):
        check_sine(s.frequency_hz, f"{_KEY}.linear_vibration.sines.{i}")
        ax = LIN_AXES.index(s.axis)
        w = 2 * math.pi * s.frequency_hz
        vel[:, ax] += -(s.amplitude_mps2 / w) * np.cos(w * t + s.phase_deg * _DEG)

    counts: dict[str, int] = {}
    for i, c in enumerate(br.random):
        check_band(c, f"{_KEY}.base_rate.random.{i}")
        j = counts[c.axis] = counts.get(c.axis, -1) + 1
        name = f"disturbance.rate.random.{c.axis}.{j}"
        rate[:, ANG_AXES.index(c.axis)] += _synthesize(c, _DEG**2, False, seeds, name, n_ticks, fs)
    counts = {}
    for i, c in enumerate(lv.random):
        check_band(c, f"{_KEY}.linear_vibration.random.{i}")
        j = counts[c.axis] = counts.get(c.axis, -1) + 1
        name = f"disturbance.linear.random.{c.axis}.{j}"
        vel[:, LIN_AXES.index(c.axis)] += _synthesize(
            c, STANDARD_GRAVITY**2, True, seeds, name, n_ticks, fs
        )

    if br.profile_csv is not None:
        prof = _profile_rates(
            br.profile_csv, Path(scenario_dir), scenario_file, f"{_KEY}.base_rate.profile_csv", t
        )
        for axis, r in prof.items():
            rate[:, ANG_AXES.index(axis)] += r

    return BaseMotion(
        rate_rad_s=np.ascontiguousarray(rate.transpose(2, 0, 1)),
        velocity_m_s=np.ascontiguousarray(vel.transpose(2, 0, 1)),
    )
