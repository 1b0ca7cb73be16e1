"""Helpers shared by the subcommands: the one-line parser, ``--param`` / vector parsing,
output-path checks, the ``--scheduler`` option and "did you mean" suggestions.

Nothing heavy is imported at module level: ``crossval --help`` stays fast.
"""

from __future__ import annotations

import argparse
import difflib

from crossval.errors import UsageError

def param_help() -> str:
    """The help of ``--param``: every field of ``models.column.ColumnParams`` with its unit
    and default (the same keys in every command)."""
    import dataclasses

    from models.column import ColumnParams
    ranges = getattr(ColumnParams, "_RANGES", {})
    keys = []
    for f in dataclasses.fields(ColumnParams):
        unit = ranges.get(f.name, {}).get("unit") or ("links" if f.name == "N" else "")
        keys.append(f"{f.name} ({unit + ', ' if unit else ''}default {f.default:g})")
    return ("column parameter KEY=VALUE, repeatable; KEY one of " + ", ".join(keys))


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (a UsageError, exit 2), no usage dump."""

    def error(self, message):
        raise UsageError(message)


def did_you_mean(word: str, choices) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices``, or ``""``."""
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.5)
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
                        help=param_help() + (f"; {extra}" if extra else ""))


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
        if key in values:
            raise UsageError(f"--param {key}: given twice; give each key once")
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


def scheduler_executor(address):
    """``--scheduler`` -> the Dask executor of a suite (None: the local joblib default)."""
    return _on_scheduler(address, lambda d, a: d.dask_executor(a))


def simulator_argument(name: str, flag: str = "--engine") -> str:
    """``name`` if it is an analytic model or a usable engine, else a UsageError naming
    ``flag``: the install command of an optional engine that is not installed, or the closest
    name and the list."""
    from crossval.simulators import check_simulator
    from models.column import ParameterError
    try:
        return check_simulator(name)
    except ParameterError as exc:
        raise UsageError(f"{flag} {name!r}: {exc.allowed}") from None


def engine_argument(name: str, flag: str = "ENGINE") -> str:
    """``name`` if it is a usable engine (not a model), else a UsageError naming ``flag``."""
    from models.column import ParameterError
    from models.engines import check_engine_name
    try:
        return check_engine_name(name)
    except ParameterError as exc:
        raise UsageError(f"{flag} {name!r}: {exc.allowed}") from None


def simulator_names_help() -> str:
    """The models and usable engines, for an ``--engine`` help text."""
    from crossval.simulators import SIMULATORS
    return "a model or engine: " + ", ".join(SIMULATORS)


#: what ``load_ratio`` means, in every command and in suites
LOAD_RATIO_HELP = ("F = R x the flutter load of the column as given: self-weight, dampers "
                   "c1, c2 and N links included (instead of --param F=...)")


def column_flutter_load(params) -> float | None:
    """The flutter load (N) of ``params``' column as given (F ignored): the two-bar column's,
    damped if c1 or c2 > 0, or the N-link chain's, dampers included
    (``reference.stability.flutter_load``); None if it has none. The reference
    of ``load_ratio`` everywhere (the suite's ``params.load_ratio`` uses the same rule)."""
    from reference.stability import flutter_load
    return flutter_load(params.with_(F=0.0))


def add_load_ratio_argument(parser) -> None:
    parser.add_argument("--load-ratio", type=float, metavar="R", help=LOAD_RATIO_HELP)


def params_with_load_ratio(param_items, load_ratio, flag: str = "--load-ratio"):
    """ColumnParams from ``--param`` items, with F = load_ratio x ``column_flutter_load``
    if ``load_ratio`` is given (UsageError if F is given too, or the column has none)."""
    import math
    params = parse_params(param_items)
    if load_ratio is None:
        return params
    if any(item.partition("=")[0].strip() == "F" for item in param_items or []):
        raise UsageError(f"{flag} {load_ratio!r}: give either --param F=... or {flag}")
    if not (math.isfinite(load_ratio) and load_ratio >= 0):
        raise UsageError(f"{flag} {load_ratio!r}: must be a finite number >= 0")
    F_fl = column_flutter_load(params)
    if F_fl is None:
        raise UsageError(f"{flag} {load_ratio!r}: this column (gamma = {params.gamma:.4g}) has "
                         "no flutter load; give --param F=... in N")
    return params.with_(F=load_ratio * F_fl)


def add_quiet_argument(parser) -> None:
    """``--quiet``: no progress bar or progress lines on stderr (``crossval.progress``)."""
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="no progress on stderr (default: a bar with ETA on a terminal, "
                        "one line per finished task otherwise)")
