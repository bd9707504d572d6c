"""The sweep file of ``losim sweep`` (``docs/sweeps.md``): its schema and its limits, checked
before any point is built.

Every count in it is capped up front, before anything grows with it: ``seeds`` at most
:data:`sim.core.limits.MAX_SEEDS` (one point's seeds are one MuJoCo batch in one process),
the points (the product of the grid's value lists times the denoisers) at most
:data:`MAX_POINTS`.  Each refusal is a :class:`~models.base.errors.ScenarioError` naming the
sweep file and its key.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError, field_validator

from filters.spec import SpecError, parse_denoiser_spec
from models.base.errors import ScenarioError, excerpt
from models.base.schema import StrictModel, error_key, error_message, input_text
from models.base.textfile import not_regular
from models.base.yamlio import dump_value, read_yaml
from sim.core.limits import MAX_SEEDS
from sim.studies.sweep_identity import canonical_json

__all__ = ["SweepConfig", "load_sweep", "MAX_POINTS", "MAX_SEEDS"]

#: Most points a sweep may have (each is validated and its identity hashed before the first runs).
MAX_POINTS = 10_000
_NAME = r"^[A-Za-z0-9_][A-Za-z0-9._-]{0,99}$"


class SweepConfig(StrictModel):
    """A sweep file."""

    scenario: str = Field(description="Scenario YAML, relative to the sweep file.")
    name: str = Field("sweep", pattern=_NAME, description="Name of the sweep (the default folder out/<name>).")
    set: list[str] = Field(default_factory=list, description="--set overrides for every point.")
    grid: dict[str, list[Any]] = Field(description="Dotted key -> values; the sweep is their product.")
    denoisers: list[str] = Field(default_factory=lambda: ["none"], description="Denoisers per grid cell.")
    seeds: int = Field(4, description=f"Seeds per point, 1 to {MAX_SEEDS} (common random numbers across points).")
    store: str | None = Field(None, description="Store of the results (default <out>/points.jsonl).")

    @field_validator("grid")
    @classmethod
    def _keys(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for k in v:
            if not k or any(not p.strip() for p in k.split(".")) or "=" in k:
                raise ValueError(f"'{k}' is not a dotted scenario key (like controller.closed_loop.natural_hz)")
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v: int) -> int:
        if not 1 <= v <= MAX_SEEDS:
            raise ValueError(
                f"must be 1 to {MAX_SEEDS} (got {excerpt(v)}): a point's seeds run as one MuJoCo batch in one "
                "process (docs/errors.md, Limits)"
            )
        return v


def _canon(v: Any) -> str:
    """``v`` as canonical JSON (its repr when its keys cannot be sorted: the point's
    validation refuses such a value)."""
    try:
        return canonical_json(v)
    except TypeError:
        return repr(v)


def load_sweep(path: Path) -> SweepConfig:
    """Read and validate a sweep file (:class:`ScenarioError` naming the key on bad input):
    the schema, then the counts (before anything is built from them), then the grid's keys,
    duplicate values and denoiser specs, and the ``set`` items' syntax."""
    from sim.core.overrides import parse_set

    path = Path(path)
    if (why := not_regular(path, "sweep")) is not None:
        raise ScenarioError(path, "", why)
    data = read_yaml(path)
    try:
        cfg = SweepConfig.model_validate(data)
    except ValidationError as exc:
        e = exc.errors(include_url=False)[0]
        msg = error_message(e)
        if e["type"] == "string_pattern_mismatch":
            msg = "must be 1-100 letters, digits, '.', '_' or '-' (not starting with '.' or '-')" + input_text(e)
        elif e["type"] == "value_error":
            msg = str(e["ctx"]["error"])
        raise ScenarioError(path, error_key(e), msg) from None
    if not cfg.grid:
        raise ScenarioError(path, "grid", "needs at least one key with a non-empty list of values")
    for k, values in cfg.grid.items():
        if not values:
            raise ScenarioError(path, f"grid.{k}", "needs at least one value (an empty list makes no point)")
    if not cfg.denoisers:
        raise ScenarioError(path, "denoisers", "needs at least one denoiser (none for no denoiser)")
    n = math.prod(len(v) for v in cfg.grid.values()) * len(cfg.denoisers)
    if n > MAX_POINTS:
        sizes = " x ".join(str(len(v)) for v in cfg.grid.values()) + f" values x {len(cfg.denoisers)} denoisers"
        raise ScenarioError(
            path,
            "grid",
            f"{n} points ({sizes}) is more than the limit of {MAX_POINTS}: every point is validated and "
            "hashed before the first one runs (docs/errors.md, Limits)",
        )
    keys = list(cfg.grid)
    for k in keys:
        for other in keys:
            if other != k and k.startswith(other + "."):
                raise ScenarioError(path, f"grid.{k}", f"overlaps the grid key {other} (set one or the other)")
        seen: dict[str, int] = {}
        for i, v in enumerate(cfg.grid[k]):
            if (j := seen.setdefault(_canon(v), i)) != i:
                raise ScenarioError(path, f"grid.{k}.{i}", f"the value {dump_value(v)} is given twice (also at {j})")
    specs: dict[str, int] = {}
    for i, spec in enumerate(cfg.denoisers):
        try:
            name, params = parse_denoiser_spec(spec)
        except SpecError as exc:
            raise ScenarioError(path, f"denoisers.{i}", str(exc)) from None
        if (j := specs.setdefault(canonical_json([name, params]), i)) != i:
            raise ScenarioError(path, f"denoisers.{i}", f"'{spec}' is given twice (also denoisers.{j})")
    for i, item in enumerate(cfg.set):
        try:
            parse_set(item, path)
        except ScenarioError as exc:
            raise ScenarioError(path, f"set.{i}", f"{excerpt(item)}: {exc.message}") from None
    return cfg
