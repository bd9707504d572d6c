"""The optional loop blocks: the built-ins, and plug-ins through the entry point group ``losim.blocks``.

The same mechanism as the denoisers (:class:`filters.plugins.Registry`): a built-in optional
block is one module with its class (``controllers.blocks.base.OptionalBlock``), registered
here with one line; a third-party package adds its own with an entry point
``name = package.module:Class`` in the group ``losim.blocks``, without editing losim.  A
broken plug-in is reported in one line naming its entry point.
"""

from __future__ import annotations

from filters.plugins import Registry

__all__ = ["BLOCKS"]


def _problems(name: str, cls: type) -> list[str]:
    from controllers.blocks.base import OPTIONAL_BLOCK_MEMBERS

    missing = [m for m in OPTIONAL_BLOCK_MEMBERS if not hasattr(cls, m)]
    out = [f"missing {', '.join(missing)}"] if missing else []
    if not missing and cls.name != name:
        out.append(f"its name is '{cls.name}', the entry point says '{name}'")
    return out


#: Optional blocks by name: the built-ins below, plus the plug-ins of ``losim.blocks``.
BLOCKS = Registry("losim.blocks", "block", check=_problems)
#: The built-ins, imported on the first lookup of their name (as the denoisers').
BLOCKS.register_lazy("prefilter", "controllers.blocks.prefilter:Prefilter", "controllers.blocks.params:PrefilterParams")
