"""The configurations of ``losim compare``: the ``--configs`` file and the limits of a
comparison, checked before the scenario (and the libraries of the simulation) are loaded.

A configs file maps a configuration name to a list of ``KEY=VALUE`` overrides (``--set``
values); the first configuration is the reference.  A comparison has 2 to
:data:`MAX_CONFIGS` configurations (or ``--denoisers``), and a configuration cannot set a key
of :data:`COMMON_KEYS`: what the paired comparison holds equal for all of them.
"""

from __future__ import annotations

from pathlib import Path

from models.base.errors import ScenarioError, excerpt
from models.base.names import forbidden_char
from models.base.textfile import not_regular
from models.base.yamlio import read_yaml
from sim.core.overrides import parse_set

__all__ = ["MAX_CONFIGS", "COMMON_KEYS", "check_count", "load_configs", "denoiser_configs", "check_configs_light"]

#: Most configurations (or denoisers) of one comparison: each is resolved (its gains
#: designed when it needs them) and its whole batch held until the summary.
MAX_CONFIGS = 64
#: Keys a configuration cannot set, and why: what the comparison holds equal for all of
#: them (its seeds, run length and metrics: a paired difference compares the same seeds
#: over the same window, measured the same way) or takes from the scenario as a whole.
COMMON_KEYS = {
    "seed": "every configuration runs on the comparison's seeds (--seeds; the first with --set seed=N)",
    "duration_s": "every configuration runs for the same time: the paired differences compare the same "
    "window of the same seeds (set it for all with --set)",
    "metrics": "the metrics are measured the same way for every configuration (set them for all with --set)",
    "output": "the outputs are the comparison's, not a configuration's (set them with --set)",
    "name": "the comparison is named after the scenario (set it for all with --set name=...)",
    "description": "the comparison's description is the scenario's (set it for all with --set)",
}


def check_count(n: int, file: Path | str | None, key: str, what: str) -> None:
    """Refuse fewer than 2 or more than :data:`MAX_CONFIGS` configurations (or denoisers)."""
    if n < 2:
        raise ScenarioError(
            file,
            key,
            f"{'only one' if n == 1 else 'no'} {what.removesuffix('s')}: a comparison needs at least two (the "
            "first is the reference the others are compared to); for one configuration's statistics over seeds, "
            "use losim run --seeds N",
        )
    if n > MAX_CONFIGS:
        raise ScenarioError(
            file,
            key,
            f"{n} {what} is more than the limit of {MAX_CONFIGS}: every configuration is resolved and its "
            "whole batch held in memory until the summary (docs/errors.md, Limits)",
        )


def load_configs(file: Path) -> dict[str, list[str]]:
    """Read a configs file: a mapping of configuration name to a list of ``KEY=VALUE``
    overrides (``--set`` values; none: an empty list or nothing).  The first is the
    reference.  Raises :class:`ScenarioError` naming ``file`` and the configuration."""
    file = Path(file)
    if (why := not_regular(file, "configs")) is not None:
        raise ScenarioError(file, "", why)
    data = read_yaml(file)
    if not isinstance(data, dict) or not data:
        raise ScenarioError(file, "", "a configs file maps each configuration name to a list of KEY=VALUE overrides")
    check_count(len(data), file, "", "configurations")
    out: dict[str, list[str]] = {}
    for name, sets in data.items():
        if not isinstance(name, str) or not name.strip():
            raise ScenarioError(file, excerpt(name), "a configuration name must be a non-empty string")
        if bad := forbidden_char(name):
            raise ScenarioError(file, excerpt(name), f"a configuration name is one line of text; this one holds {bad}")
        if sets is None:
            sets = []
        if not isinstance(sets, list) or not all(isinstance(x, str) for x in sets):
            raise ScenarioError(file, name, f"a list of KEY=VALUE overrides expected (got {excerpt(sets)})")
        for item in sets:
            try:
                keys, _ = parse_set(item, file)
            except ScenarioError as exc:
                raise ScenarioError(file, f"{name}: {exc.key}", exc.message) from None
            if keys[0] in COMMON_KEYS:
                why = COMMON_KEYS[keys[0]]
                raise ScenarioError(file, f"{name}: {'.'.join(keys)}", f"cannot vary per configuration: {why}")
        out[name] = list(sets)
    return out


def denoiser_configs(denoisers: list[str]) -> dict[str, list[str]]:
    """The configurations of the ``--denoisers`` shorthand: one per spec, named by it."""
    from filters.spec import parse_denoiser_spec, spec_overrides

    out = {}
    for spec in denoisers:
        name, params = parse_denoiser_spec(spec)
        out[spec] = [f"denoiser.name={name}", "denoiser.params={}"] + spec_overrides(params)
    return out


def check_configs_light(
    path: Path, sets: list[str], configs: dict[str, list[str]], configs_file: Path | None = None
) -> None:
    """Refuse a configuration whose scenario (``path`` with ``sets`` and its overrides) the
    schema or :func:`sim.core.resolve.check_light` refuses (its denoiser's parameters, its
    files, ...), before the simulation's libraries are imported: a refusal in well under a
    second.  The error names the configuration: in ``configs_file``, or with ``--denoisers``
    (``configs_file`` None) the option for an unknown denoiser; else the scenario's key, as
    :func:`sim.studies.compare.run_configs` says it."""
    from sim.core.resolve import check_light, files_signature
    from sim.core.scenario import load_scenario

    seen: set[str] = set()  # the loaded files checked once for each way they are used
    for name, over in configs.items():
        try:
            scn = load_scenario(path, [*sets, *over])
            sig = files_signature(scn)
            check_light(scn, path, files=sig not in seen)
            seen.add(sig)
        except ScenarioError as exc:
            if configs_file is not None:
                raise ScenarioError(configs_file, f"{name}: {exc.key}" if exc.key else name, exc.message) from None
            if exc.key == "denoiser.name":  # as sim.studies.compare.check_denoisers says it
                raise ScenarioError(path, "--denoisers", exc.message) from None
            raise  # as the comparison itself says it (the scenario's key)
