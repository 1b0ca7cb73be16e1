"""Data assembly of the report: the small analyses of the stored numbers that the sections
show (nothing is simulated: every value comes from ``crossval.results.Results`` or from the
closed-form functions of ``reference.stability`` / ``models.column``)."""

from __future__ import annotations

import math

import numpy as np

from crossval.report.markup import fmt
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


# -- sentence parts the first screen uses ------------------------------------------------
def engine_setting(name: str, settings: dict) -> str:
    """'dt = 1e-4 s' or 'rtol = 1e-10', by the engine's declared step kind."""
    try:
        from models.engines import get_engine
        kind = get_engine(name).step_kind
    except Exception:  # engine not importable here: the number alone
        return ""
    key, unit = ("dt", " s") if kind == "fixed" else ("rtol", "")
    value = settings.get(key)
    return f", {key} = {value:g}{unit}" if isinstance(value, (int, float)) else ""


def checks_sentence(res: Results) -> tuple[str, str]:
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
