"""Convergence ladder of any registered engine on the canonical run (``crossval ladder ENGINE
[--integrator I]``; ``crossval ladder --table [ENGINE ...]``: every engine and integrator,
ladder, fitted order, and the run at its default setting).

Canonical run: default column, F = half the flutter load, q0 = (0.1, 0.1) rad, 10 s. Error =
max over the run's samples and both angles of |q - q_exact|, ``exact`` by DOP853 at rtol
1e-13 with dense output (its own error ~1e-12 rad). The fitted order is the least-squares
slope of log error against log setting (dt or rtol).
"""

from __future__ import annotations

import functools
import sys

import numpy as np

from models.column import DEFAULT_COLUMN, ColumnParams, ColumnState
from models.settings import RunSettings

T_END = 10.0
Q0 = (0.1, 0.1)
LOAD_FRACTION = 0.5
OUT_DT = 1e-3  # s, output grid of adaptive engines


def canonical_params() -> ColumnParams:
    from reference.stability import flutter_load
    return DEFAULT_COLUMN.with_(F=LOAD_FRACTION * flutter_load(DEFAULT_COLUMN))


@functools.lru_cache(maxsize=8)
def exact_reference(params: ColumnParams | None = None, q0=Q0, qdot0=(0.0, 0.0), t_end=T_END):
    """``exact`` at rtol 1e-13 as a dense-output callable t -> y (4, n)."""
    from scipy.integrate import solve_ivp
    from reference.models import ExactModel
    params = params or canonical_params()
    sol = solve_ivp(ExactModel(params).rhs, (0.0, t_end), ColumnState(q=q0, qdot=qdot0).y,
                    method="DOP853", rtol=1e-13, atol=1e-15, dense_output=True)
    if not sol.success:
        raise RuntimeError(sol.message)
    return sol.sol


def settings_for(engine, value=None, *, t_end=T_END, dt_out=OUT_DT) -> RunSettings:
    """RunSettings of ``engine`` at setting ``value`` (None: its default)."""
    if engine.step_kind == "fixed":
        return RunSettings(t_end=t_end, dt=value if value is not None else engine.default_dt)
    return RunSettings(t_end=t_end, dt=dt_out,
                       rtol=value if value is not None else engine.default_rtol)


def error_vs_exact(traj, ref=None) -> float:
    ref = ref or exact_reference()
    return float(np.max(np.abs(traj.q - ref(traj.t)[:2].T)))


def ladder_run(task) -> dict:
    """One run of a ladder: ``task`` = (engine, setting value); the row of
    ``convergence_ladder``. Module-level: worker processes (joblib, Dask) run it."""
    engine, v = task
    tr = engine.simulate(canonical_params(), ColumnState(q=Q0), settings_for(engine, v))
    err = error_vs_exact(tr) if tr.ok else float("nan")
    return {"value": v, "error": err, "wall_per_s": tr.wall_time / T_END, "status": tr.status}


def _fitted_order(rows) -> float:
    good = [(r["value"], r["error"]) for r in rows if r["status"] == "ok"]
    return (float(np.polyfit(*np.log(np.array(good)).T, 1)[0]) if len(good) >= 2
            else float("nan"))


def _run_all(tasks, jobs: int, scheduler) -> list[dict]:
    """``ladder_run`` over ``tasks`` in task order: here (jobs 1), over ``jobs`` worker
    processes, or on the Dask cluster ``scheduler`` (``crossval.executor.map_tasks``). The
    runs are independent and deterministic: the rows are the same wherever they ran but
    for ``wall_per_s``, each run's own wall time where it ran (up to one run per core)."""
    from crossval.executor import map_tasks
    return map_tasks(ladder_run, tasks, jobs=jobs, scheduler=scheduler, name="ladder-run")


def convergence_ladder(engine, values=None, *, jobs: int = 1, scheduler=None):
    """Run ``engine`` on the canonical case at each setting of ``values`` (default: its
    ``ladder_for(engine.integrator)``). Returns (rows, fitted order); a row is a dict of
    value, error (rad), wall_per_s (wall time per simulated second, s) and status.
    ``jobs`` / ``scheduler``: where the runs go (``_run_all``)."""
    values = tuple(values or engine.ladder_for(engine.integrator))
    rows = _run_all([(engine, v) for v in values], jobs, scheduler)
    return rows, _fitted_order(rows)


def ladder_text(engine, rows, order) -> str:
    """The ladder ``rows`` of ``convergence_ladder(engine)`` as a table."""
    lines = [f"{engine.name} ({engine.integrator or '-'}), {engine.setting} ladder on the "
             "canonical run:",
             f"  {engine.setting:>9}  max|q-q_exact| (rad)  wall/sim-s (s)  status"]
    for r in rows:
        lines.append(f"  {r['value']:9.3g}  {r['error']:20.3e}  {r['wall_per_s']:14.4f}  "
                     f"{r['status']}")
    lines.append(f"  fitted order {order:.3f} (declared {engine.order})")
    return "\n".join(lines)


def print_ladder(engine, values=None) -> None:
    rows, order = convergence_ladder(engine, values)
    print(ladder_text(engine, rows, order))


def engine_table(names=None, *, jobs: int = 1, scheduler=None) -> list[dict]:
    """Every engine (and each of its integrators) on the canonical run: its ladder with the
    fitted order, and the run at its default setting (error, wall time per simulated s).
    All the runs of the table go out at once (``_run_all``: ``jobs`` processes or the Dask
    cluster ``scheduler``)."""
    from models.engines import engine_classes
    plan, tasks = [], []
    for name, cls in engine_classes(names).items():
        for integ in (list(cls.integrators) or [None]):
            engine = cls(integrator=integ)
            ladder = tuple(engine.ladder_for(engine.integrator))
            default = engine.default_dt if engine.step_kind == "fixed" else engine.default_rtol
            plan.append((name, engine, default, len(ladder)))
            tasks += [(engine, v) for v in ladder] + [(engine, default)]
    done = iter(_run_all(tasks, jobs, scheduler))
    rows = []
    for name, engine, default, n in plan:
        ladder = [next(done) for _ in range(n)]
        d = next(done)
        rows.append({"engine": name, "integrator": engine.integrator or "-",
                     "setting": engine.setting, "default": default, "error": d["error"],
                     "wall_per_s": d["wall_per_s"], "declared_order": engine.order,
                     "fitted_order": _fitted_order(ladder), "ladder": ladder})
    return rows


def format_table(rows) -> str:
    import os
    out = [f"load average {os.getloadavg()[0]:.1f} (2 cores, shared: wall times are noisy)",
           f"{'engine':<15}{'integrator':<14}{'setting':>16}{'max|q-q_exact|':>16}"
           f"{'wall/sim-s':>12}{'order':>14}  ladder (setting: error)"]
    for r in rows:
        lad = ", ".join(f"{x['value']:g}: {x['error']:.2e}" for x in r["ladder"])
        setting = f"{r['setting']} {r['default']:g}"
        out.append(f"{r['engine']:<15}{r['integrator']:<14}{setting:>16}"
                   f"{r['error']:>16.3e}{r['wall_per_s']:>12.4f}"
                   f"{r['fitted_order']:>8.3f} ({r['declared_order']:g})  {lad}")
    return "\n".join(out)


if __name__ == "__main__":  # an alias of ``crossval ladder``
    from crossval.cli import main
    sys.exit(main(["ladder", *sys.argv[1:]]))
