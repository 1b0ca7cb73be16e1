"""``crossval bench``: throughput of the analytic integration paths, cost of the engines,
and where the default suite's wall time goes -- measured in one run, never typed in.

1. **Analytic paths** on one sweep-like workload: n members of the ``exact`` model over
   ``T_END`` = 10 s at rtol ``RTOL`` = 1e-9 (atol 1e-12), output every ``DT_OUT``; initial
   amplitudes log-uniform in [0.01, 0.5] rad, loads uniform in [0, 0.9] of the flutter
   load, self-weight on for even and off for odd members (seeded, reproducible).

   - *baseline*: ``solve_ivp`` DOP853 with the RHS that calls ``numpy.linalg.solve``
     (``TwoBarColumnModel.rhs_solve``), on the first ``n_subset`` members (it is slow);
   - *single*: ``reference.integrate.integrate`` (closed-form RHS), same subset;
   - *batch*: ``reference.batch.integrate_batch`` on all n members, with the numba backend
     (when installed) and with the numpy backend. Its first call (numba compiling the
     model's terms, loading the cached kernel) is timed apart as ``warmup_s``.

   Accuracy: the max angle error of each path against a tight reference -- ``solve_ivp``
   DOP853 at rtol ``REF_RTOL`` = 1e-13 (an implementation independent of the batch path)
   on the subset; for the batch path also over all n members against the batch path at
   REF_RTOL.
   Throughput: trajectories per second of wall-clock time (the machine is shared: the
   1-minute load average is recorded) and per second of this process's CPU time.
2. **Engines** (exudyn, exudyn-tree, pybullet): wall-clock cost per simulated second at
   each engine's default settings on one subcritical case, and its max angle error
   against ``exact``; "unavailable: <reason>" when an engine cannot run.
3. **Suite split** from ``reports/default/run.json`` (``crossval run``): worker-seconds in
   the simulators (per simulator), in the studies, and the rest -- the harness.

Targets (reported as met / not met, never asserted by tests): batch >= 100 x baseline on
1,000 members of 10 s at rtol 1e-9; harness < 10 % of the suite's wall time.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

from models.column import ColumnParams, ColumnState, ParameterError
from models.settings import RunSettings

T_END = 10.0            # s, the sweep members' duration
DT_OUT = 0.01           # s, output grid of every path
RTOL, ATOL = 1e-9, 1e-12
REF_RTOL, REF_ATOL = 1e-13, 1e-15
AMPLITUDES = (0.01, 0.5)    # rad, log-uniform
LOAD_RATIOS = (0.0, 0.9)    # of the flutter load of the member's column (g on or off)
SEED = 20240607
N_DEFAULT, N_QUICK = 1000, 100
SUBSET_DEFAULT, SUBSET_QUICK = 20, 5
ENGINE_T_END, ENGINE_T_END_QUICK = 2.0, 0.5   # s simulated per engine
ENGINE_CASE = {"load_ratio": 0.5, "q0": (0.1, 0.1)}
TARGET_SPEEDUP = 100.0
TARGET_HARNESS_SHARE = 0.10
DEFAULT_RUN_JSON = Path("reports/default/run.json")


def workload(n: int, seed: int = SEED):
    """The benchmark's members: (params list, states (n, 4))."""
    from reference.stability import flutter_load

    rng = np.random.default_rng(seed)
    base = ColumnParams()
    flutter = {g: flutter_load(base.with_(g=g)) for g in (base.g, 0.0)}
    a = np.exp(rng.uniform(np.log(AMPLITUDES[0]), np.log(AMPLITUDES[1]), n))
    ratio = rng.uniform(-1.0, 1.0, n)
    load = rng.uniform(*LOAD_RATIOS, n)
    params, states = [], np.zeros((n, 4))
    for i in range(n):
        g = base.g if i % 2 == 0 else 0.0
        params.append(base.with_(g=g, F=load[i] * flutter[g]))
        states[i, :2] = a[i], a[i] * ratio[i]
    return params, states


def _timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def _max_q_err(y, y_ref) -> float:
    """Max |q - q_ref| over members, samples and both angles (rad); y (..., m, 4)."""
    return float(np.max(np.abs(np.asarray(y)[..., :2] - np.asarray(y_ref)[..., :2])))


def _analytic(n: int, n_subset: int) -> dict:
    from scipy.integrate import solve_ivp

    from reference.batch import integrate_batch, numba_available
    from reference.integrate import integrate
    from reference.models import ExactModel

    params, states = workload(n)
    t_eval = np.arange(int(round(T_END / DT_OUT)) + 1) * DT_OUT
    k = min(n_subset, n)
    models = [ExactModel(p) for p in params[:k]]

    def ivp(fun, y0, rtol, atol):
        sol = solve_ivp(fun, (0.0, T_END), y0, method="DOP853", rtol=rtol, atol=atol,
                        t_eval=t_eval)
        if sol.status != 0:
            raise RuntimeError(f"reference run failed: {sol.message}")
        return sol.y.T

    ref = np.array([ivp(m.rhs, states[i], REF_RTOL, REF_ATOL) for i, m in enumerate(models)])
    rows = {}
    base, wall, cpu = _timed(lambda: np.array(
        [ivp(m.rhs_solve, states[i], RTOL, ATOL) for i, m in enumerate(models)]))
    rows["baseline"] = dict(label="solve_ivp DOP853 + numpy.linalg.solve RHS", members=k,
                            wall_s=wall, cpu_s=cpu, max_err=_max_q_err(base, ref),
                            err_members=k)
    settings = RunSettings(t_end=T_END, dt=DT_OUT, rtol=RTOL, atol=ATOL)
    single, wall, cpu = _timed(lambda: [integrate(m, ColumnState.from_y(states[i]), settings)
                                        for i, m in enumerate(models)])
    rows["single"] = dict(label="reference.integrate.integrate (closed-form RHS)", members=k,
                          wall_s=wall, cpu_s=cpu,
                          max_err=_max_q_err(np.array([tr.y for tr in single]), ref),
                          err_members=k)
    backends = (["numba"] if numba_available() else []) + ["numpy"]
    notes = [] if numba_available() else ["numba not installed: batch runs on numpy only"]
    results = {}
    for be in backends:
        _, warm, _ = _timed(lambda: integrate_batch("exact", params[:2], states[:2], t_eval,
                                                    rtol=RTOL, atol=ATOL, backend=be))
        res, wall, cpu = _timed(lambda: integrate_batch("exact", params, states, t_eval,
                                                        rtol=RTOL, atol=ATOL, backend=be))
        if not all(s == "ok" for s in res.status):
            notes.append(f"batch[{be}]: {sum(s != 'ok' for s in res.status)} members not ok")
        results[be] = res
        rows[f"batch[{be}]"] = dict(
            label=f"reference.batch.integrate_batch, backend {be}", members=n, wall_s=wall,
            cpu_s=cpu, warmup_s=warm, max_err=_max_q_err(res.y[:k], ref), err_members=k,
            mean_steps=float(np.mean(res.n_steps)))
    tight = integrate_batch("exact", params, states, t_eval, rtol=REF_RTOL, atol=REF_ATOL)
    for be, res in results.items():
        rows[f"batch[{be}]"]["max_err_all_vs_batch_tight"] = _max_q_err(res.y, tight.y)
    b = rows["baseline"]
    for row in rows.values():
        row["traj_per_s"] = row["members"] / row["wall_s"]
        row["traj_per_cpu_s"] = row["members"] / row["cpu_s"] if row["cpu_s"] > 0 else math.inf
        row["speedup"] = row["traj_per_s"] / b["traj_per_s"]
        row["speedup_cpu"] = row["traj_per_cpu_s"] / b["traj_per_cpu_s"]
        row["cost_per_sim_s"] = row["wall_s"] / (row["members"] * T_END)
    best = max((r for name, r in rows.items() if name.startswith("batch")),
               key=lambda r: min(r["speedup"], r["speedup_cpu"]))
    # met only if both the wall-clock and the CPU-time ratio reach the target (the wall
    # clock of a shared machine also counts the time other processes held the cores)
    target = {"speedup_target": TARGET_SPEEDUP, "speedup": best["speedup"],
              "speedup_cpu": best["speedup_cpu"],
              "met": bool(n >= 1000
                          and min(best["speedup"], best["speedup_cpu"]) >= TARGET_SPEEDUP),
              "applies": n >= 1000}
    return {"n": n, "n_subset": k, "t_end": T_END, "dt_out": DT_OUT, "rtol": RTOL, "atol": ATOL,
            "ref_rtol": REF_RTOL, "ref_atol": REF_ATOL, "paths": rows, "notes": notes,
            "target": target}


def _engines(t_end: float) -> dict:
    from models.engines import ENGINES, get_engine
    from reference.batch import integrate_batch
    from reference.stability import flutter_load

    base = ColumnParams()
    params = base.with_(F=ENGINE_CASE["load_ratio"] * flutter_load(base))
    state0 = ColumnState(q=ENGINE_CASE["q0"])
    out = {}
    for name in ENGINES:
        try:
            engine = get_engine(name)()
            settings = engine.resolve(RunSettings(t_end=t_end))
            traj, wall, cpu = _timed(lambda: engine.simulate(params, state0, settings))
        except Exception as exc:  # an engine that cannot run is reported, not fatal
            out[name] = {"available": False, "reason": f"{type(exc).__name__}: {exc}"}
            continue
        row = {"available": True, "status": traj.status, "wall_s": wall, "cpu_s": cpu,
               "simulated_s": float(traj.t[-1]) if len(traj.t) else 0.0,
               "dt": settings.dt, "rtol": settings.rtol, "samples": int(len(traj.t))}
        row["cost_per_sim_s"] = wall / row["simulated_s"] if row["simulated_s"] > 0 else None
        try:
            ref = integrate_batch("exact", params, state0, traj.t, rtol=REF_RTOL, atol=REF_ATOL)
            row["max_err_vs_exact"] = _max_q_err(traj.y, ref.trajectory(0).y)
        except (ParameterError, ValueError) as exc:
            row["max_err_vs_exact"] = None
            row["err_note"] = str(exc)
        out[name] = row
    return {"case": {"load_ratio": ENGINE_CASE["load_ratio"], "q0": list(ENGINE_CASE["q0"]),
                     "t_end": t_end, "params": params.as_dict()}, "engines": out}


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
    run_json = Path(run_json)
    if not run_json.is_file():
        return {"available": False, "reason": f"{run_json} not found: run `crossval run` first"}
    try:
        split = suite_time_split(json.loads(run_json.read_text()))
    except (KeyError, TypeError, ValueError) as exc:
        return {"available": False, "reason": f"{run_json}: unreadable ({type(exc).__name__}: {exc})"}
    return {"available": True, "path": str(run_json), **split}


def run_benchmark(n: int | None = None, quick: bool = False,
                  run_json: str | os.PathLike = DEFAULT_RUN_JSON) -> dict:
    """Measure everything of the module docstring; returns a JSON-able dict."""
    n = (N_QUICK if quick else N_DEFAULT) if n is None else n
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError("n", n, "must be an integer >= 1 (members of the batch)")
    start = time.perf_counter()
    out = {"load_average_1min": os.getloadavg()[0], "cpu_count": os.cpu_count(),
           "quick": quick,
           "analytic": _analytic(int(n), SUBSET_QUICK if quick else SUBSET_DEFAULT),
           "engines": _engines(ENGINE_T_END_QUICK if quick else ENGINE_T_END),
           "suite": suite_timing(Path(run_json))}
    out["wall_time"] = time.perf_counter() - start
    return out


def _fmt(x, spec=".3g"):
    return "-" if x is None else format(x, spec)


def format_benchmark(res: dict) -> str:
    """The benchmark's result as the text ``crossval bench`` prints."""
    a = res["analytic"]
    lines = [f"crossval bench: {res['cpu_count']} cores, load average {res['load_average_1min']:.2f}"
             f"{' (quick)' if res['quick'] else ''}",
             "",
             f"Analytic paths: exact model, {a['n']} members x {a['t_end']:g} s, rtol {a['rtol']:g}"
             f" atol {a['atol']:g}, output every {a['dt_out']:g} s",
             f"  max err = max |q - q_ref| (rad) on the first {a['n_subset']} members against "
             f"solve_ivp DOP853 at rtol {a['ref_rtol']:g}",
             f"  {'path':<14}{'members':>8}{'wall s':>9}{'traj/s':>10}{'x base':>8}"
             f"{'traj/CPU s':>12}{'x base':>8}{'s/sim s':>10}{'max err':>10}"]
    for name, r in a["paths"].items():
        lines.append(f"  {name:<14}{r['members']:>8}{r['wall_s']:>9.3f}{r['traj_per_s']:>10.1f}"
                     f"{r['speedup']:>8.1f}{r['traj_per_cpu_s']:>12.1f}{r['speedup_cpu']:>8.1f}"
                     f"{r['cost_per_sim_s']:>10.2e}{r['max_err']:>10.2e}")
    lines.append(f"  baseline and single measured on a subset of {a['n_subset']} members (slow); "
                 "batch on all members")
    for name, r in a["paths"].items():
        if "warmup_s" in r:
            lines.append(f"  {name}: first-call warm-up {r['warmup_s']:.2f} s (excluded); "
                         f"max err of all {a['n']} members vs the batch path at rtol "
                         f"{a['ref_rtol']:g}: {r['max_err_all_vs_batch_tight']:.2e}; mean steps "
                         f"{r['mean_steps']:.0f}")
    lines += [f"  note: {note}" for note in a["notes"]]
    t = a["target"]
    verdict = ("MET" if t["met"] else "NOT MET") if t["applies"] else "n/a (needs n >= 1000)"
    lines.append(f"  target batch >= {t['speedup_target']:g}x baseline (wall and CPU): {verdict} "
                 f"(best batch {t['speedup']:.0f}x wall, {t['speedup_cpu']:.0f}x CPU)")

    e = res["engines"]
    lines += ["", f"Engines at default settings: F = {e['case']['load_ratio']:g} F_flutter, "
              f"q0 = {tuple(e['case']['q0'])} rad, {e['case']['t_end']:g} s simulated",
              f"  {'engine':<13}{'step':>14}{'wall s':>9}{'s/sim s':>10}{'max err vs exact':>18}"]
    for name, r in e["engines"].items():
        if not r["available"]:
            lines.append(f"  {name:<13}unavailable: {r['reason']}")
            continue
        step = f"dt {r['dt']:g}" if r["dt"] is not None else f"rtol {_fmt(r['rtol'], 'g')}"
        lines.append(f"  {name:<13}{step:>14}{r['wall_s']:>9.3f}{_fmt(r['cost_per_sim_s'], '10.2e')}"
                     f"{_fmt(r.get('max_err_vs_exact'), '18.2e')}"
                     + ("" if r["status"] == "ok" else f"  ({r['status']})"))

    s = res["suite"]
    if not s["available"]:
        lines += ["", "Default suite wall time:", f"  {s['reason']}"]
    else:
        lines += ["", f"Default suite wall time ({s['path']}):"]
        lines.append(f"  wall {s['wall_time']:.1f} s x {s['jobs']} jobs = "
                     f"{s['worker_seconds']:.1f} worker-s; {s['n_cases']} cases "
                     f"({s['n_cached']} cached, not counted)")
        for name, v in sorted(s["simulators"].items(), key=lambda kv: -kv[1]):
            lines.append(f"  {'simulator ' + name:<28}{v:>9.1f} s {v / s['worker_seconds']:>7.1%}")
        for name, v in s["studies"].items():
            lines.append(f"  {'study ' + name:<28}{v:>9.1f} s {v / s['worker_seconds']:>7.1%}")
        lines.append(f"  {'harness (rest)':<28}{s['harness']:>9.1f} s {s['harness_share']:>7.1%}"
                     f"   (of which inside cases: {s['in_case_harness']:.1f} s)")
        lines.append(f"  target harness < {s['target_share']:.0%}: "
                     f"{'MET' if s['met'] else 'NOT MET'}")
    lines += ["", f"benchmark wall time {res['wall_time']:.1f} s"]
    return "\n".join(lines)
