"""The parameters of the built-in denoisers (schema only), light to import.

Each built-in denoiser's ``Params`` lives here, apart from its class, whose module imports
python-control, scipy, numba or PyWavelets (seconds): :data:`filters.registry.BUILTINS`
names these classes too, so a scenario or a ``--denoisers`` spec whose parameters are
wrong (an unknown key, a missing or mistyped value, a cutoff above the Nyquist frequency)
is refused before any of those libraries is imported
(:func:`filters.registry.check_denoiser_params`, ``tests/unit/test_import_light.py``).
The denoiser modules re-export their ``Params`` from here.

A ``Params`` may define ``check_rate(sample_hz)``: the checks that need the loop rate
(raising ``ValueError`` with the message), which the denoiser's constructor runs too.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from models import noise as noise_mod
from models.base.schema import NonNeg, Pos, StrictModel
from models.gimbal import AxisPlant, MotorParams

if TYPE_CHECKING:
    from models.gyro import ARNoise

__all__ = [
    "NoneParams",
    "LowpassParams",
    "NotchParams",
    "WaveletParams",
    "ThresholdName",
    "CausalWaveletParams",
    "KalmanAR2Params",
    "ColoredPlantParams",
    "KalmanColoredParams",
    "check_model_rate",
    "kalman_ar2_params_from_ar",
]

ThresholdName = Literal["seed", "universal", "bayes", "level"]


def check_model_rate(name: str, model_sample_hz: float | None, sample_hz: float, why: str) -> None:
    """Refuse an AR model defined at ``model_sample_hz`` for a loop at ``sample_hz``
    (``ValueError``): an AR model only holds at the rate it was identified at."""
    if model_sample_hz is not None and not math.isclose(model_sample_hz, sample_hz, rel_tol=1e-12):
        raise ValueError(
            f"{name}: the AR model is defined at {model_sample_hz:g} Hz but the loop runs at "
            f"{sample_hz:g} Hz; an AR model only holds at the rate it was identified at{why}"
        )


class NoneParams(StrictModel):
    """``none`` takes no parameters."""


class LowpassParams(StrictModel):
    """Parameters of the Butterworth low-pass denoiser."""

    cutoff_hz: Pos = Field(150.0, description="-3 dB cutoff, Hz (below the Nyquist frequency).")
    order: int = Field(2, ge=1, le=8, description="Butterworth order.")

    def check_rate(self, sample_hz: float) -> None:
        """The cutoff below the Nyquist frequency ``sample_hz / 2``."""
        if self.cutoff_hz >= sample_hz / 2:
            raise ValueError(f"cutoff_hz {self.cutoff_hz:g} must be below the Nyquist frequency {sample_hz / 2:g} Hz")


class NotchParams(StrictModel):
    """Parameters of the notch denoiser."""

    frequency_hz: Pos = Field(description="Notch (centre) frequency, Hz; below the Nyquist frequency.")
    width_hz: Pos = Field(description="-3 dB width of the notch, Hz (quality factor Q = frequency_hz / width_hz).")

    def check_rate(self, sample_hz: float) -> None:
        """The notch below the Nyquist frequency, and narrower than twice its distance to 0 Hz
        and to the Nyquist frequency."""
        nyq = sample_hz / 2
        if self.frequency_hz >= nyq:
            raise ValueError(f"notch frequency_hz {self.frequency_hz:g} must be below the Nyquist frequency {nyq:g} Hz")
        if self.width_hz >= min(self.frequency_hz, nyq - self.frequency_hz) * 2:
            raise ValueError(
                f"notch width_hz {self.width_hz:g} is too wide for a notch at {self.frequency_hz:g} Hz "
                f"(it must be below twice the distance to 0 Hz and to the Nyquist frequency)"
            )


class WaveletParams(StrictModel):
    """Parameters of the offline ``wavelet`` denoiser (seed §5)."""

    wavelet: str = Field("db4", description="pywt wavelet name (the seed: db4).")
    level: int = Field(8, ge=1, le=16, description="Number of decomposition levels M (the seed: 8).")
    threshold: ThresholdName = Field("seed", description="seed (eq. 25-27), universal, bayes or level (MAD per level).")
    coarse_factor: Pos = Field(1.0, description="Factor on the coarsest level's threshold (the seed raises it).")
    mode: Literal["soft", "hard"] = Field("soft", description="Thresholding rule (the seed: soft, eq. 20 corrected).")


class CausalWaveletParams(StrictModel):
    """Parameters of ``wavelet-causal`` (module docstring)."""

    wavelet: str = Field("haar", description="pywt orthogonal wavelet whose scaling filter is the low-pass (haar).")
    levels: int = Field(
        2, ge=1, le=8, description="Number of detail bands M; each level doubles the small-signal delay."
    )
    threshold_k: NonNeg = Field(3.0, description="T_j = threshold_k * sigma_j (sigma_j: noise std in band j).")
    thresholds_dps: list[NonNeg] | None = Field(
        None, description="Fixed thresholds per level, finest first, deg/s (overrides threshold_k and sigma)."
    )
    noise_std_dps: NonNeg | None = Field(
        None, description="White input-noise std per sample, deg/s; default: estimated online from band 1."
    )
    sigma_time_s: Pos = Field(1.0, description="Time constant of the online noise estimate, s.")
    noise_probe: str = Field(
        "db4",
        description="Wavelet whose high-pass (unit norm) estimates the noise std online (db4: 4 vanishing moments).",
    )
    mode: Literal["soft", "hard"] = Field("soft", description="Thresholding rule (soft, as the seed).")

    @model_validator(mode="after")
    def _consistent(self) -> CausalWaveletParams:
        if self.thresholds_dps is not None:
            if len(self.thresholds_dps) != self.levels:
                raise ValueError(f"thresholds_dps has {len(self.thresholds_dps)} values for {self.levels} levels")
            if self.noise_std_dps is not None:
                raise ValueError("give thresholds_dps or noise_std_dps, not both")
        return self


class KalmanAR2Params(StrictModel):
    """Parameters of ``kalman-ar2`` (seed §4); all stds per sample at the loop rate, deg/s."""

    coefficients: list[float] = Field(
        description="a1, a2 of seed eq. 15 (dimensionless), at the loop rate; the AR(2) must be stationary.",
        min_length=2,
        max_length=2,
    )
    process_std_dps: Pos = Field(description="Std of the AR driving noise w(k) (seed eq. 16), deg/s; Q = this^2.")
    measurement_std_dps: Pos = Field(description="Std of the measurement noise V_k (seed eq. 17), deg/s; R = this^2.")
    steady_state: bool = Field(
        True,
        description=(
            "True: constant gain from the discrete Riccati equation (LTI, compiled in the loop); "
            "false: filterpy's time-varying filter (Python step in the loop)."
        ),
    )
    model_sample_hz: Pos | None = Field(
        None,
        description="Rate the AR model was identified at, Hz; if given it must equal the loop rate (else refused).",
    )

    @field_validator("coefficients")
    @classmethod
    def _stationary(cls, v: list[float]) -> list[float]:
        worst = float(np.max(np.abs(noise_mod.ar_roots(v))))
        if not worst < 1.0 - 1e-12:
            raise ValueError(f"AR(2) coefficients {v} are not stationary (a root has |z| = {worst:.6g} >= 1)")
        return v

    def check_rate(self, sample_hz: float) -> None:
        """``model_sample_hz``, if given, is the loop rate."""
        check_model_rate("kalman-ar2", self.model_sample_hz, sample_hz, " (refit it at the loop rate)")

    @classmethod
    def params_from_gyro(cls, gyro: Any, sample_hz: float) -> KalmanAR2Params:
        """Parameters from a resolved gyro whose noise is an AR(2) description (§3-4), for
        ``from_gyro: true`` (:func:`kalman_ar2_params_from_ar`); ``ValueError`` if it is not."""
        if getattr(gyro.noise, "model", None) != "ar":
            raise ValueError("from_gyro needs the gyro noise described by an AR model (gyro.noise.model: ar)")
        return kalman_ar2_params_from_ar(gyro.noise, sample_hz)


class ColoredPlantParams(StrictModel):
    """The linear plant of one axis, as :func:`models.plant_linear.plant_ss` takes it (SI)."""

    inertia_kgm2: Pos = Field(description="Total inertia the motor accelerates (load + rotor), kg·m².")
    viscous_nms_per_rad: NonNeg = Field(0.0, description="Viscous bearing friction, N·m·s/rad.")
    cable_stiffness_nm_per_rad: NonNeg = Field(0.0, description="Cable-wrap stiffness, N·m/rad.")
    sensor_gain: Pos = Field(1.0, description="Joint rate -> gyro axis factor (cos(elevation) on azimuth).")
    amplifier: Literal["voltage", "current"] = Field(
        description="voltage: u is the motor voltage, V; current: u is the torque command, N·m."
    )
    resistance_ohm: Pos = Field(1.0, description="Winding resistance, ohm (voltage amplifier only).")
    inductance_h: NonNeg = Field(0.0, description="Winding inductance, H (voltage amplifier only; 0 = none).")
    torque_constant_nm_per_a: Pos = Field(1.0, description="Kt, N·m/A (voltage amplifier: K = sqrt(Kt Ke)).")
    back_emf_v_s_per_rad: Pos = Field(1.0, description="Ke, V·s/rad (voltage amplifier).")
    motor_side_kgm2: NonNeg = Field(0.0, description="Two-mass mode: motor-side inertia, kg·m² (0 = rigid).")
    load_kgm2: NonNeg = Field(0.0, description="Two-mass mode: load inertia, kg·m².")
    mode_stiffness_nm_per_rad: NonNeg = Field(0.0, description="Two-mass mode: coupling stiffness, N·m/rad.")
    mode_damping_nms_per_rad: NonNeg = Field(0.0, description="Two-mass mode: coupling damping, N·m·s/rad.")

    def axis_plant(self) -> AxisPlant:
        """As :class:`models.gimbal.AxisPlant` (Coulomb friction 0: not linear)."""
        return AxisPlant(
            inertia_kgm2=self.inertia_kgm2,
            viscous_nms_per_rad=self.viscous_nms_per_rad,
            coulomb_nm=0.0,
            stiffness_nm_per_rad=self.cable_stiffness_nm_per_rad,
            sensor_gain=self.sensor_gain,
            motor_side_kgm2=self.motor_side_kgm2,
            load_kgm2=self.load_kgm2,
            mode_stiffness=self.mode_stiffness_nm_per_rad,
            mode_damping=self.mode_damping_nms_per_rad,
        )

    def motor(self) -> MotorParams:
        """As :class:`models.gimbal.MotorParams` (rotor inertia already in ``inertia_kgm2``)."""
        return MotorParams(
            resistance_ohm=self.resistance_ohm,
            inductance_h=self.inductance_h,
            torque_constant_nm_per_a=self.torque_constant_nm_per_a,
            back_emf_v_s_per_rad=self.back_emf_v_s_per_rad,
            rotor_inertia_kgm2=0.0,
        )

    @classmethod
    def from_loop_parts(cls, plant: AxisPlant, motor: MotorParams, amplifier: str) -> ColoredPlantParams:
        """From the runner's per-axis ``AxisPlant``, ``MotorParams`` and amplifier mode."""
        return cls(
            inertia_kgm2=plant.inertia_kgm2,
            viscous_nms_per_rad=plant.viscous_nms_per_rad,
            cable_stiffness_nm_per_rad=plant.stiffness_nm_per_rad,
            sensor_gain=plant.sensor_gain,
            amplifier=amplifier,
            resistance_ohm=motor.resistance_ohm,
            inductance_h=motor.inductance_h,
            torque_constant_nm_per_a=motor.torque_constant_nm_per_a,
            back_emf_v_s_per_rad=motor.back_emf_v_s_per_rad,
            motor_side_kgm2=plant.motor_side_kgm2,
            load_kgm2=plant.load_kgm2,
            mode_stiffness_nm_per_rad=plant.mode_stiffness,
            mode_damping_nms_per_rad=plant.mode_damping,
        )


class KalmanColoredParams(StrictModel):
    """Parameters of ``kalman-colored`` (module docstring).  Gyro figures in deg/s at the loop rate."""

    plants: list[ColoredPlantParams] = Field(
        description="The plant of each axis (azimuth, elevation), or one plant for every axis.", min_length=1
    )
    disturbance_torque_nm_rthz: NonNeg = Field(
        description="One-sided density of the white disturbance torque on the (load-side) rate, N·m/sqrt(Hz)."
    )
    disturbance_torque_rw_nm_s_rthz: NonNeg = Field(
        0.0,
        description="Random-walk disturbance torque: one-sided density of its rate of change, N·m/s/sqrt(Hz); "
        "0 = no torque state.",
    )
    noise_model: Literal["ar", "gauss_markov", "none"] = Field(
        description="Intrinsic noise states: ar (AR(p) of seed eq. 14), gauss_markov (one first-order process), none."
    )
    ar_coefficients: list[float] | None = Field(None, description="a_1 ... a_p of seed eq. 14 at the loop rate (ar).")
    ar_driving_std_dps: NonNeg | None = Field(None, description="Std of the AR driving noise per sample, deg/s (ar).")
    model_sample_hz: Pos | None = Field(
        None, description="Rate the AR model is defined at, Hz; if given it must equal the loop rate."
    )
    gm_std_dps: NonNeg | None = Field(None, description="Stationary std of the Gauss-Markov noise, deg/s.")
    gm_tau_s: Pos | None = Field(None, description="Correlation time of the Gauss-Markov noise, s.")
    white_std_dps: Pos = Field(description="Per-sample std of the white measurement noise at the loop rate, deg/s (R).")
    bias_random_walk_dph_rth: NonNeg = Field(
        0.0, description="Bias random walk K, deg/h/sqrt(h) (IEEE Std 952 RRW); 0 = no bias state."
    )
    gyro_lp: list[float] | None = Field(
        None,
        description="The gyro bandwidth biquad at the loop rate (b0, b1, b2, a1, a2), as sim.core.kernel applies it.",
        min_length=5,
        max_length=5,
    )

    @field_validator("ar_coefficients")
    @classmethod
    def _stationary(cls, v: list[float] | None) -> list[float] | None:
        if v is not None:
            worst = float(np.max(np.abs(noise_mod.ar_roots(v))))
            if not worst < 1.0 - 1e-12:
                raise ValueError(f"AR coefficients {v} are not stationary (a root has |z| = {worst:.6g} >= 1)")
        return v

    @model_validator(mode="after")
    def _complete(self) -> KalmanColoredParams:
        if self.noise_model == "ar" and (self.ar_coefficients is None or self.ar_driving_std_dps is None):
            raise ValueError("noise_model ar needs ar_coefficients and ar_driving_std_dps")
        if self.noise_model == "gauss_markov" and (self.gm_std_dps is None or self.gm_tau_s is None):
            raise ValueError("noise_model gauss_markov needs gm_std_dps and gm_tau_s")
        return self

    def check_rate(self, sample_hz: float) -> None:
        """``model_sample_hz``, if given, is the loop rate."""
        check_model_rate("kalman-colored", self.model_sample_hz, sample_hz, "")


def kalman_ar2_params_from_ar(ar: ARNoise, sample_hz: float, *, steady_state: bool = True) -> KalmanAR2Params:
    """``kalman-ar2`` parameters from a scenario's AR gyro noise (``gyro.noise``, model ``ar``).

    ``coefficients`` and ``driving_std_dps`` give ``Phi`` and ``Q`` (eq. 15-16),
    ``white_floor_std_dps`` gives ``R`` (the measurement noise of §3-4).

    Raises
    ------
    ValueError
        If the AR model is not AR(2), has no white floor (``R = 0``), or is defined at a rate
        other than ``sample_hz`` (the loop rate).
    """
    if len(ar.coefficients) != 2:
        raise ValueError(f"kalman-ar2 needs an AR(2) model, the gyro's is AR({len(ar.coefficients)})")
    if not math.isclose(ar.sample_hz, sample_hz, rel_tol=1e-12):
        raise ValueError(
            f"kalman-ar2: the gyro's AR model is defined at {ar.sample_hz:g} Hz, the loop runs at {sample_hz:g} Hz; "
            "an AR model only holds at the rate it was identified at"
        )
    if ar.white_floor_std_dps <= 0 or ar.driving_std_dps <= 0:
        raise ValueError("kalman-ar2 needs driving_std_dps > 0 and white_floor_std_dps > 0 (Q and R)")
    return KalmanAR2Params(
        coefficients=list(ar.coefficients),
        process_std_dps=ar.driving_std_dps,
        measurement_std_dps=ar.white_floor_std_dps,
        steady_state=steady_state,
        model_sample_hz=ar.sample_hz,
    )
