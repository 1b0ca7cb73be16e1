"""Every group of golden figures behind one file layout and one comparison:
``crossval golden [GROUP ...] [--update] [--reformat]``.

A group is the golden file of one study (``truncation``, ``damped``, ``chain``,
``postflutter``), named in ``GROUPS``; its file lives in the golden folder the caller passes
(the CLI's default: ``tests/golden`` of the project, ``GOLDEN_DIR``). Every file has ONE
layout, read and checked by ONE reader (``crossval.golden_file``: each figure's value, its
tolerance (rel, abs) with the reason for it, whether it needs the long runs, ``slow``). ONE
rule compares a recomputed figure with it (``crossval.golden.within``): passed when
|new - golden| <= abs + rel |golden|; a golden value of None (undefined, e.g. a threshold not
reached) must stay undefined; a figure of the file that was not recomputed fails. A check
that compares nothing is an error (``GoldenFileError``), never a pass.

Adding a group = a ``GoldenGroup`` line in ``GROUPS`` with its title, its compute function
(``slow -> {figure id: value}``) and its figures function for ``--update`` (``slow -> {id:
{"value", "rel", "abs", "reason", "slow"?, "unit"?, other keys -> details}}``); this module
writes the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, NamedTuple

from crossval.golden import fmt_figure, within
from crossval.golden_file import (GoldenDoc, GoldenFigure, GoldenFileError, figure_from_fields,
                                  read_document, read_golden, schema_problem, write_golden)
from crossval.provenance import project_root

#: the project's golden folder (the regression tests' files)
GOLDEN_DIR = project_root() / "tests" / "golden"


class Row(NamedTuple):
    """One figure compared: group, id, golden, new, allowed difference, passed, message."""

    group: str
    id: str
    golden: float | None
    new: float | None
    limit: float
    passed: bool
    message: str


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


def _damped_figures(slow: bool) -> dict:
    from crossval.damping_study import golden_figures
    return golden_figures(slow=slow)


def _chain_compute(slow: bool) -> dict:
    from crossval.chain_golden import golden_figures
    return {k: f["value"] for k, f in golden_figures(slow=slow).items()}


def _chain_figures(slow: bool) -> dict:
    from crossval.chain_golden import golden_figures
    return golden_figures(slow=slow)


def _postflutter_compute(slow: bool) -> dict:
    # the figures the [postflutter] study stored (reports/postflutter, `crossval run
    # postflutter`: a cached rerun recomputes them only when the code they depend on changed)
    from crossval.postflutter.golden import stored_figures
    return stored_figures()


def _postflutter_figures(slow: bool) -> dict:
    from crossval.postflutter.golden import figures
    return figures()


@dataclass(frozen=True)
class GoldenGroup:
    """name: the group (``crossval golden NAME``); file: its golden file's name in the golden
    folder; title: the file's title; compute(slow) -> {id: value}; figures(slow) -> {id:
    figure fields} for ``--update`` (every figure, ``slow`` True: the long ones too)."""

    name: str
    file: str
    title: str
    compute: Callable[[bool], dict]
    figures: Callable[[bool], dict] | None = None
    #: optional ``check(path, slow) -> list[Row]`` replacing compute + compare (the
    #: truncation group: its own runner adds the engine-through-checks rows, same rule)
    check: Callable | None = None
    #: optional ``update(path)`` replacing figures + the common writer (the truncation
    #: group measures its tolerances against a probe while it rewrites)
    update: Callable[[Path], None] | None = None


GROUPS: dict[str, GoldenGroup] = {g.name: g for g in (
    GoldenGroup("truncation", "truncation_golden.json",
                "Golden figures of the truncation accuracy of Beck's column",
                _truncation_compute, check=_truncation_check, update=_truncation_update),
    GoldenGroup("damped", "damped_golden.json", "Golden figures of the damped column",
                _damped_compute, _damped_figures),
    GoldenGroup("chain", "chain_golden.json",
                "Golden figures of the N-link chain and Beck's continuum",
                _chain_compute, _chain_figures),
    GoldenGroup("postflutter", "postflutter_golden.json",
                "Golden figures beyond flutter (torus at 1.05 F_fl, chaos at 1.2 F_fl)",
                _postflutter_compute, _postflutter_figures),
)}


def _group(name: str) -> GoldenGroup:
    if name not in GROUPS:
        raise GoldenFileError(f"unknown golden group {name!r}; groups: {', '.join(GROUPS)}")
    return GROUPS[name]


def read_group(group: GoldenGroup, golden_dir) -> dict[str, GoldenFigure]:
    """The group's figures, id -> ``GoldenFigure`` (file order); ``GoldenFileError`` (one
    line naming the file and the field) when it is absent, oversized, unreadable or not of
    the schema (``crossval.golden_file.read_golden``)."""
    path = Path(golden_dir) / group.file
    try:
        return read_golden(path, group.name).by_id()
    except GoldenFileError as exc:
        if "no golden file" in str(exc):
            raise GoldenFileError(f"{path}: no golden file; create it deliberately with "
                                  f"`crossval golden {group.name} --update`") from None
        raise


def compare(group: str, golden: dict[str, GoldenFigure], values: dict) -> list[Row]:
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
    ``golden_dir``; the slow figures only with ``slow``. Every file is read and checked
    before anything is recomputed. ``GoldenFileError`` if a group is unknown, a file is bad,
    or nothing at all is compared."""
    names = list(groups) or list(GROUPS)
    chosen = [_group(n) for n in names]
    files = {g.name: read_group(g, golden_dir) for g in chosen}
    rows = []
    for group in chosen:
        golden = {k: g for k, g in files[group.name].items() if slow or not g.slow}
        if not golden:
            continue
        if group.check is not None:
            rows += group.check(Path(golden_dir) / group.file, slow)
        else:
            rows += compare(group.name, golden, group.compute(slow))
    if not rows:
        raise GoldenFileError(f"no golden figure compared (groups {', '.join(names)}"
                              f"{'' if slow else ', fast figures only: add --slow'})")
    return rows


def provenance(command: str) -> dict:
    """Where a rewritten file comes from: the command, when, the versions and the commit."""
    from crossval.provenance import git_commit, package_versions
    return {"command": command,
            "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "versions": package_versions(), "git_commit": git_commit()}


def group_document(group: GoldenGroup, fields: dict, sources: dict | None = None) -> GoldenDoc:
    """The golden document of ``group`` from its figures' fields (id -> {"value", "rel",
    "abs", "reason", "slow"?, "unit"?, ...}); other keys of a figure go to its details."""
    from crossval.serialize import jsonable
    figs = tuple(figure_from_fields(k, jsonable(f)) for k, f in fields.items())
    return GoldenDoc(group.name, group.title, figs,
                     provenance(f"crossval golden {group.name} --update"), sources or {})


def update(groups, golden_dir) -> list[Path]:
    """Recompute and rewrite the golden files of ``groups`` (empty: all) deliberately, every
    figure (the slow ones too); their paths."""
    chosen = [_group(n) for n in (list(groups) or list(GROUPS))]
    out = []
    for group in chosen:
        path = Path(golden_dir) / group.file
        if group.update is not None:
            group.update(path)
        else:
            write_golden(group_document(group, group.figures(True)), path)
        out.append(path)
    return out


def reformat(groups, golden_dir) -> list[Path]:
    """Rewrite the golden files of ``groups`` (empty: all) in the current layout from what
    they store, recomputing nothing: every value, tolerance and reason is kept (a file of an
    older layout is converted by ``crossval.golden_legacy``; the title is the group's)."""
    from crossval.golden_legacy import legacy_document
    chosen = [_group(n) for n in (list(groups) or list(GROUPS))]
    out = []
    for group in chosen:
        path = Path(golden_dir) / group.file
        raw = read_document(path)
        if isinstance(raw, dict) and raw.get("schema") == 2:
            problem = schema_problem(raw, group.name)
            if problem:
                raise GoldenFileError(f"{path}: {problem}")
            doc = GoldenDoc.from_dict(raw)
            doc = GoldenDoc(doc.group, group.title, doc.figures, doc.provenance, doc.sources)
        else:
            try:
                doc = legacy_document(raw, group.name, group.title)
            except (KeyError, TypeError, ValueError, AttributeError) as exc:
                raise GoldenFileError(f"{path}: neither of the current nor of an older "
                                      f"golden layout ({type(exc).__name__}: {exc})") from None
        write_golden(doc, path)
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
