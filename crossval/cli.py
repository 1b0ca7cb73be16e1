"""``crossval``: a thin command line. Each command parses and validates its input, calls
one library function, and formats its result. Bad input prints one line naming what is
wrong and exits 2 before anything runs or is written.
"""

from __future__ import annotations

import argparse
import json
import sys

from models.column import ColumnParams, ColumnState, ParameterError

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class UsageError(Exception):
    """Bad command-line input (exit 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        raise UsageError(message)


# -- parsing helpers ----------------------------------------------------------
def parse_params(items: list[str] | None) -> ColumnParams:
    """``KEY=VALUE`` pairs -> ColumnParams (KEY in m, L, k, g, F)."""
    values: dict[str, float] = {}
    for item in items or []:
        key, sep, val = item.partition("=")
        key = key.strip()
        if not sep:
            raise UsageError(f"--param {item!r}: expected KEY=VALUE")
        if key not in ColumnParams.field_names():
            raise UsageError(f"--param {key!r}: unknown key; allowed: "
                             f"{', '.join(ColumnParams.field_names())}")
        try:
            values[key] = float(val)
        except ValueError:
            raise UsageError(f"--param {key}={val!r}: not a number") from None
    return ColumnParams(**values)


def parse_vector(flag: str, text: str | None, default=(0.0, 0.0)) -> tuple[float, float]:
    """``"A,B"`` -> (A, B)."""
    if text is None:
        return default
    parts = text.split(",")
    if len(parts) != 2:
        raise UsageError(f"{flag} {text!r}: expected two comma-separated numbers, like 0.1,0.1")
    try:
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise UsageError(f"{flag} {text!r}: expected two comma-separated numbers, "
                         "like 0.1,0.1") from None


# -- commands -----------------------------------------------------------------
def cmd_simulate(args) -> int:
    from crossval.simulators import check_simulator, simulate
    from models.settings import RunSettings

    check_simulator(args.engine)
    params = parse_params(args.param)
    state0 = ColumnState(q=parse_vector("--q0", args.q0), qdot=parse_vector("--qdot0", args.qdot0))
    settings = RunSettings(t_end=args.t_end, dt=args.dt, rtol=args.rtol)
    traj = simulate(args.engine, params, state0, settings)
    if args.out:
        traj.to_csv(args.out)
    else:
        import numpy as np
        np.savetxt(sys.stdout, np.column_stack([traj.t, traj.y]), delimiter=",",
                   header="t,q1,q2,q1dot,q2dot", comments="", fmt="%.17g")
    if not traj.ok:
        print(f"crossval: {args.engine}: {traj.status} at t = {traj.t_fail:.6g} s: "
              f"{traj.message}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return EXIT_OK


def cmd_stability(args) -> int:
    from reference.stability import stability_report

    report = stability_report(parse_params(args.param))
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        fl, dv = report["flutter_load"], report["divergence_load"]
        print(f"flutter load    : {fl if fl is None else f'{fl:.10g} N'}")
        print(f"divergence load : {dv if dv is None else f'{dv:.10g} N'}")
        print("frequencies     : " + ", ".join(f"{w:.8g}" for w in report["frequencies"]) + " rad/s")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="crossval", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("simulate", help="simulate one column with one model or engine -> CSV")
    s.add_argument("--engine", required=True, help="paper, exact, consistent, linear, "
                   "exudyn, exudyn-tree, pybullet")
    s.add_argument("--param", action="append", metavar="KEY=VALUE",
                   help="column parameter, KEY in m, L, k, g, F (SI); repeatable")
    s.add_argument("--q0", required=True, metavar="Q1,Q2", help="initial angles (rad)")
    s.add_argument("--qdot0", metavar="W1,W2", help="initial rates (rad/s), default 0,0")
    s.add_argument("--t-end", type=float, required=True, metavar="T", help="duration (s)")
    s.add_argument("--dt", type=float, help="output grid and step of fixed-step engines (s)")
    s.add_argument("--rtol", type=float, help="relative tolerance of adaptive integrators")
    s.add_argument("--out", metavar="FILE.csv", help="write the CSV here (default: stdout)")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("stability", help="linear stability: flutter and divergence loads")
    s.add_argument("--param", action="append", metavar="KEY=VALUE")
    s.add_argument("--json", action="store_true", help="print a JSON object")
    s.set_defaults(func=cmd_stability)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except UsageError as exc:
        print(f"crossval: error: {exc}", file=sys.stderr)
    except ParameterError as exc:
        print(f"crossval: error: {exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("crossval: interrupted", file=sys.stderr)
        return 130
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
