"""Registry of the engine builds; each engine module is imported only when used."""

from __future__ import annotations

import importlib

from models.engines.base import Engine

#: name -> "module:Class" (lazy, so analytic runs never import exudyn or pybullet)
ENGINES: dict[str, str] = {
    "exudyn": "models.engines.exudyn_redundant:ExudynRedundantColumn",
    "exudyn-tree": "models.engines.exudyn_tree:ExudynTreeColumn",
    "pybullet": "models.engines.pybullet_column:PyBulletColumn",
}


def get_engine(name: str) -> type[Engine]:
    try:
        target = ENGINES[name]
    except KeyError:
        raise KeyError(f"unknown engine {name!r}; known: {', '.join(ENGINES)}") from None
    module, cls = target.split(":")
    return getattr(importlib.import_module(module), cls)


__all__ = ["Engine", "ENGINES", "get_engine"]
