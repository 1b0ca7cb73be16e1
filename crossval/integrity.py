"""A results folder that belongs to one suite, is written by one run at a time, and whose
stored records are checked before they are reused.

* **Owner** (``owner.json``): the suite that owns the folder. A run of another suite into it
  is refused (``FolderError``, exit 2) unless ``replace`` is asked for, in which case the
  previous suite's own files (``RESULT_FILES`` and the per-case folders) are removed first
  and nothing else. A non-empty folder that no crossval run wrote is never written into.
* **Lock** (``.crossval.lock``, ``fcntl.flock``): one run (or report) at a time; the second
  gets a clear message naming the holder. The kernel releases the lock when its holder
  ends, even by SIGKILL, so a lock is never stale.
* **Leftovers**: temporary files of writes that a SIGKILL interrupted (``.crossval-tmp.*`` of
  ``atomic_write``, ``.crossval-probe.*`` of ``crossval.paths``) are removed under the lock;
  nothing else is (a user's own ``*.tmp`` stays).
* **No link followed**: a symbolic link, device, FIFO or socket anywhere in a results folder
  (or the folder itself a link) is refused before anything is written or removed
  (``crossval.paths.UnsafePathError``, exit 2); writes and removals go through
  ``crossval.paths`` (O_NOFOLLOW, relative to the folder's descriptor), and ``--replace``
  removes only the regular files of crossval's own layout (``OWN_PATTERNS``).
* **Content hashes**: a cache record is stored with the sha256 of its record (canonical
  JSON) and of the bytes of its arrays file, plus the arrays' shapes; ``check_case_record``
  verifies hash, schema (keys and JSON types) and shapes before a record is reused, and says
  in one line why it is not (the runner then recomputes the case).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import io
import json
import os
import socket
import zipfile
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from crossval.studies.registry import REGISTRY as _STUDY_REGISTRY

OWNER_FILE = "owner.json"
LOCK_FILE = ".crossval.lock"
#: version of the stored cache records (a record of another version is recomputed)
RECORD_SCHEMA = 2
#: the files a run of ``crossval run`` writes at the top of its folder (and may replace)
#: (the study files: one ``<name>.json`` per registered study, ``crossval.studies.registry``)
RESULT_FILES = (("run.json", "cases.csv", "metrics.csv", "metrics.parquet")
                + tuple(t.result_file for t in _STUDY_REGISTRY.values())
                + ("report.html", "summary.md", OWNER_FILE))
#: the suffixes a study's side files may have (``STUDY_FILE_PATTERNS``)
STUDY_FILE_SUFFIXES = (".csv", ".json", ".npz")
#: its folders of per-case files, and one folder ``<name>/`` per registered study for the
#: study's side files (``crossval.results.ResultsDir.store_study``)
RESULT_DIRS = ("trajectories", "cache") + tuple(_STUDY_REGISTRY)
#: the side files of the studies (glob patterns relative to the folder)
STUDY_FILE_PATTERNS = tuple(f"{name}/**/*{suffix}" for name in _STUDY_REGISTRY
                            for suffix in STUDY_FILE_SUFFIXES)
#: the files crossval writes inside RESULT_DIRS (glob patterns relative to the folder): the
#: only ones ``--replace`` removes there (a study's own cache below ``cache/<name>/`` stays:
#: its entries are keyed by content and checked on every read)
OWN_PATTERNS = ("trajectories/*.npz", "cache/cases/*.json",
                "cache/studies/*.json") + STUDY_FILE_PATTERNS


class FolderError(ValueError):
    """A results folder that this run may not use (owned by another suite, in use, not a
    results folder): one line naming the folder and what to do."""


# -- hashing ------------------------------------------------------------------------------
def canonical_json(obj) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def sha256_json(obj) -> str:
    return hashlib.sha256(canonical_json(obj)).hexdigest()


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def npz_bytes(arrays: dict) -> bytes:
    """The bytes of ``np.savez_compressed(**arrays)``: hashed, then written as they are."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def array_shapes(arrays: dict) -> dict[str, list[int]]:
    return {k: list(np.shape(v)) for k, v in arrays.items()}


def seal(key: str, record: dict, arrays_sha256: str | None = None,
         shapes: dict | None = None) -> dict:
    """The stored form of a cache record: key, schema, record and its hashes."""
    out = {"schema": RECORD_SCHEMA, "key": key, "record": record,
           "record_sha256": sha256_json(record)}
    if arrays_sha256 is not None:
        out.update(arrays_sha256=arrays_sha256, array_shapes=shapes)
    return out


def file_manifest(root, rels) -> dict[str, str]:
    """rel path -> sha256 of each file of ``rels`` that exists under ``root``."""
    root = Path(root)
    return {rel: sha256_file(root / rel) for rel in rels if (root / rel).is_file()}


# -- checking a stored record ---------------------------------------------------------------
#: keys of a case record and their JSON types (None allowed where listed with type(None))
CASE_RECORD_TYPES = {"case": (str,), "status": (str,), "simulators": (dict,),
                     "metrics": (list,), "errors": (list,), "resolved": (dict,),
                     "wall_time": (int, float), "t_fail": (int, float, type(None)),
                     "growth_rate_measured": (int, float, type(None)),
                     "growth_rate_linear": (int, float, type(None))}
METRIC_ROW_TYPES = {"case": (str,), "a": (str,), "b": (str,), "metric": (str,),
                    "value": (int, float, type(None))}
SIM_INFO_TYPES = {"status": (str,), "message": (str,), "n_samples": (int,)}
STUDY_RECORD_TYPES = {"status": (str,), "message": (str,), "wall_time": (int, float)}


def _types_ok(obj, types: dict) -> str:
    """'' if ``obj`` is a dict with every key of ``types`` of its type, else what is wrong."""
    if not isinstance(obj, dict):
        return f"expected an object, found {type(obj).__name__}"
    for k, ts in types.items():
        if k not in obj:
            return f"missing key '{k}'"
        v = obj[k]
        if isinstance(v, bool) and bool not in ts or not isinstance(v, ts):
            return f"key '{k}' is {type(v).__name__}"
    return ""


def read_sealed(path, key: str) -> tuple[dict | None, str]:
    """(the stored form, '') if ``path`` holds a sealed record of ``key`` whose record hash
    matches; (None, why not) otherwise -- why is '' when there is simply nothing to reuse
    (no file, another key: a changed case or code)."""
    path = Path(path)
    if not path.is_file():
        return None, ""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        return None, f"unreadable record ({type(exc).__name__})"
    if not isinstance(data, dict):
        return None, f"record is {type(data).__name__}, not an object"
    if data.get("key") != key:
        return None, ""
    if data.get("schema") != RECORD_SCHEMA:
        return None, f"record of schema {data.get('schema')!r}, not {RECORD_SCHEMA}"
    rec = data.get("record")
    if not isinstance(rec, dict):
        return None, "record is missing"
    try:
        ok = data.get("record_sha256") == sha256_json(rec)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        return None, "record content hash differs from the one written (edited or corrupted)"
    return data, ""


def check_case_record(data: dict, npz_path) -> str:
    """'' if a sealed case record (``read_sealed``) and its arrays file are what was written:
    record schema, arrays hash and shapes; else one phrase saying what is wrong."""
    rec = data["record"]
    why = _types_ok(rec, CASE_RECORD_TYPES)
    if why:
        return f"record: {why}"
    for i, row in enumerate(rec["metrics"]):
        why = _types_ok(row, METRIC_ROW_TYPES)
        if why:
            return f"record metrics[{i}]: {why}"
    for s, info in rec["simulators"].items():
        why = _types_ok(info, SIM_INFO_TYPES)
        if why:
            return f"record simulators.{s}: {why}"
    npz_path = Path(npz_path)
    why = _as_written(npz_path, data.get("arrays_sha256"))
    if why:
        return why
    try:
        with np.load(npz_path, allow_pickle=False) as z:
            shapes = {k: list(z[k].shape) for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        return f"{npz_path.name}: unreadable ({type(exc).__name__})"
    if shapes != data.get("array_shapes"):
        return f"{npz_path.name}: array shapes differ from the ones written"
    return ""


def _as_written(path: Path, digest) -> str:
    """'' if ``path`` exists with the sha256 ``digest`` recorded when it was written."""
    if not path.is_file():
        return f"{path.name} is missing"
    if digest != sha256_file(path):
        return f"{path.name}: content hash differs from the one written (truncated, edited " \
               "or replaced)"
    return ""


def check_study_record(data: dict, result_path) -> str:
    """'' if a sealed study record, its result file and its side files (``files_sha256``:
    path relative to the results folder -> sha256) are what was written."""
    why = _types_ok(data["record"], STUDY_RECORD_TYPES)
    if why:
        return f"record: {why}"
    why = _as_written(Path(result_path), data.get("arrays_sha256"))
    files = data["record"].get("files_sha256") or {}
    if why or not isinstance(files, dict):
        return why or "record: key 'files_sha256' is not an object"
    root = Path(result_path).parent
    for rel, digest in files.items():
        if _as_written(root / rel, digest):
            return (f"{rel} is missing" if not (root / rel).is_file() else
                    f"{rel}: content hash differs from the one written (truncated, edited or "
                    "replaced)")
    return ""


# -- the folder: owner, lock, leftovers --------------------------------------------------------
def _is_leftover(p: Path) -> bool:
    from crossval.paths import PROBE_PREFIX, TEMP_PREFIX
    return p.name.startswith((TEMP_PREFIX, PROBE_PREFIX))


def _real_dirs(root: Path) -> list[Path]:
    """``root`` and every folder below its RESULT_DIRS, walked without following links."""
    import stat as stat_
    out, stack = [root], [root / d for d in RESULT_DIRS]
    while stack:
        d = stack.pop()
        try:
            if not stat_.S_ISDIR(os.lstat(d).st_mode):
                continue
        except OSError:
            continue
        out.append(d)
        with os.scandir(d) as it:
            stack.extend(Path(e.path) for e in it if e.is_dir(follow_symlinks=False))
    return out


def clean_leftovers(root) -> list[Path]:
    """Remove the temporary files interrupted writes of crossval left in ``root`` and its
    result folders (``_is_leftover``: crossval's own prefixes, regular files, no link
    followed)."""
    from crossval.paths import safe_remove
    root = Path(root)
    removed = []
    for d in _real_dirs(root):
        with os.scandir(d) as it:
            names = [Path(e.path) for e in it if e.is_file(follow_symlinks=False)]
        for p in names:
            if _is_leftover(p):
                try:
                    if safe_remove(root, p):
                        removed.append(p)
                except (OSError, ValueError):
                    pass
    return removed


def read_owner(root) -> dict | None:
    """The owner record of a results folder, or None (none, or unreadable)."""
    p = Path(root) / OWNER_FILE
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("suite"), str) else None


def suite_folder_holding(path) -> tuple[Path, str] | None:
    """(folder, suite) of the results folder of a suite that ``path`` is or lies inside (the
    nearest folder above it, itself included, with an owner.json or a run.json naming its
    suite), or None: a writer that is not ``crossval run`` of that suite must not write
    there (the folder's files are sealed in its run.json)."""
    p = Path(os.path.abspath(path))
    for d in (p, *p.parents):
        owner = read_owner(d)
        suite = owner["suite"] if owner else _legacy_owner(d)
        if suite is not None:
            return d, suite
    return None


def _legacy_owner(root: Path) -> str | None:
    """The suite of a results folder written before owner.json existed (its run.json)."""
    try:
        run = json.loads((root / "run.json").read_text(encoding="utf-8"))
        name = run["suite"]["name"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return name if isinstance(name, str) else None


def _our_files(root: Path) -> list[Path]:
    return [root / n for n in RESULT_FILES + RESULT_DIRS if os.path.lexists(root / n)]


def _decide(root: Path, suite_name: str, replace: bool) -> tuple[str, str | None]:
    """(action, previous suite) for running ``suite_name`` into ``root``; FolderError if it
    may not. Reads only."""
    owner = read_owner(root)
    previous = owner["suite"] if owner else _legacy_owner(root)
    ours = _our_files(root) if root.is_dir() else []
    others = [p for p in root.iterdir() if p.name not in RESULT_FILES + RESULT_DIRS
              and p.name != LOCK_FILE and not _is_leftover(p)] if root.is_dir() else []
    if previous == suite_name:
        return ("same" if owner else "adopted"), previous
    if previous is None and others:
        raise FolderError(f"results folder {root} is not empty and holds no results of "
                          f"crossval ({OWNER_FILE}): not writing into it; give --out a new or "
                          "empty folder")
    if previous is None and not ours:
        return "new", None
    if not replace:
        if previous is None:
            raise FolderError(f"results folder {root} holds crossval files but no {OWNER_FILE} "
                              "(an interrupted run of an older version?): give --out another "
                              "folder, or --replace to start it afresh")
        raise FolderError(f"results folder {root} belongs to suite '{previous}' ({OWNER_FILE}); "
                          f"not running suite '{suite_name}' into it: give --out another "
                          f"folder, or --replace to replace the results of suite '{previous}'")
    return "replaced", previous


def check_claim(root, suite_name: str, replace: bool = False) -> None:
    """FolderError now (nothing written) if ``suite_name`` may not run into ``root``;
    UnsafePathError if a link or special file is in it (``crossval.paths.refuse_unsafe``)."""
    from crossval.paths import refuse_unsafe
    refuse_unsafe(root)
    _decide(Path(root), suite_name, replace)


def remove_own_files(root) -> None:
    """Remove the previous run's own files (RESULT_FILES, OWN_PATTERNS and leftovers),
    regular files only and no link followed, then the folders of RESULT_DIRS left empty; a
    file crossval does not write there stays (with its folders)."""
    from crossval.paths import refuse_unsafe, safe_remove
    root = Path(root)
    refuse_unsafe(root)                       # before anything is removed
    for name in RESULT_FILES:
        safe_remove(root, root / name)
    for pattern in OWN_PATTERNS:
        for p in sorted(root.glob(pattern)):
            safe_remove(root, p)
    for d in sorted(_real_dirs(root)[1:], key=lambda p: -len(p.parts)):
        for p in list(d.iterdir()):
            if _is_leftover(p):
                safe_remove(root, p)
        try:
            d.rmdir()
        except OSError:                       # not empty: someone else's file is in it
            pass


def claim(root, suite_name: str, suite_meta: dict, replace: bool = False) -> str:
    """Make sure ``root`` belongs to ``suite_name`` (call it under ``folder_lock``): returns
    "new", "same", "adopted" (a folder of this suite without owner.json) or "replaced <suite>"
    (with ``replace``: the previous suite's own files removed, nothing else). FolderError if
    the suite may not run into it."""
    from crossval.paths import refuse_unsafe
    root = Path(root)
    refuse_unsafe(root)
    action, previous = _decide(root, suite_name, replace)
    if action == "replaced":
        remove_own_files(root)
        action = f"replaced {previous or 'an unowned run'}"
    if action != "same":
        from models.trajectory import atomic_write
        doc = {"suite": suite_name, **suite_meta,
               "claimed": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        atomic_write(root / OWNER_FILE, lambda fh: fh.write(json.dumps(doc, indent=1) + "\n"),
                     root=root)
    return action


@contextlib.contextmanager
def folder_lock(root, what: str = "run"):
    """Hold the exclusive lock of results folder ``root`` (created if needed) for the block;
    FolderError at once if another process holds it."""
    from crossval.paths import UnsafePathError, check_replaceable, open_dir
    root = Path(root)
    dfd = open_dir(root, [])                  # a link as the folder is refused
    try:
        fd = os.open(LOCK_FILE, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK
                     | getattr(os, "O_CLOEXEC", 0), 0o644, dir_fd=dfd)
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.ENXIO, errno.EISDIR):
            check_replaceable(root / LOCK_FILE)
            raise UnsafePathError(root / LOCK_FILE, "is not a regular file") from None
        raise OSError(exc.errno, exc.strerror, str(root / LOCK_FILE)) from None
    finally:
        os.close(dfd)
    import stat as stat_
    if not stat_.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        check_replaceable(root / LOCK_FILE)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
            except ValueError:
                holder = {}
            who = (f"pid {holder.get('pid')} on {holder.get('host')}, {holder.get('what')} "
                   f"since {holder.get('since')}") if holder else "another process"
            raise FolderError(f"results folder {root} is in use by another crossval run "
                              f"({who}); wait for it to finish, or give --out another "
                              "folder") from None
        info = {"pid": os.getpid(), "host": socket.gethostname(), "what": what,
                "since": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        yield
    finally:
        os.close(fd)   # releases the lock (the file stays: removing it would race)
