"""The recorded time series of one closed-loop run, in reporting units.

A :class:`RunTrace` is what the runner hands to the metrics, the rerun recording and the
plots.  Arrays are sampled at the control ticks ``time_s = k / control_hz``; axis order is
``AXES`` = (azimuth, elevation).  The LOS and rate quantities are resolved in the payload
frame: "azimuth" means cross-elevation (about the payload z axis), "elevation" means about
the payload y axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from models.base.axes import AXES, BASE_AXES

__all__ = ["AXES", "BASE_AXES", "RECORDED", "N_REC_BASE", "RunTrace"]

#: The signals the kernel records at every tick (two columns each, one per axis), in record
#: order (``sim.core.kernel.layout``).
RECORDED = ("w_true", "g", "yf", "drive")
#: Columns of a run's record without the full record's sensors: :data:`RECORDED` and the
#: payload quaternion (``Layout.n_rec_base``; what ``sim.core.limits`` counts per tick).
N_REC_BASE = 2 * len(RECORDED) + 4


@dataclass
class RunTrace:
    """Time series of one run (one seed), all arrays with first dimension ``n`` ticks.

    Attributes
    ----------
    time_s : (n,) tick times, ``k / control_hz``.
    rate_true_dps : (n, 2) true inertial rate of the payload, payload frame (z, y).
    gyro_raw_dps : (n, 2) gyro output as the controller receives it.
    gyro_denoised_dps : (n, 2) denoiser output, the controller's feedback.
    command_dps : (n, 2) rate command.
    los_error_urad : (n, 2) LOS error (cross-elevation, elevation), µrad.
    motor_voltage_v : (n, 2) motor terminal voltage command (voltage mode) or amplifier
        voltage (current mode).
    motor_current_a : (n, 2) motor current.
    base_rate_dps : (n, 3) vehicle inertial rate in the vehicle frame (x, y, z).
    base_pos_m : (n, 3), base_quat_wxyz : (n, 4) vehicle pose in the world.
    yoke_quat_wxyz : (n, 4) azimuth yoke orientation in the world.
    payload_pos_m : (n, 3), payload_quat_wxyz : (n, 4) payload pose; the LOS is the
        payload's +x axis.
    name : label of the run (scenario name, denoiser, seed).
    """

    time_s: np.ndarray
    rate_true_dps: np.ndarray
    gyro_raw_dps: np.ndarray
    gyro_denoised_dps: np.ndarray
    command_dps: np.ndarray
    los_error_urad: np.ndarray
    motor_voltage_v: np.ndarray
    motor_current_a: np.ndarray
    base_rate_dps: np.ndarray
    base_pos_m: np.ndarray
    base_quat_wxyz: np.ndarray
    yoke_quat_wxyz: np.ndarray
    payload_pos_m: np.ndarray
    payload_quat_wxyz: np.ndarray
    name: str = "run"
    meta: dict = field(default_factory=dict)
