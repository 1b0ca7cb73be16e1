"""Where the default suite's wall time goes, from its run.json."""

from __future__ import annotations

from pathlib import Path

from crossval.bench.common import TARGET_HARNESS_SHARE


def suite_time_split(run: dict) -> dict:
    """Split a ``run.json`` (``crossval run``) into simulator, study and harness time.

    worker-seconds available = wall_time x jobs; simulators = the sum over cases of each
    simulator's wall time; studies = the sum of the studies' wall times; harness = the
    rest (metrics, comparisons, I/O, process start-up, idle workers). Cached cases cost
    nothing in this run and are counted apart.
    """
    wall = float(run["wall_time"])
    jobs = int(run.get("jobs") or 1)
    per_sim: dict[str, float] = {}
    cases_s, n_cached, n_cases = 0.0, 0, 0
    for case in run.get("cases", []):
        n_cases += 1
        if case.get("cached"):
            n_cached += 1
            continue
        cases_s += float(case.get("wall_time") or 0.0)
        for name, sim in (case.get("simulators") or {}).items():
            per_sim[name] = per_sim.get(name, 0.0) + float(sim.get("wall_time") or 0.0)
    studies = {k: float(v.get("wall_time") or 0.0) for k, v in (run.get("studies") or {}).items()
               if not v.get("cached")}
    capacity = wall * jobs
    sims = sum(per_sim.values())
    harness = max(capacity - sims - sum(studies.values()), 0.0)
    return {"wall_time": wall, "jobs": jobs, "worker_seconds": capacity, "simulators": per_sim,
            "simulators_total": sims, "studies": studies, "cases_total": cases_s,
            "in_case_harness": max(cases_s - sims, 0.0), "harness": harness,
            "harness_share": harness / capacity if capacity > 0 else None,
            "n_cases": n_cases, "n_cached": n_cached,
            "target_share": TARGET_HARNESS_SHARE,
            "met": (harness / capacity <= TARGET_HARNESS_SHARE) if capacity > 0 else None}


def suite_timing(run_json: Path) -> dict:
    """The time split of a run.json (``suite_time_split``), or why it is not available."""
    from crossval.results import read_json
    run_json = Path(run_json)
    if not run_json.is_file():
        return {"available": False, "reason": f"{run_json} not found: run `crossval run` first"}
    try:
        split = suite_time_split(read_json(run_json))
    except (KeyError, TypeError, ValueError) as exc:
        return {"available": False, "reason": f"{run_json}: unreadable ({type(exc).__name__}: {exc})"}
    return {"available": True, "path": str(run_json), **split}
