"""``--set`` items: ``KEY=VALUE`` parsed, without the scenario's schema (so that the sweep
and configuration files can check their items' syntax before the schema, and the linear
model's libraries, are imported).  :mod:`sim.core.scenario` applies them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from models.base.errors import ScenarioError
from models.base.yamlio import load_yaml

__all__ = ["parse_set"]


def parse_set(item: str, file: str | Path | None = None) -> tuple[list[str], Any]:
    """Split ``a.b.c=value`` into the key path and the value, read by the strict YAML rules
    (:mod:`models.base.yamlio`; an empty value is the empty string).

    ``file`` (the scenario being overridden) is only used to name it in the error.
    """
    if "=" not in item:
        raise ScenarioError(file, item, "--set takes KEY=VALUE (e.g. --set gyro.bias_dps=[0.1,0])")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key or any(not p for p in key.split(".")):
        raise ScenarioError(file, key, "empty key in --set (KEY=VALUE, KEY dotted like gyro.noise.model)")
    try:
        value = load_yaml(raw, file, key) if raw.strip() else ""
    except ScenarioError as exc:
        raise ScenarioError(file, exc.key, f"--set value: {exc.message}") from None
    return key.split("."), value
