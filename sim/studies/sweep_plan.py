"""The plan of a sweep: every point built, validated and given its identity, fast.

A sweep of :data:`~sim.studies.sweep_file.MAX_POINTS` points is checked whole before
anything is written, so a point must cost little: the scenario file is read once and each
``set`` / grid item parsed once (:class:`PointFactory`); a point's scenario is the file's
mapping with its overrides applied, validated with every top-level section that is the
same as an earlier point's taken as that point's validated section (pydantic does not
validate an instance of the section's model again; the scenario's cross-field checks all
run), so only what differs is validated; the presets are read once
(:func:`models.base.yamlio.read_yaml_cached`); what the identity and the checks derive from
a section is derived once per section (:func:`sim.studies.sweep_identity.memoized`).
About 1 ms a point.

The points are checked in an order that finds a bad value early (:func:`check_order`):
first the grid's first cell with each denoiser, then each grid value on its own (the
other keys at their first value), then the rest of the product.  The first bad point
ends the plan, named after the sweep key that caused it and, when that does not say which
point it is, the point's values.  Besides the schema, each point passes the checks of the
design that need no linear model (:func:`sim.core.resolve.check_spec`) and builds its
denoiser; the design itself, once per distinct loop, is :func:`sim.studies.sweep.run_sweep`'s.
"""

from __future__ import annotations

import copy
import itertools
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from filters.spec import parse_denoiser_spec, spec_overrides
from models.base.errors import ScenarioError
from models.base.schema import StrictModel
from models.base.textfile import not_regular
from models.base.yamlio import dump_value, read_yaml
from sim.studies.sweep_file import SweepConfig, load_sweep
from sim.studies.sweep_identity import code_fingerprint, identity_id, memoized, point_identity

__all__ = ["Point", "PointFactory", "plan", "check_order", "sweep_error"]


@dataclass(frozen=True)
class Point:
    """One grid cell with one denoiser, its validated scenario and its identity."""

    index: int
    cell: tuple[int, ...]  # the index of each grid key's value
    overrides: tuple[str, ...]  # the cell as key=value
    denoiser: str  # the spec as the sweep file writes it
    den_index: int
    sets: tuple[str, ...]  # every override of the scenario file, in order
    point_id: str
    identity: dict = field(compare=False, repr=False)
    scenario: Any = field(default=None, compare=False, repr=False)

    @property
    def label(self) -> str:
        """The point in words (its grid values and denoiser)."""
        return ", ".join(self.overrides) + f", denoiser {self.denoiser}"


class PointFactory:
    """The validated scenarios of one scenario file under many override lists.

    ``scenario(sets)`` is ``load_scenario(file, sets)`` (the same scenario, the same
    errors), with the file read once, each item parsed once and each top-level section
    validated once per distinct content (see the module docstring).
    """

    def __init__(self, file: Path) -> None:
        from sim.core.scenario import Scenario

        self.file = Path(file)
        data = read_yaml(self.file)
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ScenarioError(self.file, "", "a scenario must be a YAML mapping of keys")
        self.data = data
        self.parsed: dict[str, tuple[list[str], Any]] = {}
        self.sections: dict[tuple[str, str], StrictModel] = {}
        self.section_names = {
            k
            for k, f in Scenario.model_fields.items()
            if isinstance(f.annotation, type) and issubclass(f.annotation, StrictModel)
        }

    def _parse(self, item: str) -> tuple[list[str], Any]:
        from sim.core.overrides import parse_set

        hit = self.parsed.get(item)
        if hit is None:
            hit = self.parsed[item] = parse_set(item, self.file)
        return hit

    def _apply(self, changes: list[tuple[list[str], Any]]) -> dict:
        """:func:`sim.core.scenario.apply_values` (the same result, the same errors), copy on
        write: only the mappings and lists on the path of a change are copied, so an
        untouched section is the file's own object (validated once, see :meth:`scenario`)."""
        out = dict(self.data)
        owned = {id(out)}

        def own(node: Any) -> Any:
            if id(node) in owned or not isinstance(node, (dict, list)):
                return node
            node = dict(node) if isinstance(node, dict) else list(node)
            owned.add(id(node))
            return node

        for path, value in changes:
            node: Any = out
            for i, part in enumerate(path):
                last = i == len(path) - 1
                if isinstance(node, list):
                    if not part.isdigit() or int(part) >= len(node):
                        raise ScenarioError(self.file, ".".join(path[: i + 1]), f"no list element {part}")
                    key: Any = int(part)
                elif isinstance(node, dict):
                    key = part
                else:
                    raise ScenarioError(self.file, ".".join(path[:i]), "is not a mapping; cannot set a key in it")
                if last:
                    node[key] = copy.deepcopy(value)
                    owned.add(id(node[key]))
                    break
                if isinstance(node, dict) and node.get(key) is None:
                    node[key] = {}
                    owned.add(id(node[key]))
                node[key] = own(node[key])
                node = node[key]
        g = out.get("gyro")
        if isinstance(g, dict) and isinstance(g.get("noise"), dict) and "model" not in g["noise"]:
            out["gyro"] = own(g)  # completed from the preset in place
        return out

    def scenario(self, sets: tuple[str, ...] | list[str]) -> Any:
        """The validated scenario of the file with ``sets`` (raises :class:`ScenarioError`)."""
        from sim.core.scenario import complete_partial_noise, validate
        from sim.studies.sweep_identity import canonical_json

        data = self._apply([self._parse(s) for s in sets])
        complete_partial_noise(data)
        fresh: dict[str, tuple[str, str]] = {}
        for k, v in data.items():
            if k in self.section_names and isinstance(v, dict):
                if v is self.data.get(k):  # untouched: the file's own section
                    key = (k, "")
                else:
                    try:
                        key = (k, canonical_json(v))
                    except TypeError:  # keys that do not sort: validation refuses them
                        continue
                hit = self.sections.get(key)
                if hit is not None:
                    data[k] = hit
                else:
                    fresh[k] = key
        scn = validate(data, self.file)
        for k, key in fresh.items():
            self.sections[key] = getattr(scn, k)
        return scn


def point_sets(cfg: SweepConfig, spec: str, overrides: tuple[str, ...]) -> tuple[str, ...]:
    """Every override of a point, in order: its denoiser (name and parameters replace the
    file's), the sweep's ``set``, its grid values, no recording."""
    name, params = parse_denoiser_spec(spec)
    den = [f"denoiser.name={dump_value(name)}", "denoiser.params={}", *spec_overrides(params)]
    return (*den, *cfg.set, *overrides, "output.recording=false")


def check_order(dims: list[int], n_den: int) -> Iterator[tuple[tuple[int, ...], int]]:
    """Every ``(cell, denoiser index)`` once: the first cell with each denoiser, then each
    grid value alone (the other keys at their first value), then the rest in grid order."""
    first = tuple(0 for _ in dims)
    early = [(first, j) for j in range(n_den)]
    for i, n in enumerate(dims):
        early += [(first[:i] + (v,) + first[i + 1 :], 0) for v in range(1, n)]
    yield from early
    done = set(early)
    for cell in itertools.product(*(range(n) for n in dims)):
        for j in range(n_den):
            if (cell, j) not in done:
                yield cell, j


def _related(a: str, b: str) -> bool:
    return bool(a) and (a == b or a.startswith(b + ".") or b.startswith(a + "."))


def sweep_error(exc: ScenarioError, sweep: Path, scenario: Path, cfg: SweepConfig, pt: Point) -> ScenarioError:
    """A point's error, named after the sweep key that caused it where one did, with the
    point's values when the key alone does not say which point it is."""
    key, msg = exc.key, exc.message
    several = math.prod(len(v) for v in cfg.grid.values()) * len(cfg.denoisers) > 1
    at = f" (at the point {pt.label})" if several else ""
    if Path(exc.file) == scenario:
        for i, k in enumerate(cfg.grid):
            if _related(key, k):
                where = "" if key == k else f"{key}: "
                alone = len(cfg.grid) == 1 and len(cfg.denoisers) == 1
                value = pt.overrides[i].split("=", 1)[1]
                return ScenarioError(sweep, f"grid.{k}", f"value {value}: {where}{msg}" + ("" if alone else at))
        if _related(key, "denoiser"):
            return ScenarioError(sweep, f"denoisers.{pt.den_index}", f"'{pt.denoiser}': {key}: {msg}{at}")
        for i, s in reversed(list(enumerate(cfg.set))):  # the last one that touches it won
            if _related(key, s.split("=", 1)[0].strip()):
                return ScenarioError(sweep, f"set.{i}", f"{s}: {msg}{at}")
    return ScenarioError(exc.file, key, f"{msg} (sweep {sweep}, point {pt.label})")


def _duplicate(path: Path, keys: list[str], a: Point, b: Point) -> ScenarioError:
    """Two points with one identity: name the sweep key that makes them so."""
    if a.cell == b.cell:
        return ScenarioError(
            path,
            f"denoisers.{b.den_index}",
            f"'{b.denoiser}' gives the same points as '{a.denoiser}' (denoisers.{a.den_index}): the same "
            "denoiser once its parameters are completed from their defaults (or set/grid override it)",
        )
    diff = [i for i, (x, y) in enumerate(zip(a.cell, b.cell, strict=True)) if x != y]
    if len(diff) == 1 and a.den_index == b.den_index:
        k = keys[diff[0]]
        va, vb = a.overrides[diff[0]].split("=", 1)[1], b.overrides[diff[0]].split("=", 1)[1]
        return ScenarioError(path, f"grid.{k}", f"the values {va} and {vb} give the same scenario once validated")
    return ScenarioError(path, "grid", f"the points ({a.label}) and ({b.label}) are the same simulation")


def _check_point(scn: Any, file: Path, memo: dict) -> None:
    """What refuses a point without a linear model or the denoisers' libraries: the
    design's cheap checks (:func:`sim.core.resolve.check_spec`), the denoiser's and the
    optional blocks' names and parameters against their schemas
    (:func:`sim.core.resolve.check_plugins`: a refused one imports no scipy).  Each distinct
    section is checked once (``memo``)."""
    from models.gyro import resolve_gyro
    from sim.core.resolve import check_plugins, check_spec

    gyro = memoized(memo, "gyro-merged", scn.gyro, lambda: resolve_gyro(scn.gyro, file))
    check_spec(scn, gyro, file)

    def light() -> str:
        try:
            check_plugins(scn, file, gyro)
        except ScenarioError as exc:
            return f"{exc.key}\0{exc.message}"
        return ""

    # the check depends on the denoiser, the blocks, the rate and (from_gyro) the gyro
    tag = f"light@{scn.control_hz!r}@{id(scn.blocks)}@{id(gyro)}"
    if err := memoized(memo, tag, scn.denoiser, light):
        key, msg = err.split("\0", 1)
        raise ScenarioError(file, key, msg)


def _build_denoiser(scn: Any, file: Path, memo: dict) -> None:
    """The point's denoiser built (what its constructor refuses: a wavelet that is not
    orthogonal, a model that is not detectable); one that takes its model from the gyro or
    the plant is built when resolved.  Run once every point has passed
    :func:`_check_point`, so a point refused by those imports nothing heavy first."""
    from filters.registry import DenoiserSpecError, make_denoiser

    den = scn.denoiser
    if any(den.params.get(k) for k in ("from_gyro", "from_plant")):
        return

    def build() -> str:
        try:
            make_denoiser(den, scn.control_hz)
        except DenoiserSpecError as exc:
            return f"{exc.key}\0{exc}"
        return ""

    if err := memoized(memo, f"denoiser@{scn.control_hz!r}", den, build):
        key, msg = err.split("\0", 1)
        raise ScenarioError(file, key, msg)


def plan(
    path: Path, code: dict | None = None, progress: Callable[[int, int], None] | None = None
) -> tuple[SweepConfig, Path, list[Point]]:
    """The sweep's config, scenario file and points (grid-major, then denoiser), each point
    validated (:func:`_check_point` included) and its identity computed, checked in the
    order of :func:`check_order`; ``progress(k, n)`` is called as points are checked.

    Raises
    ------
    ScenarioError
        The sweep file, the scenario or a point is invalid, or two points would be the same.
    """
    path = Path(path)
    cfg = load_sweep(path)
    scenario = Path(os.path.realpath(path.parent / cfg.scenario))  # (never raises on a loop of links)
    if (why := not_regular(scenario, "scenario")) is not None:
        raise ScenarioError(path, "scenario", f"{scenario} {why}" if why.startswith("is ") else f"{why}: {scenario}")
    code = code_fingerprint() if code is None else code
    factory = PointFactory(scenario)
    keys = list(cfg.grid)
    dims = [len(cfg.grid[k]) for k in keys]
    n_den = len(cfg.denoisers)
    n = math.prod(dims) * n_den
    strides = [math.prod(dims[i + 1 :]) for i in range(len(dims))]
    digests: dict = {}
    memo: dict = {}
    by_index: dict[int, Point] = {}
    checked: list[Point] = []
    seen: dict[str, Point] = {}
    items = [[f"{key}={dump_value(v)}" for v in cfg.grid[key]] for key in keys]
    den_sets = [point_sets(cfg, spec, ()) for spec in cfg.denoisers]
    for k, (cell, j) in enumerate(check_order(dims, n_den)):
        ov = tuple(items[d][i] for d, i in enumerate(cell))
        spec = cfg.denoisers[j]
        sets = (*den_sets[j][:-1], *ov, den_sets[j][-1])
        index = sum(c * s for c, s in zip(cell, strides, strict=True)) * n_den + j
        pt = Point(index, cell, ov, spec, j, sets, "", {})
        try:
            scn = factory.scenario(sets)
            ident = point_identity(scn, scenario, cfg.seeds, code, digests, memo)
            _check_point(scn, scenario, memo)
        except ScenarioError as exc:
            raise sweep_error(exc, path, scenario, cfg, pt) from None
        pt = Point(index, cell, ov, spec, j, sets, identity_id(ident), ident, scn)
        if (other := seen.setdefault(pt.point_id, pt)) is not pt:
            first, second = sorted((other, pt), key=lambda p: p.index)
            raise _duplicate(path, keys, first, second)
        by_index[index] = pt
        checked.append(pt)
        if progress is not None:
            progress(k + 1, n)
    for pt in checked:  # (in the order checked) the denoisers built, once all passed the light checks
        try:
            _build_denoiser(pt.scenario, scenario, memo)
        except ScenarioError as exc:
            raise sweep_error(exc, path, scenario, cfg, pt) from None
    return cfg, scenario, [by_index[i] for i in range(n)]
