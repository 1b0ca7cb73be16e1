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

The observed order p is the least-squares slope of log err against log x over the
runs that finished and lie above the reference's own error floor, err ~ C x^p, where
x is the quantity the declared order refers to: dt (fixed-step engines, RK4, order
``engine.order`` / ``ORDER["RK4"]``), rtol (adaptive engines, ``engine.order``), or the
mean step h (DOP853, Radau, ``ORDER[method]``, the order of the method in its step).

An engine that cannot be imported, is not ready, or raises is recorded as unavailable
with the reason; the study goes on with the others.
"""

from __future__ import annotations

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
    """(trajectory, best wall time in s) of ``run()`` called ``repeats`` times."""
    best, traj = math.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        traj = run()
        best = min(best, time.perf_counter() - start)
    return traj, best


def _point(setting: float, traj: Trajectory, wall: float, reference: ReferenceSolution,
           t_end: float) -> dict:
    n_steps = max(len(traj.t) - 1, 1)
    return {
        "setting": setting,
        "dt": traj.settings.get("dt"),
        "rtol": traj.settings.get("rtol"),
        "mean_step": t_end / n_steps,
        "n_samples": int(len(traj.t)),
        "max_err": max_angle_error(traj, reference) if len(traj.t) else None,
        "wall_time": wall,
        "engine_wall_time": traj.wall_time,
        "status": traj.status,
        "message": traj.message,
        "t_fail": traj.t_fail,
    }


def _fit(series: dict, floor: float) -> dict:
    """Add the fitted order over the finished runs above FLOOR_FACTOR x the reference floor."""
    axis = series["axis"]
    pts = [p for p in series["points"]
           if p["status"] == "ok" and p["max_err"] is not None
           and p["max_err"] > FLOOR_FACTOR * floor]
    series["fitted_order"] = fit_order([p[axis] for p in pts], [p["max_err"] for p in pts])
    series["fit_points"] = len(pts)
    return series


def _integrator_series(method: str, ladder, params, state0, t_end, reference, repeats) -> dict:
    from reference.integrate import ORDER, integrate
    from reference.models import get_model
    model = get_model("exact")(params)
    fixed = method == "RK4"
    series = {"name": method, "kind": "integrator", "model": "exact", "available": True,
              "reason": "", "step_kind": "fixed" if fixed else "adaptive",
              "axis": "dt" if fixed else "mean_step", "setting_name": "dt" if fixed else "rtol",
              "declared_order": ORDER[method], "points": []}
    for value in ladder:
        settings = (RunSettings(t_end=t_end, dt=value, method=method) if fixed else
                    RunSettings(t_end=t_end, rtol=value, atol=value * 1e-2, method=method))
        traj, wall = _timed(lambda: integrate(model, state0, settings), repeats)
        series["points"].append(_point(value, traj, wall, reference, t_end))
    return series


def _engine_series(name: str, config: WorkPrecisionConfig, params, state0, reference) -> dict:
    series = {"name": name, "kind": "engine", "available": False, "reason": "", "points": []}
    try:
        from models.engines import get_engine
        cls = get_engine(name)
        engine = cls()
    except Exception as exc:  # not built yet, import error, refuses to construct
        series["reason"] = f"{type(exc).__name__}: {exc}"
        return series
    fixed = engine.step_kind == "fixed"
    ladder = (config.engine_dts if fixed else config.engine_rtols).get(name)
    series.update(step_kind=engine.step_kind, axis="dt" if fixed else "rtol",
                  setting_name="dt" if fixed else "rtol", declared_order=float(engine.order),
                  description=getattr(engine, "description", ""),
                  default_setting=engine.default_dt if fixed else engine.default_rtol)
    if not ladder:
        series["reason"] = f"no {'dt' if fixed else 'rtol'} ladder configured for {name}"
        return series
    try:
        for value in ladder:
            settings = (RunSettings(t_end=config.t_end, dt=value) if fixed else
                        RunSettings(t_end=config.t_end, dt=config.dt_out, rtol=value))
            traj, wall = _timed(lambda: engine.simulate(params, state0, settings), config.repeats)
            series["points"].append(_point(value, traj, wall, reference, config.t_end))
    except Exception as exc:
        series["reason"] = (f"{type(exc).__name__} at {series['setting_name']} = {value:g}: "
                            f"{exc}; {traceback.format_exc(limit=1).splitlines()[-1]}")
        series["points"] = []
        return series
    series["available"] = True
    return series


def run_workprecision(params: ColumnParams | None = None,
                      config: WorkPrecisionConfig | dict | None = None) -> WorkPrecisionStudy:
    """Run the study; returns the typed content of ``workprecision.json``.

    ``config``: a ``WorkPrecisionConfig`` or a plain dict (``validate_config``).
    ``params`` (if given) replaces ``config.params``: the column whose F is set to
    ``config.load_ratio`` x its flutter load (or kept, see ``validate_config``).
    """
    from dataclasses import replace
    if not isinstance(config, WorkPrecisionConfig):
        config = validate_config(config, params)
    elif params is not None:
        config = replace(config, params=params)
    start = time.perf_counter()
    case = config.case_params()
    state0 = config.state0()
    reference = reference_solution(case, state0, config.t_end)
    # the reference's own error floor: its distance from the same run at 10x the tolerance
    # estimates the error of that looser run, an upper estimate of the reference's own
    looser = reference_solution(case, state0, config.t_end, rtol=10 * REFERENCE_RTOL,
                                atol=10 * REFERENCE_ATOL)
    t_check = np.linspace(0.0, config.t_end, 2001)
    floor = float(np.max(np.abs(looser(t_check)[:, :2] - reference(t_check)[:, :2])))

    from crossval import progress
    series = []
    ladders = {"DOP853": config.dop853_rtols, "Radau": config.radau_rtols, "RK4": config.rk4_dts}
    with progress.steps(len(config.engines) + len(INTEGRATOR_NAMES), "series") as step:
        for name in config.engines:
            series.append(_engine_series(name, config, case, state0, reference))
            step()
        for method in INTEGRATOR_NAMES:
            series.append(_integrator_series(method, ladders[method], case, state0,
                                             config.t_end, reference, config.repeats))
            step()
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
        "wall_time": time.perf_counter() - start,
        "units": {"max_err": "rad", "wall_time": "s", "dt": "s", "mean_step": "s", "rtol": "-"},
    }), "work-precision study")
