"""The result objects of :mod:`sim.api` that hold a run's metrics: :class:`RunMetrics` (one
run: its status and one :class:`AxisMetrics` per axis) and :class:`PredictedMetrics` (the
linear model's figures for one axis), with :data:`METRIC_KEYS`; each is built from, and
gives back, the dictionaries of ``metrics.json`` (``from_dict``, ``as_dict``).  Imported
and re-exported by :mod:`sim.api` (``from sim.api import RunMetrics``); see docs/api.md.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from sim.core.status import DIVERGED, OK
from sim.core.trace import AXES

__all__ = ["METRIC_KEYS", "PredictedMetrics", "AxisMetrics", "RunMetrics"]

#: The per-axis metrics of a run (``sim.core.metrics.axis_metrics``), units in the names.
METRIC_KEYS = (
    "jitter_rms_urad",
    "exposure_jitter_rms_urad",
    "peak_urad",
    "drift_urad_per_s",
    "los_random_walk_urad_rts",
    "rate_error_rms_dps",
    "rate_error_var_dps2",
    "gyro_noise_var_dps2",
    "rate_noise_ratio",
)


def _opt(v) -> float | None:
    return None if v is None else float(v)


@dataclass(frozen=True)
class PredictedMetrics:
    """The linear model's figures for one axis (``sim.core.metrics`` units); ``None``
    where the model gives none.  ``drift_rms_urad_per_s`` is the RMS over seeds of
    ``drift_urad_per_s`` (whose mean is zero); the peak is not predicted."""

    jitter_rms_urad: float | None = None
    exposure_jitter_rms_urad: float | None = None
    los_random_walk_urad_rts: float | None = None
    drift_rms_urad_per_s: float | None = None
    rate_error_rms_dps: float | None = None
    rate_error_var_dps2: float | None = None
    gyro_noise_var_dps2: float | None = None
    rate_noise_ratio: float | None = None

    @classmethod
    def from_dict(cls, d: dict[str, float]) -> PredictedMetrics:
        from controllers.predict import METRICS as PREDICTED_KEYS

        return cls(**{k: _opt(d.get(k)) for k in PREDICTED_KEYS})

    def as_dict(self) -> dict[str, float]:
        """The figures given, as in ``metrics.json``'s ``predicted``."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}


@dataclass(frozen=True)
class AxisMetrics:
    """Every metric of one axis of one run (``sim.core.metrics``; units in the names).

    The metrics are ``None`` for a diverged run (or one too short for the warm-up and a
    window); ``predicted`` is the linear model's figures where it applies, else ``None``.
    """

    jitter_rms_urad: float | None = None
    exposure_jitter_rms_urad: float | None = None
    peak_urad: float | None = None
    drift_urad_per_s: float | None = None
    los_random_walk_urad_rts: float | None = None
    rate_error_rms_dps: float | None = None
    rate_error_var_dps2: float | None = None
    gyro_noise_var_dps2: float | None = None
    rate_noise_ratio: float | None = None
    predicted: PredictedMetrics | None = None

    @classmethod
    def from_dict(cls, d: dict) -> AxisMetrics:
        pred = d.get("predicted")
        return cls(
            **{k: _opt(d.get(k)) for k in METRIC_KEYS},
            predicted=PredictedMetrics.from_dict(pred) if pred else None,
        )

    def as_dict(self) -> dict:
        """As in ``metrics.json``'s ``axes.<axis>``."""
        d = {k: getattr(self, k) for k in METRIC_KEYS if getattr(self, k) is not None}
        if self.predicted is not None:
            d["predicted"] = self.predicted.as_dict()
        return d


@dataclass(frozen=True)
class RunMetrics:
    """The metrics of one run (one seed): ``status`` ``"ok"``, ``"diverged"`` (then
    ``time_s``, the time it diverged at, s, and ``reason``) or ``"unstable_linear"`` (it
    finished, but its linear loop is unstable and ``controller.allow_unstable`` let it run;
    ``reason`` names the pole), and one :class:`AxisMetrics`
    per axis (``run.azimuth``, ``run.elevation``, or ``run["azimuth"]``)."""

    seed: int
    status: str
    azimuth: AxisMetrics
    elevation: AxisMetrics
    time_s: float | None = None
    reason: str | None = None
    #: Per axis whose predictions are of low confidence, ``{"level": "low", "reasons": [...]}``
    #: (``sim.core.loop_checks.low_confidence_reasons``); axes of normal confidence are absent.
    predicted_confidence: dict | None = None
    #: Why the linear model gave no predictions for this run (it failed after the run: the
    #: run's own metrics are kept), or None.
    prediction_unavailable: str | None = None

    @property
    def ok(self) -> bool:
        """The status is ``ok`` (``unstable_linear`` finished, but is not ``ok``)."""
        return self.status == OK

    @property
    def axes(self) -> dict[str, AxisMetrics]:
        return {a: getattr(self, a) for a in AXES}

    def __getitem__(self, axis: str) -> AxisMetrics:
        if axis not in AXES:
            raise KeyError(axis)
        return getattr(self, axis)

    @classmethod
    def from_dict(cls, d: dict) -> RunMetrics:
        return cls(
            seed=int(d["seed"]),
            status=d["status"],
            time_s=d.get("time_s"),
            reason=d.get("reason"),
            predicted_confidence=d.get("predicted_confidence"),
            prediction_unavailable=d.get("prediction_unavailable"),
            **{a: AxisMetrics.from_dict(d["axes"][a]) for a in AXES},
        )

    def as_dict(self) -> dict:
        """As one element of ``metrics.json``'s ``runs``."""
        d: dict = {"seed": self.seed, "status": self.status}
        if self.status == DIVERGED:
            d["time_s"] = self.time_s
        if not self.ok:
            d["reason"] = self.reason
        d["axes"] = {a: getattr(self, a).as_dict() for a in AXES}
        if self.prediction_unavailable:
            d["prediction_unavailable"] = self.prediction_unavailable
        if self.predicted_confidence:
            d["predicted_confidence"] = self.predicted_confidence
        return d
