"""Helpers shared by the subcommands: the one-line parser, ``--param`` / vector parsing,
output-path checks, the ``--scheduler`` option and "did you mean" suggestions.

Nothing heavy is imported at module level: ``crossval --help`` stays fast.
"""

from __future__ import annotations

import argparse
import difflib

from crossval.errors import UsageError

#: the keys of ``--param KEY=VALUE`` (the fields of ``models.column.ColumnParams``), as the
#: help texts list them
PARAM_HELP = ("column parameter KEY=VALUE, KEY one of m, L, k, g, F, c1, c2 (SI units: kg, m, "
              "N m/rad, m/s^2, N, N m s/rad) or N (links, default 2); repeatable")


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (a UsageError, exit 2), no usage dump."""

    def error(self, message):
        raise UsageError(message)


def did_you_mean(word: str, choices) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices``, or ``""``."""
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def writable(kind: str, flag: str, path):
    """``crossval.paths`` check of an output path (kind "dir" or "file"), as a UsageError."""
    from crossval.paths import OutputPathError, check_output_dir, check_output_file
    try:
        return (check_output_dir if kind == "dir" else check_output_file)(flag, path)
    except OutputPathError as exc:
        raise UsageError(str(exc)) from None


def add_param_argument(parser, extra: str = "") -> None:
    """The ``--param KEY=VALUE`` option, with the same keys in every command."""
    parser.add_argument("--param", action="append", metavar="KEY=VALUE",
                        help=PARAM_HELP + (f"; {extra}" if extra else ""))


def parse_params(items: list[str] | None):
    """``KEY=VALUE`` pairs -> ColumnParams (KEY one of ``ColumnParams.field_names()``)."""
    from models.column import ColumnParams
    values: dict[str, float] = {}
    keys = ColumnParams.field_names()
    for item in items or []:
        key, sep, val = item.partition("=")
        key = key.strip()
        if not sep:
            raise UsageError(f"--param {item!r}: expected KEY=VALUE")
        if key not in keys:
            raise UsageError(f"--param {key!r}: unknown key{did_you_mean(key, keys)}; allowed: "
                             f"{', '.join(keys)}")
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
    from models.column import ParameterError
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


def scheduler_executor(address):
    """``--scheduler`` -> the Dask executor of a suite (None: the local joblib default)."""
    return _on_scheduler(address, lambda d, a: d.dask_executor(a))
