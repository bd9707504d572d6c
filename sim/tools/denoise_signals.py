"""Signal helpers of the offline denoise study: low band, AR(2)+floor fit, optical rate, CSV columns.

Holds :func:`low_band` (the part of a record below 5 Hz), :func:`rms`,
:func:`fit_ar2_floor` (the seed's AR(2) + white-floor model fitted to a zero-rate record,
by maximum likelihood), :func:`optical_rate` (body rate from orientation samples),
:func:`mask_spans`, :func:`sine_phasor` and :func:`read_columns` (columns of a CSV that
:func:`sim.tools.gyro_record.read_record` has checked).
"""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import scipy.optimize
from scipy import signal

from models.gyro import ARNoise

__all__ = [
    "LOW_BAND_HZ",
    "low_band",
    "rms",
    "fit_ar2_floor",
    "optical_rate",
    "mask_spans",
    "sine_phasor",
    "read_columns",
]

LOW_BAND_HZ = 5.0


# -------------------------------------------------------------------------- helpers


def low_band(x: np.ndarray, fs: float, f_hz: float = LOW_BAND_HZ) -> np.ndarray:
    """The part of ``x`` below ``f_hz``: zero-phase 4th-order Butterworth (``sosfiltfilt``)."""
    sos = signal.butter(4, f_hz, fs=fs, output="sos")
    return signal.sosfiltfilt(sos, np.asarray(x, dtype=float))


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def fit_ar2_floor(x: np.ndarray, fs: float, max_samples: int = 2**18) -> ARNoise:
    """AR(2) intrinsic noise + white floor (the seed's §3-4 model) from a zero-rate record.

    The floor first: the mean periodogram over the top 40 % of the band (seed §3: the
    measurement noise is white over all bands, the intrinsic noise sits low; a free floor is
    not identifiable when the record is nearly white, the AR part can then take it all).
    Then the AR(2) part by maximum likelihood with that floor: Whittle's approximation
    ``sum_j log f(w_j) + I(w_j) / f(w_j)`` over the periodogram ``I`` (the record's start, at
    most ``max_samples`` samples, mean removed), ``f(w) = sigma_w^2 / |1 - a1 e^-jw - a2 e^-2jw|^2
    + sigma_v^2``, over the reflection coefficients (always stationary) and ``log sigma_w``, by
    Nelder-Mead from a double pole at 2 Hz.  The seed's eq. 16 fit alone gives no ``R``.
    """
    from models.noise import ar_stationary_cov

    z = np.asarray(x, dtype=float)[:max_samples]
    z = z - z.mean()
    n = z.size
    per = np.abs(np.fft.rfft(z)) ** 2 / n
    j = np.arange(1, (n - 1) // 2 + 1)
    per = per[j]
    w = 2 * np.pi * j / n
    e1, e2 = np.exp(-1j * w), np.exp(-2j * w)
    var = float(z.var())
    floor_var = float(np.mean(per[w > 0.6 * np.pi]))
    floor_var = min(max(floor_var, 1e-9 * var), var)
    sv = math.sqrt(floor_var)

    def model(th: np.ndarray) -> tuple[list[float], float]:
        k1, k2 = np.tanh(th[0]), np.tanh(th[1])
        return [float(k1 * (1 - k2)), float(k2)], float(np.exp(th[2]))

    def nll(th: np.ndarray) -> float:
        a, sw = model(th)
        f = sw * sw / np.abs(1.0 - a[0] * e1 - a[1] * e2) ** 2 + sv * sv
        return float(np.sum(np.log(f) + per / f))

    r = math.exp(-2 * math.pi * 2.0 / fs)
    a1, a2 = 2 * r, -r * r
    sx2 = max(var - floor_var, 1e-3 * var)
    sw0 = math.sqrt(sx2 / ar_stationary_cov([a1, a2], 1.0)[0, 0])
    th0 = np.array([np.arctanh(a1 / (1 - a2)), np.arctanh(a2), math.log(sw0)])
    best = scipy.optimize.minimize(
        nll, th0, method="Nelder-Mead", options={"maxiter": 4000, "xatol": 1e-7, "fatol": 1e-9}
    )
    a, sw = model(best.x)
    return ARNoise(model="ar", coefficients=a, driving_std_dps=sw, sample_hz=fs, white_floor_std_dps=sv)


def optical_rate(t: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """Body-frame angular rate from orientation samples: ``rotvec(R_k^-1 R_{k+1}) / dt`` at the
    midpoints, interpolated back to the samples (NaN where either neighbour is missing)."""
    from scipy.spatial.transform import Rotation

    q = np.asarray(quat_wxyz, dtype=float)
    ok = np.all(np.isfinite(q), axis=1)
    qq = np.where(ok[:, None], q[:, [1, 2, 3, 0]], [0.0, 0.0, 0.0, 1.0])
    rot = Rotation.from_quat(qq)
    w_mid = (rot[:-1].inv() * rot[1:]).as_rotvec() / np.diff(t)[:, None]
    w_mid[~(ok[:-1] & ok[1:])] = np.nan
    out = np.full((t.size, 3), np.nan)
    out[1:-1] = 0.5 * (w_mid[:-1] + w_mid[1:])
    return out


def mask_spans(mask: np.ndarray, min_len: int) -> list[tuple[int, int]]:
    m = np.concatenate(([0], mask.astype(np.int8), [0]))
    e = np.flatnonzero(np.diff(m))
    return [(a, b) for a, b in zip(e[::2], e[1::2], strict=True) if b - a >= min_len]


def sine_phasor(y: np.ndarray, t: np.ndarray, f: float) -> complex:
    basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
    (s, c, _), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return complex(s, c)


def read_columns(file: Path, names: list[str]) -> dict[str, np.ndarray]:
    """Columns of a (gzipped) CSV as floats, NaN allowed (``read_record`` has checked the file)."""
    raw = Path(file).read_bytes()
    text = (gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw).decode("utf-8").splitlines()
    body = [ln for ln in text if ln.strip() and not ln.startswith("#")]
    hdr = [c.strip() for c in body[0].split(",")]
    idx = [hdr.index(n) for n in names]
    rows = np.array([[float(v) for v in ln.split(",")] for ln in body[1:]])
    return {n: rows[:, i] for n, i in zip(names, idx, strict=True)}
