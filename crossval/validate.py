"""Validation of stored files before anything uses them: readers (``crossval report``) call
these on what they read, and fail with one line naming the file and what is wrong
(``StoredFileError``, exit 2) instead of a traceback later on (golden files:
``crossval.golden_file``).

* ``read_json`` / ``read_csv``: the file parses, has the required keys / columns of the
  right JSON type, numeric columns parse as numbers (or are empty);
* ``check_trajectories``: a ``trajectories/<case>.npz`` opens as a zip of plain arrays, and
  every simulator's ``<sim>__t`` (n,) and ``<sim>__y`` (n, 4) agree in n, hold finite
  values with t increasing, and its status is a known one;
* ``check_results_dir``: all of the above for a results folder written by ``crossval run``.
"""

from __future__ import annotations

import csv
import json
import zipfile
from pathlib import Path

import numpy as np

# the results folder's file names: crossval.results owns the layout
from crossval.results import CASES_CSV, METRICS_CSV, RUN_JSON, TRAJECTORIES_DIR

#: statuses a stored simulator may have: the trajectory statuses plus the runner's "error"
SIM_STATUSES = ("ok", "diverged", "failed", "budget", "error")

_JSON_TYPES = {dict: "an object", list: "an array", str: "a string", bool: "true/false",
               (int, float): "a number"}


class StoredFileError(ValueError):
    """A stored file that cannot be used: names the file and what is wrong (one line)."""

    def __init__(self, path, what: str):
        self.path, self.what = str(path), what
        super().__init__(f"{path}: {what}")


def _type_name(t) -> str:
    return _JSON_TYPES.get(t, getattr(t, "__name__", str(t)))


def _is(value, t) -> bool:
    if t in ((int, float), float, int):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    return isinstance(value, t)


def read_json(path, required: dict | None = None):
    """Parse ``path`` as JSON; with ``required`` (key -> type), it must be an object holding
    each key with a value of that type (None allowed where the type is a tuple with None)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise StoredFileError(path, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise StoredFileError(path, f"unreadable ({exc.strerror or exc})") from None
    if not text.strip():
        raise StoredFileError(path, "empty file (an interrupted write?)")
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise StoredFileError(path, f"not valid JSON ({exc})") from None
    if required:
        if not isinstance(data, dict):
            raise StoredFileError(path, f"expected a JSON object, found {type(data).__name__}")
        for key, t in required.items():
            if key not in data:
                raise StoredFileError(path, f"missing key '{key}'")
            if not _is(data[key], t):
                raise StoredFileError(path, f"key '{key}' is {type(data[key]).__name__}, "
                                      f"expected {_type_name(t)}")
    return data


def read_csv(path, columns, numeric=()) -> list[dict]:
    """Rows of a CSV file whose header holds every name in ``columns``; the ``numeric``
    columns must parse as numbers or be empty."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            header = reader.fieldnames
            if not header:
                raise StoredFileError(path, "empty file, no header (an interrupted write?)")
            missing = [c for c in columns if c not in header]
            if missing:
                raise StoredFileError(path, f"header lacks column(s) {', '.join(missing)}")
            rows = []
            for i, r in enumerate(reader, start=2):
                if None in r or any(v is None for v in r.values()):
                    raise StoredFileError(path, f"line {i}: {len(header)} columns expected")
                for c in numeric:
                    v = r[c]
                    if v != "":
                        try:
                            float(v)
                        except ValueError:
                            raise StoredFileError(path, f"line {i}: column '{c}' = {v!r} is "
                                                  "not a number") from None
                rows.append(r)
    except UnicodeDecodeError as exc:
        raise StoredFileError(path, f"not UTF-8 text ({exc.reason})") from None
    except csv.Error as exc:
        raise StoredFileError(path, f"not a valid CSV file ({exc})") from None
    except OSError as exc:
        raise StoredFileError(path, f"unreadable ({exc.strerror or exc})") from None
    return rows


def check_trajectories(path, simulators=None, n_links: int = 2) -> dict[str, int]:
    """Validate a ``trajectories/<case>.npz``; returns simulator -> number of samples.
    ``simulators``: the names it must hold (None: whatever it holds); ``n_links``: the case's
    number of links N (y holds 2N columns: q1..qN, q1dot..qNdot)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise StoredFileError(path, "missing") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise StoredFileError(path, f"not a readable .npz ({type(exc).__name__}: "
                              f"{' '.join(str(exc).split())[:120]})") from None
    names = sorted({k.split("__")[0] for k in arrays if "__" in k})
    if not names:
        raise StoredFileError(path, "holds no trajectory arrays")
    for s in simulators or ():
        if s not in names:
            raise StoredFileError(path, f"no arrays for simulator '{s}'")
    out = {}
    for s in names:
        for part in ("t", "y", "status"):
            if f"{s}__{part}" not in arrays:
                raise StoredFileError(path, f"array '{s}__{part}' missing")
        t, y = arrays[f"{s}__t"], arrays[f"{s}__y"]
        if t.ndim != 1 or y.ndim != 2 or y.shape != (t.shape[0], 2 * n_links):
            raise StoredFileError(path, f"'{s}': shapes t {t.shape}, y {y.shape}; expected "
                                  f"(n,) and (n, {2 * n_links})")
        if not (np.issubdtype(t.dtype, np.floating) and np.issubdtype(y.dtype, np.floating)):
            raise StoredFileError(path, f"'{s}': t and y must be float arrays")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
            raise StoredFileError(path, f"'{s}': non-finite samples")
        if t.size > 1 and not np.all(np.diff(t) > 0):
            raise StoredFileError(path, f"'{s}': times not increasing")
        status = str(arrays[f"{s}__status"])
        if status not in SIM_STATUSES:
            raise StoredFileError(path, f"'{s}': unknown status {status!r}")
        out[s] = int(t.size)
    return out


#: what ``crossval run`` writes and the readers need
RUN_JSON_KEYS = {"suite": dict, "cases": list}
CASES_CSV_COLUMNS = ("case", "status")
METRICS_CSV_COLUMNS = ("case", "a", "b", "metric", "value")


def check_results_dir(root) -> None:
    """Validate a results folder written by ``crossval run`` before a reader uses it:
    run.json, cases.csv, metrics.csv, the study files present, every case's trajectories."""
    root = Path(root)
    run = read_json(root / RUN_JSON, RUN_JSON_KEYS)
    for i, c in enumerate(run["cases"]):
        if not isinstance(c, dict) or not isinstance(c.get("case"), str):
            raise StoredFileError(root / RUN_JSON, f"cases[{i}] lacks its 'case' name")
    if not isinstance(run["suite"].get("name"), str):
        raise StoredFileError(root / RUN_JSON, "suite lacks its 'name'")
    cases = read_csv(root / CASES_CSV, CASES_CSV_COLUMNS)
    read_csv(root / METRICS_CSV, METRICS_CSV_COLUMNS, numeric=("value",))
    from crossval.studies.registry import REGISTRY
    for study in REGISTRY.values():
        if (root / study.result_file).is_file():
            read_json(root / study.result_file)
            # a study with side files checks their schema first (a bad value is named with
            # file, row and field; the manifest below then catches any other edit)
            cls = study.result_class()
            check = getattr(cls, "check_files", None)
            if callable(check) and (root / study.name).is_dir():
                check(root / study.name)
    links = {c["case"]: ((c.get("resolved") or {}).get("params") or {}).get("N", 2)
             for c in run["cases"]}
    for r in cases:
        npz = root / TRAJECTORIES_DIR / f"{r['case']}.npz"
        if npz.exists():
            n = links.get(r["case"], 2)
            check_trajectories(npz, n_links=n if isinstance(n, int) and n >= 1 else 2)
    check_manifest(root, run)


def check_manifest(root, run: dict) -> None:
    """Every file listed in run.json's ``files`` (written by the run) has the sha256 recorded
    there: a file edited or replaced after the run is not trusted."""
    from crossval.integrity import sha256_file
    files = run.get("files")
    if files is None:   # never skipped silently: without it nothing can be checked
        raise StoredFileError(root / "run.json", "missing key 'files' (the sha256 of every "
                              "file the run wrote): its files cannot be checked; run the "
                              "suite again to rewrite the folder")
    if not isinstance(files, dict):
        raise StoredFileError(root / "run.json", "key 'files' is not an object")
    for rel, digest in files.items():
        p = root / rel
        if not p.is_file():
            raise StoredFileError(p, "missing (listed in run.json)")
        if sha256_file(p) != digest:
            raise StoredFileError(p, "content differs from the sha256 recorded in run.json "
                                  "(changed after the run)")
