"""Running a cross-validation suite: tasks, stored results, checks, outcome.

``run_suite(suite, out_dir, jobs, force)`` runs every case of a validated ``Suite``
(``crossval.suite``) and its study tables (``crossval.studies.registry``) as tasks of one
executor (``crossval.executor``: joblib's loky processes by default, each case running all
its simulators inside one worker; any function ``executor(tasks, jobs)`` plugs in). The
modules it drives, one job each:

    crossval.cases       one case: simulators, metrics, status, growth rate
    crossval.executor    running tasks (the seam for another backend)
    crossval.cache       cache keys and reuse of stored tasks
    crossval.provenance  versions, git commit, source fingerprint
    crossval.results     the results folder (layout, atomic writes, readers)
    crossval.summary     cases.csv rows, run.json, the printed table

Each finished case is stored as soon as the parent receives it (its trajectories, then its
cache record, both atomic), so an interrupted run keeps every finished case and the next run
resumes. A study that measures the suite's cases (``StudyType.needs_cases``) runs after them,
in this process, reading what was stored. A case is reused when its cache key matches
(``crossval.cache``), unless ``force``; a case with an "error" status is always rerun. The summary files are rewritten at the end
from all cases. Checks: ``evaluate_checks`` below.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from crossval.progress import Progress
from crossval.cache import reuse_cached, suite_keys
from crossval.cases import CASE_ERROR, SIM_ERROR, case_failure_record
from crossval.executor import (DEFAULT_EXECUTOR, EXECUTORS, Executor, executor_provenance,
                               joblib_executor, serial_executor)
from crossval.integrity import check_claim, claim, clean_leftovers, folder_lock
from crossval.provenance import package_versions, portable_path
from crossval.results import CaseResults, ResultsDir
from crossval.suite import STUDIES, Check, Suite, metric_pairs
from crossval.summary import case_rows, format_summary, metric_rows, run_document
from models.trajectory import OK

__all__ = ["run_suite", "RunOutcome", "evaluate_checks", "format_summary", "default_jobs"]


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


def default_jobs() -> int:
    return os.cpu_count() or 1


def _suite_studies(suite: Suite) -> dict:
    """kind -> StudySpec of every study table of the suite (``crossval.studies.registry``)."""
    return dict(suite.studies)


def _collect(results, suite: Suite, out: ResultsDir, keys: dict, skeys: dict, records: dict,
             study_recs: dict, bar: Progress) -> None:
    """Store every result as it arrives (case: trajectories then cache record)."""
    for kind, name, payload in results:
        if kind == "case":
            if "exception" in payload:
                payload = case_failure_record(suite.case(name), payload)
            out.store_case(name, keys[name], payload)
            rec = records[name] = payload["record"]
            bar.done(name, rec["status"], rec["wall_time"])
        else:
            out.store_study(name, skeys[name], payload)
            study_recs[name] = {k: v for k, v in payload.items() if k not in ("result", "files")}
            if payload.get("files"):
                study_recs[name]["files_sha256"] = out.study_files_sha256(name)
            bar.done(f"[{name}]", payload["status"], payload["wall_time"],
                     f": {payload['message']}" if payload["message"] else "")


def run_suite(suite: Suite, out_dir: str | Path | None = None, jobs: int | None = None,
              force: bool = False, progress: bool | None = None,
              executor: Executor | str | None = None, replace: bool = False) -> RunOutcome:
    """Run (or reuse from the cache) every case and study of ``suite``; write the results.

    out_dir: default ``reports/<suite name>`` (relative to the current directory);
    jobs: worker processes (default: the number of cores); force: ignore the cache;
    progress: tqdm bar (True), plain lines (False), or by whether stderr is a terminal (None);
    executor: a function ``(tasks, jobs) -> results`` or a name of ``EXECUTORS``
    (default joblib); replace: run into a folder owned by another suite, removing that
    suite's results first.

    The folder belongs to one suite and is written by one run at a time
    (``crossval.integrity``): a folder of another suite, one in use, or a non-empty folder
    crossval did not write raises ``FolderError`` before anything is written; leftovers of
    interrupted writes are removed under the lock.
    """
    root = Path(out_dir) if out_dir is not None else Path("reports") / suite.name
    check_claim(root, suite.name, replace)   # refused before anything is written
    with folder_lock(root, f"crossval run {suite.name}"):
        left = clean_leftovers(root)
        if left:
            print(f"crossval: {suite.name}: removed {len(left)} temporary file(s) left by an "
                  f"interrupted run in {root}", file=sys.stderr, flush=True)
        action = claim(root, suite.name, {"suite_path": portable_path(suite.path),
                                          "suite_sha256": suite.sha256}, replace)
        if action.startswith("replaced"):
            print(f"crossval: {suite.name}: --replace: {root} held suite "
                  f"'{action.split(' ', 1)[1]}'; its results were removed",
                  file=sys.stderr, flush=True)
        return _run_suite(suite, root, jobs, force, progress, executor)


def _run_suite(suite: Suite, root: Path, jobs, force, progress, executor) -> RunOutcome:
    started = datetime.now(timezone.utc)
    t_start = time.perf_counter()
    out = ResultsDir(root)
    jobs = jobs or default_jobs()
    run_tasks = EXECUTORS[executor or DEFAULT_EXECUTOR] if not callable(executor) else executor
    versions = package_versions()
    studies = _suite_studies(suite)
    keys, skeys = suite_keys(suite, studies, versions)
    records, study_recs, cached = ({}, {}, set()) if force else reuse_cached(out, suite, keys, skeys)

    # the studies first: they are the longest tasks; a study that measures the suite's cases
    # (StudyType.needs_cases) runs after every case is stored, given them (CaseResults)
    tasks = [("study", s, {"workdir": str(out.study_workdir(k))}) for k, s in studies.items()
             if k not in study_recs and not STUDIES[k].needs_cases]
    tasks += [("case", c) for c in suite.cases if c.name not in records]
    if len(tasks) == 1 and tasks[0][0] == "study" and run_tasks in (joblib_executor,
                                                                     serial_executor):
        # a study alone (the suite's only task left) runs in this process with the machine
        # to itself: a study that spreads its own runs (a ``jobs`` keyword) gets the cores;
        # in a pool every worker already has one core, and its study runs serially
        tasks[0][2]["jobs"] = min(jobs, os.cpu_count() or 1)
    after = [("study", s, {"workdir": str(out.study_workdir(k)),
                           "cases": CaseResults(out.root, {c.name: c for c in suite.cases})})
             for k, s in studies.items() if k not in study_recs and STUDIES[k].needs_cases]
    bar = Progress(len(tasks) + len(after), suite.name, progress)
    bar.begin([f"[{s.kind}]" if k == "study" else s.name for k, s, *_ in tasks + after], jobs)
    if cached:
        print(f"crossval: {suite.name}: reusing {len(cached)} cached task(s) from {out.root}; "
              f"running {len(tasks) + len(after)}", file=sys.stderr, flush=True)
    try:
        _collect(run_tasks(tasks, jobs), suite, out, keys, skeys, records, study_recs, bar)
        if after:  # in this process: they read the results folder (any executor's workers
            # may not see it), and measure stored arrays (seconds)
            _collect(serial_executor(after), suite, out, keys, skeys, records, study_recs, bar)
    except KeyboardInterrupt:
        bar.close()
        print(f"crossval: {len(records)} finished case(s) are kept in {out.root}; "
              "run the same command again to resume", file=sys.stderr, flush=True)
        raise
    finally:
        bar.close()

    outcome = RunOutcome(suite=suite, out_dir=out.root, records=records, studies=study_recs,
                         checks=evaluate_checks(suite, records), cached=cached,
                         wall_time=time.perf_counter() - t_start)
    out.remove_stale([c.name for c in suite.cases], list(studies), STUDIES)
    out.write_summary(case_rows(outcome), metric_rows(outcome),
                      run_document(outcome, keys, versions, started, jobs,
                                   executor_provenance(run_tasks, jobs, len(tasks))))
    return outcome
