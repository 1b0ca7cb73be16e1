"""``crossval run``: validate a suite (exit 2, nothing written), run it, print the summary."""

from __future__ import annotations

import sys
from pathlib import Path

from crossval.cli.common import (UsageError, add_quiet_argument, add_scheduler_argument,
                                 scheduler_executor, writable)
from crossval.errors import EXIT_CHECK_FAILED, EXIT_OK

HELP = "run a cross-validation suite (TOML) -> results directory"


def add_arguments(s) -> None:
    s.add_argument("suite", nargs="?", default=None, metavar="SUITE",
                   help="a suite file (.toml) or a shipped suite name (default: default)")
    s.add_argument("--out", metavar="DIR", help="results directory (default: reports/<suite name>)")
    s.add_argument("--jobs", type=int, metavar="N", help="worker processes (default: the cores)")
    add_scheduler_argument(s, "cases and studies")
    s.add_argument("--force", action="store_true", help="ignore the cache, rerun every case")
    s.add_argument("--replace", action="store_true", help="run into a results folder that "
                   "belongs to another suite, removing that suite's results first")
    s.add_argument("--report", action="store_true", help="build the report afterwards")
    add_quiet_argument(s)


def run(args) -> int:
    from crossval.runner import format_summary, run_suite
    from crossval.suite import SuiteError, load_suite

    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs {args.jobs}: must be an integer >= 1")
    if args.out is not None:
        writable("dir", "--out", args.out)
    try:
        suite = load_suite(args.suite)
    except SuiteError as exc:
        raise UsageError(str(exc)) from None
    if args.out is None:
        writable("dir", "results folder", Path("reports") / suite.name)
    executor = scheduler_executor(args.scheduler)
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
