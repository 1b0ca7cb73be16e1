"""``crossval errata``: the printed equations compared with the SymPy derivation, and
reference/ERRATA.md written from it."""

from __future__ import annotations

from pathlib import Path

from crossval.cli.common import writable
from crossval.errors import EXIT_CHECK_FAILED, EXIT_OK

HELP = ("the paper's printed equations against the SymPy derivation; --write regenerates "
        "reference/ERRATA.md")


def add_arguments(s) -> None:
    s.add_argument("--write", nargs="?", const="", metavar="PATH", help="write ERRATA.md "
                   "(default: reference/ERRATA.md of the installed package)")
    s.add_argument("--check", action="store_true", help="exit 1 if ERRATA.md (or PATH) "
                   "differs from what --write would write")
    s.add_argument("--equations", action="store_true",
                   help="also print the derived equations D3-D12")


def run(args) -> int:
    from reference.errata import ERRATA_PATH, print_equations, render_errata
    from reference.paper_equations import compare_with_paper

    path = Path(args.write) if args.write else ERRATA_PATH
    if args.write is not None:
        writable("file", "--write", path)
    if args.equations:
        print_equations()
    findings = compare_with_paper()
    for f in findings:
        print(f"{'ok ' if f.agrees else 'BAD'} {f.equation:5s} {f.part}: printed {f.printed}; "
              f"derived {f.derived}" + (f"; diff {f.difference}" if f.difference else ""))
    if args.write is None and not args.check:
        return EXIT_OK
    text = render_errata(findings)
    if args.check:
        same = path.is_file() and path.read_text() == text
        print(f"{path}: {'up to date' if same else 'differs from the derivation'}")
        if not same:
            return EXIT_CHECK_FAILED
    if args.write is not None:
        from models.trajectory import atomic_write
        atomic_write(path, lambda fh: fh.write(text))
        print(f"wrote {path}")
    return EXIT_OK
