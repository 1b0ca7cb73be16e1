"""Every group of golden figures behind one comparison: ``crossval golden [GROUP ...] [--update]``.

A group is the golden file of one study (``truncation``, ``damped``, ``chain``,
``postflutter``), named in ``GROUPS``; its file lives in the golden folder the caller passes
(the CLI's default: ``tests/golden`` of the project). Each figure, whatever the group, is read
as ONE schema, ``Golden``: its value, its tolerance (rel, abs) and the reason for it, and
whether it needs the long runs (``slow``). ONE rule compares a recomputed figure with it
(``crossval.golden.within``): passed when |new - golden| <= abs + rel |golden|; a golden
value of None (undefined, e.g. a threshold not reached) must stay undefined; a figure of the
file that was not recomputed fails. A check that compares nothing is an error
(``GoldenFileError``), never a pass.

Adding a group = a ``GoldenGroup`` line in ``GROUPS`` with the group's compute function
(``slow -> {figure id: value}``) and its writer (``path -> None``); a group whose file is not
in the common layout (``{"figures": {id: {"value", "rel", "abs", "reason", "slow"}}}``) gives a
reader too.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple

from crossval.golden import GoldenFileError, fmt_figure, within


class Golden(NamedTuple):
    """One golden figure in the common schema."""

    value: float | None
    rel: float
    abs: float
    reason: str
    slow: bool = False


class Row(NamedTuple):
    """One figure compared: group, id, golden, new, allowed difference, passed, message."""

    group: str
    id: str
    golden: float | None
    new: float | None
    limit: float
    passed: bool
    message: str


def _dict_figures(doc: dict) -> dict[str, Golden]:
    """``{"figures": {id: {"value", "rel", "abs", "reason"[, "slow"]}}}`` (chain, damped,
    post-flutter)."""
    return {k: Golden(f["value"], float(f["rel"]), float(f.get("abs", 0.0)), f["reason"],
                      bool(f.get("slow", False))) for k, f in doc["figures"].items()}


def _list_figures(doc: dict) -> dict[str, Golden]:
    """``{"figures": [{"id", "value", "tolerance": {"rel", "abs"}, "reason"}]}`` (truncation)."""
    return {f["id"]: Golden(f["value"], float(f["tolerance"]["rel"]),
                            float(f["tolerance"]["abs"]), f["reason"]) for f in doc["figures"]}


# -- the groups' compute functions and writers (imported when used) --------------------------
def _truncation_compute(slow: bool) -> dict:
    from crossval.golden import compute_figures
    return compute_figures(None).values


def _truncation_check(path: Path, slow: bool) -> list:
    from crossval.golden import run_golden
    out = run_golden(path)
    return [Row("truncation", c.id, c.golden, c.new, c.abs + c.rel * abs(c.golden or 0.0),
                c.passed, f"truncation/{c.message}") for c in out.checks + out.through]


def _truncation_update(path: Path) -> None:
    from crossval.golden import run_golden
    run_golden(path, update=True)


def _damped_compute(slow: bool) -> dict:
    from crossval.damping_study import golden_figures
    return {k: f["value"] for k, f in golden_figures(slow=slow).items()}


def _damped_update(path: Path) -> None:
    from crossval.damping_study import write_golden
    write_golden(str(path))


def _chain_compute(slow: bool) -> dict:
    from crossval.chain_golden import golden_figures
    return {k: f["value"] for k, f in golden_figures(slow=slow).items()}


def _chain_update(path: Path) -> None:
    from crossval.chain_golden import write_golden
    write_golden(path)


def _postflutter_compute(slow: bool) -> dict:
    from crossval.postflutter.golden import compute
    return compute()


def _postflutter_update(path: Path) -> None:
    from crossval.postflutter.golden import main
    main(["--update", "--golden", str(path)])


@dataclass(frozen=True)
class GoldenGroup:
    """name: the group (``crossval golden NAME``); file: its golden file's name in the golden
    folder; compute(slow) -> {id: value}; update(path) rewrites the file deliberately;
    read(doc) -> {id: Golden}."""

    name: str
    file: str
    compute: Callable[[bool], dict]
    update: Callable[[Path], None]
    read: Callable[[dict], dict] = _dict_figures
    #: optional ``check(path, slow) -> list[Row]`` replacing compute + compare (the
    #: truncation group: its own runner adds the engine-through-checks rows, same rule)
    check: Callable | None = None


GROUPS: dict[str, GoldenGroup] = {g.name: g for g in (
    GoldenGroup("truncation", "truncation_golden.json", _truncation_compute, _truncation_update,
                _list_figures, _truncation_check),
    GoldenGroup("damped", "damped_golden.json", _damped_compute, _damped_update),
    GoldenGroup("chain", "chain_golden.json", _chain_compute, _chain_update),
    GoldenGroup("postflutter", "postflutter_golden.json", _postflutter_compute,
                _postflutter_update),
)}


def read_group(group: GoldenGroup, golden_dir) -> dict[str, Golden]:
    """The group's figures in the common schema; ``GoldenFileError`` (one line naming the
    file) when it is absent, unreadable, or a figure lacks its value, tolerance or reason."""
    path = Path(golden_dir) / group.file
    try:
        doc = json.loads(path.read_text())
        figures = group.read(doc)
    except FileNotFoundError:
        raise GoldenFileError(f"{path}: no golden file; create it deliberately with "
                              f"`crossval golden {group.name} --update`") from None
    except (OSError, ValueError) as exc:
        raise GoldenFileError(f"{path}: unreadable golden file: {exc}") from None
    except (KeyError, TypeError) as exc:
        raise GoldenFileError(f"{path}: a figure lacks {exc} (value, tolerance, reason)") from None
    for fid, g in figures.items():
        if not g.reason.strip() or g.rel < 0 or g.abs < 0:
            raise GoldenFileError(f"{path}: figure {fid}: needs a tolerance >= 0 and its reason")
    return figures


def compare(group: str, golden: dict[str, Golden], values: dict) -> list[Row]:
    """Every golden figure against its recomputed value, with the one rule."""
    rows = []
    for fid, g in golden.items():
        new = values.get(fid)
        limit = g.abs + g.rel * abs(g.value) if g.value is not None else 0.0
        ok = fid in values and within(g.value, new, g.rel, g.abs)
        if fid not in values:
            msg = f"{group}/{fid}: golden {fmt_figure(g.value)} was not recomputed"
        else:
            msg = (f"{group}/{fid}: golden {fmt_figure(g.value)}, new {fmt_figure(new)}, "
                   f"allowed {limit:.3g} ({g.reason})")
        rows.append(Row(group, fid, g.value, new, limit, ok, msg))
    for fid in values:
        if fid not in golden:
            rows.append(Row(group, fid, None, values[fid], 0.0, False,
                            f"{group}/{fid}: new {fmt_figure(values[fid])} is not in the golden "
                            f"file (regenerate it deliberately: crossval golden {group} --update)"))
    return rows


def check(groups, golden_dir, slow: bool = False) -> list[Row]:
    """Recompute and compare ``groups`` (names; empty: all) against the files in
    ``golden_dir``; the slow figures only with ``slow``. ``GoldenFileError`` if a group is
    unknown or if nothing at all is compared."""
    names = list(groups) or list(GROUPS)
    for n in names:
        if n not in GROUPS:
            raise GoldenFileError(f"unknown golden group {n!r}; groups: {', '.join(GROUPS)}")
    rows = []
    for n in names:
        group = GROUPS[n]
        golden = {k: g for k, g in read_group(group, golden_dir).items() if slow or not g.slow}
        if not golden:
            continue
        if group.check is not None:
            rows += group.check(Path(golden_dir) / group.file, slow)
        else:
            rows += compare(n, golden, group.compute(slow))
    if not rows:
        raise GoldenFileError(f"no golden figure compared (groups {', '.join(names)}"
                              f"{'' if slow else ', fast figures only: add --slow'})")
    return rows


def update(groups, golden_dir) -> list[Path]:
    """Rewrite the golden files of ``groups`` (empty: all) deliberately; their paths."""
    names = list(groups) or list(GROUPS)
    for n in names:
        if n not in GROUPS:
            raise GoldenFileError(f"unknown golden group {n!r}; groups: {', '.join(GROUPS)}")
    out = []
    for n in names:
        path = Path(golden_dir) / GROUPS[n].file
        GROUPS[n].update(path)
        out.append(path)
    return out


def format_rows(rows: list[Row]) -> str:
    moved = [r for r in rows if not r.passed]
    lines = [("ok    " if r.passed else "MOVED ") + r.message for r in rows]
    by_group = {}
    for r in rows:
        by_group.setdefault(r.group, [0, 0])[0 if r.passed else 1] += 1
    lines.append("; ".join(f"{g}: {a + b} compared, {b} moved" for g, (a, b) in by_group.items())
                 + ("; PASSED" if not moved else "; FAILED"))
    return "\n".join(lines)
