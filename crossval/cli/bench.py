"""``crossval bench [engines|peers|maps] [--out FILE]``: throughput of the analytic paths,
engine costs, suite time split; ``engines``: the engines' glue factors; ``peers``: the diffrax
row; ``maps``: the stability maps' time per cell and their cache.
``--out``: the result as a benchmark results file (``crossval.bench.results``: provenance,
the ratios measured in the run, the raw measurements beside them)."""

from __future__ import annotations

import json
import sys

from crossval.cli.common import UsageError, add_quiet_argument, writable
from crossval.errors import EXIT_OK

HELP = ("benchmark: analytic paths (traj/s, x baseline), engine cost per simulated second, "
        "suite wall-time split")


def add_arguments(s) -> None:
    add_quiet_argument(s)
    s.add_argument("section", nargs="?", choices=("all", "engines", "peers", "maps"),
                   default="all",
                   help="all (default): everything below; engines: each engine's glue factor "
                   "(adapter vs native cost per step); peers: diffrax Dopri8 under jax.vmap on "
                   "the batch workload (optional extra [peers]); maps: time per cell of the "
                   "stability maps at 25^2, 50^2, 100^2 cells of 200 s and a cached rerun "
                   "(--quick: 10^2, 25^2 of 50 s)")
    s.add_argument("--n", type=int, metavar="N", help="batch members (default 1000; --quick 100)")
    s.add_argument("--quick", action="store_true", help="small sizes (about a minute)")
    s.add_argument("--run-json", default="reports/default/run.json", metavar="FILE",
                   help="run.json of the suite to split (default: reports/default/run.json)")
    s.add_argument("--json", action="store_true", help="print the measurements as JSON")
    s.add_argument("--out", metavar="FILE", help="also write the result as a benchmark results "
                   "file (JSON: provenance, the ratios measured against the run's own "
                   "baselines, the raw measurements of this machine)")
    s.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster row")
    s.add_argument("--workers", type=int, metavar="N",
                   help="threads of the all-core batch rows (default: all cores)")


def _command(args) -> str:
    """The command as recorded in the results file (no machine paths)."""
    from crossval.provenance import portable_path
    words = ["crossval", "bench", args.section]
    for flag, value in (("--n", args.n), ("--workers", args.workers)):
        if value is not None:
            words += [flag, str(value)]
    words += [f for f, on in (("--quick", args.quick), ("--no-dask", args.no_dask)) if on]
    if args.section == "all":
        words += ["--run-json", portable_path(args.run_json)]
    return " ".join(words)


def _finish(args, result, text: str) -> int:
    print(json.dumps(result, indent=2) if args.json else text)
    if args.out is not None:
        from crossval.bench.results import document, write
        write(args.out, document(args.section, result, _command(args)))
        print(f"crossval: benchmark results written to {args.out}", file=sys.stderr)
    return EXIT_OK


def run(args) -> int:
    from crossval.bench import format_benchmark, run_benchmark

    if args.n is not None and args.n < 1:
        raise UsageError(f"--n {args.n}: must be an integer >= 1")
    if args.out is not None:
        writable("file", "--out", args.out)      # before minutes of measuring
    if args.section == "engines":
        from crossval.bench.engines import bench_engines, format_engines
        result = bench_engines(quick=args.quick)
        return _finish(args, result, format_engines(result))
    if args.section == "maps":
        from crossval.postflutter.bench import bench_maps, format_maps
        result = bench_maps(quick=args.quick)
        return _finish(args, result, format_maps(result))
    if args.section == "peers":
        from crossval.bench.peers import bench_peers, format_peers
        result = bench_peers(quick=args.quick, n=args.n)
        return _finish(args, result, format_peers(result))
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be an integer >= 1")
    result = run_benchmark(n=args.n, quick=args.quick, run_json=args.run_json,
                           dask=not args.no_dask, workers=args.workers)
    return _finish(args, result, format_benchmark(result))
