"""The results folder of ``crossval run``: the one module that writes and reads it.

Layout (relative to the results directory)::

    run.json                      provenance, per-case records, studies, checks (summary)
    cases.csv                     one row per case (CASES_CSV_COLUMNS)
    metrics.csv                   one row per (case, a, b, metric) (METRICS_CSV_COLUMNS)
    metrics.parquet               the same rows, when pyarrow is installed
    trajectories/<case>.npz       per simulator s: s__t (n,), s__y (n, 2N) [q1..qN,
                                  q1dot..qNdot] (N: the case's links, run.json), s__status,
                                  s__message, s__t_fail (0-d arrays)
    <kind>.json                   a study's result (``truncation.json``, ``workprecision.json``)
    <kind>/...                    a study's side files (.csv, .json, .npz), when its result has
                                  more than one file (``store_study``)
    cache/cases/<case>.json       {"key": cache key, "record": the case record, its sha256,
                                  the sha256 and array shapes of trajectories/<case>.npz}
    cache/studies/<kind>.json     {"key": cache key, "record": status, message, wall time,
                                  the sha256 of each side file; its sha256 and the sha256
                                  of <kind>.json}
    cache/<kind>/...              a study's own cache (e.g. the map cells), keyed by content
    owner.json, .crossval.lock    the suite that owns the folder; the lock of the run writing
                                  it (``crossval.integrity``)

Writers: every file is written atomically (temp file in the same directory, then
``os.replace``: ``models.trajectory.atomic_write``), so a reader sees the old file or the
new one, never half of one. ``ResultsDir`` writes (``store_case``, ``store_study``,
``write_summary``) and reads back the cache records (``load_case``, ``load_study``);
``load_results`` reads a finished folder for the report, the golden comparison and the
benchmark: rows as stored, studies as typed records (``crossval.study_results``).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from crossval.integrity import (array_shapes, check_case_record, check_study_record,
                                file_manifest, npz_bytes, read_sealed, seal, sha256_bytes)
from crossval.serialize import jsonable
from models.column import ParameterError
from models.trajectory import STATUSES, Trajectory, atomic_write

RUN_JSON, CASES_CSV, METRICS_CSV, METRICS_PARQUET = ("run.json", "cases.csv", "metrics.csv",
                                                     "metrics.parquet")
TRAJECTORIES_DIR = "trajectories"
CACHE_CASES_DIR, CACHE_STUDIES_DIR = "cache/cases", "cache/studies"
#: the files without which a folder is not a results folder
REQUIRED_FILES = (RUN_JSON, CASES_CSV, METRICS_CSV)

CASES_CSV_COLUMNS = ("case", "status", "description", "m", "L", "k", "g", "F", "f", "gamma",
                     "load_ratio", "q1_0", "q2_0", "q1dot_0", "q2dot_0", "t_end", "dt_out",
                     "growth_rate_measured", "growth_rate_linear", "t_fail",
                     "flutter_load", "wall_time", "cached")
METRICS_CSV_COLUMNS = ("case", "a", "b", "metric", "value", "unit")
#: case status whose cache record is never reused (kept in step with crossval.cases)
CASE_ERROR = "error"


# -- atomic writers --------------------------------------------------------------------------
def write_json(path: Path, obj, root=None) -> None:
    """(Every writer here: ``root``, the results folder, means no link below it is followed.)"""
    text = json.dumps(jsonable(obj), indent=1, sort_keys=False)
    atomic_write(Path(path), lambda fh: fh.write(text + "\n"), root=root)


def write_npz(path: Path, arrays: dict, root=None) -> None:
    atomic_write(Path(path), lambda fh: np.savez_compressed(fh, **arrays), mode="wb", root=root)


def _csv_value(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return v


def write_csv(path: Path, columns, rows, root=None) -> None:
    def writer(fh):
        w = csv.DictWriter(fh, fieldnames=list(columns), lineterminator="\n",
                           extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: _csv_value(r.get(k)) for k in columns})
    atomic_write(Path(path), writer, root=root)


def write_parquet_if_possible(path: Path, columns, rows, root=None) -> bool:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    table = pa.table({c: [r.get(c) for r in rows] for c in columns})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    atomic_write(Path(path), lambda fh: fh.write(buf.getvalue()), mode="wb", root=root)
    return True


# -- readers of single files ---------------------------------------------------------------
def read_json(path: Path):
    with Path(path).open() as fh:
        return json.load(fh)


def read_csv(path: Path) -> list[dict]:
    with Path(path).open(newline="") as fh:
        return list(csv.DictReader(fh))


def to_float(text) -> float:
    """A stored CSV/JSON number as float; NaN when empty or not a number."""
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def study_result(kind: str, data):
    """A study's stored dict as its typed record (``crossval.suite.study_result_class``), or
    the dict itself for a study that declares no result class."""
    from crossval.suite import study_result_class
    cls = study_result_class(kind)
    return data if cls is None or data is None else cls.from_dict(data, f"{kind}.json")


# -- the folder -----------------------------------------------------------------------------
@dataclass
class ResultsDir:
    """Paths of a results folder and the writes ``crossval run`` makes into it."""

    root: Path

    @property
    def trajectories(self) -> Path:
        return self.root / TRAJECTORIES_DIR

    def case_npz(self, name: str) -> Path:
        return self.trajectories / f"{name}.npz"

    def case_record(self, name: str) -> Path:
        return self.root / CACHE_CASES_DIR / f"{name}.json"

    def study_record(self, kind: str) -> Path:
        return self.root / CACHE_STUDIES_DIR / f"{kind}.json"

    def study_result(self, kind: str) -> Path:
        return self.root / f"{kind}.json"

    def load_case(self, name: str, key: str) -> tuple[dict | None, str]:
        """(the cached record of case ``name``, "") if its key matches and record and
        trajectories are what was written (``crossval.integrity``: content hashes, schema,
        array shapes); else (None, why it is not reused -- "" when there is nothing to reuse:
        no record, another key, a case in status error)."""
        data, why = read_sealed(self.case_record(name), key)
        if data is None:
            return None, why
        if data["record"].get("status") == CASE_ERROR:
            return None, ""
        why = check_case_record(data, self.case_npz(name))
        return (None, why) if why else (data["record"], "")

    def store_case(self, name: str, key: str, payload: dict) -> None:
        """Trajectories first, then the cache record sealed with the content hashes of both
        (each atomic): a record always has its arrays, and says what they were."""
        blob = npz_bytes(payload["arrays"])
        atomic_write(self.case_npz(name), lambda fh: fh.write(blob), mode="wb", root=self.root)
        write_json(self.case_record(name), seal(key, jsonable(payload["record"]),
                                                sha256_bytes(blob),
                                                array_shapes(payload["arrays"])), self.root)

    def load_study(self, kind: str, key: str) -> tuple[dict | None, str]:
        """As ``load_case``, for study ``kind`` (finished, and its result file as written)."""
        data, why = read_sealed(self.study_record(kind), key)
        if data is None:
            return None, why
        if data["record"].get("status") != "ok":
            return None, ""
        why = check_study_record(data, self.study_result(kind))
        return (None, why) if why else (data["record"], "")

    def study_folder(self, kind: str) -> Path:
        """The folder of study ``kind``'s side files."""
        return self.root / kind

    def study_workdir(self, kind: str) -> Path:
        """The folder of study ``kind``'s own cache (``cache/<kind>``)."""
        return self.root / "cache" / kind

    def study_files_sha256(self, kind: str) -> dict[str, str]:
        """rel path (from the results folder) -> sha256 of every side file of ``kind`` as
        sealed in its cache record ({} when it has none)."""
        try:
            data = json.loads(self.study_record(kind).read_text(encoding="utf-8"))
            files = data["record"].get("files_sha256") or {}
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            return {}
        return dict(files) if isinstance(files, dict) else {}

    def store_study(self, kind: str, key: str, payload: dict) -> None:
        """Side files first (``payload["files"]``: {path relative to ``<kind>/``: bytes}, each
        atomic; the study's other files in ``<kind>/`` are removed), then ``<kind>.json``,
        then the cache record sealed with the sha256 of both. A study that ended with no
        result (status budget or error: ``payload["result"]`` None) removes the
        ``<kind>.json`` of an earlier run: the folder holds what this run measured, and an
        older result is never read (or sealed in run.json) as this one's."""
        from crossval.integrity import STUDY_FILE_SUFFIXES
        from crossval.paths import safe_remove
        files = payload.get("files") or {}
        folder = self.study_folder(kind)
        written = {}
        for rel, blob in sorted(files.items()):
            parts = Path(rel).parts
            if (not parts or Path(rel).is_absolute() or any(p in ("", ".", "..") for p in parts)
                    or Path(rel).suffix not in STUDY_FILE_SUFFIXES):
                raise ValueError(f"study {kind}: side file {rel!r} must be a relative path "
                                 f"ending in {', '.join(STUDY_FILE_SUFFIXES)}")
            atomic_write(folder / rel, lambda fh, b=blob: fh.write(b), mode="wb", root=self.root)
            written[f"{kind}/{Path(*parts).as_posix()}"] = sha256_bytes(blob)
        if folder.is_dir() and not folder.is_symlink():
            for p in sorted(folder.rglob("*")):
                rel = p.relative_to(self.root).as_posix()
                if p.suffix in STUDY_FILE_SUFFIXES and rel not in written and not p.is_dir():
                    safe_remove(self.root, p)
        digest = None
        if payload["result"] is not None:
            text = json.dumps(jsonable(payload["result"]), indent=1, sort_keys=False) + "\n"
            atomic_write(self.study_result(kind), lambda fh: fh.write(text), root=self.root)
            digest = sha256_bytes(text.encode())
        else:
            safe_remove(self.root, self.study_result(kind))
        rec = jsonable({k: v for k, v in payload.items() if k not in ("result", "files")})
        if written:
            rec["files_sha256"] = written
        write_json(self.study_record(kind), seal(key, rec, digest), self.root)

    def remove_stale(self, case_names, study_kinds, all_kinds) -> None:
        """Drop our own per-case/per-study files of cases and studies no longer in the suite
        (regular files only, no link followed: ``crossval.paths.safe_remove``)."""
        from crossval.paths import safe_remove
        keep = set(case_names)
        for d, suffix in ((self.trajectories, ".npz"), (self.root / CACHE_CASES_DIR, ".json")):
            if d.is_dir() and not d.is_symlink():
                for p in d.glob(f"*{suffix}"):
                    if p.name[: -len(suffix)] not in keep:
                        safe_remove(self.root, p)
        for kind in all_kinds:
            if kind not in study_kinds and safe_remove(self.root, self.study_record(kind)):
                safe_remove(self.root, self.study_result(kind))

    def write_summary(self, case_rows: list[dict], metric_rows: list[dict], run: dict) -> None:
        """cases.csv, metrics.csv (and metrics.parquet), then run.json."""
        write_csv(self.root / CASES_CSV, CASES_CSV_COLUMNS, case_rows, self.root)
        write_csv(self.root / METRICS_CSV, METRICS_CSV_COLUMNS, metric_rows, self.root)
        write_parquet_if_possible(self.root / METRICS_PARQUET, METRICS_CSV_COLUMNS, metric_rows,
                                  self.root)
        # the sha256 of every file a reader uses, written with them (crossval.validate checks)
        names = [c["case"] for c in case_rows]
        run = {**run, "files": file_manifest(
            self.root, [CASES_CSV, METRICS_CSV]
            + [f"{TRAJECTORIES_DIR}/{n}.npz" for n in names]
            + [p.name for p in (self.study_result(k) for k in (run.get("studies") or {}))
               if p.is_file()]
            + [rel for k, s in (run.get("studies") or {}).items() if isinstance(s, dict)
               for rel in (s.get("files_sha256") or {})])}
        write_json(self.root / RUN_JSON, run, self.root)


# -- reading a finished folder ---------------------------------------------------------------
def case_statuses(npz) -> dict[str, tuple[str, str, float | None]]:
    """name -> (status, message, t_fail or None) of every simulator stored in an open npz,
    in registry order."""
    from crossval.simulators import ordered
    out = {}
    for s in ordered({k.split("__")[0] for k in npz.files if "__" in k}):
        status = str(npz[f"{s}__status"]) if f"{s}__status" in npz.files else "ok"
        msg = str(npz[f"{s}__message"]) if f"{s}__message" in npz.files else ""
        tf = to_float(npz[f"{s}__t_fail"]) if f"{s}__t_fail" in npz.files else math.nan
        out[s] = (status, msg, None if math.isnan(tf) else tf)
    return out


@dataclass
class Results:
    """A finished results folder as stored: run.json, the rows of cases.csv and metrics.csv
    (``value`` as float, NaN where stored empty), the studies the suite asked for as typed
    records (None when the file is absent: its name is then in ``missing``, unless the run
    ended the study with no result -- status budget or error, in ``unfinished``; a study
    the suite did not ask for is neither in ``studies`` nor missing)."""

    root: Path
    run: dict
    cases: list[dict]
    metrics: list[dict]
    studies: dict[str, object] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)

    @property
    def requested(self) -> list[str]:
        """The study kinds the suite asked for (run.json ``studies``), in stored order."""
        studies = self.run.get("studies")
        return list(studies) if isinstance(studies, dict) else []

    def asked(self, kind: str) -> bool:
        """Whether the suite asked for study ``kind``."""
        return kind in self.requested

    @property
    def unfinished(self) -> dict[str, tuple[str, str]]:
        """kind -> (status, message) of every study this run ended in a status other than
        ok (run.json ``studies``), in stored order: with no result (budget, error) or with
        a partial one (e.g. the [map] study's own wall-time budget)."""
        studies = self.run.get("studies")
        return {k: (str(v.get("status")), str(v.get("message") or ""))
                for k, v in (studies.items() if isinstance(studies, dict) else ())
                if isinstance(v, dict) and v.get("status") != "ok"}

    def study_file(self, kind: str, rel: str) -> bytes:
        """The side file ``<kind>/<rel>`` of study ``kind`` (``ResultsDir.store_study``), its
        sha256 checked against run.json's file manifest: ``StoredFileError`` naming the file
        when it is not listed, missing, or not what the run wrote."""
        from crossval.integrity import sha256_bytes
        from crossval.validate import StoredFileError
        name = f"{kind}/{rel}"
        path = self.root / name
        digest = (self.run.get("files") or {}).get(name)
        if digest is None:
            raise StoredFileError(path, "not in run.json's file manifest (not written by the run)")
        if not path.is_file():
            raise StoredFileError(path, "missing (listed in run.json)")
        data = path.read_bytes()
        if sha256_bytes(data) != digest:
            raise StoredFileError(path, "content differs from the sha256 recorded in run.json "
                                  "(changed after the run)")
        return data

    @property
    def truncation(self):
        return self.studies.get("truncation")

    @property
    def workprecision(self):
        return self.studies.get("workprecision")

    @property
    def case_names(self) -> list[str]:
        return [c["case"] for c in self.cases]

    def metric(self, case: str, a: str, b: str, metric: str) -> float | None:
        """The stored value (NaN if stored empty), or None when no such row exists."""
        if "_index" not in self.__dict__:
            self._index = {(r["case"], r["a"], r["b"], r["metric"]): r["value"]
                           for r in self.metrics}
        return self._index.get((case, a, b, metric))

    def case_metrics(self, case: str) -> list[dict]:
        return [r for r in self.metrics if r["case"] == case]

    def simulators(self) -> list[str]:
        """Every simulator named in metrics.csv, in registry order."""
        from crossval.simulators import ordered
        return ordered({r["a"] for r in self.metrics} | {r["b"] for r in self.metrics})

    def _npz(self, case: str):
        path = self.root / TRAJECTORIES_DIR / f"{case}.npz"
        return np.load(path, allow_pickle=False) if path.is_file() else None

    def statuses(self, case: str) -> dict[str, tuple[str, str, float | None]]:
        """name -> (status as stored: ok | diverged | failed | error, message, t_fail or None)."""
        z = self._npz(case)
        if z is None:
            return {}
        with z:
            return case_statuses(z)

    def n_links(self, case: str) -> int:
        """The number of links N of ``case`` as resolved in run.json (2 when not recorded)."""
        for c in self.run.get("cases", ()):
            if isinstance(c, dict) and c.get("case") == case:
                n = ((c.get("resolved") or {}).get("params") or {}).get("N", 2)
                return n if isinstance(n, int) and not isinstance(n, bool) and n >= 1 else 2
        return 2

    def trajectories(self, case: str) -> dict[str, Trajectory]:
        """name -> Trajectory from ``trajectories/<case>.npz`` (``read_trajectories``), N the
        case's number of links (``n_links``)."""
        return read_trajectories(self.root / TRAJECTORIES_DIR / f"{case}.npz", self.n_links(case))


def read_trajectories(path: Path, n_links: int) -> dict[str, Trajectory]:
    """name -> Trajectory from one stored case file ``path`` for every simulator that stored
    at least two samples (a simulator that raised stores none): ``q`` and ``qdot`` of shape
    (n, N), N = ``n_links``; {} when the file is absent. A stored ``y`` whose shape is not
    (n, 2N) raises ``StoredFileError`` naming the file."""
    from crossval.validate import StoredFileError
    path = Path(path)
    if not path.is_file():
        return {}
    out = {}
    with np.load(path, allow_pickle=False) as z:
        for s, (status, msg, tf) in case_statuses(z).items():
            if f"{s}__t" not in z.files or f"{s}__y" not in z.files:
                continue
            t = np.asarray(z[f"{s}__t"], dtype=float)
            if len(t) < 2:
                continue
            y = np.asarray(z[f"{s}__y"], dtype=float)
            if y.shape != (len(t), 2 * n_links):
                raise StoredFileError(path, f"'{s}__y' has shape {y.shape}; expected "
                                      f"({len(t)}, {2 * n_links}) for N = {n_links} links")
            out[s] = Trajectory(t=t, q=y[:, :n_links], qdot=y[:, n_links:], source=s,
                                status=status if status in STATUSES else "failed",
                                message=msg, t_fail=tf)
    return out


@dataclass(frozen=True)
class CaseResults:
    """What a study that needs the suite's cases (``StudyType.needs_cases``) is given: the
    suite's resolved cases (name -> ``crossval.suite.CaseSpec``) and their trajectories as
    stored in the results folder ``root`` by this run (read on demand; picklable, so a
    worker process can read them itself)."""

    root: Path
    specs: dict

    def spec(self, case: str):
        """The case's ``CaseSpec``; KeyError naming the suite's cases otherwise."""
        try:
            return self.specs[case]
        except KeyError:
            raise KeyError(f"no case {case!r} in the suite; cases: "
                           f"{', '.join(self.specs)}") from None

    def trajectories(self, case: str) -> dict[str, Trajectory]:
        """name -> Trajectory of every simulator of ``case`` that stored samples."""
        spec = self.spec(case)
        return read_trajectories(Path(self.root) / TRAJECTORIES_DIR / f"{case}.npz",
                                 spec.params.N)


def read_metrics(root: Path) -> list[dict]:
    """metrics.csv rows with ``value`` as float (NaN where stored empty)."""
    rows = read_csv(Path(root) / METRICS_CSV)
    for r in rows:
        r["value"] = to_float(r.get("value"))
    return rows


def load_results(results_dir) -> Results:
    """Read a results folder; ``ParameterError`` if it is not one, ``StoredFileError``
    (``crossval.validate``) if a file does not parse or lacks its keys, columns or array
    shapes, ``RecordError`` if a study file does not have its declared fields."""
    from crossval.suite import STUDIES
    root = Path(results_dir)
    if not root.is_dir():
        raise ParameterError("results_dir", str(root), "must be a results directory written by "
                             "`crossval run` (with run.json, cases.csv, metrics.csv)")
    for name in REQUIRED_FILES:
        if not (root / name).is_file():
            raise ParameterError("results_dir", str(root),
                                 f"must hold {name} (written by `crossval run`)")
    from crossval.validate import check_results_dir
    check_results_dir(root)  # every file parses, with its keys, columns and array shapes
    run = read_json(root / RUN_JSON)
    asked = run.get("studies") if isinstance(run.get("studies"), dict) else {}
    missing, studies = [], {}
    from crossval.validate import StoredFileError
    for kind in STUDIES:
        if kind not in asked:
            continue
        p = root / f"{kind}.json"
        studies[kind] = study_result(kind, read_json(p)) if p.is_file() else None
        ran = asked[kind].get("status") if isinstance(asked[kind], dict) else None
        if studies[kind] is None:
            if ran in (None, "ok"):
                missing.append(p.name)
            continue
        # the stored result's own status is the one the run recorded for it (the executor
        # takes it from the result), or the file is not this run's
        stored = getattr(studies[kind], "status", "ok")
        if ran is not None and stored != ran:
            raise StoredFileError(p, f"a result of status {stored!r}, but run.json says this "
                                  f"run's [{kind}] study ended in status {ran!r}: not this "
                                  "run's result (an earlier run's); run the suite again")
    return Results(root=root, run=run, cases=read_csv(root / CASES_CSV),
                   metrics=read_metrics(root), studies=studies, missing=missing)
