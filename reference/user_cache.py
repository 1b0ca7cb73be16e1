"""The machine's cache folders of crossval: what is derived or compiled once per machine.

``user_cache_dir(kind)`` is the one place that says where: ``<root>/<kind>`` with ``root``

* ``$CROSSVAL_CACHE`` when set (``CROSSVAL_CACHE=off`` turns every cache off: each
  process derives, compiles and typesets again, nothing is read or written);
* else ``$XDG_CACHE_HOME/crossval``, default ``~/.cache/crossval``;

and a kind's own variable (``KIND_ENV``, e.g. ``CROSSVAL_KERNEL_CACHE``) moves that kind
alone. The kinds:

    kernels  reference/kernel_cache.py   the generated numba kernels and term functions
    sympy    reference/symbolic_cache.py  SymPy derivations (the column's equations)
    report   crossval/report/html_cache.py  typeset report sections

Every file there is keyed by the source it was made from and checked before it is used, so
the folders may be deleted at any time (``rm -rf ~/.cache/crossval``): the next process
makes what it needs again. ``own_functions(modules)``: the test every cache makes before
it reads -- a module holding a function that is not its own (a test's planted error) must
not be answered from a file made without it.
"""

from __future__ import annotations

import functools
import inspect
import os
import sys
import types
from pathlib import Path

#: environment variable moving every cache folder (``off``: no cache at all)
ENV = "CROSSVAL_CACHE"
#: the kinds of cached files and the variable that moves each alone
KIND_ENV = {"kernels": "CROSSVAL_KERNEL_CACHE", "sympy": "CROSSVAL_SYMPY_CACHE",
            "report": "CROSSVAL_REPORT_CACHE"}


def caching_off() -> bool:
    """True when ``CROSSVAL_CACHE=off``: nothing is read from or written to a cache."""
    return os.environ.get(ENV, "").strip().lower() == "off"


def user_cache_dir(kind: str) -> Path:
    """The folder of the cached files of ``kind`` (see the module docstring)."""
    if kind not in KIND_ENV:
        raise ValueError(f"unknown cache kind {kind!r}: one of {', '.join(KIND_ENV)}")
    own = os.environ.get(KIND_ENV[kind])
    if own:
        return Path(own)
    root = os.environ.get(ENV)
    if root and not caching_off():
        return Path(root) / kind
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "crossval" / kind


def store(path: Path, text: str) -> bool:
    """Write ``text`` to the cache file ``path`` atomically (``models.trajectory.atomic_write``:
    a reader sees the old file or the new one, never half of one; no link is followed).
    A folder that cannot be written, or something not a regular file in ``path``'s place,
    leaves no file and raises nothing (a cache, not a result): returns whether it wrote."""
    from models.trajectory import atomic_write
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda fh: fh.write(text.encode("utf-8")), mode="wb")
    except (OSError, ValueError):   # ValueError: crossval.paths.UnsafePathError
        return False
    return True


def _own(module: types.ModuleType) -> bool:
    """Every function in ``module``'s namespace is its own (defined in its file, under its
    name) or one it imported under its own name from the module that defines it; no
    ``functools.partial`` or mock stands in for one."""
    for attr, value in vars(module).items():
        if isinstance(value, (type, types.ModuleType)) or not callable(value):
            continue
        if isinstance(value, functools.partial) or type(value).__module__ == "unittest.mock":
            return False
        fn = inspect.unwrap(value)
        if not isinstance(fn, types.FunctionType):
            continue    # a builtin, a ufunc, a SymPy symbol: nothing a test plants
        if fn.__module__ == module.__name__:
            if fn.__code__.co_filename != module.__file__ or fn.__name__ != attr:
                return False
        elif getattr(sys.modules.get(fn.__module__), attr, None) is not value:
            return False
    return True


def own_functions(modules) -> bool:
    """No module of ``modules`` (names or modules; a name not imported is skipped) holds a
    function that is not its own."""
    loaded = [sys.modules.get(m) if isinstance(m, str) else m for m in modules]
    return all(_own(m) for m in loaded if m is not None)


__all__ = ["ENV", "KIND_ENV", "caching_off", "own_functions", "store", "user_cache_dir"]
