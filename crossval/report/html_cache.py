"""HTML of the report that depends on source files alone (the typeset equations: seconds of
SymPy; the errata with their formulas typeset: SymPy's import), cached on disk so that it is
made once per machine, not once per process.

``cached(name, modules, make)`` returns ``make()`` (a ``str``), stored in
``cache_dir() / f"{name}-{key}.json"``:

* key = sha256 of ``name``, ``CACHE_VERSION``, the SymPy version, the TEXT of the source
  file of every module in ``modules`` (read from disk: a module need not be imported to be
  keyed) and the ``data`` it is made from (the errata's Markdown), so any edit of a module
  or of the data the HTML is made from gives a new key, never stale HTML;
* the file holds ``{"key", "sha256", "html"}`` and is used only if its key is the key and the
  sha256 of its HTML is the one stored beside it (a truncated or edited file is made again
  and rewritten, atomically);
* a module of ``modules`` that is imported and holds a function that is not its own (a
  test's planted error or stand-in, put there with ``monkeypatch.setattr``) makes the call
  bypass the cache: ``make()`` is called and nothing is read or written;
* a folder that cannot be written: ``make()`` every time, no error (a cache, not a result).

Folder: ``reference.user_cache.user_cache_dir("report")`` (``CROSSVAL_REPORT_CACHE``, else
``$CROSSVAL_CACHE/report``, else ``$XDG_CACHE_HOME/crossval/report``, default
``~/.cache/crossval/report``); ``CROSSVAL_CACHE=off``: ``make()`` every time.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import json
import sys
from pathlib import Path
from typing import Callable

from reference.user_cache import KIND_ENV, caching_off, own_functions, store, user_cache_dir

#: bump when the stored form or what goes into the key changes
CACHE_VERSION = 1
#: environment variable naming the cache folder (``reference.user_cache.KIND_ENV``)
ENV = KIND_ENV["report"]


def cache_dir() -> Path:
    """The folder of the cached HTML (``reference.user_cache.user_cache_dir("report")``)."""
    return user_cache_dir("report")


def _source_file(module: str) -> Path:
    loaded = sys.modules.get(module)
    origin = getattr(loaded, "__file__", None) if loaded is not None else None
    if origin is None:
        spec = importlib.util.find_spec(module)
        origin = spec.origin if spec is not None else None
    if origin is None:
        raise ValueError(f"module {module!r}: no source file to key the cache on")
    return Path(origin)


def key_of(name: str, modules: tuple[str, ...], data: bytes = b"") -> str:
    """The cache key of ``name`` made from ``modules`` and ``data`` (hex sha256; see the
    module docstring)."""
    h = hashlib.sha256(data + b"\0")
    for part in (name, str(CACHE_VERSION), importlib.metadata.version("sympy")):
        h.update(part.encode() + b"\0")
    for module in modules:
        h.update(module.encode() + b"\0" + _source_file(module).read_bytes() + b"\0")
    return h.hexdigest()


def usable(modules: tuple[str, ...]) -> bool:
    """No module of ``modules`` that is imported holds a function that is not its own
    (``reference.user_cache.own_functions``), and caching is not off (``CROSSVAL_CACHE=off``)."""
    return not caching_off() and own_functions(modules)


def _read(path: Path, key: str) -> str | None:
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
        html = stored["html"]
        if (stored["key"] == key and isinstance(html, str)
                and hashlib.sha256(html.encode()).hexdigest() == stored["sha256"]):
            return html
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return None


def cached(name: str, modules: tuple[str, ...], make: Callable[[], str],
           data: bytes = b"") -> str:
    """``make()``, read from the cache when it holds it under the key of ``modules`` and
    ``data`` (the text the HTML is made from, if not only code; see the module docstring),
    else made and stored."""
    if not usable(modules):
        return make()
    key = key_of(name, modules, data)
    path = cache_dir() / f"{name}-{key[:32]}.json"
    html = _read(path, key)
    if html is not None:
        return html
    html = make()
    text = json.dumps({"key": key, "sha256": hashlib.sha256(html.encode()).hexdigest(),
                       "html": html})
    store(path, text)   # a folder that cannot be written: made again next time
    return html
