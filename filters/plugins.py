"""A registry of named classes: the built-ins plus plug-ins found through Python entry points.

One :class:`Registry` per kind of block.  The denoisers' is ``filters.registry.REGISTRY``
(group ``losim.denoisers``); a new kind of loop block gets its own with one line, e.g.
``CONTROLLERS = Registry("losim.controllers", "controller", check=controller_problems)``, and
the same discovery, laziness and error reporting.  This module knows nothing about
denoisers: what a class must have is the ``check`` it is given.

How it works:

* Built-ins are added with :meth:`Registry.register` when their module is imported, or
  by name with :meth:`Registry.register_lazy` (``name`` -> ``"module:Class"``), imported on
  the first lookup of that name: knowing the names (``in``, :meth:`Registry.known`, the
  message for an unknown one) imports no built-in, so a refused name costs no import of
  the libraries the built-ins use (python-control, scipy, numba).
* A plug-in is an entry point ``name = package.module:Class`` in the registry's group,
  declared by an installed distribution (``[project.entry-points."losim.denoisers"]`` in its
  ``pyproject.toml``; ``pip install`` writes it to the ``.dist-info/entry_points.txt`` that
  :func:`importlib.metadata.entry_points` reads).  Nothing in losim is edited.
* Lazy: the entry points are read (metadata only, no import) on the first lookup of any
  name -- ``in``, ``[name]``, :meth:`Registry.known`, iteration -- and a plug-in's module is
  imported on the first lookup of *its* name, then checked (``check``) and cached.
* A broken plug-in -- its module does not import, the object is not a class or lacks members
  (``check``), its name clashes with a built-in or another plug-in -- raises
  :class:`PluginError` when its name is looked up: one message naming the entry point, its
  distribution and what is wrong.  Other names are not affected; :meth:`Registry.problems`
  lists every broken plug-in at once.

The registry is a read-only :class:`~collections.abc.Mapping` from name to class (built-ins
and plug-ins, sorted by name); :attr:`Registry.builtins` holds the built-ins alone (what
``docs/scenario-reference.md`` documents, whatever is installed).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from types import MappingProxyType

from models.base.errors import excerpt

__all__ = ["Registry", "PluginError", "UnknownNameError", "entry_point_text"]


class PluginError(ValueError):
    """A plug-in that cannot be used; the message names its entry point and what is wrong."""


class UnknownNameError(KeyError):
    """A name that is neither built in nor a plug-in (``"unknown <kind> 'x'; known: ..."``)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


def entry_point_text(ep: importlib.metadata.EntryPoint) -> str:
    """``'name = module:attr' (group G, from DIST VERSION)`` for messages."""
    dist = getattr(ep, "dist", None)
    origin = f", from {dist.name} {dist.version}" if dist is not None else ""
    return f"entry point '{ep.name} = {ep.value}' (group {ep.group}{origin})"


_IMPORTLIB = str(Path(importlib.__file__).parent)


def _where(exc: BaseException) -> str:
    """`` (file:line)`` of the innermost frame in the plug-in's own code (not importlib's, not
    this module's), if any: where an import failed inside the plug-in."""
    frames = [
        f
        for f in traceback.extract_tb(exc.__traceback__)
        if not (f.filename.startswith(("<frozen", _IMPORTLIB)) or f.filename == __file__)
    ]
    if isinstance(exc, SyntaxError) and exc.filename:
        return f" ({exc.filename}:{exc.lineno})"
    return f" ({frames[-1].filename}:{frames[-1].lineno})" if frames else ""


class Registry(Mapping[str, type]):
    """Named classes of one kind: built-ins and the plug-ins of an entry-point group.

    Parameters
    ----------
    group : str
        Entry-point group of the plug-ins (``"losim.denoisers"``).
    kind : str
        What a name names, for messages (``"denoiser"``).
    check : callable, optional
        ``check(name, cls) -> list[str]``: what keeps the class loaded for ``name`` from being
        usable (empty: nothing).  Run on every plug-in when it is loaded.
    find : callable, optional
        ``find() -> iterable of importlib.metadata.EntryPoint`` (default: the installed
        entry points of ``group``); a test passes its own.
    """

    def __init__(
        self,
        group: str,
        kind: str,
        check: Callable[[str, type], list[str]] | None = None,
        find: Callable[[], Iterable[importlib.metadata.EntryPoint]] | None = None,
    ) -> None:
        self.group = group
        self.kind = kind
        self._check = check
        self._find = find or (lambda: importlib.metadata.entry_points(group=group))
        self._builtins: dict[str, type] = {}
        self._lazy: dict[str, str] = {}  # built-ins not imported yet: name -> "module:attr"
        self._lazy_params: dict[str, str] = {}  # their Params, light to import: name -> "module:attr"
        self._order: dict[str, None] = {}  # every built-in's name, in the order registered
        self._eps: dict[str, importlib.metadata.EntryPoint] | None = None  # discovered plug-ins
        self._loaded: dict[str, type] = {}
        self._broken: dict[str, PluginError] = {}

    # -- built-ins ---------------------------------------------------------------------
    def register(self, cls: type, name: str | None = None) -> type:
        """Add a built-in class under ``name`` (default ``cls.name``); usable as a decorator."""
        self._builtins[name or cls.name] = cls
        self._order[name or cls.name] = None
        self._lazy.pop(name or cls.name, None)
        return cls

    def register_lazy(self, name: str, target: str, params: str | None = None) -> None:
        """Add a built-in by name, its class ``target`` (``"package.module:Class"``)
        imported on the first lookup of ``name``; ``params``, its ``Params`` class in a
        module light to import (:meth:`params_class`)."""
        self._lazy[name] = target
        self._order[name] = None
        if params is not None:
            self._lazy_params[name] = params

    def params_class(self, name: str) -> type:
        """The ``Params`` class of ``name``: of a built-in registered with its ``params``
        target, imported from there without the class's own module (and its libraries);
        else ``self[name].Params`` (a plug-in is loaded).  Raises as :meth:`__getitem__`."""
        target = self._lazy_params.get(name)
        if target is None or name in self.plugins() or name in self._broken:
            return self[name].Params
        module, _, attr = target.partition(":")
        return getattr(importlib.import_module(module), attr)

    def _builtin(self, name: str) -> type:
        """The built-in ``name``, imported now if it was registered lazily."""
        if name in self._lazy:
            module, _, attr = self._lazy[name].partition(":")
            cls = getattr(importlib.import_module(module), attr)
            self._builtins[name] = cls
            del self._lazy[name]
        return self._builtins[name]

    def _builtin_names(self) -> set[str]:
        return set(self._order)

    @property
    def builtins(self) -> Mapping[str, type]:
        """The built-in classes by name (read-only), without the plug-ins (imports those
        registered lazily)."""
        return MappingProxyType({name: self._builtin(name) for name in self._order})

    # -- plug-ins ----------------------------------------------------------------------
    def plugins(self) -> dict[str, importlib.metadata.EntryPoint]:
        """The plug-ins' entry points by name, discovered on first use (nothing imported)."""
        if self._eps is None:
            eps: dict[str, importlib.metadata.EntryPoint] = {}
            builtins = self._builtin_names()
            for ep in self._find():
                if ep.name in builtins:
                    self._broken[ep.name] = PluginError(
                        f"plug-in {self.kind} '{ep.name}' ({entry_point_text(ep)}): its name clashes with the "
                        f"built-in {self.kind} '{ep.name}'; rename the entry point"
                    )
                elif ep.name in eps and eps[ep.name].value != ep.value:
                    self._broken[ep.name] = PluginError(
                        f"plug-in {self.kind} '{ep.name}': two entry points claim the name, "
                        f"{entry_point_text(eps[ep.name])} and {entry_point_text(ep)}; uninstall or rename one"
                    )
                eps.setdefault(ep.name, ep)
            self._eps = eps
        return self._eps

    def refresh(self) -> None:
        """Forget the discovered plug-ins (after installing one into the running process)."""
        self._eps = None
        self._loaded.clear()
        self._broken.clear()

    def origin(self, name: str) -> str:
        """``"built-in"`` or the plug-in's entry point, for messages and reports."""
        if name in self._builtin_names() and name not in self.plugins():
            return "built-in"
        return entry_point_text(self.plugins()[name])

    def _load(self, name: str) -> type:
        if name in self._loaded:
            return self._loaded[name]
        if name not in self._broken:
            ep = self.plugins()[name]
            where = f"plug-in {self.kind} '{name}' ({entry_point_text(ep)})"
            try:
                obj = ep.load()
            except Exception as exc:  # whatever the plug-in's import raises
                self._broken[name] = PluginError(f"{where}: cannot be loaded: {type(exc).__name__}: {exc}{_where(exc)}")
            else:
                problems = [f"is a {type(obj).__name__}, not a class"] if not isinstance(obj, type) else []
                if not problems and self._check is not None:
                    problems = self._check(name, obj)
                if problems:
                    self._broken[name] = PluginError(f"{where}: not a usable {self.kind}: " + "; ".join(problems))
                else:
                    self._loaded[name] = obj
                    return obj
        raise self._broken[name]

    def problems(self) -> list[PluginError]:
        """Load every plug-in; the errors of the broken ones (empty: all usable)."""
        out = []
        for name in sorted(self.plugins()):
            try:
                self._load(name)
            except PluginError as exc:
                out.append(exc)
        return out

    # -- lookup ------------------------------------------------------------------------
    def known(self) -> list[str]:
        """Every name, built-in or plug-in (broken ones too: looking one up says what is wrong)."""
        return sorted(self._builtin_names() | set(self.plugins()))

    def unknown_message(self, name: str) -> str:
        """``"unknown <kind> 'name'; known: a, b, c"``."""
        return f"unknown {self.kind} {excerpt(name)}; known: {', '.join(self.known())}"

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and (name in self._builtin_names() or name in self.plugins())

    def __getitem__(self, name: str) -> type:
        """The class registered as ``name``.

        Raises
        ------
        UnknownNameError
            (a ``KeyError``) ``name`` is neither built in nor a plug-in.
        PluginError
            ``name`` is a broken plug-in (or clashes with a built-in).
        """
        if name in self.plugins() or name in self._broken:
            return self._load(name)
        if name in self._builtin_names():
            return self._builtin(name)
        raise UnknownNameError(self.unknown_message(name))

    def __iter__(self) -> Iterator[str]:
        return iter(self.known())

    def __len__(self) -> int:
        return len(self.known())

    def __repr__(self) -> str:
        plugins = sorted(self.plugins()) if self._eps is not None else "not yet discovered"
        return f"Registry({self.group!r}, built-ins {sorted(self._builtin_names())}, plug-ins {plugins})"
