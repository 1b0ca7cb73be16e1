"""Engine cost per simulated second at the default settings, and its error against exact."""

from __future__ import annotations

from models.column import ColumnParams, ColumnState, ParameterError
from models.settings import RunSettings
from crossval.bench.common import ENGINE_CASE, REF_ATOL, REF_RTOL, _max_q_err, _timed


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
