"""The ``crossval postflutter`` and ``crossval map`` commands (thin: parse, validate, call one
library function, format). ``add_commands(sub)`` is called once by ``crossval.cli``."""

from __future__ import annotations

import json
import math


def _bad(flag: str, value, allowed: str):
    """Bad command-line input: a ParameterError naming the flag (``crossval.cli.main`` prints
    it and exits 2; raised as this class so that ``python -m crossval.cli`` catches it too)."""
    from models.column import ParameterError
    return ParameterError(flag, value, allowed)


def parse_pair(flag: str, text: str | None):
    from crossval.cli import parse_vector
    return None if text is None else parse_vector(flag, text)


def params_with_load_ratio(param_items, load_ratio):
    """ColumnParams from --param, with F = load_ratio x the column's flutter load if given."""
    from crossval.cli import parse_params
    from reference.stability import flutter_load

    params = parse_params(param_items)
    if load_ratio is None:
        return params
    if any(item.partition("=")[0].strip() == "F" for item in param_items or []):
        raise _bad("--load-ratio", load_ratio, "give either --param F=... or --load-ratio")
    if not (math.isfinite(load_ratio) and load_ratio >= 0):
        raise _bad("--load-ratio", load_ratio, "must be a finite number >= 0")
    F_fl = flutter_load(params)
    if F_fl is None:
        raise _bad("--load-ratio", load_ratio, "this column has no flutter load")
    return params.with_(F=load_ratio * F_fl)


def cmd_postflutter(args) -> int:
    """One long run of one model or engine, measured over its late window -> JSON."""
    from crossval.cli import EXIT_CHECK_FAILED, EXIT_OK
    from crossval.postflutter.measures import Window
    from crossval.postflutter.runs import check_window, run_long
    from crossval.simulators import check_simulator
    from models.column import ColumnState, ParameterError
    from reference.stability import flutter_load

    check_simulator(args.engine)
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
    try:
        traj, m = run_long(args.engine, params, state0, args.t_end, window=window, dt=args.dt,
                           rtol=args.rtol)
    except ParameterError as exc:
        if exc.field in ("dt", "rtol", "atol", "t_end"):
            raise _bad(f"--{exc.field.replace('_', '-')}", exc.value, exc.allowed) from None
        raise
    F_fl = flutter_load(params)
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


def add_commands(sub) -> None:
    s = sub.add_parser("postflutter", help="one long run beyond flutter, measured over its "
                       "late window (amplitude, band, frequencies) -> JSON")
    s.add_argument("--engine", required=True, help="a model or engine name (as `simulate`)")
    s.add_argument("--param", action="append", metavar="KEY=VALUE",
                   help="column parameter, KEY in m, L, k, g, F (SI); repeatable")
    s.add_argument("--load-ratio", type=float, metavar="R",
                   help="F = R x the flutter load of the column (instead of --param F=...)")
    s.add_argument("--q0", required=True, metavar="Q1,Q2", help="initial angles (rad)")
    s.add_argument("--qdot0", metavar="W1,W2", help="initial rates (rad/s), default 0,0")
    s.add_argument("--t-end", type=float, required=True, metavar="T", help="duration (s)")
    s.add_argument("--window", metavar="T0,T1",
                   help="late window (s), default the second half [T/2, T]")
    s.add_argument("--dt", type=float, help="output grid (analytic, default 0.01 s) or the "
                   "step of fixed-step engines (s)")
    s.add_argument("--rtol", type=float, help="tolerance of adaptive integrators/engines")
    s.add_argument("--json", action="store_true", help="print a JSON object")
    s.set_defaults(func=cmd_postflutter)
    add_map_command(sub)


def cmd_map(args) -> int:
    """Dynamic stability maps of analytic models -> tidy tables + map.json in --out."""
    from pathlib import Path

    from crossval.cli import EXIT_OK
    from crossval.postflutter.maps import DEFAULT_MODELS, PLANES, MapSpec, map_study

    models = args.model or list(DEFAULT_MODELS)
    if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        raise _bad("--out", args.out, "exists and is not a directory")
    out = Path(args.out) if args.out else Path("reports") / "maps" / args.plane
    try:
        specs = [MapSpec(args.plane, m, n=args.n, t_end=args.t_end) for m in models]
    except Exception as exc:
        from models.column import ParameterError
        if isinstance(exc, ParameterError):
            flag = {"model": "--model", "n": "--n", "t_end": "--t-end"}.get(exc.field, exc.field)
            raise _bad(flag, exc.value, exc.allowed) from None
        raise
    assert args.plane in PLANES
    from crossval.cli import scheduler_client
    client = scheduler_client(args.scheduler)
    try:
        summary = map_study(specs, out, force=args.force, scheduler=client)
    finally:
        if client is not None:
            client.close()
    print(json.dumps(summary, indent=2) if args.json else format_map_summary(summary))
    return EXIT_OK


def format_map_summary(summary: dict) -> str:
    lines = [f"maps of the {summary['plane']} plane in {summary['out']}"]
    for name, m in summary["maps"].items():
        fr = ", ".join(f"{k} {v:.1%}" for k, v in m["fractions"].items())
        lines.append(f"  {name:<11} {m['n']}x{m['n']} cells ({m['computed']} computed, "
                     f"{m['cached']} cached) in {m['wall_time']:.1f} s: {fr}")
    for pair, d in summary.get("disagreement", {}).items():
        lines.append(f"  disagreement {pair}: {d['cells']} cells = {d['fraction']:.2%} of the "
                     f"map, area {d['area']:.4g} ({d['area_units']})")
    return "\n".join(lines)


def add_map_command(sub) -> None:
    from crossval.postflutter.maps import PLANES
    from reference.models import MODELS

    s = sub.add_parser("map", help="dynamic stability maps (long runs on a grid, each cell "
                       "classified) of analytic models -> tidy tables")
    s.add_argument("--plane", choices=PLANES, default=PLANES[0],
                   help="load-amplitude: F/F_fl x a0; load-gamma: f x gamma at a0 = 0.05 rad")
    s.add_argument("--model", action="append", choices=list(MODELS),
                   help="analytic model (repeatable; default exact, paper, consistent)")
    s.add_argument("--n", type=int, default=100, help="cells per axis (default 100)")
    s.add_argument("--t-end", type=float, default=200.0, metavar="T",
                   help="run length per cell (s, default 200)")
    s.add_argument("--out", metavar="DIR", help="results folder (default reports/maps/PLANE)")
    s.add_argument("--force", action="store_true", help="ignore cached cells")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    from crossval.cli import add_scheduler_argument
    add_scheduler_argument(s, "chunks of cells")
    s.set_defaults(func=cmd_map)
