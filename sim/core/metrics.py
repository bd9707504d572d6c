"""LOS metrics of a closed-loop run (vectorised over runs and axes).

The LOS error is resolved in the payload frame (docs/conventions.md §6): with ``R0`` the payload's
orientation at ``t = 0`` and ``v = R0^T R(t) e_x`` the current LOS in that frame,

    cross-elevation ("azimuth") = atan2(v_y, v_x),   elevation = atan2(-v_z, hypot(v_x, v_y))

(a positive rotation about +y turns +x toward -z), minus the integral of the rate command
(ZOH: ``theta_cmd[k] = T sum_{j<k} w_cmd[j]``).  Every figure is computed after
``metrics.warmup_s``:

* ``jitter_rms_urad``: RMS of the error after removing, in each window of
  ``metrics.window_s``, its own least-squares line, pooled over the windows (so it does not
  grow with the run length);
* ``peak_urad``: the largest ``|error|`` left after that line removal;
* ``drift_urad_per_s``: slope of the least-squares line over the whole run;
* ``los_random_walk_urad_rts``: ``sqrt(var[theta(t+tau) - theta(t)] / tau)``, ``tau`` =
  ``metrics.window_s``;
* ``exposure_jitter_rms_urad``: RMS of the error minus its trailing moving mean over
  ``metrics.exposure_s`` (the smear a camera sees);
* ``rate_error_rms_dps``: RMS of (true payload inertial rate - command);
* ``gyro_noise_var_dps2``: sigma^2, the variance of the gyro error entering the loop
  (the additive error sequence at the ticks, seed §2);
* ``rate_noise_ratio``: ``eps_V^2 / sigma^2`` with ``eps_V^2`` the variance of the rate error.
"""

from __future__ import annotations

import numpy as np

from models.base.ticks import window_ticks

__all__ = ["los_error_rad", "axis_metrics", "windowed_detrend"]


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions ``(..., 4)`` in (w, x, y, z) order."""
    w, x, y, z = (q[..., i] for i in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def los_error_rad(quat: np.ndarray, cmd_rad_s: np.ndarray, control_hz: float) -> np.ndarray:
    """LOS error ``(n, runs, 2)`` (cross-elevation, elevation) in rad.

    Parameters
    ----------
    quat
        Payload quaternion ``(n, runs, 4)`` at the ticks (w, x, y, z).
    cmd_rad_s
        Rate command ``(n, 2)`` (payload frame, cross-elevation then elevation).
    """
    r = _quat_to_mat(quat)
    r0t = np.swapaxes(r[0], -1, -2)  # (runs, 3, 3)
    v = np.einsum("rij,nrj->nri", r0t, r[..., :, 0])  # R0^T R e_x
    xel = np.arctan2(v[..., 1], v[..., 0])
    el = np.arctan2(-v[..., 2], np.hypot(v[..., 0], v[..., 1]))
    theta = np.stack([xel, el], axis=-1)
    t = 1.0 / control_hz
    cmd_int = np.concatenate([np.zeros((1, 2)), np.cumsum(cmd_rad_s[:-1], axis=0) * t])
    return theta - cmd_int[:, None, :]


def windowed_detrend(x: np.ndarray, m: int) -> np.ndarray:
    """Residual of each non-overlapping window of ``m`` samples after its own LS line.

    ``x`` is ``(n, ...)``; a trailing partial window is dropped.  Returns ``(w, m, ...)``.
    """
    nw = x.shape[0] // m
    seg = x[: nw * m].reshape((nw, m) + x.shape[1:])
    t = np.arange(m, dtype=float) - (m - 1) / 2.0
    t = t.reshape((1, m) + (1,) * (x.ndim - 1))
    mean = seg.mean(axis=1, keepdims=True)
    slope = (seg * t).sum(axis=1, keepdims=True) / (t**2).sum()
    return seg - mean - slope * t


def _ls_slope(x: np.ndarray, fs: float) -> np.ndarray:
    n = x.shape[0]
    t = (np.arange(n, dtype=float) - (n - 1) / 2.0) / fs
    t = t.reshape((n,) + (1,) * (x.ndim - 1))
    return (x * t).sum(axis=0) / (t**2).sum()


def axis_metrics(
    los_rad: np.ndarray,
    rate_true: np.ndarray,
    cmd: np.ndarray,
    gyro_err: np.ndarray,
    control_hz: float,
    warmup_s: float,
    window_s: float,
    exposure_s: float,
) -> dict[str, np.ndarray]:
    """Every metric, arrays ``(runs, 2)``; inputs after the run (``(n, runs, 2)``, SI).

    ``cmd`` is ``(n, 2)``.  Units of the outputs are in their names.
    """
    k0 = window_ticks(warmup_s, control_hz)
    m = max(2, window_ticks(window_s, control_hz))
    me = max(1, window_ticks(exposure_s, control_hz))
    th = los_rad[k0:] * 1e6  # µrad
    res = windowed_detrend(th, m)
    jitter = np.sqrt(np.mean(res**2, axis=(0, 1)))
    peak = np.max(np.abs(res), axis=(0, 1))
    drift = _ls_slope(th, control_hz)
    d = th[m:] - th[:-m]
    rw = np.sqrt(np.var(d, axis=0) / (m / control_hz))  # the lag actually used: m ticks
    c = np.cumsum(np.concatenate([np.zeros((1,) + th.shape[1:]), th]), axis=0)
    mov = (c[me:] - c[:-me]) / me  # trailing mean ending at sample i + me - 1
    exp_j = np.sqrt(np.mean((th[me - 1 :] - mov) ** 2, axis=0))
    rerr = rate_true[k0:] - cmd[k0:, None, :]
    rate_rms = np.degrees(np.sqrt(np.mean(rerr**2, axis=0)))
    sig2 = np.var(np.degrees(gyro_err[k0:]), axis=0)
    ev2 = np.var(np.degrees(rerr), axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(sig2 > 0, ev2 / sig2, np.nan)
    return {
        "jitter_rms_urad": jitter,
        "drift_urad_per_s": drift,
        "los_random_walk_urad_rts": rw,
        "peak_urad": peak,
        "exposure_jitter_rms_urad": exp_j,
        "rate_error_rms_dps": rate_rms,
        "rate_error_var_dps2": ev2,
        "gyro_noise_var_dps2": sig2,
        "rate_noise_ratio": ratio,
    }
