"""``crossval ladder``: an engine's convergence ladder on the canonical run, and the table of
every engine and integrator (``models.engines.ladder``)."""

from __future__ import annotations

import json

from crossval.cli.common import UsageError, engine_argument
from crossval.errors import EXIT_OK

HELP = ("convergence ladder of an engine on the canonical run (error against exact per step "
        "or tolerance, fitted order); --table: every engine and integrator")


def add_arguments(s) -> None:
    from models.engines import ENGINES
    s.add_argument("engines", nargs="*", metavar="ENGINE",
                   help=f"engine(s): {', '.join(ENGINES)} (with --table: default all)")
    s.add_argument("--integrator", metavar="I", help="one of the engine's integrators "
                   "(e.g. mujoco: RK4, Euler, implicit, implicitfast), or 'all'; default: "
                   "the engine's own")
    s.add_argument("--table", action="store_true", help="every integrator of the engines: "
                   "ladder, fitted order, error and cost at the default setting")
    s.add_argument("--json", action="store_true", help="print the rows as JSON")


def _engines_for(cls, integrator):
    from models.column import ParameterError
    names = list(cls.integrators) if integrator == "all" else [integrator]
    if integrator == "all" and not names:
        names = [None]
    try:
        return [cls(integrator=i) for i in names]
    except ParameterError as exc:
        raise UsageError(f"--integrator {integrator!r}: {exc.allowed} for engine "
                         f"{cls.name!r}") from None


def run(args) -> int:
    from models.engines import get_engine
    from models.engines.ladder import convergence_ladder, engine_table, format_table, ladder_text

    names = [engine_argument(n) for n in args.engines]
    if args.table:
        if args.integrator:
            raise UsageError("--integrator: --table runs every integrator; give one or the other")
        rows = engine_table(names or None)
        print(json.dumps(rows, indent=2, default=float) if args.json else format_table(rows))
        return EXIT_OK
    if not names:
        raise UsageError("ENGINE: give at least one engine (or --table for all)")
    out = []
    for name in names:
        for engine in _engines_for(get_engine(name), args.integrator):
            rows, order = convergence_ladder(engine)
            if args.json:
                out.append({"engine": name, "integrator": engine.integrator,
                            "setting": engine.setting, "declared_order": engine.order,
                            "fitted_order": order, "ladder": rows})
            else:
                print(ladder_text(engine, rows, order))
    if args.json:
        print(json.dumps(out, indent=2, default=float))
    return EXIT_OK
