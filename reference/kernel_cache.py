"""The specialized batch kernel, compiled once per machine: generated source files compiled
with numba's on-disk cache.

A kernel specialized on a model's four term functions (``reference._batch_numba``) is ~1.5x
faster per member than the generic one, but compiling it takes seconds, and numba cannot
cache a kernel that receives the terms as function arguments (the cache key would hold the
functions' identity, new in every process). Here the kernel is written out instead as a
real Python file, ``kernel_<model>_<key>.py`` in the cache folder, holding

* the model's four term functions (their source, decorators dropped) and the numbers they
  read (``repr``: exact), each ``numba.njit(cache=True)``;
* the DOP853 chain of ``reference._batch_numba`` (``CHAIN``, its source) with the term
  arguments removed and the terms called by name, ``cache=True`` (the kernel ``parallel``
  and ``nogil``, as the generic one);

so the functions are defined in a file and numba caches their machine code beside it
(``__pycache__``): the first process compiles, every later process (a second map run, each
Dask worker) loads. The generic kernel's term functions (``numba.cfunc``) are cached the
same way, one generated file per term function (``term_cfunc``): every process that runs a
truncation study or a suite's analytic models used to compile them (~0.1-0.3 s each).
The same operations in the same order as the generic kernel: the same bits (tested).

key = sha256 of the terms' source and numbers, the source of ``_batch_numba`` and ``dop853``
and the tableau's values (the code fingerprint), numba's version and ``GENERATOR_VERSION``:
any change gives a new file, never a stale kernel. An existing file is used only if its text is the
text this process would write (else it is rewritten, atomically). Folder:
``reference.user_cache.user_cache_dir("kernels")`` (``CROSSVAL_KERNEL_CACHE``, else
``$CROSSVAL_CACHE/kernels``, else ``$XDG_CACHE_HOME/crossval/kernels``, default
``~/.cache/crossval/kernels``); ``CROSSVAL_CACHE=off``: the in-process kernel, nothing written.

A model whose terms read anything but numbers, ``np`` and ``math``, or a folder that cannot
be written, falls back to the in-process specialized kernel (compiled per process, as
before) -- ``kernel_for`` says which in its second value.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import inspect
import math
import re
import sys
import textwrap
import types
from pathlib import Path

import numba
import numpy as np

from reference.user_cache import ENV as USER_CACHE_ENV
from reference.user_cache import KIND_ENV, caching_off, user_cache_dir

#: bump when the generated text changes in form
GENERATOR_VERSION = 1
#: environment variable naming the cache folder (``reference.user_cache.KIND_ENV``)
ENV = KIND_ENV["kernels"]
#: the four term names and the aliases the chain calls them by
TERM_ALIASES = {"coupling": "cpl", "gyroscopic": "gyr", "gravity": "grv", "follower": "fol"}
_LOADED: dict[str, types.ModuleType] = {}
_CACHED: set = set()


class Unsupported(ValueError):
    """The model's terms cannot be written to a file (they read a non-number global)."""


def cache_dir() -> Path:
    """The folder of the generated kernels (``reference.user_cache.user_cache_dir``)."""
    return user_cache_dir("kernels")


def _term_source(model_cls, name: str) -> tuple[str, dict]:
    """Source of one term function (decorators dropped, dedented) and the globals it reads."""
    fn = getattr(model_cls, name)
    fn = getattr(fn, "__func__", fn)
    src = textwrap.dedent(inspect.getsource(fn))
    src = re.sub(r"^(@.*\n)+", "", src)
    if not src.startswith(f"def {name}("):
        raise Unsupported(f"{model_cls.__name__}.{name}: source does not start with its def")
    names = {}
    for g in fn.__code__.co_names:
        if g not in fn.__globals__:
            continue                        # an attribute name (np.cos: "cos")
        v = fn.__globals__[g]
        if isinstance(v, (bool, int, float)):
            names[g] = v
        elif v is np:
            names[g] = "numpy"
        elif v is math:
            names[g] = "math"
        else:
            raise Unsupported(f"{model_cls.__name__}.{name} reads {g!r} ({type(v).__name__})")
    return src, names


@functools.lru_cache(maxsize=1)
def _chain_source() -> str:
    """The DOP853 chain of ``_batch_numba`` with the four term arguments removed (once per
    process, as the two functions below: they read only ``_batch_numba`` and ``dop853``,
    which a running process does not change; a model's own terms are read on every call)."""
    from reference import _batch_numba as bn
    out = []
    for name in bn.CHAIN:
        src = inspect.getsource(getattr(bn, name).py_func)
        src = re.sub(r"^(@.*\n)+", "", src)
        src = re.sub(r"cpl,\s*gyr,\s*grv,\s*fol,\s*", "", src)
        deco = ("@numba.njit(cache=True, parallel=True, nogil=True)" if name == "_kernel"
                else "@numba.njit(cache=True)")
        out.append(f"{deco}\n{src}")
    return "\n\n".join(out)


@functools.lru_cache(maxsize=1)
def _chain_globals() -> set:
    """The module-level numbers and arrays of ``_batch_numba`` the chain reads (imported by
    the generated file from there)."""
    from reference import _batch_numba as bn
    names = set()
    for name in bn.CHAIN:
        for g in getattr(bn, name).py_func.__code__.co_names:
            v = vars(bn).get(g)
            if g in bn.CHAIN or v is None or isinstance(v, types.ModuleType):
                continue
            names.add(g)
    return names


@functools.lru_cache(maxsize=1)
def _fingerprint() -> str:
    from reference import _batch_numba, dop853
    h = hashlib.sha256()
    for mod in (_batch_numba, dop853):
        h.update(Path(mod.__file__).read_bytes())
    h.update(dop853.tableau_bytes())             # the tableau's values, read from scipy
    h.update(f"numba {numba.__version__} generator {GENERATOR_VERSION}".encode())
    return h.hexdigest()


def generated_source(model_cls) -> tuple[str, str]:
    """(key, text of the generated file) for ``model_cls``; ``Unsupported`` if it cannot be."""
    terms, consts = [], {}
    for name in TERM_ALIASES:
        src, names = _term_source(model_cls, name)
        for g, v in names.items():
            if g in consts and consts[g] != v:
                raise Unsupported(f"{model_cls.__name__}: global {g!r} differs between terms")
            consts[g] = v
        terms.append(f"@numba.njit(cache=True)\n{src}")
    chain_globals = _chain_globals()
    clash = chain_globals & set(consts)
    if clash:
        raise Unsupported(f"{model_cls.__name__}: term globals {sorted(clash)} clash with the kernel's")
    lines = ["# Generated by reference.kernel_cache: the batch kernel specialized on one model's",
             f"# terms ({model_cls.__module__}.{model_cls.__qualname__}). Do not edit: the file",
             "# name's key is a hash of everything below; a change makes a new file.",
             "import math", "", "import numba", "import numpy", "import numpy as np", "",
             "from reference._batch_numba import (" + ", ".join(sorted(chain_globals)) + ")", ""]
    for g, v in sorted(consts.items()):
        if v in ("numpy", "math"):
            if g not in ("np", "numpy", "math"):
                lines.append(f"import {v} as {g}")
        else:
            lines.append(f"{g} = {v!r}")
    body = "\n".join(lines) + "\n\n\n" + "\n\n".join(terms) + "\n\n" + "\n".join(
        f"{alias} = {name}" for name, alias in TERM_ALIASES.items()) + "\n\n\n" + _chain_source()
    key = hashlib.sha256((body + _fingerprint()).encode()).hexdigest()[:20]
    return key, body


def _path(model_cls, key: str) -> Path:
    stem = re.sub(r"[^a-z0-9]+", "_", model_cls.__name__.lower())
    return cache_dir() / f"kernel_{stem}_{key}.py"


def _write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` unless it already holds exactly that (atomic rename)."""
    try:
        if path.read_text() == text:
            return
    except (FileNotFoundError, UnicodeDecodeError):
        pass
    from models.trajectory import atomic_write
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        atomic_write(path, lambda fh: fh.write(text.encode("utf-8")), mode="wb")   # mode 0o644
    except ValueError as exc:   # crossval.paths.UnsafePathError: no regular file in its place
        raise OSError(f"{path.name}: {exc}") from None     # the callers' fallback, as before


def is_cached(model_cls) -> bool:
    """Whether the generated kernel of ``model_cls`` is on disk with numba's compiled code
    of its kernel beside it (a process would load it, not compile it). A True is remembered
    for the process by the class, ``_batch_numba.term_key`` (the terms and the numbers they
    read: a changed coefficient asks again) and the folder, as a suite's runs ask once each."""
    from reference._batch_numba import term_key
    if caching_off():
        return False
    try:
        memo = (model_cls, term_key(model_cls), cache_dir())
        if memo in _CACHED:
            return True
    except TypeError:                       # a number that cannot be hashed: ask each time
        memo = None
    try:
        key, text = generated_source(model_cls)
    except (Unsupported, OSError, TypeError):
        return False
    path = _path(model_cls, key)
    if key in _LOADED:
        found = True
    else:
        try:
            if path.read_text() != text:
                return False
        except (OSError, UnicodeDecodeError):
            return False
        pycache = path.parent / "__pycache__"
        found = any(pycache.glob(f"{path.stem}._kernel-*.nbi")) if pycache.is_dir() else False
    if found and memo is not None:
        _CACHED.add(memo)
    return found


def _import(path: Path, key: str, text: str) -> types.ModuleType:
    """The module of the generated file ``path`` holding ``text`` (written if needed,
    imported once per process, by ``key``)."""
    if caching_off():   # the callers fall back to the in-process kernel, as for a bad folder;
        # checked first: a module this process loaded from the folder earlier is not used either
        raise OSError(f"caching is off ({USER_CACHE_ENV}=off): {path.name} not used")
    module = _LOADED.get(key)
    if module is not None:
        return module
    _write(path, text)
    name = f"_crossval_kernels.{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    _LOADED[key] = module
    return module


def generated_module(model_cls) -> types.ModuleType:
    """The generated module of ``model_cls`` (written if needed, imported once per process)."""
    key, text = generated_source(model_cls)
    return _import(_path(model_cls, key), key, text)


def term_source(model_cls, name: str, signature: str) -> tuple[Path, str, str]:
    """(path, key, text) of the generated file holding one term function of ``model_cls`` as
    a ``numba.cfunc(signature, cache=True)``, with the numbers it reads (``repr``: exact).
    One file per function and numbers, whichever model class holds it (the error budget's
    hybrid models share the paper's and the exact model's terms); key = sha256 of the text,
    numba's version and ``GENERATOR_VERSION``. ``Unsupported`` if it cannot be written."""
    src, names = _term_source(model_cls, name)
    fn = getattr(model_cls, name)
    fn = getattr(fn, "__func__", fn)
    lines = ["# Generated by reference.kernel_cache: one term function of the batch kernel as a",
             f"# numba cfunc ({fn.__module__}.{fn.__qualname__}). Do not edit: the file name's",
             "# key is a hash of everything below; a change makes a new file.",
             "import math", "", "import numba", "import numpy", "import numpy as np", ""]
    for g, v in sorted(names.items()):
        if isinstance(v, str):
            if g not in ("np", "numpy", "math"):
                lines.append(f"import {v} as {g}")
        else:
            lines.append(f"{g} = {v!r}")
    text = "\n".join(lines) + f"\n\n\n@numba.cfunc({signature!r}, cache=True)\n{src}"
    key = hashlib.sha256(f"{text}numba {numba.__version__} generator {GENERATOR_VERSION}"
                         .encode()).hexdigest()[:20]
    stem = re.sub(r"[^a-z0-9]+", "_", f"{fn.__module__}_{fn.__qualname__}".lower())
    return cache_dir() / f"term_{stem}_{key}.py", key, text


def term_cfunc(model_cls, name: str, signature: str):
    """The cfunc of the term ``name`` of ``model_cls`` from its generated file
    (``term_source``): compiled by numba once per machine and cached beside the file, loaded
    by every later process -- the generic kernel's terms without a compile per process.
    ``Unsupported`` or ``OSError`` when it cannot be generated or written here."""
    path, key, text = term_source(model_cls, name, signature)
    return getattr(_import(path, key, text), name)


def kernel_for(model_cls):
    """(kernel, "cached file") -- the generated kernel, called without term arguments --
    or (None, reason) when it cannot be generated here."""
    try:
        return generated_module(model_cls)._kernel, "cached file"
    except (Unsupported, OSError) as exc:
        return None, f"{type(exc).__name__}: {exc}"


def compile_counts(model_cls) -> dict:
    """numba's cache statistics of the generated module's functions in this process:
    {"hits": n, "misses": n} summed over its dispatchers (a miss is a compile)."""
    module = generated_module(model_cls)
    hits = misses = 0
    for obj in vars(module).values():
        if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.__module__ == module.__name__:
            hits += sum(obj.stats.cache_hits.values())
            misses += sum(obj.stats.cache_misses.values())
    return {"hits": hits, "misses": misses}
