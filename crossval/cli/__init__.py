"""``crossval``: the project's one command line.

Every task is a subcommand, one small module of this package each: the module defines
``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int`` (an exit code), and
``COMMANDS`` below names it. Adding a subcommand is that module plus one line here. Modules
import their numerics inside ``run`` (and ``add_arguments`` imports only what its own help
needs), so ``crossval --help`` stays fast: only the subcommand being run is built.

Exit codes (``crossval.errors.EXIT_CODES``, the table the help and docs/cli.md show): 0
success, 1 a check failed or a run failed where that is the result, 2 bad input the user can
fix (a flag, field, file or path, or a path or size the machine refuses for it; one line), 3
internal error (a bug or a system error not tied to a path given; one line), 130/143
interrupted/terminated.
"""

from __future__ import annotations

import importlib
import sys

from crossval.cli.common import (Parser, add_scheduler_argument, did_you_mean, parse_params,
                                 parse_vector, scheduler_client)
from crossval.errors import (EXIT_BAD_INPUT, EXIT_CHECK_FAILED, EXIT_INTERNAL, EXIT_OK,
                             UsageError, exit_code_and_message, exit_codes_epilog,
                             show_traceback)

#: subcommand name -> module (in the order ``crossval --help`` lists them)
COMMANDS: dict[str, str] = {
    "run": "crossval.cli.run",
    "report": "crossval.cli.report",
    "animate": "crossval.cli.animate",
    "simulate": "crossval.cli.simulate",
    "stability": "crossval.cli.stability",
    "postflutter": "crossval.cli.postflutter",
    "map": "crossval.cli.map",
    "golden": "crossval.cli.golden",
    "bench": "crossval.cli.bench",
    "ladder": "crossval.cli.ladder",
    "errata": "crossval.cli.errata",
    "help": "crossval.cli.help",
}

DESCRIPTION = ("Beck's column under a follower force: analytic models cross-validated "
               "against multibody engines. Run `crossval COMMAND --help` for a command's "
               "options.")
EPILOG = exit_codes_epilog()   # the table of crossval.errors.EXIT_CODES


def _version() -> str:
    from crossval import __version__
    return __version__


def command_module(name: str):
    """The module of subcommand ``name`` (imported on first use)."""
    return importlib.import_module(COMMANDS[name])


def build_parser(commands=None, listed=None) -> Parser:
    """The ``crossval`` parser. The subcommands in ``listed`` (default: all) are listed;
    only those in ``commands`` (default: all) get their arguments (which may import the
    registries they list)."""
    parser = Parser(prog="crossval", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"crossval {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name in COMMANDS:
        if listed is not None and name not in listed:
            continue
        module = command_module(name)
        s = sub.add_parser(name, help=module.HELP, description=module.HELP)
        if commands is None or name in commands:
            module.add_arguments(s)
        s.set_defaults(func=module.run)
    return parser


def _chosen_command(argv: list[str]) -> str | None:
    """The subcommand named in ``argv`` (its first word that is not an option)."""
    for word in argv:
        if not word.startswith("-"):
            return word
    return None


def _parse(argv: list[str]):
    name = _chosen_command(argv)
    if name is not None and name not in COMMANDS:
        raise UsageError(f"unknown command {name!r}{did_you_mean(name, COMMANDS)}; commands: "
                         f"{', '.join(COMMANDS)}")
    # a command named before any option parses with its own parser alone (the others'
    # parsers, ~0.4 ms each, would only be listed); otherwise, e.g. ``crossval -h run``,
    # the top-level parser's help lists every command
    alone = name is not None and argv.index(name) == 0
    parser = build_parser(commands=() if name is None else (name,),
                          listed=(name,) if alone else None)
    args = parser.parse_args(argv)
    if args.command is None:  # bare `crossval`: the command list
        parser.print_help()
        return None
    return args


def main(argv: list[str] | None = None) -> int:
    """Run one ``crossval`` command; every way it can end is an exit code (crossval.errors)."""
    from crossval.lifecycle import terminate_as_interrupt

    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = _parse(argv)
        if args is None:
            return EXIT_OK
        from crossval import progress
        was_quiet = progress.is_quiet()
        progress.set_quiet(was_quiet or getattr(args, "quiet", False))
        try:
            with terminate_as_interrupt():  # SIGTERM/SIGHUP end the command as Ctrl-C does
                return args.func(args)
        finally:
            progress.set_quiet(was_quiet)
    except SystemExit:  # --help, --version
        raise
    except BaseException as exc:  # noqa: BLE001 -- the one place every error becomes a code
        code, line = exit_code_and_message(exc)
        if code == EXIT_INTERNAL and show_traceback():
            import traceback
            traceback.print_exc()
        print(f"crossval: {line}", file=sys.stderr)
        return code


__all__ = ["COMMANDS", "main", "build_parser", "command_module", "UsageError", "EXIT_OK",
           "EXIT_CHECK_FAILED", "EXIT_BAD_INPUT", "EXIT_INTERNAL", "parse_params",
           "parse_vector", "add_scheduler_argument", "scheduler_client"]
