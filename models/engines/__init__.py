"""Registry of the engine builds: the single list of engines.

Built-in engines are listed in ``ENGINES`` (name -> "module:Class", imported only when used,
so analytic runs never import exudyn, pybullet, mujoco or pinocchio). Third-party engines
register through the entry-point group ``crossval.engines`` (name = engine name, value =
"module:Class" of an ``Engine`` subclass; see docs/engines.md); they are added after the
built-ins and cannot replace one. Everything else (CLI, suites, studies, reports, plots,
golden figures, cache keys, tests) derives its engine lists from here.

Optional engines (``OPTIONAL``: an extra of the project, e.g. ``drake``) are in ``ENGINES``
only where their package is installed (found without importing it). Where it is not, the
engine is absent from every list, help text, table and study, and asking for it by name
raises ``EngineNotInstalled``: one line with the install command.
"""

from __future__ import annotations

import importlib
import importlib.util
import warnings
from dataclasses import dataclass
from importlib.metadata import entry_points

from models.engines.base import Engine, Floor

#: entry-point group through which installed packages add engines
ENTRY_POINT_GROUP = "crossval.engines"


@dataclass(frozen=True)
class OptionalEngine:
    """A built-in engine whose dependency is an optional extra."""
    target: str        # "module:Class"
    module: str        # the top-level module its package installs (found, not imported)
    install: str       # the command that installs it

    def installed(self) -> bool:
        try:
            return importlib.util.find_spec(self.module) is not None
        except (ImportError, ValueError):
            return False


#: name -> "module:Class" (lazy) of the built-ins every installation has
REQUIRED: dict[str, str] = {
    "exudyn": "models.engines.exudyn_redundant:ExudynRedundantColumn",
    "exudyn-tree": "models.engines.exudyn_tree:ExudynTreeColumn",
    "pybullet": "models.engines.pybullet_column:PyBulletColumn",
    "mujoco": "models.engines.mujoco_column:MujocoColumn",
    "pinocchio": "models.engines.pinocchio_column:PinocchioColumn",
}
#: built-in engines whose dependency is an optional extra (pyproject ``[drake]``): left out
#: where not installed, and out of the figures every installation must reproduce (default
#: suite, golden file)
OPTIONAL: dict[str, OptionalEngine] = {
    "drake": OptionalEngine("models.engines.drake_column:DrakeColumn", "pydrake",
                            "pip install drake  (or: pip install -e '.[drake]')"),
}
BUILTIN_ENGINES: tuple[str, ...] = (*REQUIRED, *OPTIONAL)
OPTIONAL_ENGINES: tuple[str, ...] = tuple(OPTIONAL)

#: name -> "module:Class" of every engine usable here: the required built-ins, the installed
#: optional ones, then the discovered plug-ins
ENGINES: dict[str, str] = {}
#: name -> install command of every optional engine that is not installed here
NOT_INSTALLED: dict[str, str] = {}


class EngineNotInstalled(ImportError):
    """An optional engine asked for by name whose package is not installed."""

    def __init__(self, name: str, install: str):
        self.name_ = name
        self.install = install
        super().__init__(f"engine {name!r} is not installed here; install it with: {install}")


def discover_plugins(group: str = ENTRY_POINT_GROUP) -> dict[str, str]:
    """Installed plug-in engines: entry-point name -> "module:Class" (not imported)."""
    found = {}
    for ep in entry_points(group=group):
        if ep.name in BUILTIN_ENGINES:
            warnings.warn(f"plug-in engine {ep.name!r} ({ep.value}) ignored: the name belongs "
                          f"to a built-in engine", stacklevel=2)
            continue
        found[ep.name] = ep.value
    return found


def refresh() -> None:
    """(Re)build ``ENGINES`` and ``NOT_INSTALLED`` in place from ``REQUIRED``, ``OPTIONAL``
    and the installed plug-ins."""
    ENGINES.clear()
    NOT_INSTALLED.clear()
    ENGINES.update(REQUIRED)
    for name, opt in OPTIONAL.items():
        if opt.installed():
            ENGINES[name] = opt.target
        else:
            NOT_INSTALLED[name] = opt.install
    ENGINES.update(discover_plugins())


refresh()


def get_engine(name: str) -> type[Engine]:
    """The engine class registered as ``name`` (imports its module); an optional engine that
    is not installed raises ``EngineNotInstalled`` (an ImportError) with the install command."""
    if name in NOT_INSTALLED:
        raise EngineNotInstalled(name, NOT_INSTALLED[name])
    try:
        target = ENGINES[name]
    except KeyError:
        raise KeyError(f"unknown engine {name!r}; known: {', '.join(ENGINES)}") from None
    module, _, cls_name = target.partition(":")
    cls = getattr(importlib.import_module(module), cls_name)
    if not (isinstance(cls, type) and issubclass(cls, Engine)):
        raise TypeError(f"engine {name!r} ({target}) is not an Engine subclass")
    if cls.name != name:
        raise TypeError(f"engine registered as {name!r} ({target}) declares name {cls.name!r}")
    return cls


def check_engine_name(name: str, field: str = "engine") -> str:
    """``name`` if it is a usable engine; else ParameterError naming ``field``: the install
    command for an optional engine that is not installed, a "did you mean" for a misspelling."""
    from models.column import ParameterError
    if name in ENGINES:
        return name
    if name in NOT_INSTALLED:
        raise ParameterError(field, name, f"engine {name!r} is not installed here; install it "
                             f"with: {NOT_INSTALLED[name]}")
    import difflib
    close = difflib.get_close_matches(str(name), list(ENGINES), n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ParameterError(field, name, f"unknown engine{hint}; must be one of {', '.join(ENGINES)}")


def engine_classes(names=None) -> dict[str, type[Engine]]:
    """name -> class of every registered engine that imports (or of ``names``); an engine
    whose module cannot be imported (a plug-in's dependency missing) is left out."""
    out = {}
    for name in (ENGINES if names is None else names):
        try:
            out[name] = get_engine(name)
        except ImportError:
            continue
    return out


def unavailable_engines() -> dict[str, str]:
    """name -> reason of every engine registered here that cannot be imported (a plug-in
    whose dependency is missing); optional engines that are not installed are not
    registered at all (``NOT_INSTALLED``)."""
    out = {}
    for name in ENGINES:
        try:
            get_engine(name)
        except ImportError as exc:
            out[name] = f"{type(exc).__name__}: {exc}"
    return out


__all__ = ["Engine", "Floor", "ENGINES", "BUILTIN_ENGINES", "OPTIONAL_ENGINES", "OPTIONAL",
           "REQUIRED", "NOT_INSTALLED", "OptionalEngine", "EngineNotInstalled",
           "ENTRY_POINT_GROUP", "discover_plugins", "refresh", "get_engine", "check_engine_name",
           "engine_classes", "unavailable_engines"]
