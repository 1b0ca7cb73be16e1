"""``crossval``: a thin command line. Each command parses and validates its input, calls
one library function, and formats its result. Bad input prints one line naming what is
wrong and exits 2 before anything runs or is written.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
from pathlib import Path

from crossval.lifecycle import EXIT_TERMINATED, Terminated, terminate_as_interrupt
from models.column import ColumnParams, ColumnState, ParameterError

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT = 0, 1, 2
#: the golden file of the regression tests, relative to the project root (the directory the
#: commands are run from, as the default results directory reports/default)
DEFAULT_GOLDEN_FILE = Path("tests") / "golden" / "truncation_golden.json"


class UsageError(Exception):
    """Bad command-line input (exit 2)."""


def _writable(kind: str, flag: str, path):
    """``crossval.paths`` check of an output path, as a UsageError (exit 2, one line)."""
    from crossval.paths import OutputPathError, check_output_dir, check_output_file
    try:
        return (check_output_dir if kind == "dir" else check_output_file)(flag, path)
    except OutputPathError as exc:
        raise UsageError(str(exc)) from None


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        raise UsageError(message)


# -- parsing helpers ----------------------------------------------------------
def parse_params(items: list[str] | None) -> ColumnParams:
    """``KEY=VALUE`` pairs -> ColumnParams (KEY one of ``ColumnParams.field_names()``)."""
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


def parse_vector(flag: str, text: str | None, default=(0.0, 0.0), n: int = 2) -> tuple[float, ...]:
    """``"A,B"`` -> (A, B); ``n`` comma-separated numbers (one per link)."""
    if text is None:
        return default
    parts = text.split(",")
    words = "two" if n == 2 else str(n)
    example = ",".join(["0.1"] * n)
    if len(parts) != n:
        raise UsageError(f"{flag} {text!r}: expected {words} comma-separated numbers, like {example}")
    try:
        return tuple(float(x) for x in parts)
    except ValueError:
        raise UsageError(f"{flag} {text!r}: expected {words} comma-separated numbers, "
                         f"like {example}") from None


# -- commands -----------------------------------------------------------------
def cmd_simulate(args) -> int:
    from crossval.simulators import check_simulator, simulate
    from models.settings import RunSettings

    check_simulator(args.engine)
    params = parse_params(args.param)
    n = params.N
    state0 = ColumnState(q=parse_vector("--q0", args.q0, n=n),
                         qdot=parse_vector("--qdot0", args.qdot0, default=(0.0,) * n, n=n))
    from reference.models import MODELS
    is_model = args.engine in MODELS
    extra = {"method": args.integrator} if is_model and args.integrator else {}
    try:
        settings = RunSettings(t_end=args.t_end, dt=args.dt, rtol=args.rtol,
                               max_steps=args.max_steps, max_wall_time=args.max_wall_time,
                               **extra)
    except ParameterError as exc:  # name the flag the user typed
        flag = "integrator" if exc.field == "method" else exc.field.replace("_", "-")
        raise UsageError(f"--{flag}: {exc}") from None
    options = {"integrator": args.integrator} if args.integrator and not is_model else {}
    if options:  # a bad integrator is refused before anything runs
        from models.engines import get_engine
        try:
            get_engine(args.engine)(**options)
        except ParameterError as exc:
            raise UsageError(f"--integrator: {exc}") from None
    if args.out:
        _writable("file", "--out", args.out)
    traj = simulate(args.engine, params, state0, settings, **options)
    if args.out:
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


def cmd_stability(args) -> int:
    from reference.continuum.chain import stability_report

    if args.continuum:
        from reference.continuum.beck import report as continuum_report
        if args.param:
            raise UsageError("--continuum: takes no --param (the continuum is dimensionless)")
        report = continuum_report()
        if args.json:
            print(json.dumps(report, indent=2))
        else:
            print(f"Beck flutter coefficient P L^2/EI : {report['flutter_coefficient']:.12g}")
        return EXIT_OK
    beta = args.damping_limit
    if beta is not None and not beta >= 0.0:
        raise UsageError(f"--damping-limit {beta!r}: must be a number >= 0 (c2/c1, or inf)")
    params = parse_params(args.param)
    report = stability_report(params, beta)  # damped loads and eigenvalues if c1, c2 > 0
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        fl, dv = report["flutter_load"], report.get("divergence_load")
        print(f"flutter load    : {fl if fl is None else f'{fl:.10g} N'}"
              + (" (damped)" if params.damped else ""))
        print(f"divergence load : {dv if dv is None else f'{dv:.10g} N'}")
        fc = report["flutter_load_coefficient"]
        shown = fc if fc is None else f"{fc:.10g}"
        print(f"flutter P L_total^2/EI : {shown} (N = {report['n_links']} links)")
        print("frequencies     : " + ", ".join(f"{w:.8g}" for w in report["frequencies"]) + " rad/s")
        if "damping_limit" in report:
            lim = report["damping_limit"]
            print(f"vanishing-damping flutter load (beta = c2/c1 = {lim['beta']:g}): "
                  f"{lim['F']:.10g} N (f = {lim['f']:.12g})")
    return EXIT_OK


def add_scheduler_argument(parser, what: str) -> None:
    """The ``--scheduler tcp://HOST:PORT`` option of a sweep command (``what`` becomes tasks)."""
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help=f"run the {what} on this Dask scheduler's workers (results and "
                        "cache stay here); default: this machine")


def _on_scheduler(address, make):
    """``make(crossval.distributed, address)``, or None without ``--scheduler``; a missing
    ``distributed`` or a scheduler that does not answer is bad input, reported before
    anything runs."""
    if address is None:
        return None
    from crossval import distributed
    try:
        return make(distributed, address)
    except ImportError as exc:
        raise UsageError(f"--scheduler {address}: needs dask[distributed] ({exc})") from None
    except ParameterError as exc:
        raise UsageError(f"--scheduler {address}: {exc.allowed}") from None


def scheduler_client(address):
    """``--scheduler tcp://HOST:PORT`` -> a connected ``distributed.Client`` (None: local)."""
    return _on_scheduler(address, lambda d, a: d.connect(a))


def scheduler_for(parser, address):
    """``scheduler_client`` for a study's own ``python -m`` parser: bad input ends it through
    ``parser.error`` (exit 2, one line)."""
    try:
        return scheduler_client(address)
    except UsageError as exc:
        parser.error(str(exc))


def _scheduler_executor(address):
    """``--scheduler`` -> the Dask executor of a suite (None: the local joblib default)."""
    return _on_scheduler(address, lambda d, a: d.dask_executor(a))


def cmd_run(args) -> int:
    """``crossval run``: validate the suite (exit 2, nothing written), run it, print the summary."""
    from pathlib import Path

    from crossval.runner import format_summary, run_suite
    from crossval.suite import SuiteError, load_suite

    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs {args.jobs}: must be an integer >= 1")
    if args.out is not None:
        _writable("dir", "--out", args.out)
    try:
        suite = load_suite(args.suite)
    except SuiteError as exc:
        raise UsageError(str(exc)) from None
    if args.out is None:
        _writable("dir", "results folder", Path("reports") / suite.name)
    executor = _scheduler_executor(args.scheduler)
    from crossval.integrity import FolderError
    try:
        outcome = run_suite(suite, out_dir=args.out, jobs=args.jobs, force=args.force,
                            executor=executor, replace=args.replace)
    except FolderError as exc:  # another suite's folder, in use, or not a results folder
        raise UsageError(str(exc)) from None
    finally:
        if executor is not None:
            executor.client.close()
    print(format_summary(outcome))
    if args.report:
        try:
            from crossval.report import build_report
        except ImportError as exc:
            print(f"crossval: --report skipped: crossval.report is not available ({exc})",
                  file=sys.stderr)
        else:
            print(f"report: {build_report(outcome.out_dir)}")
    return EXIT_OK if outcome.passed else EXIT_CHECK_FAILED


def cmd_report(args) -> int:
    """``crossval report``: one self-contained HTML file (+ summary.md) from stored results."""
    from pathlib import Path

    from crossval.records import RecordError
    from crossval.report import SUMMARY_NAME, build_report

    html = Path(args.out) if args.out else Path(args.results_dir) / "report.html"
    _writable("file", "--out" if args.out else "report", html)
    _writable("file", "summary", html.with_name(SUMMARY_NAME))
    from crossval.integrity import FolderError, folder_lock
    from crossval.validate import StoredFileError
    lock = (folder_lock(args.results_dir, "crossval report")
            if (Path(args.results_dir) / "run.json").is_file() else contextlib.nullcontext())
    try:
        with lock:  # not while a run is writing the folder
            path = build_report(args.results_dir, out=args.out)
    except (StoredFileError, FolderError) as exc:  # a corrupt stored file, a folder in use
        raise UsageError(str(exc)) from None
    except RecordError as exc:  # a stored study file without its declared shape: bad input
        raise UsageError(f"{args.results_dir}: {exc}") from None
    print(f"crossval: report written to {path} (summary: {path.with_name('summary.md')})")
    return EXIT_OK


def cmd_bench(args) -> int:
    """``crossval bench``: throughput of the analytic paths, engine costs, suite time split."""
    from crossval.bench import format_benchmark, run_benchmark

    if args.n is not None and args.n < 1:
        raise UsageError(f"--n {args.n}: must be an integer >= 1")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be an integer >= 1")
    result = run_benchmark(n=args.n, quick=args.quick, run_json=args.run_json,
                           dask=not args.no_dask, workers=args.workers)
    print(json.dumps(result, indent=2) if args.json else format_benchmark(result))
    return EXIT_OK


def cmd_golden(args) -> int:
    """``crossval golden``: recompute the truncation regression figures and compare them with
    the golden file (exit 1 if any moved); ``--update`` rewrites it deliberately."""
    from crossval.golden import GoldenFileError, format_outcome, run_golden

    if args.update:
        _writable("file", "--golden", args.golden)
    try:
        outcome = run_golden(args.golden, update=args.update)
    except GoldenFileError as exc:
        raise UsageError(str(exc)) from None
    print(format_outcome(outcome))
    return EXIT_OK if outcome.updated or outcome.passed else EXIT_CHECK_FAILED


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="crossval", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("simulate", help="simulate one column with one model or engine -> CSV")
    from crossval.simulators import SIMULATORS
    s.add_argument("--engine", required=True, help=", ".join(SIMULATORS))
    s.add_argument("--integrator", help="an engine's integrator, where it offers several "
                   "(e.g. mujoco: RK4, Euler, implicit, implicitfast; pinocchio: DOP853, RK45, "
                   "RK4); default: the engine's own")
    s.add_argument("--param", action="append", metavar="KEY=VALUE",
                   help="column parameter, KEY in m, L, k, g, F, c1, c2 (SI) or N (links); repeatable")
    s.add_argument("--q0", required=True, metavar="Q1,Q2", help="initial angles (rad), one "
                   "per link (N of them with --param N=...)")
    s.add_argument("--qdot0", metavar="W1,W2", help="initial rates (rad/s), one per link; "
                   "default 0")
    s.add_argument("--t-end", type=float, required=True, metavar="T", help="duration (s)")
    s.add_argument("--dt", type=float, help="output grid and step of fixed-step engines (s)")
    s.add_argument("--rtol", type=float, help="relative tolerance of adaptive integrators")
    s.add_argument("--max-steps", type=int, metavar="N", help="step budget of an adaptive "
                   "run (default 1e6 accepted steps); beyond it the run ends with status budget")
    s.add_argument("--max-wall-time", type=float, metavar="S", help="wall-clock budget of "
                   "the run (s); beyond it the run ends with status budget")
    s.add_argument("--out", metavar="FILE.csv", help="write the CSV here (default: stdout)")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("stability", help="linear stability: flutter and divergence loads")
    s.add_argument("--param", action="append", metavar="KEY=VALUE",
                   help="column parameter, KEY in m, L, k, g, F, c1, c2 (SI); with c1 or c2 > 0 "
                   "the flutter load and eigenvalues are the damped ones")
    s.add_argument("--damping-limit", type=float, metavar="BETA",
                   help="also give the flutter load of vanishing damping along c2/c1 = BETA")
    s.add_argument("--json", action="store_true", help="print a JSON object")
    s.add_argument("--continuum", action="store_true",
                   help="Beck's continuous column instead: flutter coefficient P L^2/EI")
    s.set_defaults(func=cmd_stability)

    s = sub.add_parser("bench", help="benchmark: analytic paths (traj/s, x baseline), engine "
                       "cost per simulated second, suite wall-time split")
    s.add_argument("--n", type=int, metavar="N", help="batch members (default 1000; --quick 100)")
    s.add_argument("--quick", action="store_true", help="small sizes (about a minute)")
    s.add_argument("--run-json", default="reports/default/run.json", metavar="FILE",
                   help="run.json of the suite to split (default: reports/default/run.json)")
    s.add_argument("--json", action="store_true", help="print the measurements as JSON")
    s.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster row")
    s.add_argument("--workers", type=int, metavar="N",
                   help="threads of the all-core batch rows (default: all cores)")
    s.set_defaults(func=cmd_bench)

    s = sub.add_parser("run", help="run a cross-validation suite (TOML) -> results directory")
    s.add_argument("suite", nargs="?", default=None, metavar="SUITE",
                   help="a suite file (.toml) or a shipped suite name (default: default)")
    s.add_argument("--out", metavar="DIR", help="results directory (default: reports/<suite name>)")
    s.add_argument("--jobs", type=int, metavar="N", help="worker processes (default: the cores)")
    add_scheduler_argument(s, "cases and studies")
    s.add_argument("--force", action="store_true", help="ignore the cache, rerun every case")
    s.add_argument("--replace", action="store_true", help="run into a results folder that "
                   "belongs to another suite, removing that suite's results first")
    s.add_argument("--report", action="store_true", help="build the report afterwards")
    s.set_defaults(func=cmd_run)

    s = sub.add_parser("report", help="render a results directory as one self-contained HTML "
                       "file plus summary.md")
    s.add_argument("results_dir", nargs="?", default="reports/default", metavar="RESULTS_DIR",
                   help="directory written by `crossval run` (default: reports/default)")
    s.add_argument("--out", metavar="FILE.html", help="HTML file to write (default: "
                   "RESULTS_DIR/report.html); summary.md is written beside it")
    s.set_defaults(func=cmd_report)

    s = sub.add_parser("golden", help="regression figures of truncation accuracy: recompute and "
                       "compare with the golden file (exit 1 if any moved)")
    s.add_argument("--update", action="store_true",
                   help="rewrite the golden file deliberately and print what moved")
    s.add_argument("--golden", metavar="FILE", default=str(DEFAULT_GOLDEN_FILE),
                   help=f"golden file (default: {DEFAULT_GOLDEN_FILE}, relative to the "
                   "current directory: the project root)")
    s.set_defaults(func=cmd_golden)

    from crossval.postflutter.cli import add_commands as add_postflutter_commands
    add_postflutter_commands(sub)      # crossval postflutter, crossval map (issue 10)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        with terminate_as_interrupt():  # SIGTERM/SIGHUP end the command as Ctrl-C does
            return args.func(args)
    except UsageError as exc:
        print(f"crossval: error: {exc}", file=sys.stderr)
    except ParameterError as exc:
        print(f"crossval: error: {exc}", file=sys.stderr)
    except Terminated as exc:
        print(f"crossval: terminated ({signal.Signals(exc.signum).name})",
              file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("crossval: interrupted", file=sys.stderr)
        return 130
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    # run the imported module's main, so that commands living in other modules (which
    # import crossval.cli) raise the same UsageError class that main catches
    from crossval.cli import main as _main
    sys.exit(_main())
