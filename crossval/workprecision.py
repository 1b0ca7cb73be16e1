"""Engine convergence and work-precision study (numerics only; plots live in ``crossval.plots``).

One canonical case (default: 10 s, q0 = (0.1, 0.1) rad, F at half the flutter load,
self-weight on) is run by every engine and every analytic integrator at a ladder of
settings:

* fixed-step engines (e.g. ``exudyn``, ``pybullet``, ``mujoco``) and RK4: a ladder of steps dt;
* adaptive engines (e.g. ``exudyn-tree``, ``pinocchio``): a ladder of tolerances rtol;
  each engine's default ladder is its class data (``Engine.study_ladder``);
* adaptive analytic integrators (DOP853, Radau): a ladder of tolerances rtol, each run on
  the integrator's own steps so that the mean step h = t_end / n_steps is known.

Each run's error is the largest angle error against the ``exact`` equations integrated
with DOP853 at rtol 1e-13 (dense output, evaluated at the run's own sample times):

    err = max over samples t_i and over j in {1, 2} of |q_j(t_i) - q_j^exact(t_i)|   (rad)

and its cost the wall-clock time of the simulate call (s), best of ``repeats``.

Every run is one task: serially in this process, over worker processes (``jobs``) or on a
Dask cluster (``scheduler``), with the same results but for the timing fields. Timing
stays honest under concurrency by ``TIMING_RULE``: each run is timed in the process that
runs it, one run per process, at most one process per core (``check_jobs``); its CPU time
is stored beside its wall time, and the study stores how the runs were spread and the
load average (``timing``), so a figure read from it says what it was measured under.

The observed order p is the least-squares slope of log err against log x over the
runs that finished and lie above the reference's own error floor, err ~ C x^p, where
x is the quantity the declared order refers to: dt (fixed-step engines, RK4, order
``engine.order`` / ``ORDER["RK4"]``), rtol (adaptive engines, ``engine.order``), or the
mean step h (DOP853, Radau, ``ORDER[method]``, the order of the method in its step).

An engine that cannot be imported, is not ready, or raises is recorded as unavailable
with the reason; the study goes on with the others.
"""

from __future__ import annotations

import functools
import math
import time
import traceback
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from models.column import DEFAULT_COLUMN, ColumnParams, ColumnState, ParameterError, check_real
from crossval.serialize import jsonable
from crossval.study_results import WorkPrecisionStudy
from models.engines import ENGINES, engine_classes
from models.settings import RunSettings
from models.trajectory import Trajectory

#: the typed result of ``run_workprecision`` (the content of workprecision.json)
RESULT_CLASS = WorkPrecisionStudy

#: engines studied, in the order reports list them: the registry (built-ins, then plug-ins)
ENGINE_NAMES = tuple(ENGINES)
#: analytic integrators studied
INTEGRATOR_NAMES = ("DOP853", "Radau", "RK4")

#: reference: the exact equations with DOP853 at this tolerance (the engines' convergence study)
REFERENCE_RTOL = 1e-13
REFERENCE_ATOL = 1e-15
#: points whose error is below this multiple of the reference's error floor are not fitted
FLOOR_FACTOR = 10.0



def default_engine_ladders(names=None) -> tuple[dict, dict]:
    """(steps, tolerances): each importable engine's study ladder (``Engine.study_ladder``,
    else its test ``ladder``), in ``steps`` for fixed-step engines (s), in ``tolerances``
    for adaptive ones. Each spans the engine's default setting."""
    dts, rtols = {}, {}
    for name, cls in engine_classes(names).items():
        ladder = tuple(cls.study_ladder or cls.ladder_for())
        if ladder:  # an engine without one must be given a ladder in the config
            (dts if cls.step_kind == "fixed" else rtols)[name] = ladder
    return dts, rtols


def _ladder(field_name: str, values, *, upper: float | None = None) -> tuple[float, ...]:
    try:
        vals = tuple(values)
    except TypeError:
        raise ParameterError(field_name, values, "must be a list of positive numbers") from None
    if not vals:
        raise ParameterError(field_name, values, "must be a non-empty list of positive numbers")
    return tuple(check_real(field_name, v, lower=0.0, upper=upper) for v in vals)


@dataclass(frozen=True, kw_only=True)
class WorkPrecisionConfig:
    """What the study runs (validated at construction).

    t_end        : s, duration of the canonical run
    q0, qdot0    : rad, rad/s, initial state
    load_ratio   : F / flutter load (0 to 1: the straight column stays stable); None: keep
                   the F of ``params``
    params       : the column (its F is replaced by load_ratio x flutter load)
    engines      : engine names to study (a subset of ENGINE_NAMES)
    engine_dts   : s, step ladder of each fixed-step engine (merged over its class data,
                   ``default_engine_ladders``)
    engine_rtols : rtol ladder of each adaptive engine (likewise)
    dop853_rtols, radau_rtols : rtol ladders of the adaptive analytic integrators
    rk4_dts      : s, step ladder of the fixed-step RK4 integrator
    dt_out       : s, output grid of the adaptive engines
    repeats      : wall time is the best of this many runs of each setting
    """

    t_end: float = 10.0
    q0: tuple[float, float] = (0.1, 0.1)
    qdot0: tuple[float, float] = (0.0, 0.0)
    load_ratio: float | None = 0.5
    params: ColumnParams = DEFAULT_COLUMN
    engines: tuple[str, ...] = ENGINE_NAMES
    engine_dts: dict = field(default_factory=dict)
    engine_rtols: dict = field(default_factory=dict)
    dop853_rtols: tuple[float, ...] = (1e-4, 1e-6, 1e-8, 1e-10, 1e-12)
    radau_rtols: tuple[float, ...] = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
    rk4_dts: tuple[float, ...] = (1e-2, 5e-3, 2.5e-3, 1.25e-3)
    dt_out: float = 0.01
    repeats: int = 1

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("t_end", check_real("t_end", self.t_end, lower=0.0, unit="s"))
        if self.load_ratio is not None:
            set_("load_ratio", check_real("load_ratio", self.load_ratio, lower=0.0,
                                           strict=False, upper=1.0))
        ColumnState(q=self.q0, qdot=self.qdot0)  # validates both vectors
        set_("q0", tuple(float(v) for v in self.q0))
        set_("qdot0", tuple(float(v) for v in self.qdot0))
        if not isinstance(self.params, ColumnParams):
            raise ParameterError("params", self.params, "must be a ColumnParams")
        engines = tuple(self.engines)
        for name in engines:
            if name not in ENGINE_NAMES:
                raise ParameterError("engines", name, f"must be among {', '.join(ENGINE_NAMES)}")
        set_("engines", engines)
        default_dts, default_rtols = default_engine_ladders(engines)
        for name, defaults, upper in (("engine_dts", default_dts, self.t_end),
                                      ("engine_rtols", default_rtols, 0.1)):
            given = getattr(self, name)
            if not isinstance(given, dict):
                raise ParameterError(name, given, "must be a table engine -> list of numbers")
            merged = {**defaults, **given}  # a table that names some engines keeps the others
            set_(name, {k: _ladder(f"{name}[{k}]", v, upper=upper) for k, v in merged.items()})
        set_("dop853_rtols", _ladder("dop853_rtols", self.dop853_rtols, upper=0.1))
        set_("radau_rtols", _ladder("radau_rtols", self.radau_rtols, upper=0.1))
        set_("rk4_dts", _ladder("rk4_dts", self.rk4_dts, upper=self.t_end))
        set_("dt_out", check_real("dt_out", self.dt_out, lower=0.0, upper=self.t_end, unit="s"))
        if isinstance(self.repeats, bool) or not isinstance(self.repeats, int) or self.repeats < 1:
            raise ParameterError("repeats", self.repeats, "must be an integer >= 1")

    def case_params(self) -> ColumnParams:
        """The column of the canonical case: F = load_ratio x flutter load."""
        from reference.stability import flutter_load
        if self.load_ratio is None:
            return self.params
        base = self.params.with_(F=0.0)
        fl = flutter_load(base)
        if fl is None:
            raise ParameterError("params", self.params.as_dict(),
                                 "must have a flutter load (gamma < 2/3)")
        return base.with_(F=self.load_ratio * fl)

    def state0(self) -> ColumnState:
        return ColumnState(q=self.q0, qdot=self.qdot0)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["params"] = self.params.as_dict()
        return d


#: the keys a ``[workprecision]`` suite section may set (besides ``params``)
CONFIG_KEYS = tuple(f for f in WorkPrecisionConfig.__dataclass_fields__ if f != "params")


def validate_config(config: dict | None, params: ColumnParams | None = None
                    ) -> WorkPrecisionConfig:
    """A ``WorkPrecisionConfig`` from a plain dict (a suite's ``[workprecision]`` table).

    Unknown keys raise ``ParameterError`` naming the key. When ``params`` carries a load
    (F > 0) and the dict sets no ``load_ratio``, that F is kept (load_ratio None).
    """
    raw = dict(config or {})
    for key in raw:
        if key not in CONFIG_KEYS:
            raise ParameterError(key, raw[key], f"unknown key; allowed: {', '.join(CONFIG_KEYS)}")
    kw = {}
    for key, value in raw.items():
        if key in ("q0", "qdot0", "engines"):
            kw[key] = tuple(value) if isinstance(value, (list, tuple)) else value
        else:
            kw[key] = value
    if params is not None:
        kw["params"] = params
        if params.F > 0 and "load_ratio" not in raw:
            kw["load_ratio"] = None
    return WorkPrecisionConfig(**kw)


# -- the reference ------------------------------------------------------------------
@dataclass(frozen=True)
class ReferenceSolution:
    """The exact equations integrated with DOP853 at ``rtol``; callable on any times (s)."""

    sol: object
    rtol: float
    atol: float
    wall_time: float
    n_steps: int

    def __call__(self, t) -> np.ndarray:
        """(n, 4) reference states [q1, q2, q1dot, q2dot] at the times t."""
        return np.asarray(self.sol(np.asarray(t, dtype=float))).T


def reference_solution(params: ColumnParams, state0: ColumnState, t_end: float,
                       rtol: float = REFERENCE_RTOL, atol: float = REFERENCE_ATOL
                       ) -> ReferenceSolution:
    """The ``exact`` model (Eq. D7) with DOP853 and its dense output (order 7) on [0, t_end]."""
    from reference.models import get_model
    model = get_model("exact")(params)
    start = time.perf_counter()
    sol = solve_ivp(model.rhs, (0.0, t_end), state0.y, method="DOP853", rtol=rtol, atol=atol,
                    dense_output=True)
    wall = time.perf_counter() - start
    if sol.status != 0:
        raise RuntimeError(f"reference DOP853 at rtol {rtol:g} failed: {sol.message}")
    return ReferenceSolution(sol.sol, rtol, atol, wall, len(sol.t) - 1)


def max_angle_error(traj: Trajectory, reference: ReferenceSolution) -> float:
    """max_i max_j |q_j(t_i) - q_j^ref(t_i)| (rad) over the run's own samples."""
    ref = reference(traj.t)[:, :2]
    return float(np.max(np.abs(traj.q - ref)))


def fit_order(x, err) -> float | None:
    """Least-squares slope p of log err = log C + p log x (None with fewer than 2 points)."""
    x = np.asarray(x, dtype=float)
    err = np.asarray(err, dtype=float)
    keep = (x > 0) & (err > 0) & np.isfinite(err)
    if np.count_nonzero(keep) < 2 or np.ptp(np.log(x[keep])) == 0:
        return None
    return float(np.polyfit(np.log(x[keep]), np.log(err[keep]), 1)[0])


# -- running one setting ---------------------------------------------------------------
def _timed(run, repeats: int):
    """(trajectory, least wall time, least CPU time of this process, in s) of ``run()``
    called ``repeats`` times."""
    best, best_cpu, traj = math.inf, math.inf, None
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        traj = run()
        best = min(best, time.perf_counter() - start)
        best_cpu = min(best_cpu, time.process_time() - cpu)
    return traj, best, best_cpu


def _point(setting: float, traj: Trajectory, wall: float, cpu: float,
           reference: ReferenceSolution, t_end: float) -> dict:
    n_steps = max(len(traj.t) - 1, 1)
    return {
        "setting": setting,
        "dt": traj.settings.get("dt"),
        "rtol": traj.settings.get("rtol"),
        "mean_step": t_end / n_steps,
        "n_samples": int(len(traj.t)),
        "max_err": max_angle_error(traj, reference) if len(traj.t) else None,
        "wall_time": wall,
        "cpu_time": cpu,
        "engine_wall_time": traj.wall_time,
        "status": traj.status,
        "message": traj.message,
        "t_fail": traj.t_fail,
    }


#: the fields of a point (and of the study) that are measurements of time, not results:
#: the only ones allowed to differ between a serial and a parallel run of the study
TIMING_FIELDS = ("wall_time", "cpu_time", "engine_wall_time", "timing")


def _fit(series: dict, floor: float) -> dict:
    """Add the fitted order over the finished runs above FLOOR_FACTOR x the reference floor."""
    axis = series["axis"]
    pts = [p for p in series["points"]
           if p["status"] == "ok" and p["max_err"] is not None
           and p["max_err"] > FLOOR_FACTOR * floor]
    series["fitted_order"] = fit_order([p[axis] for p in pts], [p["max_err"] for p in pts])
    series["fit_points"] = len(pts)
    return series


@functools.lru_cache(maxsize=4)
def _worker_reference(case: ColumnParams, q0: tuple, qdot0: tuple, t_end: float
                      ) -> ReferenceSolution:
    """The reference of the case, computed once per process (each worker of a parallel run
    computes its own: the same deterministic DOP853 run, so the same numbers)."""
    return reference_solution(case, ColumnState(q=q0, qdot=qdot0), t_end)


@dataclass(frozen=True)
class PointTask:
    """One run of the study: series ``name`` (an engine, or an analytic integrator when
    ``kind`` is "integrator") at setting ``value``; everything a worker process needs."""

    kind: str
    name: str
    value: float
    config: WorkPrecisionConfig
    case: ColumnParams

    def settings(self, fixed: bool) -> RunSettings:
        c = self.config
        if self.kind == "integrator":
            return (RunSettings(t_end=c.t_end, dt=self.value, method=self.name) if fixed else
                    RunSettings(t_end=c.t_end, rtol=self.value, atol=self.value * 1e-2,
                                method=self.name))
        return (RunSettings(t_end=c.t_end, dt=self.value) if fixed else
                RunSettings(t_end=c.t_end, dt=c.dt_out, rtol=self.value))


def run_point(task: PointTask) -> dict:
    """One point of the study (``_point``), or {"exception": why} when the engine raised.
    Module-level: it is what worker processes (joblib, Dask) run."""
    c = task.config
    reference = _worker_reference(task.case, c.q0, c.qdot0, c.t_end)
    state0 = c.state0()
    if task.kind == "integrator":
        from reference.integrate import integrate
        from reference.models import get_model
        model = get_model("exact")(task.case)
        settings = task.settings(task.name == "RK4")
        traj, wall, cpu = _timed(lambda: integrate(model, state0, settings), c.repeats)
        return _point(task.value, traj, wall, cpu, reference, c.t_end)
    from models.engines import get_engine
    engine = get_engine(task.name)()
    settings = task.settings(engine.step_kind == "fixed")
    try:
        traj, wall, cpu = _timed(lambda: engine.simulate(task.case, state0, settings), c.repeats)
        return _point(task.value, traj, wall, cpu, reference, c.t_end)
    except Exception as exc:
        return {"exception": f"{type(exc).__name__}: {exc}; "
                             f"{traceback.format_exc(limit=1).splitlines()[-1]}"}


def _integrator_series(method: str) -> dict:
    from reference.integrate import ORDER
    fixed = method == "RK4"
    return {"name": method, "kind": "integrator", "model": "exact", "available": True,
            "reason": "", "step_kind": "fixed" if fixed else "adaptive",
            "axis": "dt" if fixed else "mean_step", "setting_name": "dt" if fixed else "rtol",
            "declared_order": ORDER[method], "points": []}


def _engine_series(name: str, config: WorkPrecisionConfig) -> tuple[dict, tuple]:
    """The series of engine ``name`` without its points, and its ladder (empty when the
    engine is unavailable or has none: the reason is in the series)."""
    series = {"name": name, "kind": "engine", "available": False, "reason": "", "points": []}
    try:
        from models.engines import get_engine
        cls = get_engine(name)
        engine = cls()
    except Exception as exc:  # not built yet, import error, refuses to construct
        series["reason"] = f"{type(exc).__name__}: {exc}"
        return series, ()
    fixed = engine.step_kind == "fixed"
    ladder = (config.engine_dts if fixed else config.engine_rtols).get(name)
    series.update(step_kind=engine.step_kind, axis="dt" if fixed else "rtol",
                  setting_name="dt" if fixed else "rtol", declared_order=float(engine.order),
                  description=getattr(engine, "description", ""),
                  default_setting=engine.default_dt if fixed else engine.default_rtol)
    if not ladder:
        series["reason"] = f"no {'dt' if fixed else 'rtol'} ladder configured for {name}"
        return series, ()
    return series, tuple(ladder)


def _fill(series: dict, ladder, points: list) -> dict:
    """Put the points (in ladder order) into an engine series; the first run that raised
    makes the series unavailable with its reason (and no points), as a serial run that
    stopped there would."""
    for value, pt in zip(ladder, points):
        if "exception" in pt:
            head, _, tail = pt["exception"].partition(": ")
            series["reason"] = f"{head} at {series['setting_name']} = {value:g}: {tail}"
            series["points"] = []
            return series
        series["points"].append(pt)
    series["available"] = True
    return series


def _concurrency(jobs: int, scheduler) -> dict:
    """How the runs were spread (stored as the study's ``timing``, never compared)."""
    import os
    cores = os.cpu_count() or 1
    backend = "dask" if scheduler is not None else ("joblib" if jobs > 1 else "serial")
    runs = 1 if backend == "serial" else jobs
    if backend == "dask":     # the cluster's worker threads (None when it cannot say)
        try:
            runs = int(sum(scheduler.nthreads().values()))
        except Exception:     # an address, or a cluster that does not answer: unknown
            runs = None
    return {"backend": backend, "concurrent_runs": runs,
            "cores": cores, "load_average_start": round(os.getloadavg()[0], 2),
            "rule": TIMING_RULE}


#: how the cost axis stays honest when runs are concurrent (stored with every result)
TIMING_RULE = ("each run is timed where it runs (least wall and CPU time of its repeats), "
               "one run per worker process and at most one worker per core, so no two timed "
               "runs share a core; on a Dask cluster one run per worker thread, as many at "
               "once as concurrent_runs (whether they share cores is the cluster's setup); "
               "wall_time is the cost axis, cpu_time its witness (a wall time well above the "
               "CPU time means the run waited for a core)")


def check_jobs(jobs, scheduler=None) -> int:
    """Worker processes of the study: an integer from 1 to the number of cores (more would
    put two timed runs on one core). A Dask ``scheduler`` brings its own workers."""
    import os
    cores = os.cpu_count() or 1
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= cores:
        raise ParameterError("jobs", jobs, f"must be an integer from 1 to {cores} (the cores: "
                             "two timed runs on one core would distort the cost axis)")
    return jobs


def run_workprecision(params: ColumnParams | None = None,
                      config: WorkPrecisionConfig | dict | None = None, *, jobs: int = 1,
                      scheduler=None) -> WorkPrecisionStudy:
    """Run the study; returns the typed content of ``workprecision.json``.

    ``config``: a ``WorkPrecisionConfig`` or a plain dict (``validate_config``).
    ``params`` (if given) replaces ``config.params``: the column whose F is set to
    ``config.load_ratio`` x its flutter load (or kept, see ``validate_config``).
    ``jobs``: worker processes for the runs (1 to the number of cores, ``check_jobs``),
    or the Dask cluster at ``scheduler``; how and where the runs went does not change any
    result but the timing fields (``TIMING_FIELDS``; the rule in ``TIMING_RULE``).
    """
    from dataclasses import replace
    if scheduler is None:
        jobs = check_jobs(jobs)
    if not isinstance(config, WorkPrecisionConfig):
        config = validate_config(config, params)
    elif params is not None:
        config = replace(config, params=params)
    start = time.perf_counter()
    case = config.case_params()
    state0 = config.state0()
    reference = _worker_reference(case, config.q0, config.qdot0, config.t_end)
    # the reference's own error floor: its distance from the same run at 10x the tolerance
    # estimates the error of that looser run, an upper estimate of the reference's own
    looser = reference_solution(case, state0, config.t_end, rtol=10 * REFERENCE_RTOL,
                                atol=10 * REFERENCE_ATOL)
    t_check = np.linspace(0.0, config.t_end, 2001)
    floor = float(np.max(np.abs(looser(t_check)[:, :2] - reference(t_check)[:, :2])))

    # every run of every series is one task: run where ``jobs``/``scheduler`` say, each
    # timed where it runs (TIMING_RULE); results come back in task order
    plan, tasks = [], []
    for name in config.engines:
        s, ladder = _engine_series(name, config)
        plan.append((s, ladder))
        tasks += [PointTask("engine", name, v, config, case) for v in ladder]
    ladders = {"DOP853": config.dop853_rtols, "Radau": config.radau_rtols, "RK4": config.rk4_dts}
    for method in INTEGRATOR_NAMES:
        plan.append((_integrator_series(method), tuple(ladders[method])))
        tasks += [PointTask("integrator", method, v, config, case) for v in ladders[method]]
    timing = _concurrency(jobs, scheduler)
    from crossval import progress
    from crossval.executor import map_tasks
    done = []
    # in chunks of two runs per worker, so that the progress line moves as runs finish
    chunk = 1 if scheduler is None and jobs == 1 else 2 * jobs
    with progress.steps(len(tasks), "run") as step:
        for i in range(0, len(tasks), chunk):
            part = tasks[i:i + chunk]
            done += map_tasks(run_point, part, jobs=jobs, scheduler=scheduler,
                              name="workprecision-run")
            step(len(part))
    points = iter(done)
    series = []
    for s, ladder in plan:
        got = [next(points) for _ in ladder]
        if s["kind"] == "integrator":
            s["points"] = got
        elif ladder:                   # an engine without a ladder is unavailable already
            _fill(s, ladder, got)
        series.append(s)
    timing["load_average_end"] = round(__import__("os").getloadavg()[0], 2)
    for s in series:
        if s["available"]:
            _fit(s, floor)
    from reference.stability import flutter_load
    fl = flutter_load(case.with_(F=0.0))
    return WorkPrecisionStudy.from_dict(jsonable({
        "case": {
            "description": (f"{config.t_end:g} s, q0 = ({config.q0[0]:g}, {config.q0[1]:g}) rad, "
                            f"F = {case.F / fl if fl else 0:.3g} x flutter load, "
                            f"{'self-weight on' if case.g > 0 else 'no self-weight'}"),
            "params": case.as_dict(), "f": case.f, "gamma": case.gamma,
            "load_ratio": case.F / fl if fl else None, "flutter_load": fl,
            "q0": list(config.q0), "qdot0": list(config.qdot0), "t_end": config.t_end,
        },
        "reference": {"model": "exact", "method": "DOP853", "rtol": reference.rtol,
                      "atol": reference.atol, "n_steps": reference.n_steps,
                      "wall_time": reference.wall_time, "error_floor": floor,
                      "floor_factor": FLOOR_FACTOR},
        "error_definition": "max over samples and over q1, q2 of |q - q_exact| (rad)",
        "config": config.as_dict(),
        "series": series,
        "timing": timing,
        "wall_time": time.perf_counter() - start,
        "units": {"max_err": "rad", "wall_time": "s", "dt": "s", "mean_step": "s", "rtol": "-"},
    }), "work-precision study")
