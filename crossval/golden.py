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

Mutations (tests/test_regression.py): a coefficient of Eq. (41) changed in-process, or an
engine's tip load made a dead load, must move at least one figure beyond its tolerance.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterable, Sequence

from crossval.results import METRICS_CSV, read_csv, read_json, study_result
from crossval.study_results import AmplitudeSweep, ErrorBudget, Validity
from models.column import ParameterError
from crossval.validate import StoredFileError, check_golden
from models.engines import BUILTIN_ENGINES, OPTIONAL_ENGINES
from models.trajectory import OK, atomic_write

SCHEMA_VERSION = 1

#: the suite whose cases and truncation study the figures are taken from
SUITE = "default"
#: the canonical case of issue 3: q0 = (0.1, 0.1), F = 0.5 x flutter load, g on, 10 s
CANONICAL_CASE = "a010_f050_g"
#: cases of the default suite whose paper / consistent max_err vs exact are figures. Chosen to
#: span amplitude (0.01..0.5 rad), load (0..0.95 x flutter), g on/off and initial rates; at
#: g = 0 paper and consistent are the same cubic equations (their figures coincide), and
#: consistent at 0.01 rad (1.3e-11 rad) is left out: it is at the level of the suite's own
#: integration error (paper/consistent run at rtol 1e-10) and could not tell a change apart.
MODEL_CASES: dict[str, tuple[str, ...]] = {
    "paper": ("a001_f050_g", "a010_f050_g", "a030_f050_g", "a050_f000_g", "a050_f050_g0",
              "a010_f075_g", "a010_f095_g0", "a020_f095_g", "a010_f000_g0_v"),
    "consistent": ("a010_f050_g", "a030_f050_g", "a050_f000_g", "a050_f050_g0",
                   "a010_f075_g", "a010_f095_g0", "a020_f095_g", "a010_f000_g0_v"),
}
#: the engines whose error bars are figures (canonical case, default settings): every built-in
#: engine of the registry whose dependency is not optional (every installation has them)
ENGINES_CHECKED: tuple[str, ...] = tuple(n for n in BUILTIN_ENGINES if n not in OPTIONAL_ENGINES)

#: probe integration (tolerance measurement): every analytic model at this rtol / atol
PROBE_RTOL, PROBE_ATOL = 1e-13, 1e-15
#: validity probe: brentq evaluations at this rtol instead of truncation.VALIDITY_RTOL
PROBE_VALIDITY_RTOL = 1e-12
#: tolerance = SAFETY x the measured integration contribution (plus the floors below)
SAFETY = 10.0
REL_FLOOR = 1e-6            # analytic max_err figures (round-off, dependency patch releases)
ENGINE_REL = 0.05           # engine error bars
ORDER_ABS_FLOOR = 1e-6      # fitted orders and intercepts (decades)
SHARE_ABS_FLOOR = 1e-6      # error-budget shares
STABILITY_REL_FLOOR = 1e-9  # loads from eigen-analysis

COMPARISON_RULE = ("passed when |new - golden| <= abs + rel * |golden|; a golden value of "
                   "null (figure undefined, e.g. a threshold not reached below a_max) must "
                   "stay null, and a number must stay a number")

GROUPS = ("suite", "sweep", "budget", "validity", "stability")


class GoldenFileError(ValueError):
    """The golden file is missing or unreadable; names the file and what to do."""


# -- the figures ------------------------------------------------------------------------
@dataclass(frozen=True)
class FigureSpec:
    """One regression figure.

    id        : unique, "<group>/<case or variant>/..." (the golden file's key)
    group     : suite | sweep | budget | validity | stability
    figure    : what it is, for humans ("max_err paper vs exact", "fitted order of paper")
    case      : suite case name, truncation variant ("g_F0.5", "g0_F0.5") or column ("g", "g0")
    unit      : rad, -, decades, N
    simulators: the models / engines whose change can move it (what must run to compute it)
    key       : group-specific selector (suite: (metric, a, b); sweep: (model, field); ...)
    """

    id: str
    group: str
    figure: str
    case: str
    unit: str
    simulators: tuple[str, ...]
    key: tuple = ()


def _study_setup():
    """(suite, study params, study config) of the suite's ``[truncation]`` section."""
    from crossval import truncation as tr
    from crossval.suite import load_suite
    suite = load_suite(SUITE)
    if suite.truncation is None:
        raise ParameterError("suite", SUITE, "must have a [truncation] section (the golden "
                             "sweep, budget and validity figures are those of its study)")
    return suite, suite.truncation.params, tr.resolve_config(suite.truncation.config)


def study_variants(params, cfg) -> list[tuple[str, object]]:
    """(name, params) of each column variant, exactly as ``run_truncation_study`` builds them:
    g = params.g or 0, F = fraction x flutter load of that column."""
    from reference.stability import flutter_load
    out = []
    for grav in cfg["gravity"]:
        base = params if grav else params.with_(g=0.0)
        F_fl = flutter_load(base.with_(F=0.0))
        for frac in cfg["load_fractions"]:
            out.append((f"{'g' if grav else 'g0'}_F{frac:g}", base.with_(F=float(frac) * F_fl)))
    return out


def golden_specs() -> list[FigureSpec]:
    """Every figure of the golden file, in file order."""
    from crossval import truncation as tr
    _, params, cfg = _study_setup()
    specs: list[FigureSpec] = []
    for model, cases in MODEL_CASES.items():
        for case in cases:
            specs.append(FigureSpec(f"suite/{case}/max_err/{model}~exact", "suite",
                                    f"max_err {model} vs exact", case, "rad",
                                    (model, "exact"), ("max_err", model, "exact")))
    for eng in ENGINES_CHECKED:
        specs.append(FigureSpec(f"suite/{CANONICAL_CASE}/max_err/{eng}~exact", "suite",
                                f"max_err {eng} vs exact (engine error bar)", CANONICAL_CASE,
                                "rad", (eng, "exact"), ("max_err", eng, "exact")))
        specs.append(FigureSpec(f"suite/{CANONICAL_CASE}/max_err/paper~{eng}", "suite",
                                f"max_err paper vs {eng}", CANONICAL_CASE, "rad",
                                ("paper", eng), ("max_err", "paper", eng)))
    variants = [name for name, _ in study_variants(params, cfg)]
    for var in variants:
        for model in cfg["models"]:
            for fld, unit in (("fitted_order", "-"), ("intercept_log10", "decades")):
                what = "fitted order p of max_err ~ a^p" if fld == "fitted_order" else \
                    "intercept log10(max_err / rad) at a = 1 rad of the fit"
                specs.append(FigureSpec(f"sweep/{var}/{model}/{fld}", "sweep",
                                        f"{what}, {model} vs exact", var, unit,
                                        (model, "exact"), (model, fld)))
    a_b = float(cfg["budget_amplitude"])
    for var in variants:
        for term in tr.TERMS:
            specs.append(FigureSpec(f"budget/{var}/a{a_b:g}/share/{term}", "budget",
                                    f"error-budget share of the {term} term (paper)", var, "-",
                                    ("paper", "exact"), ("share", term)))
        specs.append(FigureSpec(f"budget/{var}/a{a_b:g}/remainder_share", "budget",
                                "error-budget remainder share (term interaction, paper)", var,
                                "-", ("paper", "exact"), ("remainder_share",)))
        specs.append(FigureSpec(f"budget/{var}/a{a_b:g}/paper_max_err", "budget",
                                "max_err paper vs exact of the budget run", var, "rad",
                                ("paper", "exact"), ("paper_max_err",)))
    for var in variants:
        for thr in cfg["validity_thresholds"]:
            specs.append(FigureSpec(f"validity/{var}/rel{100 * float(thr):g}%", "validity",
                                    f"amplitude where paper's rel_max_err reaches "
                                    f"{100 * float(thr):g} %", var, "rad",
                                    ("paper", "exact"), (float(thr),)))
    for col in ("g", "g0"):
        for fld, what in (("flutter_load", "flutter load (lowest F of frequency coalescence)"),
                          ("flutter_upper_load", "upper flutter boundary (divergence beyond)"),
                          ("divergence_load", "divergence load (entry into the divergence regime)")):
            specs.append(FigureSpec(f"stability/{col}/{fld}", "stability", what, col, "N",
                                    ("linear",), (fld,)))
    return specs


def select_specs(specs: Sequence[FigureSpec] | None = None, *, groups: Iterable[str] | None = None,
                 allowed: Iterable[str] | None = None,
                 touching: Iterable[str] | None = None) -> list[FigureSpec]:
    """The specs of ``groups`` whose simulators are all in ``allowed`` and include at least one
    of ``touching`` (each filter skipped when None)."""
    specs = golden_specs() if specs is None else list(specs)
    g = None if groups is None else set(groups)
    al = None if allowed is None else set(allowed)
    to = None if touching is None else set(touching)
    return [s for s in specs if (g is None or s.group in g)
            and (al is None or set(s.simulators) <= al)
            and (to is None or set(s.simulators) & to)]


# -- computing ----------------------------------------------------------------------------
@dataclass
class Fresh:
    """Freshly computed figures: id -> value (None: undefined, see details[id]['reason'])."""

    values: dict[str, float | None] = field(default_factory=dict)
    details: dict[str, dict] = field(default_factory=dict)
    wall_time: float = 0.0


def _case_hash(case, sims) -> str:
    """sha256 of what determines a case's figure for the pair ``sims``."""
    import hashlib
    content = {"params": case.params.as_dict(), "q0": list(case.state0.q),
               "qdot0": list(case.state0.qdot), "t_end": case.t_end, "dt_out": case.dt_out,
               "max_angle": case.max_angle,
               "settings": {s: case.settings[s].as_dict() for s in sims if s in case.settings}}
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def _suite_figures(specs, probe: bool, out: Fresh) -> None:
    from crossval.metrics import common_grid, compare
    from crossval.cases import simulator_settings
    from crossval.simulators import simulate
    from crossval.suite import load_suite
    from reference.models import MODELS

    suite = load_suite(SUITE)
    names = {c.name for c in suite.cases}
    by_case: dict[str, list[FigureSpec]] = {}
    for s in specs:
        by_case.setdefault(s.case, []).append(s)
    for case_name, sp in by_case.items():
        if case_name not in names:
            for s in sp:
                out.values[s.id] = None
                out.details[s.id] = {"reason": f"case {case_name!r} is not in suite {SUITE!r}"}
            continue
        case = suite.case(case_name)
        sims = sorted({x for s in sp for x in s.key[1:3]})
        if probe:  # only the analytic models are re-integrated for the probe
            sims = [x for x in sims if x in MODELS]
        trajs, errors = {}, {}
        for name in sims:
            if name not in case.simulators:
                errors[name] = f"{name} is not a simulator of case {case_name}"
                continue
            settings = simulator_settings(case, name)
            if probe:
                settings = replace(settings, rtol=PROBE_RTOL, atol=PROBE_ATOL)
            try:
                trajs[name] = simulate(name, case.params, case.state0, settings)
            except Exception as exc:  # an engine that raises: its figures are undefined
                errors[name] = f"{type(exc).__name__}: {exc}"
        for s in sp:
            metric, a, b = s.key
            if a not in sims or b not in sims:
                continue
            info = {"case_sha256": _case_hash(case, (a, b))}
            bad = [f"{x}: {errors[x]}" for x in (a, b) if x in errors]
            bad += [f"{x} {trajs[x].status} at t = {trajs[x].t_fail:.6g} s: {trajs[x].message}"
                    for x in (a, b) if x in trajs and trajs[x].status != OK]
            if bad:
                out.values[s.id] = None
                info["reason"] = "; ".join(bad)
                if a in trajs and b in trajs and min(len(trajs[a].t), len(trajs[b].t)) >= 2:
                    grid = common_grid([trajs[a], trajs[b]], case.dt_out)
                    part = compare(trajs[a], trajs[b], grid)
                    info["reason"] += (f"; {metric} over the {part['t_compared']:.4g} s both ran: "
                                       f"{part[metric]:.4g}")
            else:
                grid = common_grid([trajs[a], trajs[b]], case.dt_out)
                out.values[s.id] = compare(trajs[a], trajs[b], grid)[metric]
                info["settings"] = {x: trajs[x].settings for x in (a, b)}
            out.details[s.id] = info


def sweep_figure(sweep, spec: FigureSpec):
    """The value of a sweep spec from an ``AmplitudeSweep`` (fresh or a variant's stored one)."""
    model, fld = spec.key
    return getattr(sweep.models[model], fld)


def budget_figure(budget, spec: FigureSpec):
    """The value of a budget spec from an ``ErrorBudget``."""
    if spec.key[0] == "share":
        return budget.terms[spec.key[1]].share
    return getattr(budget, spec.key[0])


def validity_figure(validity, spec: FigureSpec):
    """(amplitude, details) of a validity spec from a ``Validity``."""
    entry = next(r for r in validity.results if abs(r.threshold - spec.key[0]) < 1e-15)
    return entry.amplitude, {k: v for k, v in entry.as_dict().items() if k != "amplitude"}


def _refit(sweep, rtol: float):
    """``sweep`` with every model's order refitted by the study's fit-range rule at ``rtol``."""
    from dataclasses import replace

    from crossval import truncation as tr
    models = {}
    for m, d in sweep.models.items():
        ok = ["ok" if s1 == "ok" and s2 == "ok" else "stopped"
              for s1, s2 in zip(d.status, sweep.exact_status)]
        models[m] = replace(d, **tr.fit_error_order(sweep.amplitudes, d.max_err, d.rel_err,
                                                    rtol, ok))
    return replace(sweep, models=models)


def _study_figures(specs, probe: bool, out: Fresh) -> None:
    """sweep, budget and validity figures, per variant, as ``run_truncation_study`` computes
    them (same config; validity on the paper sweep's relative errors)."""
    import numpy as np

    from crossval import truncation as tr
    _, params, cfg = _study_setup()
    common = dict(t_end=cfg["t_end"], shape=cfg["shape"], dt_out=cfg["dt_out"])
    rtol = PROBE_RTOL if probe else cfg["rtol"]
    for var, p in study_variants(params, cfg):
        sp = [s for s in specs if s.case == var]
        if not sp:
            continue
        sweep_specs = [s for s in sp if s.group == "sweep"]
        val_specs = [s for s in sp if s.group == "validity"]
        bud_specs = [s for s in sp if s.group == "budget"]
        models = sorted({s.key[0] for s in sweep_specs} | ({"paper"} if val_specs else set()))
        sweep = None
        if models:
            sweep = AmplitudeSweep.from_dict(tr.amplitude_sweep(
                p, cfg["sweep_amplitudes"], models=tuple(models), rtol=rtol, **common))
            if probe:  # refit with the study's fit-range rule (its floor is 1e3 x cfg rtol)
                sweep = _refit(sweep, cfg["rtol"])
        for s in sweep_specs:
            out.values[s.id] = sweep_figure(sweep, s)
            d = sweep.models[s.key[0]]
            out.details[s.id] = {k: getattr(d, k) for k in ("predicted_order", "n_points",
                                                            "a_range", "spread_decades", "rule")}
        if bud_specs:
            budget = ErrorBudget.from_dict(tr.error_budget(p, cfg["budget_amplitude"], rtol=rtol,
                                                           **common))
            for s in bud_specs:
                out.values[s.id] = budget_figure(budget, s)
                out.details[s.id] = {"amplitude": budget.amplitude, "status": budget.status}
        if val_specs:
            rel = [np.nan if v is None else v for v in sweep.models["paper"].rel_err]
            validity = Validity.from_dict(tr.validity_amplitudes(
                p, cfg["validity_thresholds"], a_max=cfg["validity_a_max"],
                sweep=(sweep.amplitudes, rel),
                rtol=PROBE_VALIDITY_RTOL if probe else tr.VALIDITY_RTOL, **common))
            for s in val_specs:
                out.values[s.id], out.details[s.id] = validity_figure(validity, s)


def _upper_flutter_closed_form(params) -> float:
    """Upper root of (S2) of reference/stability.py:
    f = 7/2 - 2 gamma + sqrt((1 - gamma)(2 - gamma)), F = f k / L."""
    g = params.gamma
    return (3.5 - 2.0 * g + math.sqrt((1.0 - g) * (2.0 - g))) * params.k / params.L


def _stability_figures(specs, probe: bool, out: Fresh) -> None:
    from reference.stability import (divergence_load, flutter_load, flutter_load_closed_form,
                                     stability_report)
    _, params, _ = _study_setup()
    for s in specs:
        col = params.with_(F=0.0) if s.case == "g" else params.with_(F=0.0, g=0.0)
        fld = s.key[0]
        if probe:  # the closed forms (S2): an independent evaluation of the same roots
            value = {"flutter_load": flutter_load_closed_form(col),
                     "flutter_upper_load": _upper_flutter_closed_form(col),
                     "divergence_load": None}[fld]
        elif fld == "flutter_load":
            value = flutter_load(col)
        elif fld == "divergence_load":
            value = divergence_load(col)
        else:
            value = stability_report(col)["flutter_upper_load"]
        out.values[s.id] = value
        out.details[s.id] = {"gamma": col.gamma, "params": col.as_dict()}
        if value is None:
            out.details[s.id]["reason"] = ("no such load for g >= 0 (reference/stability.py: the "
                                           "follower load never causes divergence)")


def compute_figures(specs: Sequence[FigureSpec] | None = None, probe: bool = False) -> Fresh:
    """Compute the figures of ``specs`` (default: all). ``probe``: the same figures with far
    tighter integration (PROBE_RTOL; engines are not rerun), used to measure tolerances."""
    specs = golden_specs() if specs is None else list(specs)
    start = time.perf_counter()
    out = Fresh()
    _suite_figures([s for s in specs if s.group == "suite"], probe, out)
    _study_figures([s for s in specs if s.group in ("sweep", "budget", "validity")], probe, out)
    _stability_figures([s for s in specs if s.group == "stability"], probe, out)
    out.wall_time = time.perf_counter() - start
    return out


# -- tolerances ---------------------------------------------------------------------------
def engine_tolerance(name: str) -> tuple[float, float, str]:
    """(rel, abs, reason) of an engine's error-bar figure: the engine's own
    ``golden_tolerance`` class data where it declares one, else ENGINE_REL with the reason
    of ``_engine_reason``."""
    from models.engines import get_engine
    own = getattr(get_engine(name), "golden_tolerance", None)
    return tuple(own) if own else (ENGINE_REL, 0.0, _engine_reason(name))


def _engine_reason(name: str) -> str:
    from models.engines import get_engine
    cls = get_engine(name)
    knob = (f"dt = {cls.default_dt:g} s" if cls.step_kind == "fixed"
            else f"rtol = {cls.default_rtol:g}")
    return (f"{name}'s error against exact is set by its integrator ({cls.step_kind} step, "
            f"declared order {cls.order:g}, default {knob}; exact's own error, ~1e-11 rad at rtol "
            f"1e-12, is negligible beside it); 5 % covers round-off and dependency patch "
            f"releases; a build change (tip load, joints, springs, masses, step) moves it by far "
            f"more (a dead tip load: see the mutation tests)")


def _delta(v, p):
    if v is None or p is None:
        return None
    return abs(float(v) - float(p))


def assign_tolerances(specs: Sequence[FigureSpec], fresh: Fresh, probe: Fresh) -> dict[str, dict]:
    """id -> {"rel", "abs", "reason", "measured"} for every spec (see the module docstring)."""
    from crossval import truncation as tr
    from reference.models import MODELS
    _, _, cfg = _study_setup()
    tol: dict[str, dict] = {}
    for s in specs:
        v, pv = fresh.values.get(s.id), probe.values.get(s.id)
        d = _delta(v, pv)
        measured = {"probe_value": pv, "integration_contribution": d}
        if s.group == "suite" and all(x in MODELS for x in s.simulators):
            a, b = s.key[1:3]
            st = fresh.details.get(s.id, {}).get("settings", {})
            rt = ", ".join(f"{x} at rtol {st.get(x, {}).get('rtol', float('nan')):g}"
                           for x in (a, b))
            tol[s.id] = {
                "rel": REL_FLOOR, "abs": SAFETY * (d or 0.0),
                "reason": (f"DOP853 at the suite's settings ({rt}); measured integration "
                           f"contribution |figure - figure with every model at rtol "
                           f"{PROBE_RTOL:g}| = {d if d is not None else float('nan'):.2e} rad; abs "
                           f"= {SAFETY:g} x that covers step-selection changes across scipy "
                           f"versions, rel {REL_FLOOR:g} covers round-off and patch releases, "
                           f"while a changed coefficient of the model that acts in this case "
                           f"moves the figure by percents (mutation tests)"),
                "measured": measured}
        elif s.group == "suite" and s.key[1] in MODELS:   # model vs engine: paper~E
            a, eng = s.key[1], s.key[2]
            ref_id = f"suite/{s.case}/max_err/{a}~exact"
            eng_id = f"suite/{s.case}/max_err/{eng}~exact"
            ref_tol = tol.get(ref_id) or {"rel": REL_FLOOR, "abs": 0.0}
            ref_v = fresh.values.get(ref_id) or 0.0
            eng_v = fresh.values.get(eng_id) or 0.0
            e_rel, e_abs, _ = engine_tolerance(eng)
            tol[s.id] = {
                "rel": 0.0,
                "abs": ref_tol["abs"] + ref_tol["rel"] * abs(ref_v) + e_rel * eng_v + e_abs,
                "reason": (f"= {a}-vs-exact error +- {eng}'s error bar (triangle inequality); "
                           f"tolerance = the {a}-vs-exact tolerance ({ref_id}) + {eng}'s own "
                           f"error-bar tolerance ({e_rel:g} x its error vs exact, {eng_v:.3g} "
                           f"rad, + {e_abs:g} rad)"),
                "measured": {"paper_vs_exact": ref_v, "engine_vs_exact": eng_v}}
        elif s.group == "suite":                        # engine vs exact
            e_rel, e_abs, reason = engine_tolerance(s.key[1])
            tol[s.id] = {"rel": e_rel, "abs": e_abs, "reason": reason, "measured": {}}
        elif s.group == "sweep":
            tol[s.id] = {
                "rel": 0.0, "abs": max(SAFETY * (d or 0.0), ORDER_ABS_FLOOR),
                "reason": (f"least-squares slope/intercept over the sweep points in the fit range "
                           f"(runs at DOP853 rtol {cfg['rtol']:g}, atol = rtol x a); measured "
                           f"integration contribution (same fit points, runs at rtol "
                           f"{PROBE_RTOL:g}) = {d if d is not None else float('nan'):.2e}; abs = "
                           f"max({SAFETY:g} x that, {ORDER_ABS_FLOOR:g}); a changed coefficient "
                           f"of the model moves the intercept by ~0.1 decade and more, and the "
                           f"order by ~2 where it changes the lowest truncated order (mutation "
                           f"tests)"),
                "measured": measured}
        elif s.group == "budget":
            is_err = s.key[0] == "paper_max_err"
            tol[s.id] = {
                "rel": REL_FLOOR if is_err else 0.0,
                "abs": SAFETY * (d or 0.0) if is_err else max(SAFETY * (d or 0.0), SHARE_ABS_FLOOR),
                "reason": (f"L2 projections of hybrid-model trajectory differences (DOP853 rtol "
                           f"{cfg['rtol']:g}); measured integration contribution (runs at rtol "
                           f"{PROBE_RTOL:g}) = {d if d is not None else float('nan'):.2e}; "
                           + (f"abs = {SAFETY:g} x that, rel {REL_FLOOR:g} (round-off)" if is_err
                              else f"abs = max({SAFETY:g} x that, {SHARE_ABS_FLOOR:g})")
                           + "; a change to any of the paper model's terms moves the shares "
                             "by far more (mutation tests)"),
                "measured": measured}
        elif s.group == "validity":
            rel_meas = (d / abs(v)) if (d is not None and v) else 0.0
            tol[s.id] = {
                "rel": max(SAFETY * tr.VALIDITY_XTOL_REL, SAFETY * rel_meas), "abs": 0.0,
                "reason": (f"brentq on log(rel_max_err(a)) stops within {tr.VALIDITY_XTOL_REL:g} "
                           f"relative of the root, and a different step sequence changes its "
                           f"path: rel = max({SAFETY:g} x {tr.VALIDITY_XTOL_REL:g}, {SAFETY:g} x "
                           f"measured integration contribution {rel_meas:.1e} relative (runs at "
                           f"rtol {PROBE_VALIDITY_RTOL:g} instead of {tr.VALIDITY_RTOL:g})); "
                           f"null = not reached for a <= {cfg['validity_a_max']:g} rad, must stay "
                           f"null"),
                "measured": measured}
        else:  # stability
            rel_meas = (d / abs(v)) if (d is not None and v) else 0.0
            probe_text = (f"measured |numerical - closed form (S2)| = {rel_meas:.1e} relative"
                          if d is not None else "no independent closed form is evaluated")
            tol[s.id] = {
                "rel": max(STABILITY_REL_FLOOR, SAFETY * rel_meas), "abs": 0.0,
                "reason": (f"roots of the linear characteristic quadratic (S1) from the matrices, "
                           f"polished by brentq to 4 eps relative; {probe_text}; rel = "
                           f"max({STABILITY_REL_FLOOR:g}, {SAFETY:g} x measured); a change to "
                           f"M, K or the load model moves it by > 1e-3 relative; null (no such "
                           f"load) must stay null"),
                "measured": measured}
    return tol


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
            "code_fingerprint": code_fingerprint(("truncation", "golden")),
            "study_integrator": tr.integrator_name()}


def build_document(specs: Sequence[FigureSpec], fresh: Fresh, probe: Fresh) -> dict:
    from crossval.serialize import jsonable
    suite, params, cfg = _study_setup()
    tol = assign_tolerances(specs, fresh, probe)
    figures = []
    for s in specs:
        t = tol[s.id]
        figures.append({
            "id": s.id, "group": s.group, "figure": s.figure, "case": s.case, "unit": s.unit,
            "simulators": list(s.simulators), "value": fresh.values.get(s.id),
            "tolerance": {"rel": t["rel"], "abs": t["abs"]}, "reason": t["reason"],
            "measured": t["measured"], "details": fresh.details.get(s.id, {})})
    return jsonable({
        "schema": SCHEMA_VERSION,
        "title": "Golden figures of the truncation accuracy of Beck's column (issue 6)",
        "comparison_rule": COMPARISON_RULE,
        "provenance": {**provenance(), "compute_wall_time": fresh.wall_time,
                       "probe_wall_time": probe.wall_time},
        "sources": {"suite": SUITE, "suite_path": str(suite.path.name),
                    "suite_sha256": suite.sha256,
                    "canonical_case": CANONICAL_CASE,
                    "truncation_params": params.as_dict(), "truncation_config": cfg},
        "figures": figures,
    })


def load_golden(path: str | Path) -> dict:
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise GoldenFileError(f"{path}: no golden file; create it deliberately with "
                              "`crossval golden --update`") from None
    except (OSError, ValueError) as exc:
        raise GoldenFileError(f"{path}: unreadable golden file: {exc}") from None
    if doc.get("schema") != SCHEMA_VERSION or not isinstance(doc.get("figures"), list):
        raise GoldenFileError(f"{path}: not a golden file of schema {SCHEMA_VERSION} "
                              "(regenerate it with `crossval golden --update`)")
    try:  # every figure with its value, tolerance and reason: before anything is recomputed
        check_golden(doc, path)
    except StoredFileError as exc:
        raise GoldenFileError(str(exc)) from None
    return doc


def write_golden(doc: dict, path: str | Path) -> Path:
    """Write the golden file atomically (temp file + rename)."""
    import os
    text = json.dumps(doc, indent=1) + "\n"
    atomic_write(Path(path), lambda fh: fh.write(text))
    os.chmod(path, 0o644)  # a repository file, readable by all (mkstemp creates it 0600)
    return Path(path)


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
    entries = {f["id"]: f for f in golden["figures"]}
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
                                   f"(regenerate it deliberately: crossval golden --update)"))
            continue
        rel, abs_ = float(g["tolerance"]["rel"]), float(g["tolerance"]["abs"])
        ok = within(g["value"], new, rel, abs_)
        head = f"{g['figure']} [case {g['case']}] ({fid})"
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
            msg = (f"{head}: golden {fmt_figure(g['value'])} {g['unit']}, {source} {fmt_figure(new)} "
                   f"{g['unit']}: |{source} - golden| = {d:.3g} > allowed {allowed:.3g} "
                   f"(abs {abs_:.3g} + rel {rel:.3g} x |golden|; moved by "
                   f"{d / allowed if allowed else math.inf:.3g} x the tolerance). "
                   f"Tolerance reason: {g['reason']}")
        gh = (g.get("details") or {}).get("case_sha256")
        if not ok and gh and det.get("case_sha256") and det["case_sha256"] != gh:
            msg += " NOTE: the suite case itself changed since the golden file was written."
        out.append(FigureCheck(fid, g["figure"], g["case"], g["unit"], g["value"], new, rel,
                               abs_, ok, msg))
    return out


def engine_through_checks(golden: dict, values: dict) -> list[FigureCheck]:
    """Engine-vs-paper error equals exact-vs-paper error within the engine's own error bar:

        |err(paper, E)_new - err(paper, exact)_golden| <= err(E, exact)_golden (1 + ENGINE_REL)
                                                          + allowed(paper vs exact)

    (the triangle inequality on the canonical case's common grid, with the golden error bar
    of engine E and the golden truncation error), for every engine E whose paper~E figure is
    in ``values``."""
    entries = {f["id"]: f for f in golden["figures"]}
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
        allowed_px = px["tolerance"]["abs"] + px["tolerance"]["rel"] * abs(px["value"])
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
        gone = [f for f in previous["figures"] if f["id"] not in fresh.values]
        checks += [FigureCheck(f["id"], f["figure"], f["case"], f["unit"], f["value"], None,
                               0.0, 0.0, False, f"{f['id']}: dropped from the golden set")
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
        s = specs.get(f["id"])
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
                s = specs.get(f["id"])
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
