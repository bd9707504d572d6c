"""docs/denoisers.md names only code that exists: every backticked file path, dotted
``module.attribute`` and ``file.py::test`` is looked up, and the page claims no wiring as
missing ("not yet in ...") that the code has."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = ["docs/denoisers.md"]
PACKAGES = ("filters", "controllers", "sim", "models")


def references(page: str) -> list[str]:
    text = (ROOT / page).read_text()
    return sorted(set(re.findall(r"`([^`\s]+)`", text)))


def problem(ref: str) -> str | None:
    ref = ref.rstrip("()").split("(")[0]
    if "::" in ref:
        path, test = ref.split("::", 1)
        stem = test.rstrip(".")
        src = (ROOT / path).read_text() if (ROOT / path).is_file() else None
        if src is None:
            return f"{path} does not exist"
        return None if re.search(rf"def {re.escape(stem)}", src) else f"{path} has no {test}"
    if ref.endswith(".py") and "/" in ref:
        return None if (ROOT / ref).is_file() else f"{ref} does not exist"
    if ref.split(".")[0] in PACKAGES and "." in ref and "/" not in ref:
        parts = ref.split(".")
        for i in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:i]))
            except ImportError:
                continue
            for name in parts[i:]:
                if not hasattr(obj, name):
                    return f"{'.'.join(parts[:i])} has no {'.'.join(parts[i:])}"
                obj = getattr(obj, name)
            return None
        return f"no module for {ref}"
    return None


@pytest.mark.parametrize("page", PAGES)
def test_every_named_file_module_and_test_exists(page: str) -> None:
    bad = [p for r in references(page) if (p := problem(r))]
    assert not bad, bad


@pytest.mark.parametrize("page", PAGES)
def test_no_wiring_is_claimed_missing(page: str) -> None:
    assert "not yet in" not in (ROOT / page).read_text()
