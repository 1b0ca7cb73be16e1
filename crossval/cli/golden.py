"""``crossval golden [GROUP ...] [--update] [--slow]``: recompute the golden figures of each
group (truncation, damped, chain, postflutter; none named: all) and compare them with their
files under ``--golden-dir`` with one rule (exit 1 if any moved; a check that compares nothing
is bad input, exit 2); ``--update`` rewrites the groups' files deliberately. ``--golden FILE``
checks (or rewrites) the truncation figures against that one file, with their detailed table."""

from __future__ import annotations

from pathlib import Path

from crossval.cli.common import UsageError, writable
from crossval.errors import EXIT_CHECK_FAILED, EXIT_OK

HELP = ("golden regression figures of every study: recompute and compare with the golden "
        "files (exit 1 if any moved)")

#: the golden folder of the regression tests, relative to the project root (the directory the
#: commands are run from, as the default results directory reports/default)
DEFAULT_GOLDEN_DIR = Path("tests") / "golden"
DEFAULT_GOLDEN_FILE = DEFAULT_GOLDEN_DIR / "truncation_golden.json"


def add_arguments(s) -> None:
    s.add_argument("groups", nargs="*", metavar="GROUP",
                   help="truncation, damped, chain, postflutter (default: all)")
    s.add_argument("--update", action="store_true",
                   help="rewrite the golden files deliberately and print what moved")
    s.add_argument("--slow", action="store_true",
                   help="also the figures that need long runs (limit cycles, Hopf, long chains)")
    s.add_argument("--golden-dir", metavar="DIR", default=str(DEFAULT_GOLDEN_DIR),
                   help=f"folder of the golden files (default: {DEFAULT_GOLDEN_DIR}, relative "
                   "to the current directory: the project root)")
    s.add_argument("--golden", metavar="FILE", default=None,
                   help="the truncation group only, against this golden file")


def _truncation_file(args) -> int:
    from crossval.golden import GoldenFileError, format_outcome, run_golden
    if args.update:
        writable("file", "--golden", args.golden)
    try:
        outcome = run_golden(args.golden, update=args.update)
    except GoldenFileError as exc:
        raise UsageError(str(exc)) from None
    print(format_outcome(outcome))
    return EXIT_OK if outcome.updated or outcome.passed else EXIT_CHECK_FAILED


def run(args) -> int:
    from crossval.golden import GoldenFileError
    from crossval.golden_groups import check, format_rows, update

    if args.golden is not None:
        if set(args.groups) - {"truncation"}:
            raise UsageError("--golden FILE: the truncation group's file; name no other group")
        return _truncation_file(args)
    try:
        if args.update:
            for path in update(args.groups, args.golden_dir):
                print(f"crossval golden: rewrote {path}")
            return EXIT_OK
        rows = check(args.groups, args.golden_dir, slow=args.slow)
    except GoldenFileError as exc:
        raise UsageError(str(exc)) from None
    print(format_rows(rows))
    return EXIT_OK if all(r.passed for r in rows) else EXIT_CHECK_FAILED
