"""Running a cross-validation suite: simulators, metrics, checks, stored results, cache, summary.

``run_suite(suite, out_dir, jobs, force)`` runs every case of a validated ``Suite``
(``crossval.suite``) in parallel over cases (joblib, loky backend; each case runs all its
simulators inside one worker), and the ``[truncation]`` / ``[workprecision]`` studies as
tasks of the same pool. The results directory (layout agreed for ``crossval report``)::

    run.json  cases.csv  metrics.csv  trajectories/<case>.npz  truncation.json  workprecision.json
    cache/cases/<case>.json  cache/studies/<kind>.json        (the per-task cache records)

Each finished case is stored as soon as the parent receives it (its trajectories, then its
cache record, both atomic), so an interrupted run keeps every finished case and the next run
resumes. A case is reused when its cache key -- sha256 of its resolved content (parameters,
state, grid, simulators and their settings), the package versions and a fingerprint of the
source that computes it (``models/``, ``reference/``, crossval's simulators/metrics/suite/
runner) -- matches, unless ``force``; a case with an "error" status is always rerun. The
summary files are rewritten at the end from all cases.

Per case: every simulator runs (one that raises is recorded as "error" with its message; the
others go on), then ``crossval.metrics.compare`` for every pair of ``suite.metric_pairs`` on
the common grid of step ``dt_out`` over the span both runs cover. Case status:

* "error"    a simulator raised, its integrator gave up (status "failed") or it ran out of
             its step or wall-clock budget (status "budget"); fails the suite unless the
             case says ``expect_error = true``;
* "flutter"  the linear classification is flutter (F above the flutter load) and the exact
             motion grows (measured growth rate > 0); not a failure;
* "diverged" a simulator stopped beyond the angle bound or with a non-finite state;
* "ok"       otherwise.

Growth rate of a supercritical case (``measure_growth``): ``metrics.growth_rate`` (least-
squares slope of log half-period peaks) of q1 and of q2 of the ``exact`` run, averaged, over
the linear-growth window: the time interval in which the running maximum of max(|q1|, |q2|)
lies in [lo, hi]. Defaults: lo = 10 x the initial amplitude a0 = max_j sqrt(q_j0^2 +
(qdot_j0/omega)^2) (omega: frequency of the flutter pair). The decaying partner -sigma of the
flutter pair starts about as large as the growing one; once the envelope has grown tenfold
their ratio is ~ 10^-2 x 1/4 or less, so it no longer biases the peaks. hi = 0.1 rad: the cubic
terms change the motion by ~ hi^2 ~ 1 %. Compared with the largest real part of the linear
eigenvalues, ``reference.stability.modal_summary``.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import platform
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from crossval.serialize import jsonable
from crossval.suite import STUDIES, CaseSpec, Check, StudySpec, Suite, metric_pairs, study_config_class
from models.engines import ENGINES
from models.trajectory import BUDGET, DIVERGED, FAILED, FAILURES, OK, atomic_write

#: case statuses (cases.csv)
CASE_OK, CASE_FLUTTER, CASE_DIVERGED, CASE_ERROR = "ok", "flutter", "diverged", "error"
#: simulator status of a simulator that raised (besides Trajectory's ok/diverged/failed)
SIM_ERROR = "error"

#: growth-window defaults (see the module docstring)
GROWTH_LO_FACTOR = 10.0
GROWTH_HI = 0.1  # rad


#: packages whose versions go into run.json and the cache keys, besides each engine's own
#: distribution (``Engine.distribution``, added by ``version_packages``)
VERSION_PACKAGES = ("numpy", "scipy", "sympy", "joblib", "becks-column-crossval")


def version_packages() -> tuple[str, ...]:
    """VERSION_PACKAGES plus the distribution of every registered engine that imports."""
    from models.engines import engine_classes
    dists = [c.distribution for c in engine_classes().values() if c.distribution]
    return tuple(dict.fromkeys([*VERSION_PACKAGES[:-1], *dists, VERSION_PACKAGES[-1]]))

CASES_CSV_COLUMNS = ("case", "status", "description", "m", "L", "k", "g", "F", "f", "gamma",
                     "load_ratio", "q1_0", "q2_0", "q1dot_0", "q2dot_0", "t_end", "dt_out",
                     "growth_rate_measured", "growth_rate_linear", "t_fail",
                     "flutter_load", "wall_time", "cached")
METRICS_CSV_COLUMNS = ("case", "a", "b", "metric", "value", "unit")


# -- provenance -------------------------------------------------------------------------
def package_versions() -> dict[str, str | None]:
    from importlib.metadata import PackageNotFoundError, version
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in version_packages():
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _project_root() -> Path:
    return Path(__file__).resolve().parents[1]


def git_commit() -> str | None:
    """``git rev-parse HEAD`` of the project, or None (no git, not a repository, timeout)."""
    try:
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=_project_root(),
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() or None if res.returncode == 0 else None


def code_fingerprint(extra: tuple[str, ...] = ()) -> str:
    """sha256 over the source that computes a case: models/, reference/ and crossval's
    simulators, metrics, suite and runner modules (plus ``extra`` crossval modules)."""
    root = _project_root()
    files = sorted(p for d in ("models", "reference") for p in (root / d).rglob("*.py"))
    files += [root / "crossval" / f"{m}.py"
              for m in ("simulators", "metrics", "suite", "runner") + tuple(extra)]
    h = hashlib.sha256()
    for p in files:
        if p.exists():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def _sha256_json(obj) -> str:
    return hashlib.sha256(json.dumps(jsonable(obj), sort_keys=True).encode()).hexdigest()


def case_key(case: CaseSpec, versions: dict, fingerprint: str) -> str:
    return _sha256_json({"case": case.content(), "versions": versions, "code": fingerprint})


def study_key(spec: StudySpec, versions: dict, fingerprint: str) -> str:
    return _sha256_json({"study": spec.kind, "params": spec.params.as_dict(),
                         "config": spec.config, "versions": versions, "code": fingerprint})


# -- one case ----------------------------------------------------------------------------
def initial_amplitude(q0, qdot0, omega: float) -> float:
    """Amplitude (rad) of the linear oscillation started from (q0, qdot0) at frequency omega:
    max_j sqrt(q_j0^2 + (qdot_j0 / omega)^2)."""
    return float(max(math.hypot(q, w / omega) for q, w in zip(q0, qdot0)))


def measure_growth(t, q, a0: float, window: tuple[float, float] | None) -> dict:
    """Growth rate (1/s) of an oscillation that grows: ``metrics.growth_rate`` of q1 and q2 over
    the linear-growth window (module docstring), averaged.

    The window is the time interval in which the running maximum of max(|q1|, |q2|) lies in
    [lo, hi]; default lo = GROWTH_LO_FACTOR x a0 (``initial_amplitude``), hi = GROWTH_HI."""
    from crossval.metrics import growth_rate, half_period_peaks
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    env = np.max(np.abs(q), axis=1)
    running = np.maximum.accumulate(env)
    if window is None:
        lo, hi = GROWTH_LO_FACTOR * a0, GROWTH_HI
        rule = (f"lo = {GROWTH_LO_FACTOR:g} x the initial amplitude {a0:.3g} rad, "
                f"hi = {GROWTH_HI:g} rad")
    else:
        lo, hi = window
        rule = "growth_window of the suite"
    sel = (running >= lo) & (running <= hi)
    out = {"window_q": [lo, hi], "window_rule": rule, "window_t": None, "rate_q1": None,
           "rate_q2": None, "measured": None, "n_peaks": 0, "initial_amplitude": a0,
           "envelope_end": float(env[-1])}
    if np.count_nonzero(sel) >= 3:
        ts, qs = t[sel], q[sel]
        rates = [growth_rate(ts, qs[:, j]) for j in (0, 1)]
        finite = [r for r in rates if np.isfinite(r)]
        out.update(window_t=[float(ts[0]), float(ts[-1])], rate_q1=rates[0], rate_q2=rates[1],
                   n_peaks=int(len(half_period_peaks(ts, qs[:, 0])[0])),
                   measured=float(np.mean(finite)) if finite else None)
    # does the motion grow? the measured rate, or (not measurable) the envelope at the end
    # against lo
    out["grows"] = (bool(out["measured"] > 0) if out["measured"] is not None
                    else bool(running[-1] > lo))
    return out


def _sim_info(traj, wall: float) -> dict:
    return {"status": traj.status, "message": traj.message, "t_fail": traj.t_fail,
            "wall_time": wall, "engine_wall_time": traj.wall_time,
            "n_samples": int(len(traj.t)), "settings": jsonable(traj.settings)}


def simulator_settings(case: CaseSpec, name: str):
    """The settings handed to simulator ``name``: the suite's; an adaptive engine without a
    ``dt`` gets the case's output grid (for a fixed-step engine dt would be its step, so a
    fixed-step engine without ``dt`` keeps its own default step)."""
    from dataclasses import replace

    from models.engines import get_engine
    settings = case.settings[name]
    if name in ENGINES and settings.dt is None and get_engine(name).step_kind == "adaptive":
        settings = replace(settings, dt=min(case.dt_out, settings.t_end))
    return settings


def stored_samples(traj, dt_out: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) of ``traj`` on the case's output grid 0, dt_out, ... within its span, plus its
    last sample: the compact form kept in ``trajectories/<case>.npz``. Grid points that are
    samples of the run are copied exactly (the cubic Hermite interpolant of
    ``metrics.resample`` passes through its nodes); others are interpolated, O(h^4)."""
    from crossval.metrics import resample
    if len(traj.t) < 2:
        return traj.t, traj.y
    n = int(math.floor((traj.t[-1] - traj.t[0]) / dt_out + 1e-9))
    grid = traj.t[0] + dt_out * np.arange(n + 1)
    if traj.t[-1] - grid[-1] > 1e-9 * dt_out:
        grid = np.append(grid, traj.t[-1])
    r = resample(traj, grid)
    # exact copies where the grid meets the run's own samples
    idx = np.clip(np.searchsorted(traj.t, r.t - 1e-9 * dt_out), 0, len(traj.t) - 1)
    hit = np.abs(traj.t[idx] - r.t) <= 1e-9 * dt_out
    y = np.hstack([r.q, r.qdot])
    y[hit] = traj.y[idx[hit]]
    return r.t, y


def run_case(case: CaseSpec) -> dict:
    """Run every simulator of ``case`` and compare them; returns {"record": ..., "arrays": ...}.

    Runs inside a worker. A simulator that raises is recorded as "error" (message kept) and
    the others go on; a pair whose comparison raises is recorded in ``record["errors"]``.
    """
    from crossval.metrics import METRIC_UNITS, common_grid, compare
    from crossval.simulators import simulate
    from reference.damped_stability import FLUTTER, classify, modal_summary  # = undamped at c = 0

    start = time.perf_counter()
    sims: dict[str, dict] = {}
    trajs = {}
    for name in case.simulators:
        t0 = time.perf_counter()
        try:
            traj = simulate(name, case.params, case.state0, simulator_settings(case, name))
        except Exception as exc:  # an engine that raises: error for this simulator only
            sims[name] = {"status": SIM_ERROR, "message": f"{type(exc).__name__}: {exc}",
                          "traceback": traceback.format_exc(limit=4), "t_fail": None,
                          "wall_time": time.perf_counter() - t0, "n_samples": 0,
                          "settings": jsonable(case.settings[name].as_dict())}
            continue
        sims[name] = _sim_info(traj, time.perf_counter() - t0)
        trajs[name] = traj

    rows, errors = [], []
    for a, b in metric_pairs(case.simulators):
        if a not in trajs or b not in trajs or len(trajs[a].t) < 2 or len(trajs[b].t) < 2:
            continue
        try:
            grid = common_grid([trajs[a], trajs[b]], case.dt_out)
            values = compare(trajs[a], trajs[b], grid)
        except Exception as exc:
            errors.append({"a": a, "b": b, "message": f"{type(exc).__name__}: {exc}"})
            continue
        for metric, value in values.items():
            rows.append({"case": case.name, "a": a, "b": b, "metric": metric,
                         "value": jsonable(value), "unit": METRIC_UNITS.get(metric, "")})

    classification = classify(case.params)
    growth = None
    linear_rate = None
    if classification == FLUTTER:
        ms = modal_summary(case.params)
        i = int(np.argmax(ms.growth_rates))
        linear_rate = float(ms.growth_rates[i])
        ref = trajs.get("exact")
        if ref is not None and len(ref.t) >= 3:
            a0 = initial_amplitude(case.state0.q, case.state0.qdot, ms.frequencies[i])
            growth = measure_growth(ref.t, ref.q, a0, case.growth_window)

    statuses = [s["status"] for s in sims.values()]
    t_fails = [s["t_fail"] for s in sims.values() if s["status"] == DIVERGED and s["t_fail"] is not None]
    if SIM_ERROR in statuses or any(st in FAILURES for st in statuses) or errors:
        status = CASE_ERROR
    elif classification == FLUTTER and growth is not None and growth["grows"]:
        status = CASE_FLUTTER
    elif DIVERGED in statuses:
        status = CASE_DIVERGED
    else:
        status = CASE_OK

    arrays = {}
    for name in case.simulators:
        tr = trajs.get(name)
        t_s, y_s = stored_samples(tr, case.dt_out) if tr is not None else (np.zeros(0), np.zeros((0, 4)))
        arrays[f"{name}__t"] = t_s
        arrays[f"{name}__y"] = y_s
        arrays[f"{name}__status"] = np.array(sims[name]["status"])
        arrays[f"{name}__message"] = np.array(sims[name]["message"])
        tf = sims[name]["t_fail"]
        arrays[f"{name}__t_fail"] = np.array(np.nan if tf is None else float(tf))

    p = case.params
    record = {
        "case": case.name, "description": case.description, "status": status,
        "classification": classification,
        "resolved": case.content(),
        "f": p.f, "gamma": p.gamma, "flutter_load": case.flutter_load,
        "load_ratio": case.load_ratio,
        "simulators": sims, "metrics": rows, "errors": errors,
        "growth": growth, "growth_rate_linear": linear_rate,
        "growth_rate_measured": growth["measured"] if growth else None,
        "t_fail": min(t_fails) if t_fails else None,
        "wall_time": time.perf_counter() - start,
    }
    return {"record": jsonable(record), "arrays": arrays}


def run_study(spec: StudySpec) -> dict:
    """Run a ``[truncation]`` / ``[workprecision]`` study; its result dict (JSON-able)."""
    import importlib
    module, fn_name, _ = STUDIES[spec.kind]
    mod = importlib.import_module(module)
    cfg_cls = study_config_class(spec.kind)
    config = cfg_cls(**spec.config) if cfg_cls is not None else dict(spec.config)
    return jsonable(getattr(mod, fn_name)(spec.params, config))


def _execute(task):
    """One pool task: ("case", CaseSpec) or ("study", StudySpec) -> (kind, name, payload)."""
    kind, spec = task
    if kind == "case":
        try:
            return kind, spec.name, run_case(spec)
        except Exception as exc:  # a bug outside the simulators: this case only
            return kind, spec.name, {"exception": f"{type(exc).__name__}: {exc}",
                                     "traceback": traceback.format_exc(limit=6)}
    start = time.perf_counter()
    try:
        result = run_study(spec)
        return kind, spec.kind, {"result": result, "status": "ok", "message": "",
                                 "wall_time": time.perf_counter() - start}
    except Exception as exc:
        return kind, spec.kind, {"result": None, "status": "error",
                                 "message": f"{type(exc).__name__}: {exc}",
                                 "traceback": traceback.format_exc(limit=6),
                                 "wall_time": time.perf_counter() - start}


# -- storage -------------------------------------------------------------------------------
def _read_record(path: Path, key: str) -> dict | None:
    """The ``record`` of a cache file whose ``key`` equals ``key``; None if missing or stale."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if data.get("key") != key:
        return None
    return data.get("record") or {}


def _write_json(path: Path, obj) -> None:
    text = json.dumps(jsonable(obj), indent=1, sort_keys=False)
    atomic_write(path, lambda fh: fh.write(text + "\n"))


def _write_npz(path: Path, arrays: dict) -> None:
    atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays), mode="wb")


def _write_csv(path: Path, columns, rows) -> None:
    def writer(fh):
        w = csv.DictWriter(fh, fieldnames=list(columns), lineterminator="\n",
                           extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: _csv_value(r.get(k)) for k in columns})
    atomic_write(path, writer)


def _csv_value(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return v


def _write_parquet_if_possible(path: Path, columns, rows) -> bool:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    table = pa.table({c: [r.get(c) for r in rows] for c in columns})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    atomic_write(path, lambda fh: fh.write(buf.getvalue()), mode="wb")
    return True


@dataclass
class ResultsDir:
    root: Path

    @property
    def trajectories(self) -> Path:
        return self.root / "trajectories"

    def case_npz(self, name: str) -> Path:
        return self.trajectories / f"{name}.npz"

    def case_record(self, name: str) -> Path:
        return self.root / "cache" / "cases" / f"{name}.json"

    def study_record(self, kind: str) -> Path:
        return self.root / "cache" / "studies" / f"{kind}.json"

    def study_result(self, kind: str) -> Path:
        return self.root / f"{kind}.json"

    def load_case(self, name: str, key: str) -> dict | None:
        """The cached record of case ``name`` if its key matches and its trajectories exist."""
        rec = _read_record(self.case_record(name), key)
        if rec is None or rec.get("status") == CASE_ERROR or not self.case_npz(name).is_file():
            return None
        return rec

    def store_case(self, name: str, key: str, payload: dict) -> None:
        _write_npz(self.case_npz(name), payload["arrays"])
        _write_json(self.case_record(name), {"key": key, "record": payload["record"]})

    def load_study(self, kind: str, key: str) -> dict | None:
        """The cached record of study ``kind`` if its key matches, it finished and its file exists."""
        rec = _read_record(self.study_record(kind), key)
        if rec is None or rec.get("status") != "ok" or not self.study_result(kind).is_file():
            return None
        return rec

    def store_study(self, kind: str, key: str, payload: dict) -> None:
        if payload["result"] is not None:
            _write_json(self.study_result(kind), payload["result"])
        rec = {k: v for k, v in payload.items() if k != "result"}
        _write_json(self.study_record(kind), {"key": key, "record": rec})

    def remove_stale(self, case_names, study_kinds) -> None:
        """Drop our own per-case/per-study files of cases and studies no longer in the suite."""
        keep = set(case_names)
        for d, suffix in ((self.trajectories, ".npz"), (self.root / "cache" / "cases", ".json")):
            if d.is_dir():
                for p in d.glob(f"*{suffix}"):
                    if p.name[: -len(suffix)] not in keep:
                        p.unlink()
        for kind in STUDIES:
            if kind not in study_kinds and self.study_record(kind).exists():
                self.study_record(kind).unlink()
                if self.study_result(kind).exists():
                    self.study_result(kind).unlink()


# -- checks ----------------------------------------------------------------------------------
def evaluate_checks(suite: Suite, records: dict[str, dict]) -> list[dict]:
    """Every check on every case it targets whose simulators include its pair.

    A check fails when the value is outside its limit, when the metric is undefined, or when
    either simulator did not finish cleanly (raised, gave up or diverged: the value would
    cover only part of the run)."""
    out = []
    for check in suite.checks:
        for case in suite.cases:
            if not check.applies_to(case.name) or (check.a, check.b) not in metric_pairs(case.simulators):
                continue
            rec = records.get(case.name)
            out.append(_evaluate(check, case.name, rec))
    return out


def _evaluate(check: Check, case: str, rec: dict | None) -> dict:
    res = {"check": check.index + 1, "case": case, "metric": check.metric,
           "pair": check.pair, "a": check.a, "b": check.b, "value": None,
           "limit": check.limit_text(), "max": check.max, "min": check.min,
           "passed": False, "reason": ""}
    if rec is None:
        res["reason"] = "case did not run"
        return res
    value = next((r["value"] for r in rec["metrics"] if r["a"] == check.a and r["b"] == check.b
                  and r["metric"] == check.metric), None)
    res["value"] = value
    bad = [f"{s} {rec['simulators'][s]['status']}"
           + (f" at t = {rec['simulators'][s]['t_fail']:.4g} s"
              if rec["simulators"][s].get("t_fail") is not None else "")
           + (f" ({rec['simulators'][s]['message']})" if rec["simulators"][s]["status"] == SIM_ERROR
              else "")
           for s in (check.a, check.b) if rec["simulators"].get(s, {}).get("status") != OK]
    if bad:
        res["reason"] = "; ".join(bad)
    elif value is None:
        res["reason"] = "metric undefined for this pair"
    else:
        res["passed"] = check.passes(value)
        if not res["passed"]:
            res["reason"] = f"value outside the limit {check.limit_text()}"
    return res


# -- the run --------------------------------------------------------------------------------
@dataclass
class RunOutcome:
    suite: Suite
    out_dir: Path
    records: dict[str, dict]
    studies: dict[str, dict]
    checks: list[dict]
    cached: set[str] = field(default_factory=set)
    wall_time: float = 0.0

    @property
    def failed_checks(self) -> list[dict]:
        return [c for c in self.checks if not c["passed"]]

    @property
    def failed_studies(self) -> list[str]:
        return [k for k, s in self.studies.items() if s.get("status") != "ok"]

    @property
    def failed_cases(self) -> list[str]:
        """Cases in status "error" that the suite does not expect to be (``expect_error``)."""
        return [c.name for c in self.suite.cases
                if self.records.get(c.name, {}).get("status") == CASE_ERROR
                and not c.expect_error]

    @property
    def passed(self) -> bool:
        return not self.failed_checks and not self.failed_studies and not self.failed_cases


class _Progress:
    """tqdm bar on a terminal, else one plain line per finished task (stderr)."""

    def __init__(self, total: int, label: str, tty: bool | None = None):
        self.total, self.n = total, 0
        self.tty = sys.stderr.isatty() if tty is None else tty
        self.bar = None
        if self.tty and total:
            from tqdm import tqdm
            self.bar = tqdm(total=total, desc=label, unit="task", file=sys.stderr)

    def done(self, name: str, status: str, wall: float | None, note: str = "") -> None:
        self.n += 1
        text = f"{name} {status}" + (f" {wall:.1f} s" if wall is not None else "") + note
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=False)
            self.bar.update(1)
        else:
            print(f"crossval: [{self.n:>{len(str(self.total))}}/{self.total}] {text}",
                  file=sys.stderr, flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _case_failure_record(case: CaseSpec, payload: dict) -> dict:
    """A whole-case error (an exception outside the simulators): record it, run no metrics."""
    sims = {s: {"status": SIM_ERROR, "message": payload["exception"], "t_fail": None,
                "wall_time": 0.0, "n_samples": 0, "settings": {}} for s in case.simulators}
    rec = {"case": case.name, "description": case.description, "status": CASE_ERROR,
           "classification": None, "resolved": case.content(), "f": case.params.f,
           "gamma": case.params.gamma, "flutter_load": case.flutter_load,
           "load_ratio": case.load_ratio, "simulators": sims, "metrics": [],
           "errors": [{"a": None, "b": None, "message": payload["exception"],
                       "traceback": payload["traceback"]}],
           "growth": None, "growth_rate_linear": None, "growth_rate_measured": None,
           "t_fail": None, "wall_time": 0.0}
    arrays = {}
    for s in case.simulators:
        arrays.update({f"{s}__t": np.zeros(0), f"{s}__y": np.zeros((0, 4)),
                       f"{s}__status": np.array(SIM_ERROR),
                       f"{s}__message": np.array(payload["exception"]),
                       f"{s}__t_fail": np.array(np.nan)})
    return {"record": jsonable(rec), "arrays": arrays}


def default_jobs() -> int:
    return os.cpu_count() or 1


def run_suite(suite: Suite, out_dir: str | Path | None = None, jobs: int | None = None,
              force: bool = False, progress: bool | None = None) -> RunOutcome:
    """Run (or reuse from the cache) every case and study of ``suite``; write the results.

    out_dir: default ``reports/<suite name>`` (relative to the current directory);
    jobs: worker processes (default: the number of cores); force: ignore the cache;
    progress: tqdm bar (True), plain lines (False), or by whether stderr is a terminal (None).
    """
    started = datetime.now(timezone.utc)
    t_start = time.perf_counter()
    out = ResultsDir(Path(out_dir) if out_dir is not None else Path("reports") / suite.name)
    jobs = jobs or default_jobs()
    versions = package_versions()
    fp_cases = code_fingerprint()
    keys = {c.name: case_key(c, versions, fp_cases) for c in suite.cases}
    studies = {k: s for k, s in (("truncation", suite.truncation),
                                 ("workprecision", suite.workprecision)) if s is not None}
    skeys = {k: study_key(s, versions, code_fingerprint((k,))) for k, s in studies.items()}

    records: dict[str, dict] = {}
    study_recs: dict[str, dict] = {}
    cached: set[str] = set()
    if not force:
        for c in suite.cases:
            rec = out.load_case(c.name, keys[c.name])
            if rec is not None:
                records[c.name] = rec
                cached.add(c.name)
        for k in studies:
            rec = out.load_study(k, skeys[k])
            if rec is not None:
                study_recs[k] = {**rec, "cached": True}
                cached.add(f"[{k}]")

    # the studies first: they are the longest tasks
    tasks = [("study", s) for k, s in studies.items() if k not in study_recs]
    tasks += [("case", c) for c in suite.cases if c.name not in records]
    bar = _Progress(len(tasks), suite.name, progress)
    if cached:
        print(f"crossval: {suite.name}: reusing {len(cached)} cached task(s) from {out.root}; "
              f"running {len(tasks)}", file=sys.stderr, flush=True)
    try:
        if jobs == 1 or len(tasks) <= 1:
            results = (_execute(t) for t in tasks)
        else:
            from joblib import Parallel, delayed, parallel_config

            from crossval.lifecycle import watch_parent
            # each worker starts a watchdog first thing: it ends when this process is gone
            with parallel_config(backend="loky", initializer=watch_parent,
                                 initargs=(os.getpid(),)):
                results = Parallel(n_jobs=min(jobs, len(tasks)),
                                   return_as="generator_unordered")(
                    delayed(_execute)(t) for t in tasks)
        for kind, name, payload in results:
            if kind == "case":
                case = suite.case(name)
                if "exception" in payload:
                    payload = _case_failure_record(case, payload)
                out.store_case(name, keys[name], payload)
                records[name] = payload["record"]
                rec = payload["record"]
                bar.done(name, rec["status"], rec["wall_time"])
            else:
                out.store_study(name, skeys[name], payload)
                study_recs[name] = {k: v for k, v in payload.items() if k != "result"}
                bar.done(f"[{name}]", payload["status"], payload["wall_time"],
                         f": {payload['message']}" if payload["message"] else "")
    except KeyboardInterrupt:
        bar.close()
        print(f"crossval: {len(records)} finished case(s) are kept in {out.root}; "
              "run the same command again to resume", file=sys.stderr, flush=True)
        raise
    finally:
        bar.close()

    checks = evaluate_checks(suite, records)
    outcome = RunOutcome(suite=suite, out_dir=out.root, records=records, studies=study_recs,
                         checks=checks, cached=cached, wall_time=time.perf_counter() - t_start)
    out.remove_stale([c.name for c in suite.cases], list(studies))
    _write_summary_files(outcome, keys, versions, started, jobs)
    return outcome


def _write_summary_files(outcome: RunOutcome, keys, versions, started, jobs) -> None:
    suite, root = outcome.suite, outcome.out_dir
    case_rows, metric_rows = [], []
    for c in suite.cases:
        rec = outcome.records[c.name]
        p, s = c.params, c.state0
        case_rows.append({
            "case": c.name, "status": rec["status"], "description": c.description,
            "m": p.m, "L": p.L, "k": p.k, "g": p.g, "F": p.F, "f": p.f, "gamma": p.gamma,
            "load_ratio": c.load_ratio, "q1_0": s.q[0], "q2_0": s.q[1],
            "q1dot_0": s.qdot[0], "q2dot_0": s.qdot[1], "t_end": c.t_end, "dt_out": c.dt_out,
            "growth_rate_measured": rec.get("growth_rate_measured"),
            "growth_rate_linear": rec.get("growth_rate_linear"), "t_fail": rec.get("t_fail"),
            "flutter_load": c.flutter_load, "wall_time": rec.get("wall_time"),
            "cached": c.name in outcome.cached,
        })
        metric_rows += rec["metrics"]
    _write_csv(root / "cases.csv", CASES_CSV_COLUMNS, case_rows)
    _write_csv(root / "metrics.csv", METRICS_CSV_COLUMNS, metric_rows)
    _write_parquet_if_possible(root / "metrics.parquet", METRICS_CSV_COLUMNS, metric_rows)
    run = {
        "suite": {"name": suite.name, "description": suite.description,
                  "path": str(suite.path.resolve()), "sha256": suite.sha256},
        "versions": versions,
        "git_commit": git_commit(),
        "code_fingerprint": code_fingerprint(),
        "start_time": started.isoformat(timespec="seconds"),
        "end_time": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "wall_time": outcome.wall_time,
        "jobs": jobs,
        "cases": [{
            "case": c.name, "status": outcome.records[c.name]["status"],
            "cached": c.name in outcome.cached, "key": keys[c.name],
            "classification": outcome.records[c.name].get("classification"),
            "resolved": outcome.records[c.name]["resolved"],
            "flutter_load": c.flutter_load, "load_ratio": c.load_ratio,
            "f": c.params.f, "gamma": c.params.gamma,
            "wall_time": outcome.records[c.name]["wall_time"],
            "simulators": outcome.records[c.name]["simulators"],
            "growth": outcome.records[c.name].get("growth"),
            "growth_rate_linear": outcome.records[c.name].get("growth_rate_linear"),
            "t_fail": outcome.records[c.name].get("t_fail"),
            "errors": outcome.records[c.name].get("errors", []),
        } for c in suite.cases],
        "studies": {k: {**v, "file": f"{k}.json" if v.get("status") == "ok" else None}
                    for k, v in outcome.studies.items()},
        "checks": outcome.checks,
        "n_checks": len(outcome.checks),
        "n_failed": len(outcome.failed_checks),
        "failed_cases": outcome.failed_cases,
        "passed": outcome.passed,
    }
    _write_json(root / "run.json", run)


# -- the summary table -----------------------------------------------------------------------
def _cell(rec: dict, a: str, b: str = "exact", width: int = 12) -> str:
    sim = rec["simulators"].get(a)
    if sim is None:
        return f"{'-':>{width}}"
    if sim["status"] == SIM_ERROR:
        return f"{'ERROR':>{width}}"
    v = next((r["value"] for r in rec["metrics"] if r["a"] == a and r["b"] == b
              and r["metric"] == "max_err"), None)
    text = "n/a" if v is None else f"{v:.2e}"
    if sim["status"] == DIVERGED:
        text += "d"
    elif sim["status"] == FAILED:
        text += "f"
    elif sim["status"] == BUDGET:
        text += "b"
    return f"{text:>{width}}"


def format_summary(outcome: RunOutcome) -> str:
    """The table printed at the end of ``crossval run``, then flutter, divergence, error and
    check-failure lines."""
    suite = outcome.suite
    from reference.models import MODELS
    sims = [s for s in ENGINES if any(s in c.simulators for c in suite.cases)]
    models = [s for s in MODELS if s != "exact" and any(s in c.simulators for c in suite.cases)]
    name_w = max(12, max(len(c.name) for c in suite.cases))
    lines = [f"suite {suite.name}: {len(suite.cases)} cases "
             f"({len(suite.cases) - len([c for c in suite.cases if c.name in outcome.cached])} run, "
             f"{len([c for c in suite.cases if c.name in outcome.cached])} cached) -> {outcome.out_dir}",
             "max_err vs exact (rad): engines = their own error bars | models = truncation errors"
             "  (d: diverged, f: failed, b: budget)"]
    head = f"{'case':<{name_w}} {'status':<8}" + "".join(f"{s:>12}" for s in sims) + " |" + \
        "".join(f"{m:>12}" for m in models) + "   checks"
    lines += [head, "-" * len(head)]
    by_case = {}
    for ch in outcome.checks:
        by_case.setdefault(ch["case"], []).append(ch["passed"])
    for c in suite.cases:
        rec = outcome.records[c.name]
        res = by_case.get(c.name, [])
        ctext = f"{sum(res)}/{len(res)}" + ("" if all(res) else " FAIL") if res else "-"
        lines.append(f"{c.name:<{name_w}} {rec['status']:<8}"
                     + "".join(_cell(rec, s) for s in sims) + " |"
                     + "".join(_cell(rec, m) for m in models) + f"   {ctext}")
    flutter = [(c, outcome.records[c.name]) for c in suite.cases
               if outcome.records[c.name].get("growth_rate_linear") is not None]
    if flutter:
        lines.append("")
        lines.append("supercritical cases: growth rate of the exact motion (metrics.growth_rate over "
                     "the linear-growth window) vs Re(s) of the linear eigenvalue")
        for c, rec in flutter:
            g, lin = rec.get("growth") or {}, rec["growth_rate_linear"]
            meas = g.get("measured")
            if meas is None:
                lines.append(f"  {c.name}: linear {lin:.4f} 1/s; growth not measurable in the window "
                             f"{g.get('window_q')} rad")
                continue
            wt, wq = g["window_t"], g["window_q"]
            lines.append(f"  {c.name}: measured {meas:.4f} 1/s vs linear {lin:.4f} 1/s "
                         f"({100 * (meas - lin) / lin:+.2f} %), t in [{wt[0]:.2f}, {wt[1]:.2f}] s, "
                         f"|q| in [{wq[0]:.3g}, {wq[1]:.3g}] rad, {g['n_peaks']} peaks")
    events = []
    for c in suite.cases:
        rec = outcome.records[c.name]
        for s, info in rec["simulators"].items():
            if info["status"] == DIVERGED:
                events.append(f"  {c.name}: {s} diverged at t = {info['t_fail']:.4g} s: {info['message']}")
            elif info["status"] in (SIM_ERROR,) + FAILURES:
                events.append(f"  {c.name}: {s} {info['status']}: {info['message']}")
        for e in rec.get("errors", []):
            events.append(f"  {c.name}: comparison {e.get('a')} vs {e.get('b')} raised: {e['message']}")
    if events:
        lines += ["", "stopped runs and errors:"] + events
    if outcome.studies:
        lines.append("")
        for k, s in outcome.studies.items():
            state = "cached" if s.get("cached") else f"{s.get('wall_time', 0):.1f} s"
            msg = f": {s['message']}" if s.get("message") else ""
            lines.append(f"study [{k}]: {s['status']} ({state}){msg}"
                         + (f" -> {outcome.out_dir / (k + '.json')}" if s["status"] == "ok" else ""))
    lines.append("")
    for ch in outcome.failed_checks:
        v = "n/a" if ch["value"] is None else f"{ch['value']:.4g}"
        lines.append(f"FAIL check #{ch['check']}: case {ch['case']}: {ch['metric']} {ch['pair']} = {v}, "
                     f"limit {ch['limit']}" + (f" ({ch['reason']})" if ch["reason"] else ""))
    for k in outcome.failed_studies:
        lines.append(f"FAIL study [{k}]: {outcome.studies[k].get('message')}")
    for name in outcome.failed_cases:
        lines.append(f"FAIL case {name}: status error (a simulator raised, gave up or ran out "
                     "of its budget, see above); expect_error = true in the case if intended")
    n_fail = len(outcome.failed_checks)
    lines.append(f"{len(outcome.checks)} checks, {n_fail} failed; "
                 f"{'PASSED' if outcome.passed else 'FAILED'}; wall time {outcome.wall_time:.1f} s")
    return "\n".join(lines)
