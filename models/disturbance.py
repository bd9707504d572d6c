"""The ``disturbance`` scenario schema: the vehicle's prescribed angular rate and vibration.

Holds the section's models (:class:`DisturbanceConfig`, :class:`BaseRateConfig`,
:class:`LinearVibrationConfig` and their components :class:`RateSine`, :class:`RatePSD`,
:class:`RateProfile`, :class:`AccelSine`, :class:`AccelPSD`), the axis names and
:data:`STANDARD_GRAVITY`.  The commands made from them are built by
:func:`models.base_motion.base_motion`; the PSD tables are evaluated, integrated and
synthesised in :mod:`models.disturbance_psd`, the CSV profile is read in
:mod:`models.disturbance_profile`.

The vehicle (the gimbal's base) follows a prescribed motion: an angular rate about its
three axes (roll, pitch, yaw = about vehicle x, y, z) and, optionally, a linear vibration
along x, y, z.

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
  rows and is zero outside its band (see :func:`models.disturbance_psd.rate_psd_at`).
* CSV profile (rates only): a recorded or designed rate history, linearly interpolated at
  the ticks (see :class:`RateProfile`).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from models.base.schema import NonNeg, Pos, StrictModel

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
]

AngAxis = Literal["roll", "pitch", "yaw"]
LinAxis = Literal["x", "y", "z"]
#: Order of the last dimension of :attr:`models.base_motion.BaseMotion.rate_rad_s` (about vehicle x, y, z).
ANG_AXES: tuple[str, str, str] = ("roll", "pitch", "yaw")
#: Order of the last dimension of :attr:`models.base_motion.BaseMotion.velocity_m_s`.
LIN_AXES: tuple[str, str, str] = ("x", "y", "z")
#: Standard gravity, m/s^2: the ``g`` of the acceleration PSD tables (g^2/Hz).
STANDARD_GRAVITY = 9.80665


def _check_table(rows: list[tuple[float, float]]) -> list[tuple[float, float]]:
    freqs = [f for f, _ in rows]
    for i in range(1, len(freqs)):
        if not freqs[i] > freqs[i - 1]:
            raise ValueError(
                f"frequencies must be strictly increasing: row {i} has {freqs[i]} Hz after {freqs[i - 1]} Hz"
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
    units: Literal["dps", "rps"] = Field("dps", description="Units of the rate columns: dps = deg/s, rps = rad/s.")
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
    random: list[RatePSD] = Field(default_factory=list, description="Random rates, each given by its one-sided PSD.")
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

    base_rate: BaseRateConfig = Field(default_factory=BaseRateConfig, description="Angular rate of the vehicle.")
    linear_vibration: LinearVibrationConfig = Field(
        default_factory=LinearVibrationConfig, description="Linear vibration of the vehicle."
    )
