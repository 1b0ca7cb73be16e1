"""Exit codes of ``crossval`` and the exceptions that map onto them (one table, one handler).

==== =====================================================================================
code meaning
==== =====================================================================================
0    success: the command ran and every check it makes passed
1    the command ran and its result is a failure: a check failed, a figure moved against its
     golden value, a simulation diverged or ran out of its budget
2    bad input: a one-line message naming the flag, field or file and what is allowed;
     nothing has run or been written. Also a path or a resource the machine refuses (disk
     full, read-only file system, permission, out of memory): one line naming it
3    internal error: an unexpected exception (a bug); one line, the traceback with
     ``CROSSVAL_TRACEBACK=1``
130  interrupted (Ctrl-C); 143 terminated (SIGTERM or SIGHUP): cleanup has run
==== =====================================================================================

``exit_code_and_message(exc)`` is the single place an exception becomes a code and a line;
``crossval.cli.main`` calls it. Errors of the machine and of paths (ENOSPC, EROFS, EACCES,
MemoryError, unsafe paths, ...) are mapped by ``crossval.lifecycle.exit_line``, asked before
the internal-error fallback.
"""

from __future__ import annotations

import os
import sys

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # the same value as crossval.lifecycle.EXIT_TERMINATED (128 + SIGTERM)

#: set to a non-empty value other than 0 to see the traceback of an internal error
TRACEBACK_ENV = "CROSSVAL_TRACEBACK"


class UsageError(Exception):
    """Bad command-line input (exit 2): the message names the flag and what is allowed."""


def _resource_line(exc: BaseException) -> tuple[int, str] | None:
    """``crossval.lifecycle.exit_line(exc)``: (code, line) for an error of the machine or of
    a path rather than of the code, or None."""
    from crossval import lifecycle
    exit_line = getattr(lifecycle, "exit_line", None)
    return None if exit_line is None else exit_line(exc)


def _is_bad_input(exc: BaseException) -> bool:
    if isinstance(exc, UsageError):
        return True
    column = sys.modules.get("models.column")  # loaded by anything that could raise it
    return column is not None and isinstance(exc, column.ParameterError)


def exit_code_and_message(exc: BaseException) -> tuple[int, str]:
    """The exit code and the one line ``crossval`` prints for an exception that ended a
    command."""
    from crossval.lifecycle import Terminated
    if isinstance(exc, Terminated):
        import signal
        return EXIT_TERMINATED, f"terminated ({signal.Signals(exc.signum).name})"
    if isinstance(exc, KeyboardInterrupt):
        return EXIT_INTERRUPTED, "interrupted"
    if _is_bad_input(exc):
        return EXIT_BAD_INPUT, f"error: {exc}"
    mapped = _resource_line(exc)
    if mapped is not None:
        code, text = mapped
        return code, (text if text.startswith("error: ") else f"error: {text}")
    first = (str(exc).strip().splitlines() or [""])[0]
    return EXIT_INTERNAL, (f"internal error: {type(exc).__name__}: {first} (set "
                           f"{TRACEBACK_ENV}=1 for the traceback)")


def show_traceback() -> bool:
    return os.environ.get(TRACEBACK_ENV, "") not in ("", "0")
