"""``crossval bench engines``: each engine's glue factor -- the wall time per step of the
adapter (``Engine.simulate``, everything included: build, stepping, recording, checks,
conversion) over the engine's native cost per step on the same model, measured by the
engine's own fastest path:

* MuJoCo: ``mujoco.rollout`` of the built model from the same state (constant control);
* Exudyn (both builds): the solver with sensors (``storeInternal``) and no Python callback;
* PyBullet: ``stepSimulation`` alone in a loop (no loads written, nothing read back);
* Pinocchio: ``pin.aba`` alone, times the right-hand-side evaluations per step of the run.

Every engine at its default integrator and step on the canonical case (F = 0.5 F_flutter,
q0 = (0.1, 0.1) rad) over ``T_END`` s; the adapter, the native path and the reference path
are run in alternation ``REPEAT`` times after a warm-up (more rounds for runs of a few
milliseconds, see ``MIN_TIMED``) and each figure is the least of its runs (the runs
least disturbed by a shared machine, a drift of its load hitting all paths alike); the
load average at the start and end. MuJoCo and both Exudyn builds also run their per-step
Python reference paths (``stepping="loop"``, ``recording="callback"``) in the same run: the
glue the native paths removed. The native Exudyn path stores q and q' only; the tree's
adapter also stores q'' (its dense output needs it), so its glue factor includes that third
sensor. Target: glue factor <= ``TARGET_GLUE`` for MuJoCo and Exudyn (MET / NOT MET); the
others are stated.
"""

from __future__ import annotations

import os
import time

import numpy as np

from crossval.bench.common import ENGINE_CASE

T_END = 2.0             # s simulated per run
T_END_QUICK = 0.5
REPEAT = 5
#: a path whose run takes milliseconds is repeated until the adapter has run this long in
#: all (at most MAX_REPEAT rounds): on a shared machine the least of 5 runs of 10 ms each
#: still carries other processes' slices, the least of 50 rarely does
MIN_TIMED = 0.5
MAX_REPEAT = 50
TARGET_GLUE = 2.0
#: engines the glue target applies to
TARGETED = ("mujoco", "exudyn", "exudyn-tree")


def _case():
    from models.column import ColumnParams, ColumnState
    from reference.stability import flutter_load
    base = ColumnParams()
    return base.with_(F=ENGINE_CASE["load_ratio"] * flutter_load(base)), ColumnState(q=ENGINE_CASE["q0"])


def _steps(traj) -> int:
    s = traj.settings
    for key in ("accepted_steps", "steps"):
        if key in s:
            return int(s[key])
    return len(traj.t) - 1


def _native_mujoco(params, state0, settings, steps):
    """One native run: ``mujoco.rollout`` of the built model, ``steps`` steps (timed)."""
    import mujoco
    from mujoco import rollout
    from models.engines.mujoco_column import MujocoColumnBuild
    b = MujocoColumnBuild(params, state0, settings.dt)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.empty(mujoco.mj_stateSize(b.model, spec))
    mujoco.mj_getState(b.model, b.data, x0, spec)
    ctrl = b.data.ctrl.reshape(1, 1, -1).copy()

    def run():
        b.model.opt.timestep = settings.dt
        t0 = time.perf_counter()
        rollout.rollout(b.model, b.data, x0, ctrl, nstep=steps)
        return time.perf_counter() - t0
    return run, "mujoco.rollout"


def _native_exudyn(engine, params, state0, settings):
    """One native run: the solver with sensors and no Python callback (the solve timed)."""
    import exudyn as exu
    from exudyn.itemInterface import SensorNode
    from models.engines._exudyn_common import SensorRecorder

    def run():
        if engine.name == "exudyn":
            from models.engines.exudyn_redundant import RedundantModel
            model = RedundantModel(params, state0, engine.tip_load)
            nodes = model.nodes
            ss = engine.simulation_settings(settings.t_end, settings.dt)
            kind = exu.DynamicSolverType.TrapezoidalIndex2
        else:
            from models.engines.exudyn_tree import TreeModel
            model = TreeModel(params, state0, engine.tip_load, assemble=False)
            nodes = [model.node]
            rtol, atol = engine.tolerances(settings)
            ss = engine.simulation_settings(settings.t_end, rtol, atol, params.time_scale)
            kind = exu.DynamicSolverType.DOPRI5
        mbs = model.mbs
        for node in nodes:
            for ov in (exu.OutputVariableType.Coordinates, exu.OutputVariableType.Coordinates_t):
                mbs.AddSensor(SensorNode(nodeNumber=node, storeInternal=True, writeToFile=False,
                                         outputVariableType=ov))
        mbs.Assemble()
        SensorRecorder.sensor_settings(ss)
        t0 = time.perf_counter()
        mbs.SolveDynamic(ss, solverType=kind)
        return time.perf_counter() - t0
    return run, "SolveDynamic with sensors, no Python callback"


def _native_pybullet(params, state0, settings, steps):
    """One native run: ``stepSimulation`` alone, ``steps`` times (a client kept open)."""
    import pybullet as p
    from models.engines.pybullet_column import PyBulletColumnBuild
    b = PyBulletColumnBuild(params, state0, settings.dt)
    cid = b.client

    def run():
        t0 = time.perf_counter()
        for _ in range(steps):
            p.stepSimulation(physicsClientId=cid)
        return time.perf_counter() - t0
    return run, "stepSimulation alone (Python loop)", b.close


def _native_pinocchio(engine, params, state0, settings, traj):
    """One native run: ``pin.aba`` alone as many times as the run evaluated its dynamics."""
    import pinocchio as pin
    from models.engines.pinocchio_column import PinocchioColumnBuild, _BuildAsModel
    from reference.integrate import integrate
    build = PinocchioColumnBuild(params, engine.tip_load, state0)
    calls = [0]
    rhs = build.rhs

    def counted(t, y):
        calls[0] += 1
        return rhs(t, y)
    model = _BuildAsModel(build)
    model.rhs = counted
    integrate(model, state0, settings)
    theta = np.diff(np.asarray(state0.q, float), prepend=0.0)
    omega = np.zeros_like(theta)
    tau = -params.k * theta
    n = calls[0]

    def run():
        t0 = time.perf_counter()
        for _ in range(n):
            pin.aba(build.model, build.data, theta, omega, tau, build.fext)
        return time.perf_counter() - t0
    return run, f"pin.aba alone x {n / max(_steps(traj), 1):.1f} evaluations per step"


def _row(name, cls, params, state0, repeat):
    """The adapter, the native path and (MuJoCo, Exudyn) the per-step reference path, timed
    in alternation ``repeat`` times (a drift of the machine's load hits all three alike);
    the least of each."""
    from models.settings import RunSettings
    engine = cls()
    settings = engine.resolve(RunSettings(t_end=ENGINE_T))
    traj = engine.simulate(params, state0, settings)         # warm-up (imports, compile)
    steps = max(_steps(traj), 1)
    row = {"available": True, "integrator": engine.integrator or engine.description.split(";")[-1].strip(),
           "setting": f"dt {settings.dt:g}" if engine.step_kind == "fixed" else f"rtol {settings.rtol:g}",
           "steps": steps, "status": traj.status}

    def timed(fn):
        def run():
            t0 = time.perf_counter()
            fn()
            return time.perf_counter() - t0
        return run
    runs = {"adapter": timed(lambda: engine.simulate(params, state0, settings))}
    close = None
    if name == "mujoco":
        runs["native"], row["native"] = _native_mujoco(params, state0, settings, steps)
        runs["reference"] = timed(lambda: engine.simulate(params, state0, settings, stepping="loop"))
        row["reference"] = "mj_step per Python call"
    elif name in ("exudyn", "exudyn-tree"):
        runs["native"], row["native"] = _native_exudyn(engine, params, state0, settings)
        runs["reference"] = timed(lambda: engine.simulate(params, state0, settings,
                                                          recording="callback"))
        row["reference"] = "Python post-step recorder"
    elif name == "pybullet":
        runs["native"], row["native"], close = _native_pybullet(params, state0, settings, steps)
    elif name == "pinocchio":
        runs["native"], row["native"] = _native_pinocchio(engine, params, state0, settings, traj)
    else:
        row["native"] = "no native path measured"
    best = {k: float("inf") for k in runs}
    done, spent = 0, 0.0
    try:
        # at least ``repeat`` rounds; short runs (a few ms: one scheduler slice) get more
        # rounds, until the adapter has run MIN_TIMED s in all or MAX_REPEAT rounds
        while done < repeat or (spent < MIN_TIMED and done < MAX_REPEAT):
            for k, fn in runs.items():
                took = fn()
                best[k] = min(best[k], took)
                if k == "adapter":
                    spent += took
            done += 1
    finally:
        if close is not None:
            close()
    row["rounds"] = done
    row["adapter_s_per_step"] = best["adapter"] / steps
    row["native_s_per_step"] = best["native"] / steps if "native" in best else None
    if "reference" in best:
        row["reference_s_per_step"] = best["reference"] / steps
    nat = row["native_s_per_step"]
    row["glue_factor"] = row["adapter_s_per_step"] / nat if nat else None
    if row.get("reference_s_per_step"):
        row["reference_glue_factor"] = row["reference_s_per_step"] / nat
        row["speedup_vs_reference"] = row["reference_s_per_step"] / row["adapter_s_per_step"]
    row["targeted"] = name in TARGETED
    row["met"] = ((row["glue_factor"] is not None and row["glue_factor"] <= TARGET_GLUE)
                  if row["targeted"] else None)
    return row


ENGINE_T = T_END


def bench_engines(quick: bool = False, repeat: int | None = None) -> dict:
    """Every registered engine's glue factor (module docstring); a JSON-able dict."""
    global ENGINE_T
    from models.engines import ENGINES, get_engine
    ENGINE_T = T_END_QUICK if quick else T_END
    repeat = (3 if quick else REPEAT) if repeat is None else repeat
    params, state0 = _case()
    out = {"load_average": list(os.getloadavg()), "cpu_count": os.cpu_count(), "t_end": ENGINE_T,
           "repeat": repeat, "case": {"F": params.F, "q0": list(state0.q)}, "engines": {}}
    from crossval.progress import Progress
    with Progress(len(ENGINES), "bench engines", unit="engine") as bar:
        for name in ENGINES:
            bar.started(name)
            t0 = time.perf_counter()
            try:
                cls = get_engine(name)
            except ImportError as exc:
                out["engines"][name] = {"available": False,
                                        "reason": f"{type(exc).__name__}: {exc}"}
                bar.done(name, "unavailable")
                continue
            out["engines"][name] = _row(name, cls, params, state0, repeat)
            bar.done(name, "done", time.perf_counter() - t0)
    from models.engines import NOT_INSTALLED
    for name, install in NOT_INSTALLED.items():    # an optional engine: said, not measured
        out["engines"][name] = {"available": False, "reason": f"not installed ({install})"}
    out["load_average_end"] = list(os.getloadavg())
    return out


def _col(x, width: int) -> str:
    return f"{'-':>{width}}" if x is None else f"{x:>{width}.2f}"


def format_engines(res: dict) -> str:
    la, le = res["load_average"], res["load_average_end"]
    us = 1e6
    lines = [f"crossval bench engines: {res['cpu_count']} cores, load average (1/5/15 min) "
             f"{la[0]:.2f} {la[1]:.2f} {la[2]:.2f} at the start, {le[0]:.2f} {le[1]:.2f} {le[2]:.2f} "
             "at the end (a shared machine: compare figures within this run only)",
             f"  case F = {res['case']['F']:.2f} N (0.5 F_flutter), q0 = {tuple(res['case']['q0'])} rad, "
             f"{res['t_end']:g} s; every figure the least of >= {res['repeat']} runs "
             "(rounds per engine in the last column)",
             f"  {'engine':<13}{'setting':>12}{'steps':>7}{'adapter us':>12}{'native us':>11}"
             f"{'glue':>7}{'ref us':>9}{'ref glue':>9}  <= {TARGET_GLUE:g}?  rounds"]
    for name, r in res["engines"].items():
        if not r["available"]:
            lines.append(f"  {name:<13}unavailable: {r['reason']}")
            continue
        ref = r.get("reference_s_per_step")
        verdict = ("MET" if r["met"] else "NOT MET") if r["targeted"] else "(stated)"
        lines.append(f"  {name:<13}{r['setting']:>12}{r['steps']:>7}{r['adapter_s_per_step'] * us:>12.2f}"
                     f"{_col(r['native_s_per_step'] and r['native_s_per_step'] * us, 11)}"
                     f"{_col(r['glue_factor'], 7)}{_col(ref and ref * us, 9)}"
                     f"{_col(r.get('reference_glue_factor'), 9)}  {verdict:<9}{r.get('rounds', '-'):>4}"
                     + ("" if r["status"] == "ok" else f"  ({r['status']})"))
    lines.append("  adapter = Engine.simulate per step (build, stepping, recording, checks); native:")
    for name, r in res["engines"].items():
        if r["available"]:
            ref = f"; ref = {r['reference']} (the path before)" if r.get("reference") else ""
            lines.append(f"    {name}: {r['native']}{ref}")
    return "\n".join(lines)
