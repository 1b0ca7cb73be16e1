"""Tolerances of the golden figures, each with its reason (``assign_tolerances``): most are
SAFETY x a measured integration contribution (the probe), with a stated floor."""

from __future__ import annotations

from typing import Sequence

from crossval.golden_compute import PROBE_RTOL, PROBE_VALIDITY_RTOL, Fresh
from crossval.golden_specs import FigureSpec, study_setup

#: tolerance = SAFETY x the measured integration contribution (plus the floors below)
SAFETY = 10.0
REL_FLOOR = 1e-6            # analytic max_err figures (round-off, dependency patch releases)
ENGINE_REL = 0.05           # engine error bars
ORDER_ABS_FLOOR = 1e-6      # fitted orders and intercepts (decades)
SHARE_ABS_FLOOR = 1e-6      # error-budget shares
STABILITY_REL_FLOOR = 1e-9  # loads from eigen-analysis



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


def _nan_text(d) -> str:
    return f"{d if d is not None else float('nan'):.2e}"


def _suite_model_tol(s: FigureSpec, d, measured: dict, fresh: Fresh) -> dict:
    """A model's max_err vs exact in a suite case."""
    a, b = s.key[1:3]
    st = fresh.details.get(s.id, {}).get("settings", {})
    rt = ", ".join(f"{x} at rtol {st.get(x, {}).get('rtol', float('nan')):g}" for x in (a, b))
    return {"rel": REL_FLOOR, "abs": SAFETY * (d or 0.0),
            "reason": (f"DOP853 at the suite's settings ({rt}); measured integration "
                       f"contribution |figure - figure with every model at rtol "
                       f"{PROBE_RTOL:g}| = {_nan_text(d)} rad; abs "
                       f"= {SAFETY:g} x that covers step-selection changes across scipy "
                       f"versions, rel {REL_FLOOR:g} covers round-off and patch releases, "
                       f"while a changed coefficient of the model that acts in this case "
                       f"moves the figure by percents (mutation tests)"),
            "measured": measured}


def _suite_model_engine_tol(s: FigureSpec, fresh: Fresh, tol: dict) -> dict:
    """A model vs an engine (paper~E): the model's tolerance plus the engine's error bar."""
    a, eng = s.key[1], s.key[2]
    ref_id = f"suite/{s.case}/max_err/{a}~exact"
    eng_id = f"suite/{s.case}/max_err/{eng}~exact"
    ref_tol = tol.get(ref_id) or {"rel": REL_FLOOR, "abs": 0.0}
    ref_v = fresh.values.get(ref_id) or 0.0
    eng_v = fresh.values.get(eng_id) or 0.0
    e_rel, e_abs, _ = engine_tolerance(eng)
    return {"rel": 0.0,
            "abs": ref_tol["abs"] + ref_tol["rel"] * abs(ref_v) + e_rel * eng_v + e_abs,
            "reason": (f"= {a}-vs-exact error +- {eng}'s error bar (triangle inequality); "
                       f"tolerance = the {a}-vs-exact tolerance ({ref_id}) + {eng}'s own "
                       f"error-bar tolerance ({e_rel:g} x its error vs exact, {eng_v:.3g} "
                       f"rad, + {e_abs:g} rad)"),
            "measured": {"paper_vs_exact": ref_v, "engine_vs_exact": eng_v}}


def _sweep_tol(d, measured: dict, cfg: dict) -> dict:
    return {"rel": 0.0, "abs": max(SAFETY * (d or 0.0), ORDER_ABS_FLOOR),
            "reason": (f"least-squares slope/intercept over the sweep points in the fit range "
                       f"(runs at DOP853 rtol {cfg['rtol']:g}, atol = rtol x a); measured "
                       f"integration contribution (same fit points, runs at rtol "
                       f"{PROBE_RTOL:g}) = {_nan_text(d)}; abs = "
                       f"max({SAFETY:g} x that, {ORDER_ABS_FLOOR:g}); a changed coefficient "
                       f"of the model moves the intercept by ~0.1 decade and more, and the "
                       f"order by ~2 where it changes the lowest truncated order (mutation "
                       f"tests)"),
            "measured": measured}


def _budget_tol(s: FigureSpec, d, measured: dict, cfg: dict) -> dict:
    is_err = s.key[0] == "paper_max_err"
    return {"rel": REL_FLOOR if is_err else 0.0,
            "abs": SAFETY * (d or 0.0) if is_err else max(SAFETY * (d or 0.0), SHARE_ABS_FLOOR),
            "reason": (f"L2 projections of hybrid-model trajectory differences (DOP853 rtol "
                       f"{cfg['rtol']:g}); measured integration contribution (runs at rtol "
                       f"{PROBE_RTOL:g}) = {_nan_text(d)}; "
                       + (f"abs = {SAFETY:g} x that, rel {REL_FLOOR:g} (round-off)" if is_err
                          else f"abs = max({SAFETY:g} x that, {SHARE_ABS_FLOOR:g})")
                       + "; a change to any of the paper model's terms moves the shares "
                         "by far more (mutation tests)"),
            "measured": measured}


def _validity_tol(v, d, measured: dict, cfg: dict) -> dict:
    from crossval import truncation as tr
    rel_meas = (d / abs(v)) if (d is not None and v) else 0.0
    return {"rel": max(SAFETY * tr.VALIDITY_XTOL_REL, SAFETY * rel_meas), "abs": 0.0,
            "reason": (f"brentq on log(rel_max_err(a)) stops within {tr.VALIDITY_XTOL_REL:g} "
                       f"relative of the root, and a different step sequence changes its "
                       f"path: rel = max({SAFETY:g} x {tr.VALIDITY_XTOL_REL:g}, {SAFETY:g} x "
                       f"measured integration contribution {rel_meas:.1e} relative (runs at "
                       f"rtol {PROBE_VALIDITY_RTOL:g} instead of {tr.VALIDITY_RTOL:g})); "
                       f"null = not reached for a <= {cfg['validity_a_max']:g} rad, must stay "
                       f"null"),
            "measured": measured}


def _stability_tol(v, d, measured: dict) -> dict:
    rel_meas = (d / abs(v)) if (d is not None and v) else 0.0
    probe_text = (f"measured |numerical - closed form (S2)| = {rel_meas:.1e} relative"
                  if d is not None else "no independent closed form is evaluated")
    return {"rel": max(STABILITY_REL_FLOOR, SAFETY * rel_meas), "abs": 0.0,
            "reason": (f"roots of the linear characteristic quadratic (S1) from the matrices, "
                       f"polished by brentq to 4 eps relative; {probe_text}; rel = "
                       f"max({STABILITY_REL_FLOOR:g}, {SAFETY:g} x measured); a change to "
                       f"M, K or the load model moves it by > 1e-3 relative; null (no such "
                       f"load) must stay null"),
            "measured": measured}


def assign_tolerances(specs: Sequence[FigureSpec], fresh: Fresh, probe: Fresh) -> dict[str, dict]:
    """id -> {"rel", "abs", "reason", "measured"} for every spec (see the module docstring)."""
    from reference.models import MODELS
    _, _, cfg = study_setup()
    tol: dict[str, dict] = {}
    for s in specs:
        v, pv = fresh.values.get(s.id), probe.values.get(s.id)
        d = _delta(v, pv)
        measured = {"probe_value": pv, "integration_contribution": d}
        if s.group == "suite" and all(x in MODELS for x in s.simulators):
            tol[s.id] = _suite_model_tol(s, d, measured, fresh)
        elif s.group == "suite" and s.key[1] in MODELS:   # model vs engine: paper~E
            tol[s.id] = _suite_model_engine_tol(s, fresh, tol)
        elif s.group == "suite":                        # engine vs exact
            e_rel, e_abs, reason = engine_tolerance(s.key[1])
            tol[s.id] = {"rel": e_rel, "abs": e_abs, "reason": reason, "measured": {}}
        elif s.group == "sweep":
            tol[s.id] = _sweep_tol(d, measured, cfg)
        elif s.group == "budget":
            tol[s.id] = _budget_tol(s, d, measured, cfg)
        elif s.group == "validity":
            tol[s.id] = _validity_tol(v, d, measured, cfg)
        else:  # stability
            tol[s.id] = _stability_tol(v, d, measured)
    return tol
