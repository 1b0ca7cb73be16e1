"""``crossval ladder``: an engine's convergence ladder on the canonical run, and the table of
every engine and integrator (``models.engines.ladder``)."""

from __future__ import annotations

import json

from crossval.cli.common import UsageError, add_scheduler_argument, engine_argument, scheduler_client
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
    s.add_argument("--jobs", type=int, metavar="N",
                   help="worker processes for the runs, 1 to the cores (default: the cores; "
                   "one run per process, so each run's wall time is its own core's)")
    add_scheduler_argument(s, "runs")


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
    import os

    from models.engines.ladder import convergence_ladder, engine_table, format_table, ladder_text
    cores = os.cpu_count() or 1
    jobs = cores if args.jobs is None else args.jobs
    if not 1 <= jobs <= cores:
        raise UsageError(f"--jobs {args.jobs}: must be an integer from 1 to {cores} (the cores: "
                         "two timed runs on one core would distort their wall times)")
    names = [engine_argument(n) for n in args.engines]
    if args.table:
        if args.integrator:
            raise UsageError("--integrator: --table runs every integrator; give one or the other")
        client = scheduler_client(args.scheduler)
        rows = engine_table(names or None, jobs=jobs, scheduler=client)
        print(json.dumps(rows, indent=2, default=float) if args.json else format_table(rows))
        return EXIT_OK
    if not names:
        raise UsageError("ENGINE: give at least one engine (or --table for all)")
    engines = [(name, e) for name in names for e in _engines_for(get_engine(name), args.integrator)]
    client = scheduler_client(args.scheduler)
    out = []
    for name, engine in engines:
        rows, order = convergence_ladder(engine, jobs=jobs, scheduler=client)
        if args.json:
            out.append({"engine": name, "integrator": engine.integrator,
                        "setting": engine.setting, "declared_order": engine.order,
                        "fitted_order": order, "ladder": rows})
        else:
            print(ladder_text(engine, rows, order))
    if args.json:
        print(json.dumps(out, indent=2, default=float))
    return EXIT_OK
