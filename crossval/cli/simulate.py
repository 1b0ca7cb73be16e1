"""``crossval simulate``: one column, one model or engine -> CSV (t, q1..qN, q1dot..qNdot)."""

from __future__ import annotations

import sys

from crossval.cli.common import (UsageError, add_load_ratio_argument, add_param_argument,
                                 params_with_load_ratio, parse_vector, simulator_argument,
                                 simulator_names_help, writable)
from crossval.errors import EXIT_CHECK_FAILED, EXIT_OK

HELP = "simulate one column with one model or engine -> CSV"


def add_arguments(s) -> None:
    s.add_argument("--engine", required=True, help=simulator_names_help())
    s.add_argument("--integrator", help="an engine's integrator, where it offers several "
                   "(e.g. mujoco: RK4, Euler, implicit, implicitfast; pinocchio: DOP853, RK45, "
                   "RK4); default: the engine's own")
    add_param_argument(s)
    add_load_ratio_argument(s)
    s.add_argument("--q0", required=True, metavar="Q1,Q2", help="initial angles (rad), one "
                   "per link (N of them with --param N=...)")
    s.add_argument("--qdot0", metavar="W1,W2", help="initial rates (rad/s), one per link; "
                   "default 0")
    s.add_argument("--t-end", type=float, required=True, metavar="T", help="duration (s)")
    s.add_argument("--dt", type=float, help="output grid and step of fixed-step engines (s)")
    s.add_argument("--rtol", type=float, help="relative tolerance of adaptive integrators")
    s.add_argument("--max-steps", type=int, metavar="N", help="step budget of an adaptive "
                   "run (default 1e6 accepted steps); beyond it the run ends with status budget")
    from crossval.budgets import DEFAULT_RUN_WALL_TIME
    s.add_argument("--max-wall-time", type=float, metavar="S", help="wall-clock budget of "
                   f"the run (s, default {DEFAULT_RUN_WALL_TIME:g}); beyond it the run ends "
                   "with status budget")
    s.add_argument("--out", metavar="FILE.csv", help="write the CSV here (default: stdout)")


def run(args) -> int:
    from crossval.budgets import run_wall_time
    from crossval.simulators import simulate
    from models.column import ColumnState, ParameterError
    from models.settings import RunSettings

    simulator_argument(args.engine)
    params = params_with_load_ratio(args.param, args.load_ratio)
    n = params.N
    state0 = ColumnState(q=parse_vector("--q0", args.q0, n=n),
                         qdot=parse_vector("--qdot0", args.qdot0, default=(0.0,) * n, n=n))
    from reference.models import MODELS
    is_model = args.engine in MODELS
    extra = {"method": args.integrator} if is_model and args.integrator is not None else {}
    if extra.get("method") == "RK4" and args.dt is None:
        raise UsageError("--dt: required by the fixed-step RK4 integrator (its step and "
                         "output grid)")
    try:
        settings = RunSettings(t_end=args.t_end, dt=args.dt, rtol=args.rtol,
                               max_steps=args.max_steps,
                               max_wall_time=run_wall_time(args.max_wall_time), **extra)
    except ParameterError as exc:  # name the flag the user typed
        flag = "integrator" if exc.field == "method" else exc.field.replace("_", "-")
        raise UsageError(f"--{flag}: {exc}") from None
    if is_model and args.max_steps is None:  # cannot finish in the default budget: refused
        from crossval.budgets import check_step_budget
        try:
            check_step_budget(params, settings.t_end, settings.method, settings.step_budget)
        except ParameterError as exc:
            raise UsageError(f"--t-end: {exc}") from None
    options = ({"integrator": args.integrator} if args.integrator is not None and not is_model
               else {})
    if options:  # a bad integrator is refused before anything runs
        from models.engines import get_engine
        try:
            get_engine(args.engine)(**options)
        except ParameterError as exc:
            raise UsageError(f"--integrator: {exc}") from None
    if args.out is not None:
        writable("file", "--out", args.out)
    traj = simulate(args.engine, params, state0, settings, **options)
    if args.out is not None:
        traj.to_csv(args.out)
    else:
        import numpy as np
        np.savetxt(sys.stdout, np.column_stack([traj.t, traj.y]), delimiter=",",
                   header=traj.csv_header(), comments="", fmt="%.17g")
    if not traj.ok:
        print(f"crossval: {args.engine}: {traj.status} at t = {traj.t_fail:.6g} s: "
              f"{traj.message}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return EXIT_OK
