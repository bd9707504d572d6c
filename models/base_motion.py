"""Base-motion generator: the velocity commands of the base servos at the control ticks.

Holds :class:`BaseMotion` and :func:`base_motion`, which turn a
:class:`models.disturbance.DisturbanceConfig` into the vehicle's angular rate and linear
vibration velocity for a batch of runs (the components are described in
:mod:`models.disturbance`; the random ones are synthesised by :mod:`models.disturbance_psd`,
the CSV profile is read by :mod:`models.disturbance_profile`).

The simulator drives the base joints with stiff velocity servos, so this module produces
velocity *commands*, one per control tick.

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

Random streams
--------------
Run ``i`` draws only from streams of ``seeds[i]`` (:func:`models.rng.stream`), one stream
per component, named ``disturbance.rate.random.<axis>.<j>`` and
``disturbance.linear.random.<axis>.<j>`` where ``j`` counts the random components on that
axis in list order.  A batch and the same seeds one by one therefore give identical
arrays, and adding a component on one axis leaves every other axis's noise unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from models.base.errors import ScenarioError
from models.disturbance import (
    ANG_AXES,
    LIN_AXES,
    STANDARD_GRAVITY,
    AccelPSD,
    DisturbanceConfig,
    RatePSD,
)
from models.disturbance_profile import ProfileRates
from models.disturbance_psd import synthesize

__all__ = ["BaseMotion", "BaseMotionStream", "base_motion"]

_DEG = math.pi / 180.0
_KEY = "disturbance"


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

    The whole run at once: :class:`BaseMotionStream` ``.chunk(0, n_ticks)`` (see it for
    the parameters and the errors).

    Returns
    -------
    BaseMotion
        ``rate_rad_s`` and ``velocity_m_s``, each ``(n_ticks, len(seeds), 3)``.
    """
    return BaseMotionStream(cfg, seeds, n_ticks, control_hz, scenario_dir, scenario_file).chunk(0, n_ticks)


class BaseMotionStream:
    """The base motion of :func:`base_motion`, chunk by chunk (bit for bit the same values).

    Everything is checked when it is built (the errors of :func:`base_motion`); the sines
    and the CSV profile are evaluated at each chunk's ticks.  The random components are
    synthesised here, whole: a component's FFT record is one spectrum over the whole run
    (``models.disturbance_psd``), so it cannot be made in pieces without changing its
    numbers; each is held as ``(n_runs, n_ticks)`` float64, 8 bytes per tick per run and
    component (about 29 MB per hour at 1 kHz), the one part of a run's memory that grows
    with its length (``docs/architecture.md``, "Streaming").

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

    Raises
    ------
    ScenarioError
        A sine at or above ``control_hz / 2``, a PSD table entirely above it, or any
        problem with the profile CSV (missing file or column, a non-numeric or non-finite
        value, time not strictly increasing, a profile shorter than the run without
        ``repeat``).
    """

    def __init__(
        self,
        cfg: DisturbanceConfig,
        seeds: Sequence[int],
        n_ticks: int,
        control_hz: float,
        scenario_dir: Path,
        scenario_file: str | Path | None = None,
        *,
        synthesize_random: bool = True,
    ) -> None:
        if n_ticks < 1:
            raise ValueError(f"n_ticks must be >= 1, got {n_ticks}")
        if not (control_hz > 0 and math.isfinite(control_hz)):
            raise ValueError(f"control_hz must be a positive finite number, got {control_hz}")
        self.seeds = [int(s) for s in seeds]
        self.n_ticks = int(n_ticks)
        self.fs = fs = float(control_hz)
        nyquist = fs / 2.0
        self.cfg = cfg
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
        for i, s in enumerate(lv.sines):
            check_sine(s.frequency_hz, f"{_KEY}.linear_vibration.sines.{i}")
        #: per random component: (angular?, axis index, its record (n_runs, n_ticks) or None)
        self._random: list[tuple[bool, int, np.ndarray | None]] = []
        counts: dict[str, int] = {}
        for i, c in enumerate(br.random):
            check_band(c, f"{_KEY}.base_rate.random.{i}")
            j = counts[c.axis] = counts.get(c.axis, -1) + 1
            name = f"disturbance.rate.random.{c.axis}.{j}"
            rec = synthesize(c, _DEG**2, False, self.seeds, name, n_ticks, fs) if synthesize_random else None
            self._random.append((True, ANG_AXES.index(c.axis), rec))
        counts = {}
        for i, c in enumerate(lv.random):
            check_band(c, f"{_KEY}.linear_vibration.random.{i}")
            j = counts[c.axis] = counts.get(c.axis, -1) + 1
            name = f"disturbance.linear.random.{c.axis}.{j}"
            rec = synthesize(c, STANDARD_GRAVITY**2, True, self.seeds, name, n_ticks, fs) if synthesize_random else None
            self._random.append((False, LIN_AXES.index(c.axis), rec))
        self._profile = None
        if br.profile_csv is not None:
            self._profile = ProfileRates(
                br.profile_csv,
                Path(scenario_dir),
                scenario_file,
                f"{_KEY}.base_rate.profile_csv",
                float((n_ticks - 1) / fs),
                n_ticks,
            )

    @property
    def random_bytes(self) -> int:
        """Memory held by the synthesised random components, bytes."""
        return sum(r.nbytes for _, _, r in self._random if r is not None)

    def chunk(self, k0: int, k1: int) -> BaseMotion:
        """The commands at the ticks ``k0 .. k1 - 1``, each ``(k1 - k0, n_runs, 3)``."""
        n_runs = len(self.seeds)
        t = np.arange(k0, k1) / self.fs
        rate = np.zeros((n_runs, 3, k1 - k0))
        vel = np.zeros((n_runs, 3, k1 - k0))
        br, lv = self.cfg.base_rate, self.cfg.linear_vibration
        for s in br.sines:
            ax = ANG_AXES.index(s.axis)
            rate[:, ax] += (s.amplitude_dps * _DEG) * np.sin(2 * math.pi * s.frequency_hz * t + s.phase_deg * _DEG)
        for s in lv.sines:
            ax = LIN_AXES.index(s.axis)
            w = 2 * math.pi * s.frequency_hz
            vel[:, ax] += -(s.amplitude_mps2 / w) * np.cos(w * t + s.phase_deg * _DEG)
        for angular, ax, rec in self._random:
            if rec is None:
                raise RuntimeError("BaseMotionStream(synthesize_random=False) only checks the configuration")
            (rate if angular else vel)[:, ax] += rec[:, k0:k1]
        if self._profile is not None:
            for axis, r in self._profile.at(t).items():
                rate[:, ANG_AXES.index(axis)] += r
        return BaseMotion(
            rate_rad_s=np.ascontiguousarray(rate.transpose(2, 0, 1)),
            velocity_m_s=np.ascontiguousarray(vel.transpose(2, 0, 1)),
        )
