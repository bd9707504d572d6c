"""The optional loop blocks: the built-in modules, and plug-ins through entry points.

A built-in optional block is one module that calls
:func:`controllers.blocks.base.register_block` at import; it is listed here once.  A
third-party package adds its own through the entry point group ``losim.blocks`` (each
entry point names such a module), the same mechanism as ``losim.denoisers``.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from controllers.blocks.base import OPTIONAL_BLOCKS, OptionalBlock

__all__ = ["optional_blocks", "BUILTIN"]

#: Modules of the built-in optional blocks.
BUILTIN = ("controllers.blocks.prefilter",)

_loaded = False


def optional_blocks() -> dict[str, OptionalBlock]:
    """Every optional block by name (built-ins, then plug-ins of ``losim.blocks``)."""
    global _loaded
    if not _loaded:
        for mod in BUILTIN:
            importlib.import_module(mod)
        for ep in entry_points(group="losim.blocks"):
            try:
                ep.load()
            except Exception as exc:  # noqa: BLE001 - a broken plug-in must not break losim
                raise ValueError(f"plug-in block entry point '{ep.name}' ({ep.value}) failed to load: {exc}") from None
        _loaded = True
    return OPTIONAL_BLOCKS
