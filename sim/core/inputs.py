"""The files a scenario loads, found before any work.

A run reads the scenario file and, through its keys, :data:`FILE_KEYS`: the MJCF model
``gimbal.model_file`` (relative to the scenario's folder, as
:func:`sim.core.loaded_files.read_model_file` reads it when the scenario is resolved) and
the base-rate profile CSV ``disturbance.base_rate.profile_csv.file`` (relative to the
scenario's folder unless absolute, as :func:`models.disturbance_profile.profile_rates`
reads it).  Those are the files an output
folder must not hold (:func:`sim.core.outdir.check_out_dir`: replacing the folder would
delete them) and the files a sweep point's identity hashes
(:mod:`sim.studies.sweep_identity`).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = ["FILE_KEYS", "loaded_files", "scenario_inputs", "config_inputs"]

#: The scenario keys that name a file the run reads.
FILE_KEYS = ("gimbal.model_file", "disturbance.base_rate.profile_csv.file")


def _abs(p: Path) -> Path:
    return Path(os.path.realpath(p))  # never raises (a loop of links stays as it is)


def loaded_files(scn: Any, file: str | Path | None) -> dict[str, Path]:
    """Every file the validated scenario ``scn`` (read from ``file``) loads, by its key
    (:data:`FILE_KEYS`), resolved as the run resolves it (symbolic links followed)."""
    base = Path(file).parent if file is not None else Path.cwd()
    out: dict[str, Path] = {}
    if scn.gimbal.model_file:
        out["gimbal.model_file"] = _abs(base / scn.gimbal.model_file)
    prof = scn.disturbance.base_rate.profile_csv
    if prof is not None:
        p = Path(prof.file)
        out["disturbance.base_rate.profile_csv.file"] = _abs(p if p.is_absolute() else base / p)
    return out


def _named(scn: Any, path: Path, where: str) -> list[tuple[str, Path]]:
    return [(f"{key} of {where}", p) for key, p in loaded_files(scn, path).items()]


def scenario_inputs(path: str | Path, sets: Iterable[str] = (), scn: Any = None) -> list[tuple[str, Path]]:
    """The scenario file and every file it loads with the ``--set`` overrides ``sets``, as
    ``(label, path)`` pairs for :func:`sim.core.outdir.check_out_dir`; the label names the
    key (``"gimbal.model_file of s.yaml"``, ``""`` for the scenario itself).  ``scn`` is the
    scenario already loaded with ``sets``, if it is.

    Raises
    ------
    ScenarioError
        The scenario (with ``sets``) is invalid: the command's own refusal, found first.
    """
    from sim.core.scenario import load_scenario

    path = Path(path)
    if scn is None:
        scn = load_scenario(path, list(sets))
    return [("", path), *_named(scn, path, str(path))]


def config_inputs(path: str | Path, sets: Iterable[str], configs: dict[str, list[str]]) -> list[tuple[str, Path]]:
    """:func:`scenario_inputs` of each configuration of ``compare --configs`` (its overrides
    on top of ``sets``), labelled by the configuration; a configuration the scenario refuses
    is left to the comparison's own check (which names it)."""
    from models.base.errors import ScenarioError
    from sim.core.scenario import load_scenario

    path = Path(path)
    out: list[tuple[str, Path]] = []
    for name, over in configs.items():
        try:
            scn = load_scenario(path, [*sets, *over])
        except ScenarioError:
            continue
        out += _named(scn, path, f"{path}, configuration {name}")
    return out
