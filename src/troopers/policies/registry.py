"""The strategy registry: built-in strategies, ``@register_strategy``, plugins and entry points.

A strategy is a factory (usually a class) that takes its parameters as keyword arguments and
returns a :class:`~troopers.protocol.Policy`. It becomes usable everywhere a strategy name
is accepted (scenario files, ``troopers run --strategy``, ``compare``, ``sweep``) once it is
registered, in one of three ways:

- ``@register_strategy("name")`` on the factory, in a module that is imported;
- a plugin: a ``.py`` file or a module name given to :func:`load_plugin`, ``troopers run --plugin``
  or a scenario's ``[strategy] plugin = "file.py"``; importing it runs its decorators;
- an installed package's entry point in the group ``troopers.strategies``
  (``name = "package.module:Factory"``), loaded the first time a name is looked up.

A strategy written against :class:`~troopers.view.TeamView` alone runs on a planar map and in a
voxel scene alike. Where one name needs its own implementation in 3-D (the built-in ``leader``,
``field``, ``utility`` and ``troopers``), ``@register_strategy("name", dimension=3)`` registers it; a 3-D run
takes that one, and every other run the general one. A factory whose ``dimensions`` attribute
does not hold a run's dimension is refused for it (:func:`factory_for`).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import re
import sys
import warnings
from pathlib import Path
from typing import Any, Callable, TypeVar

from ..errors import ScenarioError, cut_text

__all__ = ["register_strategy", "load_plugin", "factories", "factory_for", "ENTRY_POINT_GROUP"]

ENTRY_POINT_GROUP = "troopers.strategies"
_NAME = re.compile(r"^[a-z][a-z0-9_-]*$")
_FACTORIES: dict[str, Callable[..., Any]] = {}
_IN_SPACE: dict[str, Callable[..., Any]] = {}  # name -> its own 3-D implementation
_SPACE_BUILTINS = "troopers.space.strategies"  # registers the 3-D built-ins when imported
_BROKEN: dict[str, str] = {}  # entry points that failed to load: name -> why
_entry_points_loaded = False
_plugins: dict[str, str] = {}  # plugin spec -> module name

F = TypeVar("F", bound=Callable[..., Any])


def _where(factory: Callable[..., Any]) -> str:
    return f"{getattr(factory, '__module__', '?')}.{getattr(factory, '__qualname__', repr(factory))}"


def register_strategy(name: str, dimension: int | None = None) -> Callable[[F], F]:
    """Register the decorated factory as the strategy ``name`` (lower case letters, digits, ``-``
    and ``_``); with ``dimension=3``, as that strategy's own implementation in voxel scenes.
    Registering a factory of another name under a taken name is an error; one of the same name
    again (a plugin imported again, or from a copy of its file) replaces it.

    Examples
    --------
    >>> from troopers.policies import PlannedTeam, register_strategy
    >>> @register_strategy("doc-nearest")
    ... class DocNearest(PlannedTeam):
    ...     name = "doc-nearest"
    >>> "doc-nearest" in factories()
    True
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise ScenarioError(f"strategy name {name!r}: use lower case letters, digits, '-' and '_', "
                            "starting with a letter")
    if dimension not in (None, 3):
        raise ScenarioError(f"strategy {name!r}: dimension = {dimension!r}; give 3 for a 3-D implementation, "
                            "or leave it out")
    table = _FACTORIES if dimension is None else _IN_SPACE

    def register(factory: F) -> F:
        if not callable(factory):
            raise ScenarioError(f"strategy {name!r}: {factory!r} is not a class or function")
        old = table.get(name)
        if old is not None and getattr(old, "__qualname__", None) != getattr(factory, "__qualname__", None):
            raise ScenarioError(f"strategy {name!r} is already registered by {_where(old)}; "
                                f"{_where(factory)} needs another name")
        table[name] = factory
        return factory

    return register


def _load_entry_points() -> None:
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in _FACTORIES:
            continue
        try:
            factory = ep.load()
            if ep.name not in _FACTORIES:  # the module may have registered it by its decorator
                register_strategy(ep.name)(factory)
        except Exception as exc:  # a broken plugin must not break the other strategies
            _BROKEN[ep.name] = f"entry point {ep.name} = {ep.value!r} failed to load: {type(exc).__name__}: {exc}"
            warnings.warn(f"troopers: {_BROKEN[ep.name]}", RuntimeWarning, stacklevel=2)


def factories() -> dict[str, Callable[..., Any]]:
    """Every registered strategy: name -> factory (entry points included)."""
    _load_entry_points()
    return dict(_FACTORIES)


def factory_for(name: str, dimension: int) -> Callable[..., Any] | None:
    """The factory of strategy ``name`` for runs in ``dimension`` (2 or 3): its own 3-D
    implementation where one is registered, otherwise the general one; None when ``name`` is
    not registered.

    Raises
    ------
    ScenarioError
        When the strategy does not run in that dimension (its ``dimensions`` attribute).
    """
    _load_entry_points()
    if dimension == 3:
        importlib.import_module(_SPACE_BUILTINS)
        if name in _IN_SPACE:
            return _IN_SPACE[name]
    factory = _FACTORIES.get(name)
    if factory is not None and dimension not in getattr(factory, "dimensions", (2, 3)):
        where = "planar maps" if dimension == 3 else "voxel scenes"
        raise ScenarioError(f"strategy {name!r} runs on {where} only so far")
    return factory


def broken(name: str) -> str | None:
    """Why the entry point ``name`` could not be loaded, if it could not."""
    _load_entry_points()
    return _BROKEN.get(name)


def _imported(spec: str, do: Callable[[], Any]) -> Any:
    """``do()``, the import of plugin ``spec``: whatever its code raises, ``sys.exit`` included,
    becomes one :class:`ScenarioError` naming the plugin (Ctrl-C and SIGTERM pass through)."""
    try:
        return do()
    except ScenarioError:
        raise
    except ImportError as exc:
        if isinstance(exc, ModuleNotFoundError) and exc.name and (spec + ".").startswith(exc.name + "."):
            raise ScenarioError(f"plugin {spec}: cannot import it ({exc})") from None
        raise ScenarioError(f"plugin {spec}: importing it failed: {type(exc).__name__}: {exc}") from None
    except (Exception, SystemExit) as exc:
        what = f"it called sys.exit({exc.code!r})" if isinstance(exc, SystemExit) else f"{type(exc).__name__}: {exc}"
        raise ScenarioError(f"plugin {spec}: importing it failed: {cut_text(what, 200)}") from None


def load_plugin(spec: str | Path) -> str:
    """Import a plugin (a ``.py`` file, or an importable module name) so that its strategies
    register; returns the module's name. Each plugin is imported once per process."""
    spec = str(spec)
    if spec in _plugins:
        return _plugins[spec]
    if spec.endswith(".py") or "/" in spec or "\\" in spec:
        path = Path(spec).expanduser().resolve()
        if not path.is_file():
            raise ScenarioError(f"plugin {spec}: no such file")
        name = f"troopers_plugin_{re.sub(r'[^0-9a-zA-Z_]', '_', path.stem)}_" \
               f"{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"
        module_spec = importlib.util.spec_from_file_location(name, path)
        if module_spec is None or module_spec.loader is None:
            raise ScenarioError(f"plugin {spec}: cannot be imported as a Python module")
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[name] = module
        try:
            _imported(spec, lambda: module_spec.loader.exec_module(module))
        except ScenarioError:
            del sys.modules[name]
            raise
    else:
        name = _imported(spec, lambda: importlib.import_module(spec)).__name__
    _plugins[spec] = name
    return name
