"""House rules of the source tree, as tests (docs/conventions.md §9).

* Imports point down only: ``models < filters < controllers < sim``; a module may import
  its own layer and the layers below it, never one above.  Every ``import`` statement
  counts, including those inside functions and ``if TYPE_CHECKING`` blocks (the source is
  parsed, not imported).
* ``models/base`` is the ground floor: it imports nothing of losim but ``models.base``.
* No source module exceeds ``MAX_LINES`` lines.

Today's offenders are listed in ``KNOWN_EXCEPTIONS`` and skipped, so the tests are green
now; an entry that no longer offends fails the tests (remove it), so the list can only
shrink, and once it is empty the rules hold strictly.  Run with ``-s`` to see what the
scan finds.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LAYERS = ("models", "filters", "controllers", "sim")  # bottom to top
GROUND = "models.base"
MAX_LINES = 500

#: Offenders of today: ``"import <importer> -> <imported>"`` (module names) for an upward
#: import or one out of models.base, ``"lines <path>"`` for a module over MAX_LINES.
KNOWN_EXCEPTIONS: list[str] = []


def source_files() -> list[Path]:
    files = []
    for pkg in LAYERS:
        files += [p for p in (ROOT / pkg).rglob("*.py") if "__pycache__" not in p.parts]
    return sorted(files)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def is_module(name: str) -> bool:
    base = ROOT.joinpath(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def imported_modules(path: Path) -> dict[str, int]:
    """Every module ``path`` imports (absolute names), with the first line that does."""
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    found: dict[str, int] = {}
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # ``from pkg import sub`` imports the module pkg.sub when there is one
            names = [f"{mod}.{a.name}" if is_module(f"{mod}.{a.name}") else mod for a in node.names]
        for name in names:
            found.setdefault(name, node.lineno)
    return found


def layer(module: str) -> int | None:
    top = module.split(".")[0]
    return LAYERS.index(top) if top in LAYERS else None


def import_offences() -> dict[str, str]:
    """``"import a -> b"`` -> where and why, for every import that breaks a rule."""
    out: dict[str, str] = {}
    for path in source_files():
        me = module_name(path)
        for target, line in imported_modules(path).items():
            lt = layer(target)
            if lt is None:
                continue  # not losim
            where = f"{path.relative_to(ROOT)}:{line}"
            if me == GROUND or me.startswith(GROUND + "."):
                if not (target == GROUND or target.startswith(GROUND + ".")):
                    out[f"import {me} -> {target}"] = f"{where}: models.base imports {target}"
            elif lt > layer(me):
                out[f"import {me} -> {target}"] = f"{where}: {LAYERS[layer(me)]} imports up into {LAYERS[lt]}"
    return out


def size_offences() -> dict[str, str]:
    out = {}
    for path in source_files():
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > MAX_LINES:
            out[f"lines {path.relative_to(ROOT).as_posix()}"] = f"{n} lines > {MAX_LINES}"
    return out


def _check(kind: str, found: dict[str, str]) -> None:
    listed = {e for e in KNOWN_EXCEPTIONS if e.startswith(kind + " ")}
    print(f"\n{kind}: {len(found)} offence(s), {len(listed)} listed in KNOWN_EXCEPTIONS")
    for key, why in sorted(found.items()):
        print(f"  {'(known) ' if key in listed else 'NEW     '}{key}  [{why}]")
    new = sorted(set(found) - listed)
    stale = sorted(listed - set(found))
    msg = []
    if new:
        msg.append("house rule broken (fix it; do not add to KNOWN_EXCEPTIONS):")
        msg += [f"  {k}  [{found[k]}]" for k in new]
    if stale:
        msg.append("no longer offends: remove from KNOWN_EXCEPTIONS:")
        msg += [f"  {k}" for k in stale]
    assert not msg, "\n".join(msg)


def test_the_scan_sees_the_tree() -> None:
    """Guard against a scan that finds nothing (wrong root, renamed packages)."""
    names = {module_name(p) for p in source_files()}
    assert {"models.base.schema", "filters.base", "controllers.pi", "sim.core.metrics", "sim.cli"} <= names
    assert "models.base.errors" in imported_modules(ROOT / "sim" / "core" / "scenario.py")
    # function-level imports count: the API imports metrics inside a method (Run.los_error_urad)
    assert "sim.core.metrics" in imported_modules(ROOT / "sim" / "api.py")
    assert all(e.split(" ", 1)[0] in ("import", "lines") for e in KNOWN_EXCEPTIONS)


def test_imports_point_down_only_and_models_base_stands_alone() -> None:
    _check("import", import_offences())


def test_no_module_exceeds_the_line_limit() -> None:
    _check("lines", size_offences())
