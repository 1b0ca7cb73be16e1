"""Where the paper's model stops being good enough (part of the truncation study,
``crossval.truncation``): the error budget of its four truncated terms and the validity
amplitudes of its relative error.

* ``error_budget``: the ``paper`` model's error attributed to its four truncated terms by
  restoring each exact term in turn (hybrid models, ``crossval.truncation.hybrid_model``).
* ``paper_relative_error``, ``validity_amplitudes``: the amplitude at which the ``paper``
  model's relative error first exceeds given thresholds (brentq on a monotone-checked
  sweep, up to ``VALIDITY_A_MAX``).

Plain JSON-able results (floats, lists, dicts, None for undefined values), as the rest of
the study; every run goes through ``crossval.truncation.integrate_jobs``.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import brentq

from crossval.metrics import compare, resample
from crossval.serialize import jsonable
from crossval.truncation import (TERM_DESCRIPTIONS, TERMS, _amplitudes, _settings, _shape,
                                 _state, hybrid_model, integrate_jobs)
from crossval.truncation_config import (DEFAULT_DT_OUT, DEFAULT_RTOL, DEFAULT_T_END,
                                        VALIDITY_A_MAX, VALIDITY_RTOL, VALIDITY_XTOL_REL)
from models.column import ColumnParams, check_real
from reference.models import ExactModel, PaperModel


# -- error budget -------------------------------------------------------------------
def error_budget(params: ColumnParams, amplitude: float = 0.1, t_end: float = DEFAULT_T_END,
                 rtol: float = DEFAULT_RTOL, shape=(1, 1), qdot0=0,
                 dt_out: float = DEFAULT_DT_OUT) -> dict:
    """Attribute the ``paper`` model's error against ``exact`` to its four truncated terms.

    Runs: exact, paper, the four hybrids ``hybrid_model({i})`` (paper with the exact term i)
    and the hybrid with all four restored (the exact equations again: a check, its error
    must vanish). On the common output grid, with e(t) = q_paper - q_exact (both angles):

    Reduction view (max norms, as asked of a budget):
        E_paper = max|e|, E_i = max|q_hybrid_i - q_exact|, E_all likewise
        reduction_i       = E_paper - E_i            (rad; < 0 if restoring i alone makes the
                                                      error larger: term errors that cancel)
        reduction_share_i = reduction_i / sum_j reduction_j   (None unless the sum is > 0)
        reduction_remainder = E_paper - E_all - sum_j reduction_j

    Additive view (the signed error decomposition, the ``share`` reported first):
        c_i(t) = q_paper - q_hybrid_i                (what term i's truncation does)
        share_i = <c_i, e> / <e, e>                  (L2 over the grid and both angles)
        remainder(t) = e - (q_all - q_exact) - sum_i c_i,  remainder_share = <remainder, e>/<e, e>
    so that sum_i share_i + remainder_share + <q_all - q_exact, e>/<e, e> = 1 identically;
    the remainder is the interaction of the terms (zero if their effects superposed
    linearly), a negative share a term whose error opposes the total.

    With g = 0 the self-weight terms vanish from both models, the gravity hybrid *is* the
    paper model, and its reduction and shares are exactly 0.
    """
    a = check_real("amplitude", amplitude, lower=0.0, upper=np.pi, unit="rad")
    shape = _shape(shape)
    start = time.perf_counter()
    st, s = _state(a, shape, qdot0), _settings(t_end, rtol, a, dt_out)
    classes = {"exact": ExactModel, "paper": PaperModel,
               **{t: hybrid_model({t}) for t in TERMS}, "all": hybrid_model(TERMS)}
    trajs = dict(zip(classes, integrate_jobs([(cls(params), st, s) for cls in classes.values()])))
    grid = trajs["exact"].t
    t_lo, t_hi = max(tr.t[0] for tr in trajs.values()), min(tr.t[-1] for tr in trajs.values())
    grid = grid[(grid >= t_lo) & (grid <= t_hi)]
    q = {k: resample(tr, grid).q for k, tr in trajs.items()}
    e = q["paper"] - q["exact"]
    ee = float(np.sum(e * e))

    def proj(v):
        return float(np.sum(v * e)) / ee if ee > 0 else math.nan

    max_err = {k: float(np.max(np.abs(q[k] - q["exact"]))) for k in classes if k != "exact"}
    e_paper, e_all = max_err["paper"], max_err["all"]
    reductions = {t: e_paper - max_err[t] for t in TERMS}
    total = sum(reductions.values())
    effects = {t: q["paper"] - q[t] for t in TERMS}
    residual = e - (q["all"] - q["exact"]) - sum(effects.values())
    terms = {}
    for t in TERMS:
        terms[t] = {
            "description": TERM_DESCRIPTIONS[t],
            "model": classes[t].name,
            "share": proj(effects[t]),
            "effect_max": float(np.max(np.abs(effects[t]))),
            "max_err_restored": max_err[t],
            "reduction": reductions[t],
            "reduction_share": reductions[t] / total if total > 0 else None,
            "reduction_fraction_of_paper_error": reductions[t] / e_paper if e_paper > 0 else None,
        }
    return jsonable({
        "params": params.as_dict(), "amplitude": a, "shape": shape, "t_end": t_end,
        "rtol": rtol, "dt_out": dt_out, "t_compared": float(grid[-1] - grid[0]),
        "paper_max_err": e_paper,
        "paper_rel_err": e_paper / float(np.max(np.abs(q["exact"]))),
        "all_restored_max_err": e_all,
        "terms": terms,
        "remainder_share": proj(residual),
        "remainder_max": float(np.max(np.abs(residual))),
        "all_restored_share": proj(q["all"] - q["exact"]),
        "sum_of_reductions": total,
        "reduction_remainder": e_paper - e_all - total,
        "share_definition": "share_i = <q_paper - q_hybrid_i, e> / <e, e>, e = q_paper - q_exact "
                            "(L2 over grid and both angles); remainder_share likewise for "
                            "e - (q_all - q_exact) - sum_i (q_paper - q_hybrid_i); "
                            "shares + remainder_share + all_restored_share = 1",
        "reduction_definition": "reduction_i = max_err(paper) - max_err(paper with exact term i); "
                                "reduction_share_i = reduction_i / sum of reductions (if > 0); "
                                "reduction_remainder = max_err(paper) - max_err(all restored) "
                                "- sum of reductions",
        "status": {k: tr.status for k, tr in trajs.items()},
        "wall_time": time.perf_counter() - start,
    })


# -- validity amplitudes ------------------------------------------------------------
def paper_relative_error(params: ColumnParams, a: float, t_end: float = DEFAULT_T_END,
                         rtol: float = VALIDITY_RTOL, shape=(1, 1), qdot0=0,
                         dt_out: float = DEFAULT_DT_OUT) -> float:
    """rel_max_err of ``paper`` vs ``exact`` over [0, t_end] from q0 = a * shape."""
    shape = _shape(shape)
    st, s = _state(a, shape, qdot0), _settings(t_end, rtol, a, dt_out)
    paper, exact = integrate_jobs([(PaperModel(params), st, s), (ExactModel(params), st, s)])
    return compare(paper, exact)["rel_max_err"]


def validity_amplitudes(params: ColumnParams, thresholds=(0.01, 0.10), sweep_amplitudes=None,
                        t_end: float = DEFAULT_T_END, rtol: float = VALIDITY_RTOL, shape=(1, 1),
                        qdot0=0, dt_out: float = DEFAULT_DT_OUT, a_max: float = VALIDITY_A_MAX,
                        sweep=None) -> dict:
    """Amplitude a* at which the ``paper`` model's relative error (``rel_max_err`` vs exact
    over [0, t_end]) first exceeds each threshold, for a <= a_max (default 0.5 rad).

    A sweep (``sweep_amplitudes``, default 10 geometric points 0.005..a_max, plus a_max; or
    ``sweep`` = (amplitudes, rel errors) computed by the caller) gives the first point above
    the threshold; brentq on log(rel(a)) - log(threshold) between it and the sweep point
    before it refines a*. ``monotone_below`` says whether rel(a) increased monotonically
    over the sweep up to that bracket (if not, an earlier crossing between sweep points
    cannot be excluded). None when the threshold is not reached at a <= a_max, or already
    exceeded at the smallest sweep amplitude (``below_sweep``).
    """
    thresholds = [float(check_real("thresholds", v, lower=0.0, upper=10.0)) for v in thresholds]
    a_max = check_real("a_max", a_max, lower=0.0, upper=np.pi, unit="rad")
    start = time.perf_counter()
    kw = dict(t_end=t_end, rtol=rtol, shape=shape, qdot0=qdot0, dt_out=dt_out)
    if sweep is not None:
        amps = np.asarray(sweep[0], dtype=float)
        rel = np.asarray(sweep[1], dtype=float)
        keep = amps <= a_max
        amps, rel = amps[keep], rel[keep]
        sweep_source = "given"
    else:
        amps = (_amplitudes(sweep_amplitudes, "sweep_amplitudes") if sweep_amplitudes is not None
                else np.geomspace(0.005, a_max, 11))
        amps = amps[amps <= a_max]
        rel = np.array([paper_relative_error(params, a, **kw) for a in amps])
        sweep_source = "computed"
    n_evals = 0

    def log_excess(a, thr):
        nonlocal n_evals
        n_evals += 1
        return math.log(paper_relative_error(params, a, **kw)) - math.log(thr)

    results = []
    for thr in thresholds:
        entry = {"threshold": thr, "amplitude": None, "bracket": None, "monotone_below": None,
                 "rel_err_at_amplitude": None}
        above = np.flatnonzero(rel > thr)
        if len(above) == 0:
            entry["reason"] = f"not reached for a <= {amps.max():g} rad"
        elif above[0] == 0:
            entry["reason"] = f"already exceeded at the smallest sweep amplitude {amps[0]:g} rad"
            entry["below_sweep"] = True
        else:
            i = int(above[0])
            lo, hi = float(amps[i - 1]), float(amps[i])
            entry["bracket"] = [lo, hi]
            entry["monotone_below"] = bool(np.all(np.diff(rel[: i + 1]) > 0))
            a_star = brentq(log_excess, lo, hi, args=(thr,), xtol=1e-12, rtol=VALIDITY_XTOL_REL)
            entry["amplitude"] = a_star
            entry["rel_err_at_amplitude"] = paper_relative_error(params, a_star, **kw)
        results.append(entry)
    return jsonable({
        "params": params.as_dict(), "t_end": t_end, "rtol": rtol, "shape": _shape(shape),
        "a_max": a_max, "sweep_source": sweep_source, "sweep_amplitudes": amps, "sweep_rel_err": rel,
        "rel_err_definition": "max |q_paper - q_exact| / max |q_exact| over both angles, [0, t_end]",
        "results": results, "brentq_evaluations": n_evals,
        "wall_time": time.perf_counter() - start,
    })
