"""losim as a library: ``load -> resolve -> simulate -> metrics / predict``, and ``write``.

The command line is a thin layer over these functions (``losim run`` is
:func:`resolve`, :func:`simulate`, :func:`write` and a printed table), so a script gets
the same numbers as ``metrics.json``, as objects::

    from sim import api

    res = api.resolve("scenarios/quickstart.yaml", sets=["duration_s=3"])
    run = api.simulate(res, seeds=2)
    run.metrics[0].azimuth.jitter_rms_urad      # µrad
    run.los_error_urad                           # (n, runs, 2), µrad
    api.predict(res).azimuth.jitter_rms_urad     # the linear model's figure, µrad

Units are in the names (``_urad``, ``_dps``, ``_s``); SI arrays (``Run.result``) are
rad, rad/s, s.  See docs/api.md.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sim.api_metrics import METRIC_KEYS, AxisMetrics, PredictedMetrics, RunMetrics
from sim.core.scenario import Scenario
from sim.core.status import OK, overall_status, run_statuses
from sim.core.trace import AXES, RunTrace

if TYPE_CHECKING:
    from controllers.predict import Prediction as ModelPrediction
    from sim.core.resolve import Resolved
    from sim.core.runner import SimResult

# Importing this module costs only the schema (pydantic, the strict YAML reader): the
# resolver, the runner and the linear model (MuJoCo, numba, python-control, scipy: seconds)
# are imported by the functions that need them, so that ``losim`` refuses a scenario that
# fails its schema in well under a second (``tests/unit/test_import_light.py``).

__all__ = [
    "load",
    "resolve",
    "simulate",
    "predict",
    "write",
    "Run",
    "RunMetrics",
    "AxisMetrics",
    "PredictedMetrics",
    "Prediction",
    "check_out_dir",
    "METRIC_KEYS",
    "PREDICTED_KEYS",  # noqa: F822 - a module __getattr__ (PEP 562): imported on first use
]


def __getattr__(name: str):
    """``PREDICTED_KEYS`` (``controllers.predict.METRICS``), imported on first use (PEP 562)."""
    if name == "PREDICTED_KEYS":
        from controllers.predict import METRICS

        return METRICS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ----------------------------------------------------------------------------- the steps


def load(path: str | Path, sets: Iterable[str] = ()) -> Scenario:
    """Read and validate a scenario file, each ``KEY=VALUE`` of ``sets`` applied first
    (as ``--set``); raise :class:`models.base.errors.ScenarioError`."""
    from sim.core.scenario import load_scenario

    return load_scenario(Path(path), list(sets))


def resolve(
    scenario: Scenario | str | Path,
    sets: Iterable[str] = (),
    *,
    file: str | Path | None = None,
    strict: bool = False,
) -> Resolved:
    """Resolve a scenario (a :class:`Scenario` or a file path) once: presets, plants,
    designed PI gains, the loop's blocks and reports (``Resolved.reports[axis]``).

    A path is loaded with ``sets`` applied.  A :class:`Scenario` takes no ``sets`` (load
    it with them); pass ``file`` so that its relative paths (``gimbal.model_file``, a
    base-rate CSV) resolve beside it and errors name it.  ``strict`` (as ``--strict``,
    ``controller.strict: true``) refuses a design that leaves a slow, lightly damped mode
    instead of warning about it (``Resolved.reports[axis].warnings``).
    """
    sets = list(sets)
    if isinstance(scenario, Scenario):
        from sim.core.resolve import resolve as _resolve

        if sets:
            raise TypeError("resolve(Scenario, sets): apply the sets when loading: load(path, sets)")
        if strict:
            scenario = scenario.model_copy(
                update={"controller": scenario.controller.model_copy(update={"strict": True})}
            )
        return _resolve(scenario, Path(file) if file is not None else None)
    if strict:
        sets.append("controller.strict=true")
    path = Path(scenario)
    scn = load(path, sets)  # the schema's refusals come before the resolver is imported
    from sim.core.resolve import resolve as _resolve

    return _resolve(scn, path)


def simulate(
    resolved: Resolved,
    seeds: int | Sequence[int] | None = None,
    *,
    full_record: bool = False,
    progress: Callable[[int, int], None] | None = None,
    keep: bool = True,
) -> Run:
    """Run the closed loop and return a :class:`Run`.

    ``seeds``: ``None`` runs the scenario's ``seed``; an int ``n`` runs ``seed .. seed+n-1``
    (``losim run --seeds n``); a sequence runs exactly those seeds.  ``full_record``
    records run ``output.record_seed_index`` to a recording as the run goes (for
    :func:`write`, when the scenario's ``output.recording`` is on) and, with ``keep``, keeps
    the poses, base motion and motor torque of every run (for :meth:`Run.trace`).
    ``keep`` (default) keeps the whole arrays (:attr:`Run.los_error_urad`,
    :meth:`Run.signal_dps`): memory grows with ticks x runs; ``keep=False`` streams, as the
    command line does: metrics and recording in memory that does not grow with the run
    (``docs/architecture.md``, "Streaming").  ``progress(k, n)`` is called every few
    dozen ticks with the ticks done (``sim.output.progress.RunProgress``).  A batch that
    cannot fit in the machine's memory is refused first (:class:`ScenarioError`,
    ``sim.core.limits``).
    """
    from sim.core.resolve import Resolved
    from sim.core.runner import simulate as _simulate

    if not isinstance(resolved, Resolved):
        raise TypeError(f"simulate() takes a Resolved (from resolve()), not {type(resolved).__name__}")
    base = resolved.scenario.seed
    if seeds is None:
        seeds = [base]
    elif isinstance(seeds, (int, np.integer)):
        if seeds < 1:
            raise ValueError("simulate(seeds=n) needs n >= 1")
        seeds = [base + i for i in range(int(seeds))]
    else:
        seeds = [int(s) for s in seeds]
        if not seeds:
            raise ValueError("simulate(seeds=[]) : give at least one seed")
    from sim.core.scenario_checks import check_record_index

    scn = resolved.scenario
    check_record_index(scn, len(seeds), resolved.file)  # the recorded run is in the batch
    writer = record = None
    if full_record and scn.output.recording:
        from sim.output.recording_stream import temp_recording

        writer = temp_recording(scn, 1)
        record = (scn.output.record_seed_index, writer.sink(scn.denoiser.name, scn.n_ticks))
    try:
        res = _simulate(resolved, seeds, full_record=full_record and keep, progress=progress, keep=keep, record=record)
        if writer is not None:
            from sim.output.recording_stream import forget_on_collect

            res.recording = writer.close()
            res.recorded = True
            forget_on_collect(res, res.recording)
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    return Run(res)


def predict(resolved: Resolved) -> Prediction:
    """The linear model's predictions of the metrics (``controllers.predict``), for the
    scenario's full duration; ``applies`` is false (with ``reasons``) where it does not
    apply (a non-LTI denoiser, a rate command, a CSV base-rate profile, a user MJCF)."""
    from controllers.predict import predict_built

    p = predict_built(resolved)
    axes = {a: PredictedMetrics.from_dict(ap.metrics) for a, ap in p.axes.items()} if p.applies else {}
    return Prediction(
        applies=p.applies,
        reasons=tuple(p.reasons),
        azimuth=axes.get("azimuth"),
        elevation=axes.get("elevation"),
        detail=p,
    )


def write(run: Run, out_dir: str | Path) -> Path:
    """Write ``out_dir/metrics.json`` (:meth:`Run.metrics_dict`) and, when the scenario's
    ``output.recording`` is on, ``out_dir/recording.rrd`` (written while the run went:
    :func:`simulate` with ``full_record=True``), atomically (a hidden temporary folder beside
    ``out_dir`` replaces it when everything is written), as ``losim run`` does.  Return
    ``out_dir``."""
    from sim.core.atomic import atomic_dir
    from sim.core.inputs import loaded_files
    from sim.core.results import write_json
    from sim.output.recording_stream import place_recording

    out = Path(out_dir)
    file = run.resolved.file
    inputs = (
        []
        if file is None
        else [("", file), *((f"{k} of {file}", p) for k, p in loaded_files(run.scenario, file).items())]
    )
    check_out_dir(out, inputs)
    res = run.result
    scn = run.scenario
    if scn.output.recording and not res.recorded:
        raise ValueError(
            "write(): the scenario records (output.recording) but the run has no full record; "
            "simulate(..., full_record=True) or set output.recording=false"
        )
    doc = run.metrics_dict()
    with atomic_dir(out, "run") as tmp:
        write_json(tmp / "metrics.json", doc)
        # a diverged run was recorded up to (not including) the tick it diverged at; a run
        # that ended within its first two ticks has no recording
        if scn.output.recording and res.recording is not None:
            place_recording(res.recording, tmp / "recording.rrd")
    return out


def check_out_dir(out: str | Path, inputs: Iterable[str | Path] = (), key: str = "--out", command: str = "run") -> None:
    """Refuse, leaving nothing behind, an output folder that cannot or must not be
    written (:class:`ScenarioError` naming it): a file, ``/``, the current folder or a
    parent of it, a non-empty folder losim did not write, a folder another command than
    ``command`` wrote (a sweep's), a folder inside another output folder, a folder holding
    one of ``inputs``, a folder that cannot be created or written
    (:func:`sim.core.outdir.check_out_dir`); ``key`` is the option named in the message."""
    from sim.core.outdir import check_out_dir as check

    check(out, inputs, key, command=command)


# ----------------------------------------------------------------------------- result objects


@dataclass(frozen=True)
class Prediction:
    """The linear model's predictions (:func:`predict`): per axis a
    :class:`PredictedMetrics` (``None`` where ``applies`` is false, ``reasons`` saying
    why); ``detail`` is the model's full answer (``controllers.predict.Prediction``: the
    variance budget per source, the cumulative PSDs)."""

    applies: bool
    reasons: tuple[str, ...]
    azimuth: PredictedMetrics | None
    elevation: PredictedMetrics | None
    detail: ModelPrediction = field(repr=False)

    @property
    def axes(self) -> dict[str, PredictedMetrics | None]:
        return {a: getattr(self, a) for a in AXES}


@dataclass(frozen=True)
class Run:
    """A simulated batch (one run per seed), after the model of python-control's
    ``TimeResponseData``: named arrays with their units in the names.

    ``result``
        The raw :class:`sim.core.runner.SimResult` (SI; ``.signal(name)``, ``.quat``).
    ``time_s``
        Tick times ``(n,)``, s, of the ``n`` ticks simulated.
    ``los_error_urad``
        LOS error ``(n, runs, 2)``, µrad (cross-elevation "azimuth", elevation); a
        diverged run's rows from its divergence on are not meaningful.
    ``status``
        Per run ``"ok"``, ``"diverged"`` or ``"unstable_linear"`` (:class:`RunMetrics`);
        ``diverged_at_s`` the time (or ``None``).
    ``metrics``
        Per run a :class:`RunMetrics`; :meth:`metrics_dict` is ``metrics.json``.
    """

    result: SimResult = field(repr=False)

    def __post_init__(self) -> None:
        """The runs' outcome is final (the runner settled it as the runs ended: a run whose
        metrics overflow ended diverged, ``sim.core.runner``), so :attr:`status` is a plain
        read of the result; ``sim.core.results.settle`` hands out the metric arrays."""
        from sim.core.results import settle

        settle(self.result)

    @property
    def resolved(self) -> Resolved:
        return self.result.built

    @property
    def scenario(self) -> Scenario:
        return self.result.built.scenario

    @property
    def seeds(self) -> tuple[int, ...]:
        return tuple(self.result.seeds)

    @property
    def n_runs(self) -> int:
        return len(self.result.seeds)

    @property
    def time_s(self) -> np.ndarray:
        return self.result.time_s[: self.result.n_done]

    @property
    def kept(self) -> bool:
        """Whether the whole arrays were kept (``simulate(..., keep=True)``)."""
        return self.result.rec is not None

    @property
    def status(self) -> tuple[str, ...]:
        # settled when the Run was made (sim.core.results.settle); a finished run whose linear
        # loop is unstable (controller.allow_unstable) is "unstable_linear" (sim.core.status)
        return run_statuses(self.result)

    @property
    def diverged_at_s(self) -> tuple[float | None, ...]:
        hz = self.scenario.control_hz
        return tuple(None if s < 0 else float(s / hz) for s in self.result.status)

    @property
    def ok(self) -> bool:
        """Every run is ``ok``: none diverged, and the linear loop is stable (a run that
        finished with an unstable linear loop, ``unstable_linear``, is not ``ok``; the
        command's exit code is then 1, as for a divergence)."""
        return all(s == OK for s in self.status)

    @cached_property
    def los_error_urad(self) -> np.ndarray:
        from sim.core.metrics import los_error_rad

        n = self.result.n_done
        quat = self.result.quat  # raises for a run that kept no arrays
        return los_error_rad(quat[:n], self.result.cmd[:n], self.scenario.control_hz) * 1e6

    def signal_dps(self, name: str) -> np.ndarray:
        """A recorded rate signal ``(n, runs, 2)`` in deg/s: ``w_true`` (payload inertial
        rate), ``g`` (gyro), ``yf`` (denoised gyro)."""
        return np.degrees(self.result.signal(name)[: self.result.n_done])

    def trace(self, i: int = 0) -> RunTrace:
        """The :class:`RunTrace` of run ``i`` (needs ``full_record=True``)."""
        return self.result.trace(i)

    @cached_property
    def _runs(self) -> list[dict]:
        from sim.core.results import run_metrics

        return run_metrics(self.result)

    @cached_property
    def metrics(self) -> tuple[RunMetrics, ...]:
        return tuple(RunMetrics.from_dict(r) for r in self._runs)

    @property
    def loop_warnings(self) -> list[str]:
        """Warnings about the linear loop (``sim.core.loop_checks.loop_warnings``): unstable,
        or PM < 30 deg or GM < 6 dB; empty for a sound loop (``metrics.json``'s ``loop_warnings``)."""
        from sim.core.loop_checks import loop_warnings

        return [w for ws in loop_warnings(self.resolved.loops, self.resolved.reports).values() for w in ws]

    def metrics_list(self) -> list[dict]:
        """The per-run metrics as dictionaries (``metrics.json``'s ``runs``, with ``seed``)."""
        return self._runs

    def metrics_dict(self) -> dict:
        """Exactly what ``losim run`` writes to ``metrics.json`` (before non-finite floats
        become ``null`` and floats are rounded to 12 digits)."""
        runs = self._runs
        scn = self.scenario
        one = len(runs) == 1
        doc: dict = {
            "scenario": scn.name,
            "seed": scn.seed,
            "status": overall_status([r["status"] for r in runs]),
        }
        doc["loop_warnings"] = self.loop_warnings
        if one:
            doc.update({k: v for k, v in runs[0].items() if k != "seed"})
        else:
            doc["runs"] = runs
        doc["parameters"] = parameters(self.resolved)
        return doc


def parameters(built: Resolved) -> dict:
    """``metrics.json``'s ``parameters``: the resolved scenario (gyro preset merged) and
    ``derived`` (the designed loop per axis, motor constant, axis inertias)."""
    d = built.scenario.model_dump(mode="json")
    d["gyro"] = built.gyro.model_dump(mode="json")
    d["derived"] = {
        "loops": {a: built.reports[a].as_dict() for a in AXES},
        "motor_k_nm_per_a": {a: built.motors[a].k for a in AXES},
        "inertia_kgm2": {a: built.loops[a].plant.inertia_kgm2 for a in AXES},
    }
    return d
