"""Data assembly of the report: the small analyses of the stored numbers that the sections
show (nothing is simulated: every value comes from ``crossval.results.Results`` or from the
closed-form functions of ``reference.stability`` / ``models.column``)."""

from __future__ import annotations

import math

import numpy as np

from crossval.report.markup import fmt, order_text
from crossval.results import Results, to_float
from models.column import ParameterError
from models.trajectory import Trajectory

#: shown where a case did not run a simulator (n/a: ran, but the metric is undefined)
NOT_RUN = "—"
#: metric columns of the per-case tables, in this order (others follow)
METRIC_ORDER = ("max_err", "rms_err", "rel_max_err", "err_growth", "freq_a", "freq_b",
                "freq_shift_rel", "amp_a", "amp_b", "amp_diff_rel", "t_compared")


def best_engine_error(res: Results, case: str) -> float | None:
    """Smallest max_err of any engine against ``exact`` in ``case``: how finely the most
    accurate independent witness resolves the mechanics (None without engine metrics)."""
    vals = [res.metric(case, e, "exact", "max_err") for e in res.simulators() if is_engine(e)]
    vals = [v for v in vals if v is not None and math.isfinite(v)]
    return min(vals) if vals else None


def is_engine(name: str) -> bool:
    from models.engines import ENGINES
    return name in ENGINES


def is_model(name: str) -> bool:
    from reference.models import MODELS
    return name in MODELS


def checks(res: Results) -> list[dict]:
    out = []
    for c in res.run.get("checks", []) or []:
        pair = c.get("pair")
        if isinstance(pair, (list, tuple)):
            pair = " vs ".join(str(p) for p in pair)
        elif pair is None and "a" in c:
            pair = f"{c.get('a')} vs {c.get('b')}"
        out.append({**c, "pair": pair or ""})
    return out


def case_check_status(res: Results, case: str) -> tuple[int, list[dict]]:
    """(number of checks on ``case``, the failed ones)."""
    cs = [c for c in checks(res) if c.get("case") == case]
    return len(cs), [c for c in cs if not c.get("passed")]


def engine_agreement(res: Results) -> list[dict]:
    """Per engine: max of max_err vs exact over the cases of each status, and where."""
    status = {c["case"]: c.get("status", "") for c in res.cases}
    out = []
    for e in [s for s in res.simulators() if is_engine(s)]:
        rows = [r for r in res.metrics if r["a"] == e and r["b"] == "exact"
                and r["metric"] == "max_err" and math.isfinite(r["value"])]
        by = {}
        for r in rows:
            st = status.get(r["case"], "")
            if st not in by or r["value"] > by[st][0]:
                by[st] = (r["value"], r["case"])
        out.append({"engine": e, "n_cases": len(rows), "by_status": by})
    return out


def variants(trunc) -> tuple:
    """The column variants of a ``TruncationStudy`` (self-weight on/off x load fraction)."""
    return trunc.variants if trunc is not None else ()


def variant_label(v) -> str:
    g = "self-weight on" if v.gravity else "no self-weight"
    return f"{v.name} ({g}, F = {fmt(v.load_fraction)} x flutter load)"


def truncation_orders(trunc) -> list[tuple[str, str, float | None, float | None]]:
    """(variant, model, fitted order, predicted order) from the amplitude sweeps."""
    return [(v.name, m, d.fitted_order, d.predicted_order)
            for v in variants(trunc) for m, d in v.amplitude_sweep.models.items()]


def validity_amplitudes(trunc) -> list[tuple[str, float, float | None, str]]:
    """(variant, threshold, amplitude or None, reason) of the paper model's validity limits."""
    return [(v.name, r.threshold, r.amplitude, r.reason or "")
            for v in variants(trunc) for r in v.validity.results]


def summary_columns(res: Results) -> tuple[list[str], list[str]]:
    sims = res.simulators()
    engines = [s for s in sims if is_engine(s) and
               any(r["a"] == s and r["b"] == "exact" for r in res.metrics)]
    models = [s for s in sims if is_model(s) and s != "exact" and
              any(r["a"] == s and r["b"] == "exact" for r in res.metrics)]
    return engines, models


def error_series(trajs: dict[str, Trajectory], ref: str) -> dict[str, tuple]:
    """name -> (t (n,), max_j |q_j - q_j,ref| over the N links (n,)) on the reference's samples (Hermite
    resampling of ``crossval.metrics.resample``, exact at shared samples)."""
    from crossval.metrics import resample
    out = {}
    r = trajs[ref]
    for name, tr in trajs.items():
        if name == ref or len(tr.t) < 2:
            continue
        ra = resample(tr, r.t)
        rb = resample(r, ra.t)
        out[name] = (ra.t, np.max(np.abs(ra.q - rb.q), axis=1))
    return out


def case_params(row: dict):
    from models.column import ColumnParams
    try:
        return ColumnParams(**{k: to_float(row[k]) for k in ("m", "L", "k", "g", "F")})
    except (KeyError, ParameterError):
        return None


def base_params(res: Results):
    """The suite's column with F = 0 (first case with self-weight, else the first case)."""
    from models.column import DEFAULT_COLUMN
    rows = sorted(res.cases, key=lambda c: -(to_float(c.get("g")) > 0))
    for c in rows:
        p = case_params(c)
        if p is not None:
            return p.with_(F=0.0)
    return DEFAULT_COLUMN


def suite_engine_errors(res: Results, variant) -> dict[str, tuple]:
    """Engine vs exact max_err of the suite's cases on the variant's column (same g and load
    ratio, from rest), by initial amplitude max |q0|: the engines' error bars."""
    g_on = variant.gravity
    frac = variant.load_fraction
    amp_case = {}
    for c in res.cases:
        lr = to_float(c.get("load_ratio"))
        if ((to_float(c.get("g")) > 0) != g_on or not math.isfinite(lr) or abs(lr - frac) > 1e-6
                or to_float(c.get("q1dot_0")) != 0 or to_float(c.get("q2dot_0")) != 0):
            continue
        amp_case[c["case"]] = max(abs(to_float(c.get("q1_0"))), abs(to_float(c.get("q2_0"))))
    out = {}
    for e in [s for s in res.simulators() if is_engine(s)]:
        pts = sorted((amp_case[r["case"]], r["value"]) for r in res.metrics
                     if r["case"] in amp_case and r["a"] == e and r["b"] == "exact"
                     and r["metric"] == "max_err" and math.isfinite(r["value"]))
        if pts:
            out[e] = ([p[0] for p in pts], [p[1] for p in pts])
    return out


def nan_list(values) -> list[float]:
    return [math.nan if x is None else x for x in values]


def flatten(d, prefix="") -> list[tuple[str, object]]:
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            out += flatten(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(d, list) and d and all(isinstance(x, dict) for x in d):
        out.append((prefix, f"{len(d)} entries"))
    else:
        out.append((prefix, d))
    return out


def wall_times(run: dict) -> dict[str, dict[str, float]]:
    """{case: {simulator: seconds, "case total": seconds}} from run.json's per-case records."""
    cases = run.get("cases")
    if isinstance(cases, dict):
        cases = [{"case": k, **v} for k, v in cases.items() if isinstance(v, dict)]
    out = {}
    for c in cases if isinstance(cases, list) else []:
        if not isinstance(c, dict):
            continue
        per = {}
        sims = c.get("simulators")
        if isinstance(sims, dict):
            per = {s: to_float(d.get("wall_time")) for s, d in sims.items() if isinstance(d, dict)}
        if c.get("wall_time") is not None:
            per["case total"] = to_float(c["wall_time"])
        if per:
            out[str(c.get("case", c.get("name", "?")))] = per
    return out


# -- the headline: findings in sentences ----------------------------------------------------
def _variant(trunc, gravity: bool):
    """The first truncation variant with (True) or without (False) self-weight, or None."""
    return next((v for v in variants(trunc) if v.gravity == gravity), None)


def _order_of(v, model: str) -> float | None:
    d = v.amplitude_sweep.models.get(model) if v is not None else None
    return d.fitted_order if d is not None else None


def _truncation_finding(trunc) -> str | None:
    """What is wrong with Eq. (41): its observed order, and the term the budget blames."""
    vg, v0 = _variant(trunc, True), _variant(trunc, False)
    if vg is None or _order_of(vg, "paper") is None:
        return None
    text = (f"What is wrong with Eq. (41): with self-weight its error against the exact mechanics "
            f"grows like a^{order_text(_order_of(vg, 'paper'))} with the initial amplitude a")
    if _order_of(vg, "consistent") is not None:
        text += (f", where a consistent cubic truncation gives "
                 f"a^{order_text(_order_of(vg, 'consistent'))}")
    if v0 is not None and _order_of(v0, "paper") is not None:
        text += f"; without self-weight it is a^{order_text(_order_of(v0, 'paper'))}"
    text += "."
    budget = vg.error_budget
    shares = {t: d for t, d in budget.terms.items() if d.share is not None}
    if shares:
        term, d = max(shares.items(), key=lambda kv: abs(kv[1].share))
        text += (f" The error budget at a = {fmt(budget.amplitude)} rad gives the {term} term "
                 f"({d.description}) a share {d.share:.3f} of that error.")
    return text


def _size_finding(trunc) -> str | None:
    """How big the paper model's error is at the budget amplitude."""
    vg = _variant(trunc, True) or next(iter(variants(trunc)), None)
    if vg is None:
        return None
    b = vg.error_budget
    rel = ("" if b.paper_rel_err is None
           else f", {100 * b.paper_rel_err:.2g} % of the largest exact angle")
    return (f"How big: started from q0 = a·{tuple(b.shape)} with a = {fmt(b.amplitude)} rad on "
            f"column {vg.name}, the paper model is off the exact motion by up to "
            f"{fmt(b.paper_max_err)} rad{rel}, within {fmt(b.t_end)} s.")


def _validity_finding(trunc) -> str | None:
    """Up to which amplitude the paper model holds, per variant."""
    parts = []
    for v in variants(trunc):
        res = v.validity.results
        if not res:
            continue
        found = [f"{100 * r.threshold:g} % at a = {fmt(r.amplitude)} rad" for r in res
                 if r.amplitude is not None]
        missing = [f"{100 * r.threshold:g} %" for r in res if r.amplitude is None]
        label = "with self-weight" if v.gravity else "without self-weight"
        text = f"{label} (column {v.name}) " + (", ".join(found) if found else "")
        if missing:
            text += ("; " if found else "") + (" and ".join(missing) + " not reached for "
                                               f"a <= {fmt(v.validity.a_max)} rad")
        parts.append(text)
    if not parts:
        return None
    return ("Up to which amplitude it holds: the paper model's error first exceeds the given "
            "fraction of the amplitude " + "; ".join(parts) + ".")


def _engine_setting(name: str, settings: dict) -> str:
    """'dt = 1e-4 s' or 'rtol = 1e-10', by the engine's declared step kind."""
    try:
        from models.engines import get_engine
        kind = get_engine(name).step_kind
    except Exception:  # engine not importable here: the number alone
        return ""
    key, unit = ("dt", " s") if kind == "fixed" else ("rtol", "")
    value = settings.get(key)
    return f", {key} = {value:g}{unit}" if isinstance(value, (int, float)) else ""


def _engine_finding(res: Results) -> str | None:
    """How far each engine can be trusted: its worst error over the cases that ended ok."""
    settings = {c.get("case"): c.get("simulators") or {} for c in res.run.get("cases", [])}
    parts = []
    for ag in engine_agreement(res):
        worst = ag["by_status"].get("ok")
        if worst is None:
            continue
        value, case = worst
        sim = settings.get(case, {}).get(ag["engine"], {})
        parts.append(f"{fmt(value)} rad for {ag['engine']} (worst case {case}"
                     f"{_engine_setting(ag['engine'], sim.get('settings') or {})})")
    if not parts:
        return None
    n_ok = sum(1 for c in res.cases if c.get("status") == "ok")
    return ("How far each engine can be trusted: over the " + str(n_ok) + " cases that ended "
            "ok, the worst angle error against the exact equations is " + ", ".join(parts)
            + ". These are the error bars beside which the truncation errors are printed.")


def _stability_finding(res: Results) -> str:
    from reference import stability as st
    p = base_params(res)
    fl = st.flutter_load(p)
    div = st.divergence_load(p)
    text = (f"Linear stability of the suite's column: flutter at F = {fmt(fl)} N "
            f"(f = {fmt(fl * p.L / p.k if fl else None)})")
    return text + (f", divergence past {fmt(div)} N." if div is not None else ".")


def _checks_finding(res: Results) -> tuple[str, str]:
    """(sentence, css class) of the checks."""
    cs = checks(res)
    failed = [c for c in cs if not c.get("passed")]
    if not cs:
        return "No checks are declared in the suite.", "warn"
    if not failed:
        return f"All {len(cs)} checks passed.", "pass"
    lst = ", ".join(f"{c.get('case')}: {c.get('metric')} {c.get('pair')} = {fmt(c.get('value'))} "
                    f"(limit {c.get('limit')})" for c in failed)
    return f"{len(failed)} of {len(cs)} checks failed: {lst}.", "fail"


def findings(res: Results) -> list[tuple[str, str]]:
    """The headline: (sentence, css class) pairs, the findings first, then the checks."""
    trunc = res.truncation
    out = []
    if trunc is None and res.asked("truncation"):
        out.append(("truncation.json is missing from the results: no statement about the "
                    "truncation error of Eq. (41) can be made.", "warn"))
    for sentence in (_truncation_finding(trunc), _size_finding(trunc),
                     _validity_finding(trunc)):
        if sentence:
            out.append((sentence, ""))
    engines = _engine_finding(res)
    if engines:
        out.append((engines, ""))
    out.append((_stability_finding(res), ""))
    out.append(_checks_finding(res))
    return out
