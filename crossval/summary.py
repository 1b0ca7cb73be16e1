"""What a finished run writes and prints: cases.csv rows, the run.json document, the table.

``case_rows`` and ``run_document`` build the summary files (written by
``crossval.results.ResultsDir.write_summary``); ``format_summary`` is the text
``crossval run`` prints at the end: the max_err table (engines = their own error bars,
models = truncation errors), then flutter, stopped runs, studies and failed checks.
"""

from __future__ import annotations

from datetime import datetime, timezone

from crossval.cases import SIM_ERROR
from crossval.provenance import code_fingerprint, git_commit, portable_path
from models.engines import ENGINES
from models.trajectory import BUDGET, DIVERGED, FAILED, FAILURES
from reference.models import MODELS


# -- the summary files ----------------------------------------------------------------------
def case_rows(outcome) -> list[dict]:
    """One cases.csv row per case of the suite (columns ``results.CASES_CSV_COLUMNS``)."""
    rows = []
    for c in outcome.suite.cases:
        rec = outcome.records[c.name]
        p, s = c.params, c.state0
        rows.append({
            "case": c.name, "status": rec["status"], "description": c.description,
            "m": p.m, "L": p.L, "k": p.k, "g": p.g, "F": p.F, "f": p.f, "gamma": p.gamma,
            "load_ratio": c.load_ratio, "q1_0": s.q[0], "q2_0": s.q[1],
            "q1dot_0": s.qdot[0], "q2dot_0": s.qdot[1], "t_end": c.t_end, "dt_out": c.dt_out,
            "growth_rate_measured": rec.get("growth_rate_measured"),
            "growth_rate_linear": rec.get("growth_rate_linear"), "t_fail": rec.get("t_fail"),
            "flutter_load": c.flutter_load, "wall_time": rec.get("wall_time"),
            "cached": c.name in outcome.cached,
        })
    return rows


def metric_rows(outcome) -> list[dict]:
    return [r for c in outcome.suite.cases for r in outcome.records[c.name]["metrics"]]


def _run_case_entry(outcome, c, key: str) -> dict:
    rec = outcome.records[c.name]
    return {
        "case": c.name, "status": rec["status"], "cached": c.name in outcome.cached, "key": key,
        "classification": rec.get("classification"), "resolved": rec["resolved"],
        "flutter_load": c.flutter_load, "load_ratio": c.load_ratio,
        "f": c.params.f, "gamma": c.params.gamma, "wall_time": rec["wall_time"],
        "simulators": rec["simulators"], "growth": rec.get("growth"),
        "growth_rate_linear": rec.get("growth_rate_linear"), "t_fail": rec.get("t_fail"),
        "errors": rec.get("errors", []),
    }


def run_document(outcome, keys: dict, versions: dict, started: datetime, jobs: int,
                 executor: dict | None = None) -> dict:
    """The content of run.json: suite, provenance (with ``executor``: what ran the tasks),
    per-case records, studies, checks."""
    suite = outcome.suite
    return {
        "suite": {"name": suite.name, "description": suite.description,
                  "path": portable_path(suite.path), "sha256": suite.sha256},
        "versions": versions,
        "git_commit": git_commit(),
        "code_fingerprint": code_fingerprint(),
        "start_time": started.isoformat(timespec="seconds"),
        "end_time": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "wall_time": outcome.wall_time,
        "jobs": jobs,
        "executor": executor,
        "cases": [_run_case_entry(outcome, c, keys[c.name]) for c in suite.cases],
        "studies": {k: {**v, "file": f"{k}.json" if v.get("status") == "ok" else None}
                    for k, v in outcome.studies.items()},
        "checks": outcome.checks,
        "n_checks": len(outcome.checks),
        "n_failed": len(outcome.failed_checks),
        "failed_cases": outcome.failed_cases,
        "passed": outcome.passed,
    }


# -- the printed table ------------------------------------------------------------------------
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


def _table_lines(outcome) -> list[str]:
    suite = outcome.suite
    used = {s for c in suite.cases for s in c.simulators}
    sims = [s for s in ENGINES if s in used]
    models = [m for m in MODELS if m != "exact" and m in used]
    name_w = max(12, max(len(c.name) for c in suite.cases))
    n_cached = len([c for c in suite.cases if c.name in outcome.cached])
    lines = [f"suite {suite.name}: {len(suite.cases)} cases ({len(suite.cases) - n_cached} run, "
             f"{n_cached} cached) -> {outcome.out_dir}",
             "max_err vs exact (rad): engines = their own error bars | models = truncation errors"
             "  (d: diverged, f: failed, b: budget)"]
    head = f"{'case':<{name_w}} {'status':<8}" + "".join(f"{s:>12}" for s in sims) + " |" + \
        "".join(f"{m:>12}" for m in models) + "   checks"
    lines += [head, "-" * len(head)]
    by_case: dict[str, list[bool]] = {}
    for ch in outcome.checks:
        by_case.setdefault(ch["case"], []).append(ch["passed"])
    for c in suite.cases:
        rec = outcome.records[c.name]
        res = by_case.get(c.name, [])
        ctext = f"{sum(res)}/{len(res)}" + ("" if all(res) else " FAIL") if res else "-"
        lines.append(f"{c.name:<{name_w}} {rec['status']:<8}"
                     + "".join(_cell(rec, s) for s in sims) + " |"
                     + "".join(_cell(rec, m) for m in models) + f"   {ctext}")
    return lines


def _flutter_lines(outcome) -> list[str]:
    flutter = [(c, outcome.records[c.name]) for c in outcome.suite.cases
               if outcome.records[c.name].get("growth_rate_linear") is not None]
    if not flutter:
        return []
    lines = ["", "supercritical cases: growth rate of the exact motion (metrics.growth_rate over "
             "the linear-growth window) vs Re(s) of the linear eigenvalue"]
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
    return lines


def _event_lines(outcome) -> list[str]:
    events = []
    for c in outcome.suite.cases:
        rec = outcome.records[c.name]
        for s, info in rec["simulators"].items():
            if info["status"] == DIVERGED:
                events.append(f"  {c.name}: {s} diverged at t = {info['t_fail']:.4g} s: "
                              f"{info['message']}")
            elif info["status"] in (SIM_ERROR,) + FAILURES:
                events.append(f"  {c.name}: {s} {info['status']}: {info['message']}")
        for e in rec.get("errors", []):
            events.append(f"  {c.name}: comparison {e.get('a')} vs {e.get('b')} raised: "
                          f"{e['message']}")
    return ["", "stopped runs and errors:"] + events if events else []


def _study_lines(outcome) -> list[str]:
    if not outcome.studies:
        return []
    lines = [""]
    for k, s in outcome.studies.items():
        state = "cached" if s.get("cached") else f"{s.get('wall_time', 0):.1f} s"
        msg = f": {s['message']}" if s.get("message") else ""
        lines.append(f"study [{k}]: {s['status']} ({state}){msg}"
                     + (f" -> {outcome.out_dir / (k + '.json')}" if s["status"] == "ok" else ""))
    return lines


def format_summary(outcome) -> str:
    """The table printed at the end of ``crossval run``, then flutter, divergence, error and
    check-failure lines."""
    lines = (_table_lines(outcome) + _flutter_lines(outcome) + _event_lines(outcome)
             + _study_lines(outcome) + [""])
    for ch in outcome.failed_checks:
        v = "n/a" if ch["value"] is None else f"{ch['value']:.4g}"
        lines.append(f"FAIL check #{ch['check']}: case {ch['case']}: {ch['metric']} {ch['pair']} "
                     f"= {v}, limit {ch['limit']}" + (f" ({ch['reason']})" if ch["reason"] else ""))
    for k in outcome.failed_studies:
        lines.append(f"FAIL study [{k}]: {outcome.studies[k].get('message')}")
    for name in outcome.failed_cases:
        lines.append(f"FAIL case {name}: status error (a simulator raised, gave up or ran out "
                     "of its budget, see above); expect_error = true in the case if intended")
    n_fail = len(outcome.failed_checks)
    lines.append(f"{len(outcome.checks)} checks, {n_fail} failed; "
                 f"{'PASSED' if outcome.passed else 'FAILED'}; wall time {outcome.wall_time:.1f} s")
    return "\n".join(lines)
