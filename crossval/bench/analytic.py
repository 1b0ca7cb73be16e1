"""The analytic paths: throughput and accuracy of the batch path against the baselines,
where a member's time goes, scaling with the batch size, memory, Dask (items 1-4 of
``crossval.bench``)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from models.column import ColumnState
from models.settings import RunSettings
from crossval.bench.common import (ATOL, DT_OUT, REF_ATOL, REF_RTOL, REPEAT, RTOL, T_END,
                                   TARGET_SPEEDUP, TARGET_SPEEDUP_SCALAR, TARGET_TRAJ_PER_S,
                                   _best_of, _grid, _max_q_err, _timed, scalar_rhs, workload)


def _pool_chunk(params, states, t_eval, specialize):
    """One process-pool task: a chunk of members on one numba thread (its arrays back)."""
    from reference.batch import integrate_batch
    res = integrate_batch("exact", params, states, t_eval, rtol=RTOL, atol=ATOL,
                          backend="numba", workers=1, specialize=specialize)
    return np.ma.getdata(res.y), res.n_samples, res.status, res.n_steps


def _pool_run(params, states, t_eval, processes: int, specialize: bool):
    """The batch over a joblib/loky process pool: one chunk per process."""
    from joblib import Parallel, delayed
    bounds = np.linspace(0, len(params), processes + 1).astype(int)
    parts = Parallel(n_jobs=processes, backend="loky")(
        delayed(_pool_chunk)(params[a:b], states[a:b], t_eval, specialize)
        for a, b in zip(bounds[:-1], bounds[1:]) if b > a)
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
            tuple(s for p in parts for s in p[2]), np.concatenate([p[3] for p in parts]))


def _rate_row(row: dict, base: dict, scalar: dict) -> dict:
    row["traj_per_s"] = row["members"] / row["wall_s"]
    row["traj_per_cpu_s"] = row["members"] / row["cpu_s"] if row["cpu_s"] > 0 else math.inf
    row["speedup"] = row["traj_per_s"] / base["traj_per_s"]
    row["speedup_cpu"] = row["traj_per_cpu_s"] / base["traj_per_cpu_s"]
    row["speedup_scalar"] = row["traj_per_s"] / scalar["traj_per_s"]
    row["speedup_scalar_cpu"] = row["traj_per_cpu_s"] / scalar["traj_per_cpu_s"]
    row["cost_per_sim_s"] = row["wall_s"] / (row["members"] * T_END)
    return row


def _analytic(n: int, n_subset: int, workers: int | None = None) -> dict:
    from scipy.integrate import solve_ivp

    from reference.batch import available_workers, integrate_batch, numba_available
    from reference.integrate import integrate
    from reference.models import ExactModel

    params, states = workload(n)
    t_eval = _grid()
    k = min(n_subset, n)
    models = [ExactModel(p) for p in params[:k]]

    def ivp(fun, y0, rtol, atol, args=None):
        sol = solve_ivp(fun, (0.0, T_END), y0, method="DOP853", rtol=rtol, atol=atol,
                        t_eval=t_eval, args=args)
        if sol.status != 0:
            raise RuntimeError(f"reference run failed: {sol.message}")
        return sol.y.T

    ref = np.array([ivp(m.rhs, states[i], REF_RTOL, REF_ATOL) for i, m in enumerate(models)])
    rows = {}
    base, wall, cpu = _best_of(lambda: np.array(
        [ivp(m.rhs_solve, states[i], RTOL, ATOL) for i, m in enumerate(models)]))
    rows["baseline"] = dict(label="solve_ivp DOP853 + numpy.linalg.solve RHS", members=k,
                            wall_s=wall, cpu_s=cpu, max_err=_max_q_err(base, ref), threads=1)
    scal, wall, cpu = _best_of(lambda: np.array(
        [ivp(scalar_rhs, states[i], RTOL, ATOL, (m.w_k, m.w_g, m.w_F))
         for i, m in enumerate(models)]))
    rows["scalar"] = dict(label="solve_ivp DOP853 + scalar closed-form RHS (plain Python)",
                          members=k, wall_s=wall, cpu_s=cpu, max_err=_max_q_err(scal, ref),
                          threads=1)
    settings = RunSettings(t_end=T_END, dt=DT_OUT, rtol=RTOL, atol=ATOL)
    single, wall, cpu = _best_of(lambda: [integrate(m, ColumnState.from_y(states[i]), settings)
                                        for i, m in enumerate(models)])
    rows["single"] = dict(label="reference.integrate.integrate (closed-form RHS)", members=k,
                          wall_s=wall, cpu_s=cpu, threads=1,
                          max_err=_max_q_err(np.array([tr.y for tr in single]), ref))
    notes = [] if numba_available() else ["numba not installed: batch runs on numpy only"]
    all_threads = available_workers() if workers is None else min(workers, available_workers())
    variants = [("batch[numpy]", dict(backend="numpy"))]
    if numba_available():
        variants += [("numba 1 thr", dict(backend="numba", workers=1, specialize=False)),
                     (f"numba {all_threads} thr", dict(backend="numba", workers=all_threads,
                                                       specialize=False)),
                     ("numba spec 1", dict(backend="numba", workers=1, specialize=True)),
                     (f"numba spec {all_threads}", dict(backend="numba", workers=all_threads,
                                                        specialize=True))]
    results = {}
    for name, kw in variants:
        _, warm, _ = _timed(lambda: integrate_batch("exact", params[:2], states[:2], t_eval,
                                                    rtol=RTOL, atol=ATOL, **kw))
        res, wall, cpu = _best_of(lambda: integrate_batch("exact", params, states, t_eval,
                                                        rtol=RTOL, atol=ATOL, **kw))
        if not all(s == "ok" for s in res.status):
            notes.append(f"{name}: {sum(s != 'ok' for s in res.status)} members not ok")
        results[name] = res
        rows[name] = dict(label=f"integrate_batch {kw}", members=n, wall_s=wall, cpu_s=cpu,
                          warmup_s=warm, max_err=_max_q_err(res.y[:k], ref),
                          threads=res.settings["threads"], mean_steps=float(np.mean(res.n_steps)))
    if numba_available() and (os.cpu_count() or 1) > 1:
        procs = os.cpu_count() or 1
        name = f"pool {procs} proc"
        _, warm, _ = _timed(lambda: _pool_run(params[:2 * procs], states[:2 * procs], t_eval,
                                              procs, False))
        (y, n_samp, status, n_steps), wall, cpu = _best_of(
            lambda: _pool_run(params, states, t_eval, procs, False))
        ref_res = results[f"numba {all_threads} thr"]
        same = bool(np.array_equal(y, np.ma.getdata(ref_res.y))
                    and np.array_equal(n_samp, ref_res.n_samples) and status == ref_res.status)
        rows[name] = dict(label=f"joblib/loky pool of {procs} single-thread numba processes "
                          f"(generic kernel: compare with 'numba {all_threads} thr'), one chunk each",
                          members=n, wall_s=wall,
                          cpu_s=cpu, warmup_s=warm, threads=1, processes=procs,
                          max_err=_max_q_err(y[:k], ref), mean_steps=float(np.mean(n_steps)),
                          note="CPU columns: the parent's CPU time only (the work is in the pool)",
                          same_bits_as_threads=same)
    tight = integrate_batch("exact", params, states, t_eval, rtol=REF_RTOL, atol=REF_ATOL)
    for name, res in results.items():
        rows[name]["max_err_all_vs_batch_tight"] = _max_q_err(res.y, tight.y)
    b, sc = rows["baseline"], rows["scalar"]
    _rate_row(b, b, b)
    _rate_row(sc, b, sc)
    for name, row in rows.items():
        _rate_row(row, b, sc)
    # the all-core targets are wall-clock figures (the cores are what is measured); the
    # CPU-time ratios are printed beside them
    batch_rows = {nm: r for nm, r in rows.items() if nm not in ("baseline", "scalar", "single")
                  and not nm.startswith("pool")}
    best_name = max(batch_rows, key=lambda nm: batch_rows[nm]["traj_per_s"])
    best = rows[best_name]
    applies = n >= 1000
    target = {"best": best_name, "applies": applies,
              "traj_per_s": best["traj_per_s"], "traj_target": TARGET_TRAJ_PER_S,
              "traj_met": applies and best["traj_per_s"] >= TARGET_TRAJ_PER_S,
              "speedup": best["speedup"], "speedup_target": TARGET_SPEEDUP,
              "speedup_met": applies and best["speedup"] >= TARGET_SPEEDUP,
              "speedup_scalar": best["speedup_scalar"],
              "speedup_scalar_target": TARGET_SPEEDUP_SCALAR,
              "speedup_scalar_met": applies and best["speedup_scalar"] >= TARGET_SPEEDUP_SCALAR}
    return {"n": n, "n_subset": k, "t_end": T_END, "dt_out": DT_OUT, "rtol": RTOL, "atol": ATOL,
            "ref_rtol": REF_RTOL, "ref_atol": REF_ATOL, "paths": rows, "notes": notes,
            "threads_available": all_threads, "target": target}


def _profile(n: int) -> dict:
    """Where a member's time goes (module docstring, item 2): specialized kernel, 1 thread."""
    from reference.batch import integrate_batch, numba_available, numba_kernel
    from reference.models import ExactModel

    if not numba_available():
        return {"available": False, "reason": "numba not installed"}
    params, states = workload(n)
    RT, AT = np.full(n, RTOL), np.full(n, ATOL)
    grids = {"steps": np.array([0.0, T_END]), "out": _grid(), "fine": _grid(dt=DT_OUT / 10)}
    kernel = {}
    for name, grid in grids.items():   # best of REPEAT: the least disturbed by other processes
        def kernel_run(k=n):
            return numba_kernel(ExactModel, params[:k], states[:k], grid, RT[:k], AT[:k],
                                threads=1, specialize=True)
        kernel_run(1)
        kernel[name] = _best_of(kernel_run)[1] / n
        out = kernel_run()
        if name == "steps":
            nfev_steps = out[4]
    steps = float(np.mean(out[5]))
    nfev = float(np.mean(out[4]))
    m_out, m_fine = grids["out"].size, grids["fine"].size
    per_sample = (kernel["fine"] - kernel["out"]) / (m_fine - m_out)
    dense = kernel["out"] - kernel["steps"] - per_sample * m_out
    libm = _libm_per_eval()
    total = _best_of(lambda: integrate_batch("exact", params, states, grids["out"], rtol=RTOL,
                                             atol=ATOL, backend="numba", workers=1,
                                             specialize=True))[1] / n
    return {"available": True, "n": n, "mean_steps": steps, "mean_nfev_fine": nfev,
            "samples": m_out, "per_member_s": total, "steps_s": kernel["steps"],
            "dense_s": dense, "sampling_s": per_sample * m_out, "per_sample_s": per_sample,
            "per_step_s": kernel["steps"] / steps, "python_s": total - kernel["out"],
            "libm_per_eval_s": libm, "nfev_steps": float(np.mean(nfev_steps))}


def _libm_per_eval(n: int = 2_000_000) -> float:
    """Seconds for the four libm calls of one exact-model RHS evaluation (cos and sin of
    q1 - q2, sin q1, sin q2) in a compiled scalar loop: what vectorizing across members
    would have to beat, and only a vector libm (e.g. SVML) could -- whose last bits differ
    from the scalar libm's, so the bit-identity with one core would be lost."""
    import numba

    @numba.njit
    def loop(n):
        acc, x = 0.0, 0.1
        for _ in range(n):
            d = x - 0.5 * x
            acc += math.cos(d) + math.sin(d) + math.sin(x) + math.sin(0.7 * x)
            x += 1e-7
        return acc
    loop(10)
    return _best_of(lambda: loop(n))[1] / n


def _scaling(sizes, workers: int | None = None) -> dict:
    from reference.batch import integrate_batch_summary

    rows = []
    t_eval = _grid()
    params, states = workload(max(sizes))
    kw = dict(rtol=RTOL, atol=ATOL, specialize=True, workers=workers)
    integrate_batch_summary("exact", params[:2], states[:2], t_eval, **kw)
    for n in sizes:
        repeat = REPEAT if n <= 10_000 else 1   # 10^5 members take ~30 s a run
        res, wall, cpu = _best_of(lambda: integrate_batch_summary(
            "exact", params[:n], states[:n], t_eval, **kw), repeat)
        rows.append({"members": n, "repeat": repeat, "wall_s": wall, "cpu_s": cpu,
                     "per_member_s": wall / n,
                     "traj_per_s": n / wall, "ok": int(np.sum(res.ok)),
                     "load_average_1min": os.getloadavg()[0]})
    return {"threads": res.settings["threads"], "rows": rows,
            "flatness": max(r["per_member_s"] for r in rows) / min(r["per_member_s"] for r in rows)}


_MEMORY_CODE = r"""
import json, resource, sys, numpy as np
from crossval.bench import workload, _grid, RTOL, ATOL
from reference.batch import integrate_batch, integrate_batch_summary
mode, n = sys.argv[1], int(sys.argv[2])
params, states = workload(n)
fn = integrate_batch if mode == "trajectories" else integrate_batch_summary
fn("exact", params[:2], states[:2], _grid(), rtol=RTOL, atol=ATOL, specialize=False)
import os, tracemalloc
before = os.sysconf("SC_PAGE_SIZE") * int(open("/proc/self/statm").read().split()[1]) // 1024
tracemalloc.start()
res = fn("exact", params, states, _grid(), rtol=RTOL, atol=ATOL, specialize=False)
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"before_kb": before, "after_kb": after, "members": len(res),
                  "numpy_peak_kb": tracemalloc.get_traced_memory()[1] // 1024}))
"""


def _memory(n: int) -> dict:
    """Peak RSS of n members with trajectories and with summaries, each in a fresh process:
    the process's peak RSS after the run (``ru_maxrss``) minus its RSS just before it (an
    upper bound on what the run added, if an earlier peak was higher), and the peak of the
    arrays alive at once (``tracemalloc``, which numpy reports to): the RSS also holds what
    glibc keeps of freed chunks, which varies from run to run."""
    out = {"members": n}
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(Path(__file__).resolve().parents[2])] + [p for p in
                                                     [os.environ.get("PYTHONPATH")] if p])}
    for mode in ("trajectories", "summaries"):
        proc = subprocess.run([sys.executable, "-c", _MEMORY_CODE, mode, str(n)],
                              capture_output=True, text=True, env=env, timeout=600)
        if proc.returncode != 0:
            out[mode] = {"available": False, "reason": proc.stderr.strip().splitlines()[-1:]}
            continue
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        peak = (r["after_kb"] - r["before_kb"]) / 1024.0
        out[mode] = {"available": True, "peak_mb": peak, "process_peak_mb": r["after_kb"] / 1024.0,
                     "peak_mb_per_1e4": peak * 1e4 / n,
                     "numpy_peak_mb": r["numpy_peak_kb"] / 1024.0}
    out["trajectory_bytes_mb"] = n * _grid().size * 4 * 8 / 2**20   # the float64 samples alone
    return out


def _dask(n: int) -> dict:
    """LocalCluster of 2 single-thread workers on the n-member summary sweep vs local."""
    try:
        from crossval import distributed as cd
    except ImportError as exc:
        return {"available": False, "reason": f"crossval.distributed: {exc}"}
    try:
        return cd.benchmark_sweep(n, workload, _grid(), RTOL, ATOL)
    except Exception as exc:  # a cluster that cannot start is reported, not fatal
        return {"available": False, "reason": f"{type(exc).__name__}: {exc}"}
