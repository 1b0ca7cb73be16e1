"""SymPy results derived once per machine: a dict of expressions kept on disk as ``srepr``
text, keyed by the source of the code that derives them.

``cached_expressions(name, modules, compute)`` returns ``compute()`` -- a dict of SymPy
expressions or matrices (or of plain data ``srepr`` writes as Python: str, bool, None,
numbers, dicts of them) -- from the file ``<name>-<key>.json`` of the cache folder when
that file holds what this process would write, else computes it and writes the file
(atomically; a folder that cannot be written only means no file). ``key`` = sha256 of the
source text of ``modules`` (the modules whose functions derive the result), SymPy's
version and ``FORMAT_VERSION``: a change in any of them gives a new file, never a stale
result. The file is ``{"sha256": <of the body>, "body": {name: srepr}}``; it is read only
if the body hashes to the recorded value and every entry evaluates (``srepr`` in SymPy's
names, no builtins) to an expression whose ``srepr`` is the stored text again -- anything
else is recomputed and rewritten. ``srepr`` is exact (integers, rationals, the symbols'
assumptions), so the expressions read back are equal (``==``, the same tree) to the ones
derived.

A module of ``modules`` holding a function that is not its own (a test's planted error,
``reference.user_cache.own_functions``) makes the call bypass the cache: ``compute()``,
nothing read or written; so does ``CROSSVAL_CACHE=off``.

Folder: ``reference.user_cache.user_cache_dir("sympy")`` (``CROSSVAL_SYMPY_CACHE``, else
``$CROSSVAL_CACHE/sympy``, else ``$XDG_CACHE_HOME/crossval/sympy``, default
``~/.cache/crossval/sympy``).
"""

from __future__ import annotations

import hashlib
import inspect
import json
from pathlib import Path

import sympy as sp

from reference.user_cache import KIND_ENV, caching_off, own_functions, store, user_cache_dir

#: bump when the file's form changes
FORMAT_VERSION = 1
#: environment variable naming the cache folder (``reference.user_cache.KIND_ENV``)
ENV = KIND_ENV["sympy"]
_NAMES = {n: getattr(sp, n) for n in dir(sp) if not n.startswith("_")}


def cache_folder() -> Path:
    return user_cache_dir("sympy")


def source_key(modules) -> str:
    """sha256 of the modules' source text, SymPy's version and ``FORMAT_VERSION``."""
    h = hashlib.sha256(f"{FORMAT_VERSION} sympy {sp.__version__}".encode())
    for module in modules:
        h.update(b"\0" + module.__name__.encode() + b"\0" + inspect.getsource(module).encode())
    return h.hexdigest()


def _body_hash(body: dict) -> str:
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _read(path: Path) -> dict | None:
    """The expressions of ``path``, or None when it is missing or not what was written."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        body = doc["body"]
        if not isinstance(body, dict) or doc["sha256"] != _body_hash(body):
            return None
        out = {}
        for name, text in body.items():
            expr = eval(text, {"__builtins__": {}}, _NAMES)   # noqa: S307 -- srepr, hash-checked
            if sp.srepr(expr) != text:
                return None
            out[name] = expr
        return out
    except (OSError, ValueError, KeyError, TypeError, SyntaxError, NameError, AttributeError):
        return None


def _write(path: Path, body: dict) -> None:
    """Write the file atomically (``reference.user_cache.store``); an unwritable folder
    leaves no file and raises nothing."""
    store(path, json.dumps({"sha256": _body_hash(body), "body": body}))


def cache_path(name: str, modules) -> Path:
    return cache_folder() / f"{name}-{source_key(modules)[:32]}.json"


def cached_expressions(name: str, modules, compute) -> dict:
    """``compute()`` (a dict of SymPy objects), read from the cache file when it holds
    exactly what this process would write, else computed and written (see the module
    docstring)."""
    if caching_off() or not own_functions(modules):
        return compute()
    path = cache_path(name, modules)
    got = _read(path)
    if got is not None:
        return got
    result = compute()
    _write(path, {k: sp.srepr(v) for k, v in result.items()})
    return result


__all__ = ["ENV", "FORMAT_VERSION", "cache_folder", "cache_path", "cached_expressions",
           "source_key"]
