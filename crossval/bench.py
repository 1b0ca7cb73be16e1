"""``crossval bench``: throughput of the analytic integration paths, cost of the engines,
and where the default suite's wall time goes -- measured in one run, never typed in.

1. **Analytic paths** on one sweep-like workload: n members of the ``exact`` model over
   ``T_END`` = 10 s at rtol ``RTOL`` = 1e-9 (atol 1e-12), output every ``DT_OUT``; initial
   amplitudes log-uniform in [0.01, 0.5] rad, loads uniform in [0, 0.9] of the flutter
   load, self-weight on for even and off for odd members (seeded, reproducible).

   Two baselines, on the first ``n_subset`` members (they are slow):

   - *baseline*: ``solve_ivp`` DOP853 with the RHS that calls ``numpy.linalg.solve``
     (``TwoBarColumnModel.rhs_solve``);
   - *scalar*: ``solve_ivp`` DOP853 with the closed-form RHS written out in plain Python on
     scalars (``scalar_rhs``: what a careful user writes in a few lines) -- the honest one;

   and the project's paths: *single* (``reference.integrate.integrate``, same subset) and
   the batch path ``reference.batch.integrate_batch`` on all n members: numpy backend;
   numba on 1 thread and on all threads (``workers``), through the cached generic kernel
   and specialized on the model's terms (``specialize=True``); and a process pool over
   chunks (joblib/loky, one single-thread numba process per core) to compare with the
   threads. First calls (compiling, starting processes) are timed apart as ``warmup_s``.

   Accuracy: the max angle error of each path against a tight reference -- ``solve_ivp``
   DOP853 at rtol ``REF_RTOL`` = 1e-13 (an implementation independent of the batch path)
   on the subset; for the batch paths also over all n members against the batch path at
   REF_RTOL. Throughput: trajectories per second of wall-clock time (the machine may be
   shared: the 1-minute load average is recorded at the start and the end) and per second
   of this process's CPU time (all its threads).
2. **Where a member's time goes** (specialized kernel, 1 thread): the kernel alone on the
   same members with output grids of 2, 1001 and 10001 points: steps = the 2-point run;
   sampling = (10001-point - 1001-point) / 9000 per sample; dense-output stages = the
   1001-point run minus steps minus its samples; the Python around the kernel
   (validation, results) = ``integrate_batch`` minus the kernel.
3. **Scaling and memory**: ``integrate_batch_summary`` (summaries, no trajectories) on
   10^3, 10^4, 10^5 members (--quick: 10^3, 10^4), all threads: time per member should stay
   flat. Peak RSS of 10^4 members, with trajectories and with summaries, each measured in a
   fresh process (``ru_maxrss`` after the run minus before it).
4. **Dask**: a ``distributed.LocalCluster`` of 2 single-thread worker processes on
   127.0.0.1 runs the 10^4-member summary sweep through ``crossval.distributed`` (chunks of
   members as tasks); compared with the local all-thread run of the same sweep, and its
   result checked bit for bit against it. Cluster start and warm-up (imports, code
   identity, compile in every process) are timed apart; local and Dask runs then alternate
   ``crossval.distributed.BENCH_REPEATS`` (5) times and the fastest of each is compared;
   the Dask task stream says where its time went (workers' busy share, first task, idle
   tail).
5. **Engines** (every registered engine, then its other integrators): wall-clock cost per simulated second at
   each engine's default settings on one subcritical case, and its max angle error
   against ``exact``; "unavailable: <reason>" when an engine cannot run.
6. **Suite split** from ``reports/default/run.json`` (``crossval run``): worker-seconds in
   the simulators (per simulator), in the studies, and the rest -- the harness.

Targets (reported as MET / NOT MET with the measured figure, never asserted by tests):
all-core batch >= 5,000 trajectories/s (10 s at rtol 1e-9, output every 0.01 s, n >= 1000);
all-core batch >= 200 x the scalar-RHS solve_ivp loop and >= 100 x the linalg.solve
baseline (wall clock); the Dask LocalCluster of 2 workers within 20 % of the local all-core
throughput on 10^4 members; harness < 10 % of the suite's wall time.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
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
N_PROFILE, N_PROFILE_QUICK = 200, 100
REPEAT = 5              # every timed row is the best of REPEAT runs (``_best_of``)
SCALING, SCALING_QUICK = (1_000, 10_000, 100_000), (500, 2_000)
N_MEMORY, N_MEMORY_QUICK = 10_000, 2_000
N_DASK, N_DASK_QUICK = 10_000, 2_000
ENGINE_T_END, ENGINE_T_END_QUICK = 2.0, 0.5   # s simulated per engine
ENGINE_CASE = {"load_ratio": 0.5, "q0": (0.1, 0.1)}
TARGET_SPEEDUP = 100.0          # x the linalg.solve baseline
TARGET_SPEEDUP_SCALAR = 200.0   # x the scalar-RHS solve_ivp loop
TARGET_TRAJ_PER_S = 5000.0      # all cores
TARGET_DASK_SHARE = 0.20        # Dask LocalCluster throughput within 20 % of local all-core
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


def scalar_rhs(t, y, wk, wg, wf):
    """The exact model's RHS as a user writes it: plain Python on scalars, 2x2 inverse by hand.

    Written out here on purpose (not ``ExactModel.rhs``): it is the second baseline, what a
    careful user of scipy writes in a few lines for Eq. (31) / m L^2 with
    c = cos(q1 - q2), s = sin(q1 - q2), G = (3 sin q1, sin q2), P = sin(q1 - q2);
    its max error against the reference in the output shows it is the same model.
    """
    q1, q2, w1, w2 = y
    d = q1 - q2
    c, s = math.cos(d), math.sin(d)
    r1 = -s * w2 * w2 - wk * (2.0 * q1 - q2) + wg * 3.0 * math.sin(q1) + wf * s
    r2 = s * w1 * w1 - wk * (q2 - q1) + wg * math.sin(q2)
    det = 3.0 - c * c
    return [w1, w2, (r1 - c * r2) / det, (3.0 * r2 - c * r1) / det]


def _timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def _best_of(fn, repeat: int = REPEAT):
    """``_timed`` ``repeat`` times: (last output, least wall time, least CPU time). The
    least of a few runs is the run least disturbed by the rest of a shared machine; every
    row of a table (baselines and batch paths alike) is measured this way."""
    runs = [_timed(fn) for _ in range(repeat)]
    return runs[-1][0], min(r[1] for r in runs), min(r[2] for r in runs)


def _max_q_err(y, y_ref) -> float:
    """Max |q - q_ref| over members, samples and both angles (rad); y (..., m, 4)."""
    return float(np.max(np.abs(np.asarray(y)[..., :2] - np.asarray(y_ref)[..., :2])))


def _grid(t_end=T_END, dt=DT_OUT) -> np.ndarray:
    return np.arange(int(round(t_end / dt)) + 1) * dt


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
        [str(Path(__file__).resolve().parents[1])] + [p for p in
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


def _engines(t_end: float) -> dict:
    from models.engines import ENGINES, get_engine
    from reference.batch import integrate_batch
    from reference.stability import flutter_load

    base = ColumnParams()
    params = base.with_(F=ENGINE_CASE["load_ratio"] * flutter_load(base))
    state0 = ColumnState(q=ENGINE_CASE["q0"])
    out = {}
    runs = []  # (row name, engine name, integrator): each engine at its default, then its other integrators
    for name in ENGINES:
        runs.append((name, name, None))
        try:
            cls = get_engine(name)
        except Exception:  # reported by the default row below
            continue
        runs += [(f"{name}/{i}", name, i) for i in cls.integrators if i != cls.default_integrator]
    for row_name, name, integrator in runs:
        try:
            engine = get_engine(name)(integrator=integrator)
            settings = engine.resolve(RunSettings(t_end=t_end))
            traj, wall, cpu = _timed(lambda: engine.simulate(params, state0, settings))
        except Exception as exc:  # an engine that cannot run is reported, not fatal
            out[row_name] = {"available": False, "reason": f"{type(exc).__name__}: {exc}"}
            continue
        row = {"available": True, "status": traj.status, "wall_s": wall, "cpu_s": cpu,
               "simulated_s": float(traj.t[-1]) if len(traj.t) else 0.0,
               "dt": settings.dt, "rtol": settings.rtol, "samples": int(len(traj.t)),
               "integrator": engine.integrator, "step_kind": engine.step_kind}
        row["cost_per_sim_s"] = wall / row["simulated_s"] if row["simulated_s"] > 0 else None
        try:
            ref = integrate_batch("exact", params, state0, traj.t, rtol=REF_RTOL, atol=REF_ATOL)
            row["max_err_vs_exact"] = _max_q_err(traj.y, ref.trajectory(0).y)
        except (ParameterError, ValueError) as exc:
            row["max_err_vs_exact"] = None
            row["err_note"] = str(exc)
        out[row_name] = row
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


def run_benchmark(n: int | None = None, quick: bool = False,
                  run_json: str | os.PathLike = DEFAULT_RUN_JSON, dask: bool = True,
                  workers: int | None = None) -> dict:
    """Measure everything of the module docstring; returns a JSON-able dict.

    workers: threads of the all-core rows (default: all, ``available_workers()``)."""
    n = (N_QUICK if quick else N_DEFAULT) if n is None else n
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError("n", n, "must be an integer >= 1 (members of the batch)")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer))
                                or workers < 1):
        raise ParameterError("workers", workers, "must be an integer >= 1 (threads)")
    start = time.perf_counter()
    out = {"load_average_1min": os.getloadavg()[0], "load_average": list(os.getloadavg()),
           "cpu_count": os.cpu_count(), "quick": quick}
    sections = (("analytic", lambda: _analytic(int(n), SUBSET_QUICK if quick else SUBSET_DEFAULT,
                                               workers)),
                ("profile", lambda: _profile(N_PROFILE_QUICK if quick else N_PROFILE)),
                ("scaling", lambda: _scaling(SCALING_QUICK if quick else SCALING, workers)),
                ("memory", lambda: _memory(N_MEMORY_QUICK if quick else N_MEMORY)),
                ("dask", (lambda: _dask(N_DASK_QUICK if quick else N_DASK)) if dask else
                 (lambda: {"available": False, "reason": "skipped (--no-dask)"})),
                ("engines", lambda: _engines(ENGINE_T_END_QUICK if quick else ENGINE_T_END)),
                ("suite", lambda: suite_timing(Path(run_json))))
    for name, fn in sections:
        t0 = time.perf_counter()
        out[name] = fn()
        out.setdefault("section_wall_s", {})[name] = time.perf_counter() - t0
    out["load_average_end"] = list(os.getloadavg())
    d = out["dask"]
    if d.get("available"):
        d["applies"] = d["members"] >= N_DASK
        d["met"] = d["applies"] and d["ratio"] >= 1.0 - TARGET_DASK_SHARE
        d["target_share"] = TARGET_DASK_SHARE
    out["wall_time"] = time.perf_counter() - start
    return out


def _fmt(x, spec=".3g"):
    return "-" if x is None else format(x, spec)


def _verdict(met: bool, applies: bool = True, needs: str = "n >= 1000") -> str:
    return ("MET" if met else "NOT MET") if applies else f"n/a (needs {needs})"


def format_benchmark(res: dict) -> str:
    """The benchmark's result as the text ``crossval bench`` prints."""
    a = res["analytic"]
    la, le = res["load_average"], res["load_average_end"]
    lines = [f"crossval bench: {res['cpu_count']} cores, load average (1/5/15 min) "
             f"{la[0]:.2f} {la[1]:.2f} {la[2]:.2f} at the start, {le[0]:.2f} {le[1]:.2f} "
             f"{le[2]:.2f} at the end{' (quick)' if res['quick'] else ''}",
             "  (a load above the core count means other processes shared the cores: wall-clock "
             "figures are then pessimistic)",
             "",
             f"Analytic paths: exact model, {a['n']} members x {a['t_end']:g} s, rtol {a['rtol']:g}"
             f" atol {a['atol']:g}, output every {a['dt_out']:g} s",
             f"  max err = max |q - q_ref| (rad) on the first {a['n_subset']} members against "
             f"solve_ivp DOP853 at rtol {a['ref_rtol']:g}",
             "  x base = x the linalg.solve baseline, x scal = x the scalar-RHS solve_ivp loop",
             f"  every row: the least wall (and CPU) time of {REPEAT} runs, baselines included",
             f"  {'path':<15}{'members':>8}{'thr':>4}{'wall s':>9}{'traj/s':>10}{'x base':>8}"
             f"{'x scal':>8}{'traj/CPU s':>11}{'x scal':>8}{'s/sim s':>10}{'max err':>10}"]
    for name, r in a["paths"].items():
        cpu = (f"{'-':>11}{'-':>8}" if "processes" in r else
               f"{r['traj_per_cpu_s']:>11.1f}{r['speedup_scalar_cpu']:>8.1f}")
        lines.append(f"  {name:<15}{r['members']:>8}{r['threads']:>4}{r['wall_s']:>9.3f}"
                     f"{r['traj_per_s']:>10.1f}{r['speedup']:>8.1f}{r['speedup_scalar']:>8.1f}"
                     f"{cpu}{r['cost_per_sim_s']:>10.2e}{r['max_err']:>10.2e}")
    lines.append(f"  baseline, scalar and single measured on a subset of {a['n_subset']} members "
                 "(slow); the batch paths on all members; spec = model terms compiled into the kernel")
    for name, r in a["paths"].items():
        if "warmup_s" in r:
            extra = (f"; max err of all {a['n']} members vs the batch path at rtol "
                     f"{a['ref_rtol']:g}: {r['max_err_all_vs_batch_tight']:.2e}"
                     if "max_err_all_vs_batch_tight" in r else "")
            lines.append(f"  {name}: first-call warm-up {r['warmup_s']:.2f} s (excluded){extra}")
        if "same_bits_as_threads" in r:
            lines.append(f"  {name}: {r['label']}; result bit-identical to the threads: "
                         f"{r['same_bits_as_threads']}; {r['note']}")
    lines += [f"  note: {note}" for note in a["notes"]]
    t = a["target"]
    lines += [f"  target all-core batch >= {t['traj_target']:,.0f} traj/s: "
              f"{_verdict(t['traj_met'], t['applies'])} ({t['best']}: {t['traj_per_s']:,.0f} traj/s)",
              f"  target >= {t['speedup_scalar_target']:g}x the scalar-RHS solve_ivp loop (wall): "
              f"{_verdict(t['speedup_scalar_met'], t['applies'])} ({t['best']}: "
              f"{t['speedup_scalar']:.0f}x)",
              f"  target >= {t['speedup_target']:g}x the linalg.solve baseline (wall): "
              f"{_verdict(t['speedup_met'], t['applies'])} ({t['best']}: {t['speedup']:.0f}x)"]

    p = res["profile"]
    lines += ["", "Where a member's time goes (specialized kernel, 1 thread, "
              f"{p.get('n', 0)} members):"]
    if not p["available"]:
        lines.append(f"  {p['reason']}")
    else:
        us = 1e6
        tot = p["per_member_s"]
        lines += [f"  {'steps':<34}{p['steps_s'] * us:>9.1f} us {p['steps_s'] / tot:>6.1%}   "
                  f"({p['mean_steps']:.0f} steps, {p['per_step_s'] * 1e9:.0f} ns per step)",
                  f"  {'dense-output stages':<34}{p['dense_s'] * us:>9.1f} us "
                  f"{p['dense_s'] / tot:>6.1%}",
                  f"  {'sampling (' + str(p['samples']) + ' points)':<34}{p['sampling_s'] * us:>9.1f} us "
                  f"{p['sampling_s'] / tot:>6.1%}   ({p['per_sample_s'] * 1e9:.0f} ns per sample)",
                  f"  {'Python around the kernel':<34}{p['python_s'] * us:>9.1f} us "
                  f"{p['python_s'] / tot:>6.1%}",
                  f"  {'total per member':<34}{tot * us:>9.1f} us",
                  f"  of the steps: {p['nfev_steps']:.0f} RHS evaluations x "
                  f"{p['libm_per_eval_s'] * 1e9:.1f} ns of libm calls (4 sin/cos each) = "
                  f"{p['nfev_steps'] * p['libm_per_eval_s'] * us:.1f} us "
                  f"({p['nfev_steps'] * p['libm_per_eval_s'] / p['steps_s']:.0%} of the steps)"]

    sc = res["scaling"]
    lines += ["", f"Scaling: integrate_batch_summary (summaries, no trajectories), "
              f"{sc['threads']} threads, specialized"]
    lines.append(f"  {'members':>9}{'wall s':>9}{'traj/s':>10}{'us/member':>11}{'load':>7}"
                 f"{'runs':>6}")
    for r in sc["rows"]:
        lines.append(f"  {r['members']:>9}{r['wall_s']:>9.2f}{r['traj_per_s']:>10.0f}"
                     f"{r['per_member_s'] * 1e6:>11.1f}{r['load_average_1min']:>7.2f}"
                     f"{r.get('repeat', 1):>6}")
    lines.append(f"  time per member, largest / smallest: {sc['flatness']:.2f}")

    m = res["memory"]
    lines += ["", f"Memory: peak RSS of {m['members']} members (fresh process each; the float64 "
              f"samples alone are {m['trajectory_bytes_mb']:.0f} MB)"]
    for mode in ("trajectories", "summaries"):
        r = m[mode]
        lines.append(f"  {mode:<14}" + (f"{r['peak_mb']:>8.0f} MB = {r['peak_mb_per_1e4']:.0f} MB "
                                         f"per 10^4 members (process peak "
                                         f"{r['process_peak_mb']:.0f} MB); arrays alive at once "
                                         f"(tracemalloc peak) {r['numpy_peak_mb']:.0f} MB"
                                         if r["available"] else f"unavailable: {r['reason']}"))
    lines.append("  (peak RSS also counts what the allocator keeps after a chunk is freed; the "
                 "tracemalloc peak is what the code holds)")

    d = res["dask"]
    lines += ["", "Dask LocalCluster (2 single-thread workers, 127.0.0.1):"]
    if not d["available"]:
        lines.append(f"  {d['reason']}")
    else:
        walls = lambda k: ", ".join(f"{w:.2f}" for w in d[k])  # noqa: E731
        ts = d.get("task_stream") or {}
        lines += [f"  {d['members']} members, summaries, chunks of {d['chunk']} members as tasks;"
                  f" local and dask alternate {d['repeats']} times, the fastest of each shown",
                  f"  local all-core  {d['local_wall_s']:>8.2f} s {d['local_traj_per_s']:>9.0f} traj/s"
                  f"   ({d['local_threads']} threads; all runs {walls('local_walls_s')} s)",
                  f"  dask            {d['dask_wall_s']:>8.2f} s {d['dask_traj_per_s']:>9.0f} traj/s"
                  f"   (all runs {walls('dask_walls_s')} s)",
                  f"  excluded: cluster start {d['startup_s']:.1f} s, warm-up {d['warmup_s']:.1f} s "
                  "(imports, code identity, kernel compile in every process)"]
        if ts:
            lines.append(f"  fastest dask run: {ts['tasks']} tasks on {ts['workers']} workers, "
                         f"busy {ts['busy_share']:.0%} of wall x workers; task median "
                         f"{ts['median_task_s']:.3f} s, first {ts['first_task_s']:.3f} s; idle tail "
                         f"{ts['tail_s']:.3f} s; gaps between tasks {ts['gaps_s']:.3f} s")
        lines += [f"  same bits as the local run (every repetition): {d['identical']}",
                  f"  local / dask of each back-to-back pair, median: "
                  f"{d.get('paired_ratio_median', float('nan')):.2f} (the load's drift check)",
                  f"  target dask within {d['target_share']:.0%} of local all-core: "
                  f"{_verdict(d['met'], d['applies'], f'{N_DASK} members')} "
                  f"(dask / local = {d['ratio']:.2f})"]

    e = res["engines"]
    lines += ["", f"Engines at default settings: F = {e['case']['load_ratio']:g} F_flutter, "
              f"q0 = {tuple(e['case']['q0'])} rad, {e['case']['t_end']:g} s simulated",
              f"  {'engine[/integrator]':<24}{'step':>14}{'wall s':>9}{'s/sim s':>10}"
              f"{'max err vs exact':>18}"]
    for name, r in e["engines"].items():
        if not r["available"]:
            lines.append(f"  {name:<24}unavailable: {r['reason']}")
            continue
        step = (f"dt {r['dt']:g}" if r.get("step_kind", "fixed" if r["rtol"] is None else "adaptive")
                == "fixed" else f"rtol {_fmt(r['rtol'], 'g')}")
        lines.append(f"  {name:<24}{step:>14}{r['wall_s']:>9.3f}{_fmt(r['cost_per_sim_s'], '10.2e')}"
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
    lines += ["", f"benchmark wall time {res['wall_time']:.1f} s ("
              + ", ".join(f"{k} {v:.0f} s" for k, v in res["section_wall_s"].items()) + ")"]
    return "\n".join(lines)
