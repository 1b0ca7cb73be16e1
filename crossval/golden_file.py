"""The golden file: one layout for every group of golden figures, one reader, one writer.

A golden file (``tests/golden/<group>_golden.json`` of the project; library code takes the
path as an argument) is a JSON object:

    {"schema": 2, "group": "chain", "title": "...", "comparison_rule": "...",
     "provenance": {"command": "crossval golden chain --update", ...},
     "sources": {...},                       (the group's inputs; may be empty)
     "figures": [{"figure": "<id>", "value": <number or null>, "rel": <number >= 0>,
                  "abs": <number >= 0>, "reason": "<why this tolerance>", "slow": <bool>,
                  "unit": "<unit>",           (optional)
                  "details": {...}},          (optional: the group's own notes on the figure)
                 ...]}

Rule (``crossval.golden.within``): a figure passes when |new - golden| <= abs + rel |golden|;
a golden value of null (undefined, e.g. a threshold not reached) must stay null.

``read_golden`` checks, before anything else is read or recomputed: the file is a regular
file of at most ``MAX_GOLDEN_BYTES``, UTF-8 JSON, an object of this schema (keys, types,
every number anywhere in it finite, ids unique, the group the caller expects); any defect is
one ``GoldenFileError`` line naming the file and the field.
"""

from __future__ import annotations

import json
import math
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

SCHEMA_VERSION = 2

#: the largest golden file read: a group holds tens to a few hundred figures of ~0.3-1.5 KB
#: each (the largest file, truncation, is 72 KB for 61 figures); 4 MiB is > 50 x that, so a
#: real golden file never reaches it, while a huge or runaway file is refused before it is
#: read into memory (it is parsed whole)
MAX_GOLDEN_BYTES = 4 * 1024 * 1024

COMPARISON_RULE = ("passed when |new - golden| <= abs + rel * |golden|; a golden value of "
                   "null (figure undefined, e.g. a threshold not reached) must stay null, "
                   "and a number must stay a number")

#: keys of a figure: required ones with their JSON type, and the optional ones
FIGURE_KEYS = {"figure": str, "value": (float, type(None)), "rel": float, "abs": float,
               "reason": str, "slow": bool}
FIGURE_OPTIONAL = {"unit": str, "details": dict}
DOC_KEYS = {"schema": int, "group": str, "title": str, "comparison_rule": str,
            "provenance": dict, "sources": dict, "figures": list}


class GoldenFileError(ValueError):
    """A golden file that is missing, unreadable or not of the schema; one line naming the
    file (and the field) and what to do."""


@dataclass(frozen=True)
class GoldenFigure:
    """One golden figure: its id, value (None: undefined, must stay so), tolerance (rel,
    abs) with the reason for it, whether it needs the long runs, its unit and the group's
    notes on it (``details``: measured contributions, inputs; JSON values)."""

    figure: str
    value: float | None
    rel: float
    abs: float
    reason: str
    slow: bool = False
    unit: str = ""
    details: Mapping[str, Any] = field(default_factory=dict)

    @property
    def allowed(self) -> float | None:
        """abs + rel |value|; None where the value is undefined."""
        return None if self.value is None else self.abs + self.rel * abs(self.value)

    def as_dict(self) -> dict:
        out = {"figure": self.figure, "value": self.value, "rel": self.rel, "abs": self.abs,
               "reason": self.reason, "slow": self.slow}
        if self.unit:
            out["unit"] = self.unit
        if self.details:
            out["details"] = dict(self.details)
        return out

    @classmethod
    def from_dict(cls, d: Mapping) -> "GoldenFigure":
        return cls(d["figure"], None if d["value"] is None else float(d["value"]),
                   float(d["rel"]), float(d["abs"]), d["reason"], bool(d["slow"]),
                   d.get("unit", ""), dict(d.get("details", {})))


@dataclass(frozen=True)
class GoldenDoc:
    """A golden file: its group, title, figures (file order), provenance and sources."""

    group: str
    title: str
    figures: tuple[GoldenFigure, ...]
    provenance: Mapping[str, Any] = field(default_factory=dict)
    sources: Mapping[str, Any] = field(default_factory=dict)

    def by_id(self) -> dict[str, GoldenFigure]:
        return {f.figure: f for f in self.figures}

    def as_dict(self) -> dict:
        return {"schema": SCHEMA_VERSION, "group": self.group, "title": self.title,
                "comparison_rule": COMPARISON_RULE, "provenance": dict(self.provenance),
                "sources": dict(self.sources),
                "figures": [f.as_dict() for f in self.figures]}

    @classmethod
    def from_dict(cls, d: Mapping) -> "GoldenDoc":
        return cls(d["group"], d["title"], tuple(GoldenFigure.from_dict(f) for f in d["figures"]),
                   dict(d["provenance"]), dict(d["sources"]))


def figure_from_fields(fid: str, fields: Mapping) -> GoldenFigure:
    """A ``GoldenFigure`` from a group's figure dict ``{"value", "rel", "abs", "reason",
    "slow"?, "unit"?, ...}``: every other key goes to ``details``."""
    own = {"value", "rel", "abs", "reason", "slow", "unit", "details"}
    details = {**dict(fields.get("details") or {}),
               **{k: v for k, v in fields.items() if k not in own}}
    v = fields["value"]
    return GoldenFigure(fid, None if v is None else float(v), float(fields["rel"]),
                        float(fields.get("abs", 0.0)), str(fields["reason"]),
                        bool(fields.get("slow", False)), str(fields.get("unit", "")), details)


# -- validation ---------------------------------------------------------------------------------
_TYPE_NAMES = {str: "a string", float: "a number", int: "an integer", bool: "true/false",
               dict: "an object", list: "an array", type(None): "null"}


def _has_type(v, t) -> bool:
    if isinstance(t, tuple):
        return any(_has_type(v, x) for x in t)
    if t is float:
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    if t is int:
        return isinstance(v, int) and not isinstance(v, bool)
    return isinstance(v, t)


def _type_name(t) -> str:
    if isinstance(t, tuple):
        return " or ".join(_TYPE_NAMES[x] for x in t)
    return _TYPE_NAMES[t]


def _first_non_finite(v, where: str) -> str | None:
    """The path of the first non-finite number (NaN, inf) anywhere in ``v``, or None."""
    if isinstance(v, float) and not math.isfinite(v):
        return where
    if isinstance(v, dict):
        for k, x in v.items():
            hit = _first_non_finite(x, f"{where}.{k}")
            if hit:
                return hit
    elif isinstance(v, list):
        for i, x in enumerate(v):
            hit = _first_non_finite(x, f"{where}[{i}]")
            if hit:
                return hit
    return None


def schema_problem(doc, group: str | None = None) -> str | None:
    """What is wrong with a parsed golden document (field and why), or None."""
    if not isinstance(doc, dict):
        return f"a golden file is a JSON object, found {type(doc).__name__}"
    if doc.get("schema") != SCHEMA_VERSION:
        return (f"'schema' = {doc.get('schema')!r}: not a golden file of schema "
                f"{SCHEMA_VERSION} (rewrite it with `crossval golden --update`)")
    for key, t in DOC_KEYS.items():
        if key not in doc:
            return f"lacks '{key}'"
        if not _has_type(doc[key], t):
            return f"'{key}' must be {_type_name(t)}"
    unknown = set(doc) - set(DOC_KEYS)
    if unknown:
        return f"unknown key {sorted(unknown)[0]!r} (allowed: {', '.join(DOC_KEYS)})"
    if group is not None and doc["group"] != group:
        return f"'group' = {doc['group']!r}: the file of group {group!r} was expected"
    seen = set()
    for i, f in enumerate(doc["figures"]):
        fid = f.get("figure") if isinstance(f, dict) else None
        where = f"figures[{i}]" + (f" '{fid}'" if isinstance(fid, str) else "")
        if not isinstance(f, dict):
            return f"{where}: must be an object"
        for key, t in FIGURE_KEYS.items():
            if key not in f:
                return f"{where}: lacks '{key}'"
            if not _has_type(f[key], t):
                return f"{where}: '{key}' = {f[key]!r:.40}: must be {_type_name(t)}"
        for key, t in FIGURE_OPTIONAL.items():
            if key in f and not _has_type(f[key], t):
                return f"{where}: '{key}' must be {_type_name(t)}"
        unknown = set(f) - set(FIGURE_KEYS) - set(FIGURE_OPTIONAL)
        if unknown:
            return f"{where}: unknown key {sorted(unknown)[0]!r}"
        if not fid:
            return f"{where}: 'figure' (the id) is empty"
        if fid in seen:
            return f"{where}: duplicate id"
        seen.add(fid)
        for key in ("rel", "abs"):
            if not math.isfinite(f[key]) or f[key] < 0:
                return f"{where}: '{key}' = {f[key]!r}: must be a finite number >= 0"
        if f["value"] is not None and not math.isfinite(f["value"]):
            return f"{where}: 'value' = {f['value']!r}: must be a finite number or null"
        if not f["reason"].strip():
            return f"{where}: 'reason' is empty: every tolerance says where it comes from"
    hit = _first_non_finite(doc, "")
    return f"{hit.lstrip('.')}: not a finite number" if hit else None


# -- reading and writing --------------------------------------------------------------------------
def read_document(path) -> dict:
    """The parsed JSON of a golden file, size-bounded; ``GoldenFileError`` on a missing,
    non-regular, oversized, non-UTF-8 or non-JSON file (no schema check)."""
    path = Path(path)
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):   # a FIFO would block the read, a device never end it
            from crossval.paths import file_kind
            raise GoldenFileError(f"{path}: golden file is {file_kind(st.st_mode)}, not a "
                                  "regular file")
        if st.st_size > MAX_GOLDEN_BYTES:
            raise GoldenFileError(f"{path}: golden file of {st.st_size} bytes, beyond the "
                                  f"bound of {MAX_GOLDEN_BYTES} bytes")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_GOLDEN_BYTES + 1)
        if len(raw) > MAX_GOLDEN_BYTES:     # it grew since the stat
            raise GoldenFileError(f"{path}: golden file beyond the bound of "
                                  f"{MAX_GOLDEN_BYTES} bytes")
        return json.loads(raw.decode("utf-8"))
    except FileNotFoundError:
        raise GoldenFileError(f"{path}: no golden file; create it deliberately with "
                              "`crossval golden --update`") from None
    except (OSError, ValueError, RecursionError) as exc:
        if isinstance(exc, GoldenFileError):
            raise
        what = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise GoldenFileError(f"{path}: unreadable golden file: {what}") from None


def read_golden(path, group: str | None = None) -> GoldenDoc:
    """The golden file at ``path`` (of ``group``, if given), validated before use."""
    doc = read_document(path)
    problem = schema_problem(doc, group)
    if problem:
        raise GoldenFileError(f"{path}: {problem}")
    return GoldenDoc.from_dict(doc)


def write_golden(doc: GoldenDoc, path) -> Path:
    """Write ``doc`` at ``path`` atomically (temp file + rename, no link followed); it is
    checked against the schema first, so nothing unreadable is ever written."""
    from models.trajectory import atomic_write
    data = doc.as_dict()
    problem = schema_problem(data, doc.group)
    if problem:
        raise GoldenFileError(f"{path}: not written: {problem}")
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    if len(text.encode()) > MAX_GOLDEN_BYTES:
        raise GoldenFileError(f"{path}: not written: {len(text.encode())} bytes, beyond the "
                              f"bound of {MAX_GOLDEN_BYTES} bytes")
    atomic_write(Path(path), lambda fh: fh.write(text))
    os.chmod(path, 0o644)  # a repository file, readable by all (the temp file is 0600)
    return Path(path)
