"""Registry of the engine builds: the single list of engines.

Built-in engines are listed in ``ENGINES`` (name -> "module:Class", imported only when used,
so analytic runs never import exudyn, pybullet, mujoco or pinocchio). Third-party engines
register through the entry-point group ``crossval.engines`` (name = engine name, value =
"module:Class" of an ``Engine`` subclass; see README, "Bring your own engine"); they are
added after the built-ins and cannot replace one. Everything else (CLI, suites, studies,
reports, plots, golden figures, cache keys, tests) derives its engine lists from here.
"""

from __future__ import annotations

import importlib
import warnings
from importlib.metadata import entry_points

from models.engines.base import Engine, Floor

#: entry-point group through which installed packages add engines
ENTRY_POINT_GROUP = "crossval.engines"

#: name -> "module:Class" (lazy), built-ins first, then the discovered plug-ins
ENGINES: dict[str, str] = {
    "exudyn": "models.engines.exudyn_redundant:ExudynRedundantColumn",
    "exudyn-tree": "models.engines.exudyn_tree:ExudynTreeColumn",
    "pybullet": "models.engines.pybullet_column:PyBulletColumn",
    "mujoco": "models.engines.mujoco_column:MujocoColumn",
    "pinocchio": "models.engines.pinocchio_column:PinocchioColumn",
    "drake": "models.engines.drake_column:DrakeColumn",        # optional: pip install drake
}
BUILTIN_ENGINES: tuple[str, ...] = tuple(ENGINES)
#: built-in engines whose dependency is an optional extra (pyproject ``[drake]``): they are
#: left out where not installed, and out of the figures every installation must reproduce
#: (default suite, golden file)
OPTIONAL_ENGINES: tuple[str, ...] = ("drake",)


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


ENGINES.update(discover_plugins())


def get_engine(name: str) -> type[Engine]:
    """The engine class registered as ``name`` (imports its module)."""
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


def engine_classes(names=None) -> dict[str, type[Engine]]:
    """name -> class of every registered engine that imports (or of ``names``); an engine
    whose module cannot be imported (an optional dependency missing) is left out."""
    out = {}
    for name in (ENGINES if names is None else names):
        try:
            out[name] = get_engine(name)
        except ImportError:
            continue
    return out


def unavailable_engines() -> dict[str, str]:
    """name -> reason of every registered engine that cannot be imported here."""
    out = {}
    for name in ENGINES:
        try:
            get_engine(name)
        except ImportError as exc:
            out[name] = f"{type(exc).__name__}: {exc}"
    return out


__all__ = ["Engine", "Floor", "ENGINES", "BUILTIN_ENGINES", "OPTIONAL_ENGINES", "ENTRY_POINT_GROUP",
           "discover_plugins", "get_engine", "engine_classes", "unavailable_engines"]
