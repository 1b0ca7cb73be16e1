"""``crossval golden [GROUP ...] [--update] [--reformat] [--slow]``: recompute the golden
figures of each group (truncation, damped, chain, postflutter; none named: all) and compare
them with their files under ``--golden-dir`` with one rule (exit 1 if any moved; a bad golden
file or a check that compares nothing is bad input, exit 2); ``--update`` recomputes and
rewrites the groups' files deliberately; ``--reformat`` rewrites them in the current layout
keeping every stored value, tolerance and reason (nothing recomputed). ``--golden FILE``
checks (or rewrites) the truncation figures against that one file, with their detailed table."""

from __future__ import annotations

from pathlib import Path

from crossval.cli.common import UsageError, writable
from crossval.errors import EXIT_CHECK_FAILED, EXIT_OK

HELP = ("golden regression figures of every study: recompute and compare with the golden "
        "files (exit 1 if any moved)")

#: the golden folder of the regression tests, relative to the project root (the default
#: of --golden-dir is resolved there, whatever the current directory)
DEFAULT_GOLDEN_DIR = Path("tests") / "golden"
DEFAULT_GOLDEN_FILE = DEFAULT_GOLDEN_DIR / "truncation_golden.json"


def add_arguments(s) -> None:
    s.add_argument("groups", nargs="*", metavar="GROUP",
                   help="truncation, damped, chain, postflutter (default: all)")
    s.add_argument("--update", action="store_true",
                   help="recompute every figure (the slow ones too) and rewrite the golden files "
                   "deliberately")
    s.add_argument("--reformat", action="store_true",
                   help="rewrite the golden files in the current layout, keeping every value, "
                   "tolerance and reason (nothing recomputed)")
    s.add_argument("--slow", action="store_true",
                   help="also the figures that need long runs (limit cycles, Hopf, long chains)")
    s.add_argument("--golden-dir", metavar="DIR", default=None,
                   help=f"folder of the golden files (default: {DEFAULT_GOLDEN_DIR} of the "
                   "project)")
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
    from crossval.golden_groups import GOLDEN_DIR, check, format_rows, reformat, update

    if args.update and args.reformat:
        raise UsageError("--update and --reformat: choose one (--update recomputes, "
                         "--reformat keeps the stored figures)")
    golden_dir = GOLDEN_DIR if args.golden_dir is None else Path(args.golden_dir)
    if args.golden is not None:
        if args.reformat:
            raise UsageError("--golden FILE with --reformat: use --golden-dir DIR")
        if set(args.groups) - {"truncation"}:
            raise UsageError("--golden FILE: the truncation group's file; name no other group")
        return _truncation_file(args)
    try:
        if args.update or args.reformat:
            for path in (update if args.update else reformat)(args.groups, golden_dir):
                print(f"crossval golden: rewrote {path}")
            return EXIT_OK
        rows = check(args.groups, golden_dir, slow=args.slow)
    except GoldenFileError as exc:
        raise UsageError(str(exc)) from None
    print(format_rows(rows))
    return EXIT_OK if all(r.passed for r in rows) else EXIT_CHECK_FAILED
