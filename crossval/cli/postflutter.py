"""``crossval postflutter``: one long run beyond flutter, measured over its late window."""

from __future__ import annotations

import json
import math

from crossval.cli.common import (add_load_ratio_argument, add_param_argument,
                                 column_flutter_load, params_with_load_ratio, parse_vector,
                                 simulator_argument, simulator_names_help)
from crossval.errors import EXIT_CHECK_FAILED, EXIT_OK

HELP = ("one long run beyond flutter, measured over its late window (amplitude, band, "
        "frequencies) -> JSON")


def _bad(flag: str, value, allowed: str):
    """Bad command-line input: a ParameterError naming the flag (exit 2, one line)."""
    from models.column import ParameterError
    return ParameterError(flag, value, allowed)


def parse_pair(flag: str, text: str | None):
    return None if text is None else parse_vector(flag, text)


def add_arguments(s) -> None:
    s.add_argument("--engine", required=True, help=simulator_names_help())
    add_param_argument(s)
    add_load_ratio_argument(s)
    s.add_argument("--q0", required=True, metavar="Q1,Q2", help="initial angles (rad)")
    s.add_argument("--qdot0", metavar="W1,W2", help="initial rates (rad/s), default 0,0")
    s.add_argument("--t-end", type=float, required=True, metavar="T", help="duration (s)")
    s.add_argument("--window", metavar="T0,T1",
                   help="late window (s), default the second half [T/2, T]")
    s.add_argument("--dt", type=float, help="output grid (analytic, default 0.01 s) or the "
                   "step of fixed-step engines (s)")
    s.add_argument("--rtol", type=float, help="tolerance of adaptive integrators/engines")
    s.add_argument("--max-steps", type=int, metavar="N", help="step budget of an adaptive "
                   "run (default 1e6 accepted steps); beyond it the run ends with status budget")
    from crossval.budgets import DEFAULT_RUN_WALL_TIME
    s.add_argument("--max-wall-time", type=float, metavar="S", help="wall-clock budget of "
                   f"the run (s, default {DEFAULT_RUN_WALL_TIME:g}); beyond it the run ends "
                   "with status budget")
    s.add_argument("--json", action="store_true", help="print a JSON object")


def run(args) -> int:
    """One long run of one model or engine, measured over its late window -> JSON."""
    from crossval.budgets import run_wall_time
    from crossval.postflutter.measures import Window
    from crossval.postflutter.runs import check_window, run_long
    from models.column import ColumnState, ParameterError

    simulator_argument(args.engine)
    params = params_with_load_ratio(args.param, args.load_ratio)
    state0 = ColumnState(q=parse_pair("--q0", args.q0),
                         qdot=parse_pair("--qdot0", args.qdot0) or (0.0, 0.0))
    if not (math.isfinite(args.t_end) and args.t_end > 0):
        raise _bad("--t-end", args.t_end, "must be a finite duration > 0 s")
    try:
        pair = parse_pair("--window", args.window)
        window = check_window(None if pair is None else Window(*pair), args.t_end)
    except ParameterError as exc:
        raise _bad("--window", args.window, exc.allowed) from None
    from models.settings import RunSettings
    try:  # every number checked before the run starts, naming its flag
        probe = RunSettings(t_end=args.t_end, dt=args.dt, rtol=args.rtol,
                            max_steps=args.max_steps,
                            max_wall_time=run_wall_time(args.max_wall_time))
    except ParameterError as exc:
        raise _bad(f"--{exc.field.replace('_', '-')}", exc.value, exc.allowed) from None
    from reference.models import MODELS
    if args.engine in MODELS and args.max_steps is None:   # cannot finish in its budget
        from crossval.budgets import check_step_budget
        try:
            check_step_budget(params, args.t_end, "DOP853", probe.step_budget)
        except ParameterError as exc:
            raise _bad("--t-end", exc.value, exc.allowed) from None
    try:
        traj, m = run_long(args.engine, params, state0, args.t_end, window=window, dt=args.dt,
                           rtol=args.rtol, max_steps=args.max_steps,
                           max_wall_time=run_wall_time(args.max_wall_time))
    except ParameterError as exc:
        if exc.field in ("dt", "rtol", "atol", "t_end"):
            raise _bad(f"--{exc.field.replace('_', '-')}", exc.value, exc.allowed) from None
        raise
    F_fl = column_flutter_load(params)
    out = {"engine": args.engine, "params": params.as_dict(), "f": params.f,
           "gamma": params.gamma, "load_ratio": None if F_fl is None else params.F / F_fl,
           "q0": list(state0.q), "qdot0": list(state0.qdot), "t_end": args.t_end,
           **m.as_dict(), "settings": traj.settings, "wall_time": traj.wall_time}
    if args.json:
        print(json.dumps(out, indent=2, default=float))
    else:
        print(f"{args.engine}: {m.status}" + (f" at t = {m.t_fail:.6g} s: {m.message}"
                                               if not m.ok else ""))
        print(f"window          : [{window.t0:g}, {window.t1:g}] s")
        if m.ok:
            print(f"amplitude       : q1 {m.amplitude[0]:.6g} rad, q2 {m.amplitude[1]:.6g} rad")
            print(f"band of q1      : [{m.band_q1.low:.6g}, {m.band_q1.high:.6g}] rad")
            print("frequencies     : " + ", ".join(f"{w:.6g}" for w in m.frequencies[:5])
                  + f" rad/s ({m.spectrum})")
    return EXIT_OK if m.ok else EXIT_CHECK_FAILED
