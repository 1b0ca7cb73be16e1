"""Regression figures of truncation accuracy: compute them, compare them with the golden file,
rewrite it deliberately.

The golden file (the path is always passed in: the CLI's default is
``tests/golden/truncation_golden.json`` of the project, written only by
``crossval golden --update``) holds, for a canonical set of cases, figures of five groups:

suite      per-case metrics of the shipped default suite (``crossval/suites/default.toml``),
           computed exactly as ``crossval run`` computes them: the suite's own case resolution,
           the settings each simulator gets there (``crossval.cases.simulator_settings``) and
           ``crossval.metrics.compare`` on the common grid of step ``dt_out``. ``max_err`` of
           ``paper`` and ``consistent`` vs ``exact`` in nine cases (amplitudes 0.01-0.5 rad,
           loads 0-0.95 x flutter, g on/off, one with initial rates); in the canonical case
           ``a010_f050_g`` (q0 = (0.1, 0.1), F = 0.5 x flutter load, g on, 10 s) each engine's
           ``max_err`` vs ``exact`` at its default settings and ``paper`` vs each engine.
           The same (case, a, b, metric) rows are in ``reports/default/metrics.csv``.
sweep      fitted truncation orders p of max_err ~ a^p and their intercepts
           (``crossval.truncation.amplitude_sweep``) of paper, consistent and linear, for each
           column variant of the suite's ``[truncation]`` study (F = 0.5 x flutter, g on/off),
           computed with that study's config, as ``run_truncation_study`` does (the same
           figures are in ``reports/default/truncation.json``);
budget     the error-budget shares of the paper model (``error_budget``, a = 0.1 rad);
validity   the 1 % and 10 % validity amplitudes (``validity_amplitudes``);
stability  flutter, upper flutter and divergence loads of the default column, g on and off
           (``reference.stability``).

Each figure is stored with its value, a tolerance (rel and abs) and the reason for that
tolerance beside it; most tolerances are 10 x a *measured* integration contribution (the same
figure recomputed with far tighter integration: the "probe", stored under ``measured``) with a
stated floor. Rule: |new - golden| <= abs + rel * |golden|; a figure that is undefined in the
golden file (None, e.g. a threshold not reached) must stay undefined.

Mutations (tests/test_golden.py): a coefficient of Eq. (41) changed in-process, or an
engine's tip load made a dead load, must move at least one figure beyond its tolerance.

Modules: ``crossval.golden_specs`` (which figures), ``crossval.golden_compute`` (computing
them), ``crossval.golden_tolerances`` (their tolerances and reasons), and this one: the
golden file, the comparison, the ``crossval golden`` command and the stored-results reader.
The names of the other three that callers use are re-exported here.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterable, Sequence

from crossval.golden_compute import (Fresh, budget_figure, compute_figures, sweep_figure,
                                     validity_figure)
from crossval.golden_specs import (CANONICAL_CASE, ENGINES_CHECKED, SUITE, FigureSpec,
                                   golden_specs, select_specs, study_setup)
from crossval.golden_tolerances import ENGINE_REL, assign_tolerances
from crossval.golden_file import (COMPARISON_RULE, GoldenDoc, GoldenFileError, GoldenFigure,
                                  read_golden)
from crossval.golden_file import write_golden as write_golden_doc
from crossval.results import METRICS_CSV, read_csv, read_json, study_result

__all__ = ["run_golden", "format_outcome", "GoldenOutcome", "load_golden", "write_golden",
           "GoldenFileError", "compare_figures", "engine_through_checks", "FigureCheck",
           "fmt_figure", "within", "stored_values", "compute_figures", "Fresh", "golden_specs",
           "select_specs", "FigureSpec", "SUITE", "CANONICAL_CASE", "ENGINES_CHECKED",
           "COMPARISON_RULE"]

#: crossval modules whose source goes into the golden file's code fingerprint
GOLDEN_MODULES = ("truncation", "truncation_config", "truncation_limits", "golden", "golden_specs",
                  "golden_compute", "golden_tolerances", "golden_file")

#: the group of this golden file in ``crossval.golden_groups``, and its title
GROUP = "truncation"
TITLE = "Golden figures of the truncation accuracy of Beck's column"


# -- the golden file --------------------------------------------------------------------
def provenance() -> dict:
    from crossval import truncation as tr
    from crossval.provenance import code_fingerprint, git_commit, package_versions
    from importlib.metadata import PackageNotFoundError, version
    versions = package_versions()
    try:
        versions["numba"] = version("numba")
    except PackageNotFoundError:
        versions["numba"] = None
    return {"created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "command": "crossval golden --update",
            "versions": versions, "git_commit": git_commit(),
            "code_fingerprint": code_fingerprint(GOLDEN_MODULES),
            "study_integrator": tr.integrator_name()}


def build_document(specs: Sequence[FigureSpec], fresh: Fresh, probe: Fresh) -> dict:
    """The golden document (``crossval.golden_file`` layout) of the fresh figures, each with
    its tolerance measured against the probe."""
    from crossval.serialize import jsonable
    suite, params, cfg = study_setup()
    tol = assign_tolerances(specs, fresh, probe)
    figures = []
    for s in specs:
        t = tol[s.id]
        details = {"group": s.group, "description": s.figure, "case": s.case,
                   "simulators": list(s.simulators), "measured": t["measured"],
                   **fresh.details.get(s.id, {})}
        v = fresh.values.get(s.id)
        figures.append(GoldenFigure(s.id, None if v is None else float(v), float(t["rel"]),
                                    float(t["abs"]), t["reason"], False, s.unit,
                                    jsonable(details)))
    doc = GoldenDoc(GROUP, TITLE, tuple(figures),
                    jsonable({**provenance(), "compute_wall_time": fresh.wall_time,
                              "probe_wall_time": probe.wall_time}),
                    jsonable({"suite": SUITE, "suite_path": str(suite.path.name),
                              "suite_sha256": suite.sha256, "canonical_case": CANONICAL_CASE,
                              "truncation_params": params.as_dict(),
                              "truncation_config": cfg}))
    return doc.as_dict()


def load_golden(path: str | Path) -> dict:
    """The truncation golden file at ``path``, validated (``crossval.golden_file``: size
    bound, schema, finite numbers) before anything is recomputed; its document."""
    return read_golden(path, GROUP).as_dict()


def write_golden(doc: dict, path: str | Path) -> Path:
    """Write the golden document atomically (temp file + rename)."""
    return write_golden_doc(GoldenDoc.from_dict(doc), path)


# -- comparing --------------------------------------------------------------------------
@dataclass(frozen=True)
class FigureCheck:
    """One figure compared with its golden value."""

    id: str
    figure: str
    case: str
    unit: str
    golden: float | None
    new: float | None
    rel: float
    abs: float
    passed: bool
    message: str

    @property
    def allowed(self) -> float | None:
        return None if self.golden is None else self.abs + self.rel * abs(self.golden)

    @property
    def diff(self) -> float | None:
        if self.golden is None or self.new is None:
            return None
        return abs(self.new - self.golden)


def fmt_figure(v) -> str:
    return "null" if v is None else f"{v:.10g}"


def within(golden, new, rel: float, abs_: float) -> bool:
    """The comparison rule (COMPARISON_RULE)."""
    if golden is None or new is None:
        return golden is None and new is None
    if not (math.isfinite(golden) and math.isfinite(new)):
        return False
    return abs(new - golden) <= abs_ + rel * abs(golden)


def compare_figures(golden: dict, values: dict, details: dict | None = None,
                    ids: Iterable[str] | None = None, source: str = "new") -> list[FigureCheck]:
    """Every id of ``values`` (or ``ids``) against the golden file's entry, in file order.

    An id missing from the golden file fails ("not in the golden file"); golden figures that
    were not computed are not reported. Messages name the figure, the case, the golden and
    the new value, the difference, the allowed difference and the tolerance's reason.
    """
    details = details or {}
    entries = {f["figure"]: f for f in golden["figures"]}
    wanted = list(values) if ids is None else list(ids)
    order = [i for i in entries if i in wanted] + [i for i in wanted if i not in entries]
    out = []
    for fid in order:
        new = values.get(fid)
        det = details.get(fid, {})
        g = entries.get(fid)
        if g is None:
            out.append(FigureCheck(fid, fid, "?", "", None, new, 0.0, 0.0, False,
                                   f"{fid}: {source} {fmt_figure(new)} is not in the golden file "
                                   f"(regenerate it deliberately: crossval golden {GROUP} "
                                   "--update)"))
            continue
        rel, abs_ = float(g["rel"]), float(g["abs"])
        ok = within(g["value"], new, rel, abs_)
        gd = g.get("details") or {}
        case, unit = gd.get("case", "?"), g.get("unit", "")
        head = f"{gd.get('description', fid)} [case {case}] ({fid})"
        if ok:
            msg = f"{head}: golden {fmt_figure(g['value'])}, {source} {fmt_figure(new)}: within tolerance"
        elif g["value"] is None or new is None:
            why = det.get("reason") or ""
            msg = (f"{head}: golden {fmt_figure(g['value'])}, {source} {fmt_figure(new)}: the figure went "
                   f"from {'undefined' if g['value'] is None else 'a number'} to "
                   f"{'undefined' if new is None else 'a number'}" + (f" ({why})" if why else ""))
        else:
            allowed = abs_ + rel * abs(g["value"])
            d = abs(new - g["value"])
            msg = (f"{head}: golden {fmt_figure(g['value'])} {unit}, {source} {fmt_figure(new)} "
                   f"{unit}: |{source} - golden| = {d:.3g} > allowed {allowed:.3g} "
                   f"(abs {abs_:.3g} + rel {rel:.3g} x |golden|; moved by "
                   f"{d / allowed if allowed else math.inf:.3g} x the tolerance). "
                   f"Tolerance reason: {g['reason']}")
        gh = gd.get("case_sha256")
        if not ok and gh and det.get("case_sha256") and det["case_sha256"] != gh:
            msg += " NOTE: the suite case itself changed since the golden file was written."
        out.append(FigureCheck(fid, gd.get("description", fid), case, unit, g["value"], new,
                               rel, abs_, ok, msg))
    return out


def engine_through_checks(golden: dict, values: dict) -> list[FigureCheck]:
    """Engine-vs-paper error equals exact-vs-paper error within the engine's own error bar:

        |err(paper, E)_new - err(paper, exact)_golden| <= err(E, exact)_golden (1 + ENGINE_REL)
                                                          + allowed(paper vs exact)

    (the triangle inequality on the canonical case's common grid, with the golden error bar
    of engine E and the golden truncation error), for every engine E whose paper~E figure is
    in ``values``."""
    entries = {f["figure"]: f for f in golden["figures"]}
    px = entries.get(f"suite/{CANONICAL_CASE}/max_err/paper~exact")
    out = []
    for fid, new in values.items():
        head = f"suite/{CANONICAL_CASE}/max_err/paper~"
        if not fid.startswith(head) or fid.endswith("~exact"):
            continue
        eng = fid[len(head):]
        ee = entries.get(f"suite/{CANONICAL_CASE}/max_err/{eng}~exact")
        name = f"through/{CANONICAL_CASE}/{eng}"
        if px is None or ee is None or px["value"] is None or ee["value"] is None or new is None:
            out.append(FigureCheck(name, f"paper vs {eng} through the engine", CANONICAL_CASE,
                                   "rad", None, new, 0.0, 0.0, False,
                                   f"{name}: cannot check (golden paper~exact / {eng}~exact or the "
                                   f"new paper~{eng} error is missing or undefined)"))
            continue
        bar = ee["value"] * (1.0 + ENGINE_REL)
        allowed_px = px["abs"] + px["rel"] * abs(px["value"])
        d = abs(new - px["value"])
        ok = d <= bar + allowed_px
        msg = (f"paper vs {eng} through the engine [case {CANONICAL_CASE}]: new err(paper, {eng}) "
               f"= {new:.10g} rad, golden err(paper, exact) = {px['value']:.10g} rad, difference "
               f"{d:.3g} rad {'<=' if ok else '>'} {eng}'s golden error bar {ee['value']:.3g} rad "
               f"x (1 + {ENGINE_REL:g}) + paper-vs-exact tolerance {allowed_px:.3g} rad")
        out.append(FigureCheck(name, f"paper vs {eng} through the engine", CANONICAL_CASE, "rad",
                               px["value"], new, 0.0, bar + allowed_px, ok, msg))
    return out


# -- the command ----------------------------------------------------------------------------
@dataclass
class GoldenOutcome:
    path: Path
    updated: bool
    checks: list[FigureCheck]
    through: list[FigureCheck]
    wall_time: float
    previous_existed: bool = True

    @property
    def moved(self) -> list[FigureCheck]:
        return [c for c in self.checks + self.through if not c.passed]

    @property
    def passed(self) -> bool:
        return not self.moved


def run_golden(path: str | Path, update: bool = False,
               specs: Sequence[FigureSpec] | None = None) -> GoldenOutcome:
    """Recompute the golden figures and compare them with the golden file; with ``update``,
    rewrite the file (atomically) and report what moved relative to the previous one."""
    path = Path(path)
    start = time.perf_counter()
    if not update:
        golden = load_golden(path)
        fresh = compute_figures(specs)
        return GoldenOutcome(path, False, compare_figures(golden, fresh.values, fresh.details),
                             engine_through_checks(golden, fresh.values),
                             time.perf_counter() - start)
    all_specs = golden_specs() if specs is None else list(specs)
    try:
        previous = load_golden(path)
    except GoldenFileError:
        previous = None
    fresh = compute_figures(all_specs)
    probe = compute_figures(all_specs, probe=True)
    doc = build_document(all_specs, fresh, probe)
    checks, through = [], []
    if previous is not None:
        checks = compare_figures(previous, fresh.values, fresh.details)
        gone = [f for f in previous["figures"] if f["figure"] not in fresh.values]
        checks += [FigureCheck(f["figure"], f["details"].get("description", f["figure"]),
                               f["details"].get("case", "?"), f.get("unit", ""), f["value"],
                               None, 0.0, 0.0, False, f"{f['figure']}: dropped from the golden set")
                   for f in gone]
        through = engine_through_checks(previous, fresh.values)
    write_golden(doc, path)
    return GoldenOutcome(path, True, checks, through, time.perf_counter() - start,
                         previous is not None)


def format_outcome(outcome: GoldenOutcome) -> str:
    """The table printed by ``crossval golden``."""
    rows = outcome.checks + outcome.through
    w_fig = max([len("figure")] + [len(c.id) for c in rows])
    head = f"{'figure':<{w_fig}}  {'golden':>16}  {'new':>16}  {'tolerance':>22}  pass"
    lines = []
    if outcome.updated:
        lines.append(f"crossval golden: rewrote {outcome.path}"
                     + ("" if outcome.previous_existed else " (new file)"))
        if outcome.previous_existed:
            lines.append("changes relative to the previous golden file (its tolerances):")
    if rows:
        lines += [head, "-" * len(head)]
        for c in rows:
            tol = (f"<= {c.abs:.2g} abs" if c.id.startswith("through/") else
                   f"{c.abs:.2g} + {c.rel:.2g} rel")
            lines.append(f"{c.id:<{w_fig}}  {fmt_figure(c.golden):>16}  {fmt_figure(c.new):>16}  "
                         f"{tol:>22}  {'ok' if c.passed else 'MOVED'}")
    moved = outcome.moved
    if moved:
        lines.append("")
        lines += [f"MOVED {c.message}" for c in moved]
    n = len(rows)
    if outcome.updated:
        lines.append(f"{len(moved)} of {n} figures moved (file rewritten deliberately); "
                     f"wall time {outcome.wall_time:.1f} s")
    else:
        lines.append(f"{n} figures, {len(moved)} moved; {'PASSED' if not moved else 'FAILED'}; "
                     f"wall time {outcome.wall_time:.1f} s")
    return "\n".join(lines)


# -- the suite's stored results --------------------------------------------------------------
def stored_values(results_dir: str | Path, golden: dict) -> tuple[dict, dict, list[str]]:
    """Golden-figure values read from a results directory of ``crossval run``.

    metrics.csv rows (case, a, b, metric) give the suite figures; truncation.json (if present
    and run with the golden file's study config) the sweep, budget and validity figures.
    Returns (values, details, notes); raises FileNotFoundError without metrics.csv.
    """
    root = Path(results_dir)
    rows = {(r["case"], r["a"], r["b"], r["metric"]): r["value"]
            for r in read_csv(root / METRICS_CSV)}
    specs = {s.id: s for s in golden_specs()}
    values, details, notes = {}, {}, []
    for f in golden["figures"]:
        s = specs.get(f["figure"])
        if s is None or s.group != "suite":
            continue
        metric, a, b = s.key
        raw = rows.get((s.case, a, b, metric))
        if raw is None:
            notes.append(f"{s.id}: no metrics.csv row ({s.case}, {a}, {b}, {metric})")
            continue
        values[s.id] = float(raw) if raw != "" else None
        details[s.id] = {"reason": "empty metrics.csv value"} if raw == "" else {}
    tj = root / "truncation.json"
    if tj.is_file():
        study = study_result("truncation", read_json(tj))
        from crossval.serialize import jsonable
        if jsonable(study.config) != jsonable(golden["sources"]["truncation_config"]):
            notes.append("truncation.json was run with another study config: not compared")
        else:
            variants = {v.name: v for v in study.variants}
            for f in golden["figures"]:
                s = specs.get(f["figure"])
                if (s is None or s.group not in ("sweep", "budget", "validity")
                        or s.case not in variants):
                    continue
                v = variants[s.case]
                if s.group == "sweep":
                    values[s.id] = sweep_figure(v.amplitude_sweep, s)
                elif s.group == "budget":
                    values[s.id] = budget_figure(v.error_budget, s)
                else:
                    values[s.id], details[s.id] = validity_figure(v.validity, s)
    else:
        notes.append(f"{tj} absent: sweep, budget and validity figures not compared")
    return values, details, notes
