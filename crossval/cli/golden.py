"""``crossval golden``: recompute the truncation regression figures and compare them with the
golden file (exit 1 if any moved); ``--update`` rewrites it deliberately."""

from __future__ import annotations

from pathlib import Path

from crossval.cli.common import UsageError, writable
from crossval.errors import EXIT_CHECK_FAILED, EXIT_OK

HELP = ("regression figures of truncation accuracy: recompute and compare with the golden "
        "file (exit 1 if any moved)")

#: the golden file of the regression tests, relative to the project root (the directory the
#: commands are run from, as the default results directory reports/default)
DEFAULT_GOLDEN_FILE = Path("tests") / "golden" / "truncation_golden.json"


def add_arguments(s) -> None:
    s.add_argument("--update", action="store_true",
                   help="rewrite the golden file deliberately and print what moved")
    s.add_argument("--golden", metavar="FILE", default=str(DEFAULT_GOLDEN_FILE),
                   help=f"golden file (default: {DEFAULT_GOLDEN_FILE}, relative to the "
                   "current directory: the project root)")


def run(args) -> int:
    from crossval.golden import GoldenFileError, format_outcome, run_golden

    if args.update:
        writable("file", "--golden", args.golden)
    try:
        outcome = run_golden(args.golden, update=args.update)
    except GoldenFileError as exc:
        raise UsageError(str(exc)) from None
    print(format_outcome(outcome))
    return EXIT_OK if outcome.updated or outcome.passed else EXIT_CHECK_FAILED
