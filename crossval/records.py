"""Typed records: frozen dataclasses that convert to and from plain JSON data, strictly.

A ``Record`` subclass declares its fields once; ``as_dict()`` gives the JSON-able dict (in
field order) and ``from_dict(d)`` builds the record back, or raises ``RecordError`` naming
the path of the offending field (``truncation.json: variants[0].error_budget: missing
field 'terms'``). A reader never probes for keys: a field is there, typed, or the file is
refused with a message that says what is wrong.

Field annotations understood by ``from_dict``:

- a ``Record`` subclass (nested record), optionally ``| None``;
- ``tuple[R, ...]`` of a ``Record`` subclass R (a JSON list of objects);
- ``dict[str, R]`` of a ``Record`` subclass R (a JSON object of objects keyed by name);
- ``float``, ``int``, ``str``, ``bool``, optionally ``| None`` (checked: an int is a float;
  a bool is neither);
- anything else (``list``, ``dict``, ``object``): plain JSON data, taken as stored.

An optional field is declared with ``optional()``: it may be absent from the dict (it is
then None) and ``as_dict`` leaves it out when it is None, so files written before the field
existed, and files of runs where it does not apply, round-trip unchanged.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from functools import lru_cache

_OPTIONAL = "record_optional"


class RecordError(ValueError):
    """A stored record does not have the declared shape; the message names the field."""


def optional(default=None):
    """A field that may be absent from the stored dict (and is omitted when None)."""
    return dataclasses.field(default=default, metadata={_OPTIONAL: True})


def _is_record(tp) -> bool:
    return isinstance(tp, type) and issubclass(tp, Record)


def _strip_none(tp):
    """(type without None, None allowed?) of an annotation."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return (args[0] if len(args) == 1 else tp), len(args) < len(typing.get_args(tp))
    return tp, False


def _check_plain(tp, value, where: str):
    if tp is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    elif tp is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif tp in (str, bool):
        ok = isinstance(value, tp)
    else:
        return value
    if not ok:
        raise RecordError(f"{where}: expected {tp.__name__}, got {type(value).__name__} "
                          f"{value!r:.60}")
    return value  # as stored: an int stays an int, so as_dict round-trips exactly


def _convert(tp, value, where: str):
    tp, nullable = _strip_none(tp)
    if value is None:
        if nullable or not (_is_record(tp) or tp in (float, int, str, bool)):
            return None
        raise RecordError(f"{where}: is null, expected {getattr(tp, '__name__', tp)}")
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if _is_record(tp):
        return tp.from_dict(value, where)
    if origin is tuple and args and _is_record(args[0]):
        if not isinstance(value, list):
            raise RecordError(f"{where}: expected a list of {args[0].__name__}")
        return tuple(args[0].from_dict(v, f"{where}[{i}]") for i, v in enumerate(value))
    if origin is dict and len(args) == 2 and _is_record(args[1]):
        if not isinstance(value, dict):
            raise RecordError(f"{where}: expected an object of {args[1].__name__} by name")
        return {k: args[1].from_dict(v, f"{where}.{k}") for k, v in value.items()}
    return _check_plain(tp, value, where)


def _plain(value):
    if isinstance(value, Record):
        return value.as_dict()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict) and value and isinstance(next(iter(value.values())), Record):
        return {k: v.as_dict() for k, v in value.items()}
    return value


@lru_cache(maxsize=None)
def _fields(cls) -> tuple[tuple[str, object, bool], ...]:
    hints = typing.get_type_hints(cls)
    return tuple((f.name, hints[f.name], bool(f.metadata.get(_OPTIONAL)))
                 for f in dataclasses.fields(cls))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Record:
    """Base of the typed records (see the module docstring). Subclasses are made frozen,
    keyword-only dataclasses automatically: declare the annotated fields, nothing else."""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        dataclasses.dataclass(frozen=True, kw_only=True)(cls)

    def as_dict(self) -> dict:
        """The JSON-able dict, in field order (optional fields left out when None)."""
        out = {}
        for name, _, opt in _fields(type(self)):
            value = getattr(self, name)
            if opt and value is None:
                continue
            out[name] = _plain(value)
        return out

    @classmethod
    def from_dict(cls, data, where: str | None = None):
        """The record of ``data``; ``RecordError`` naming ``where`` and the field otherwise."""
        where = where or cls.__name__
        if not isinstance(data, dict):
            raise RecordError(f"{where}: expected an object ({cls.__name__}), got "
                              f"{type(data).__name__}")
        known = {name for name, _, _ in _fields(cls)}
        extra = [k for k in data if k not in known]
        if extra:
            raise RecordError(f"{where}: unexpected field(s) {', '.join(map(repr, extra))} for "
                              f"{cls.__name__}; known: {', '.join(sorted(known))}")
        kwargs = {}
        for name, tp, opt in _fields(cls):
            if name not in data:
                if opt:
                    continue
                raise RecordError(f"{where}: missing field {name!r} ({cls.__name__})")
            kwargs[name] = _convert(tp, data[name], f"{where}.{name}")
        return cls(**kwargs)
