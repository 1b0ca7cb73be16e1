"""Truncation study: how much the cubic models lose against the exact equations, and why.

Numerics only (plots live elsewhere); every public function returns plain JSON-able data
(floats, lists, dicts, None for undefined values) for ``truncation.json``.

Parts
-----
* ``amplitude_sweep``: max |q_model - q_exact| and the relative error ``rel_max_err`` of
  ``crossval.metrics.compare`` vs the initial amplitude a (q0 = a * shape, qdot0 given), with
  the observed order p of err ~ a^p fitted on the small-amplitude range and the model's
  predicted ``error_order()`` beside it.
* ``backbone``: the frequency of q1 vs amplitude for every model and, optionally, engine,
  started on the lowest linear mode shape, with the linear frequency (a -> 0).
* ``error_budget``: the ``paper`` model's error attributed to its four truncated terms by
  restoring each exact term in turn (hybrid models).
* ``validity_amplitudes``: the amplitude at which the ``paper`` model's relative error first
  exceeds given thresholds (brentq on a monotone-checked sweep, up to ``VALIDITY_A_MAX``).
* ``run_truncation_study``: all of it, from one config dict, per column variant (load as a
  fraction of that variant's flutter load, self-weight on or off).

All analytic runs go through ``integrate_jobs`` (the one integration call: the batch
integrator ``reference.batch`` when available, else ``reference.integrate`` run by run).
Errors are measured over [0, t_end] on the output grid dt_out, with DOP853 at rtol and
atol = rtol * a.
"""

from __future__ import annotations

import copy
import math
import time
from typing import Iterable, Sequence

import numpy as np
from scipy.optimize import brentq

from crossval.serialize import jsonable
from crossval.study_results import TruncationStudy
from crossval.metrics import (compare, fit_loglog_slope, frequency_estimate, oscillation_amplitude,
                              resample)
from models.column import ColumnParams, ColumnState, ParameterError, check_real
from models.settings import RunSettings
from models.trajectory import Trajectory
from reference.models import MODELS, ExactModel, PaperModel, TwoBarColumnModel, get_model
from reference.stability import flutter_load, linear_matrices, natural_frequencies

#: the typed result of ``run_truncation_study`` (the content of truncation.json)
RESULT_CLASS = TruncationStudy

#: the paper model's four truncated terms (the term functions of ``TwoBarColumnModel``)
TERMS: tuple[str, ...] = ("coupling", "gyroscopic", "follower", "gravity")
TERM_DESCRIPTIONS = {
    "coupling": "inertia coupling M12: cos(q1 - q2) instead of 1 - (q1 - q2)^2/2 (Eq. 32)",
    "gyroscopic": "velocity-squared factor: sin(q1 - q2) instead of (q1 - q2) (Eq. 36)",
    "follower": "follower-force torque: sin(q1 - q2) instead of the cubic of Eq. 29",
    "gravity": "self-weight torques: (3 sin q1, sin q2) instead of (3 q1, q2) (Eq. 40)",
}

DEFAULT_T_END = 10.0       # s, about 6 periods of the lower mode of the default column
DEFAULT_RTOL = 1e-12       # DOP853 tolerance of the sweep runs (atol = rtol * amplitude)
DEFAULT_DT_OUT = 0.002     # s, output grid: omega_2 dt = 0.03 for the default column, so the
                           # sampled max of an error oscillation is within (omega dt)^2/8 ~ 1e-4

#: order fit ("small-amplitude range"): sweep points with
#:   rel_max_err >= FIT_REL_FLOOR_FACTOR * rtol   (the two runs' integration errors, of order
#:                                                 rtol relative, stay below ~0.1 % of it), and
#:   rel_max_err <= FIT_REL_CAP                   (error << amplitude: the error stays linear in
#:                                                 the neglected terms; beyond, the phase drift
#:                                                 saturates it near 2a and the slope drops), and
#:   a <= FIT_A_MAX                               (the next Maclaurin terms, ~a^2/20 relative,
#:                                                 stay below ~0.2 %)
FIT_REL_FLOOR_FACTOR = 1e3
FIT_REL_CAP = 1e-2
FIT_A_MAX = 0.2            # rad

#: validity amplitudes are searched for up to this amplitude (rad, ~29 deg): beyond it the
#: cubic Maclaurin series itself is off by > 0.26 % (sin 0.5 vs 0.5 - 0.5^3/6) and the
#: column is far from the small-deflection regime the cubic model is meant for
VALIDITY_A_MAX = 0.5
VALIDITY_RTOL = 1e-10      # thresholds are >= 1e-3 relative: 1e-10 integration error is ample
VALIDITY_XTOL_REL = 1e-5   # brentq relative tolerance on the amplitude

BACKBONE_T_END = 8.0       # s, about 5 periods of the lower mode of the default column


# -- small helpers ----------------------------------------------------------------
def _amplitudes(values, field: str = "amplitudes") -> np.ndarray:
    try:
        a = np.array([float(v) for v in values], dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(field, values, "must be a list of amplitudes in (0, pi) rad") from None
    if len(a) == 0 or not np.all(np.isfinite(a)) or np.any(a <= 0) or np.any(a >= np.pi):
        raise ParameterError(field, values, "must be a non-empty list of amplitudes in (0, pi) rad")
    return np.sort(a)


def _shape(shape) -> np.ndarray:
    try:
        s = np.array([float(v) for v in shape], dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("shape", shape, "must be 2 numbers (q0 = a * shape)") from None
    if s.shape != (2,) or not np.all(np.isfinite(s)) or not np.any(s != 0):
        raise ParameterError("shape", shape, "must be 2 finite numbers, not both 0")
    return s


def lowest_mode_shape(params: ColumnParams) -> np.ndarray:
    """Shape (1, v2/v1) of the lower linear mode: the real eigenvector of M^-1 K for the
    smaller omega^2 (real below the flutter load), scaled so that q1 = 1."""
    M, K = linear_matrices(params)
    lam, vec = np.linalg.eig(np.linalg.solve(M, K))
    if np.any(np.abs(lam.imag) > 1e-12 * np.max(np.abs(lam))) or np.min(lam.real) <= 0:
        raise ParameterError("F", params.F, "must be below the flutter and divergence loads "
                             "for the linear modes to be real oscillations")
    v = vec[:, int(np.argmin(lam.real))].real
    return v / v[0]


def _state(a: float, shape: np.ndarray, qdot0) -> ColumnState:
    """q0 = a * shape; qdot0 = 0 or a pair of rates (rad/s)."""
    if np.isscalar(qdot0):
        if qdot0 != 0:
            raise ParameterError("qdot0", qdot0, "must be 0 or a pair (q1dot, q2dot) in rad/s")
        qdot0 = (0.0, 0.0)
    return ColumnState(q=tuple(float(a) * shape), qdot=tuple(qdot0))


def _settings(t_end: float, rtol: float, a: float, dt_out: float) -> RunSettings:
    """DOP853 at rtol, atol = rtol * a (the same relative accuracy at every amplitude)."""
    return RunSettings(t_end=t_end, dt=dt_out, rtol=rtol, atol=rtol * a)


# -- the one integration call -------------------------------------------------------
def integrate_jobs(jobs: Sequence[tuple[TwoBarColumnModel, ColumnState, RunSettings]]
                   ) -> list[Trajectory]:
    """Integrate every (model instance, initial state, settings) job; one Trajectory each.

    The single place where this module integrates analytic models. Uses the batch
    integrator ``reference.batch.integrate_jobs`` (same DOP853 step control per member as
    ``reference.integrate.integrate``, members integrated together) when it is importable,
    else ``reference.integrate.integrate`` job by job.
    """
    try:
        from reference.batch import integrate_jobs as batch_jobs
    except ImportError:
        from reference.integrate import integrate
        return [integrate(model, state0, settings) for model, state0, settings in jobs]
    return batch_jobs(jobs)


def integrator_name() -> str:
    """Which integration path ``integrate_jobs`` takes (recorded in the results)."""
    try:
        import reference.batch  # noqa: F401
    except ImportError:
        return "reference.integrate.integrate (DOP853, one job at a time)"
    return "reference.batch.integrate_jobs (DOP853, batched)"


# -- hybrid models ------------------------------------------------------------------
_HYBRIDS: dict[frozenset, type[PaperModel]] = {}


def hybrid_model(restored: Iterable[str]) -> type[PaperModel]:
    """``PaperModel`` with the named term functions replaced by ``ExactModel``'s.

    ``restored`` is a subset of TERMS; the class is cached, so repeated calls return the
    same class. Its ``error_order`` is 5 once self-weight is exact or g = 0 (every other
    term of Eq. 41 is exact to third order), else 3 as for ``paper``.
    """
    restored = frozenset(restored)
    unknown = restored - set(TERMS)
    if unknown:
        raise ParameterError("restored", sorted(unknown), f"must be a subset of {', '.join(TERMS)}")
    if restored in _HYBRIDS:
        return _HYBRIDS[restored]
    names = [t for t in TERMS if t in restored]
    attrs = {t: staticmethod(getattr(ExactModel, t)) for t in names}
    attrs.update(
        name="paper+exact_" + "+".join(names) if names else "paper",
        description="Eq. (41) with the exact " + (", ".join(names) or "no") + " term(s) restored",
        equation="Eq. (41) with terms of Eq. (D7)",
        __doc__=f"Paper model with exact {', '.join(names) or 'no'} term(s) (truncation study).",
    )

    def error_order(self):
        return 5 if ("gravity" in restored or self.params.g == 0) else 3
    attrs["error_order"] = error_order
    cls = type("PaperHybrid_" + ("_".join(names) or "none"), (PaperModel,), attrs)
    _HYBRIDS[restored] = cls
    return cls


# -- amplitude sweep ----------------------------------------------------------------
def fit_error_order(amps, max_err, rel_err, rtol, status) -> dict:
    """Fit err ~ a^p on the small-amplitude range (see FIT_* above)."""
    amps, max_err, rel_err = (np.asarray(v, dtype=float) for v in (amps, max_err, rel_err))
    floor = FIT_REL_FLOOR_FACTOR * rtol
    use = ((rel_err >= floor) & (rel_err <= FIT_REL_CAP) & (amps <= FIT_A_MAX)
           & np.isfinite(max_err) & (max_err > 0) & np.array([s == "ok" for s in status]))
    out = {"rule": (f"{floor:.1e} <= rel_max_err <= {FIT_REL_CAP:g} and a <= {FIT_A_MAX:g} rad, "
                    "runs that reached t_end"),
           "fitted_order": None, "intercept_log10": None, "spread_decades": None,
           "slope_stderr": None, "n_points": int(use.sum()), "a_range": None}
    if use.sum() >= 2:
        fit = fit_loglog_slope(amps[use], max_err[use])
        out.update(fitted_order=fit.slope, intercept_log10=fit.intercept,
                   spread_decades=fit.spread, slope_stderr=fit.slope_stderr,
                   a_range=[float(amps[use].min()), float(amps[use].max())])
    else:
        out["reason"] = "fewer than 2 sweep points in the fit range"
    return out


def amplitude_sweep(params: ColumnParams, amplitudes, models=("paper", "consistent", "linear"),
                    t_end: float = DEFAULT_T_END, rtol: float = DEFAULT_RTOL, qdot0=0,
                    shape=(1, 1), dt_out: float = DEFAULT_DT_OUT) -> dict:
    """Error of each model against ``exact`` vs initial amplitude a (q0 = a * shape).

    For every a: the ``crossval.metrics.compare`` metrics of model vs exact over
    [0, t_end] (max_err, rel_max_err, freq_shift_rel, ...). Per model: the observed order
    p of max_err ~ a^p fitted on the small-amplitude range (``fit_error_order``) and the
    predicted ``error_order()`` (cubic truncation missing a cubic term: 3; complete cubic:
    5; linear: 3). Runs use DOP853 at ``rtol`` with atol = rtol * a.
    """
    amps = _amplitudes(amplitudes)
    shape = _shape(shape)
    t_end = check_real("t_end", t_end, lower=0.0, unit="s")
    rtol = check_real("rtol", rtol, lower=0.0, upper=1e-6)
    for name in models:
        if name not in MODELS or name == "exact":
            raise ParameterError("models", name, "must be analytic models other than exact: "
                                 + ", ".join(m for m in MODELS if m != "exact"))
    start = time.perf_counter()
    names = ("exact",) + tuple(models)
    instances = {n: get_model(n)(params) for n in names}
    jobs, keys = [], []
    for a in amps:
        st, s = _state(a, shape, qdot0), _settings(t_end, rtol, a, dt_out)
        for n in names:
            jobs.append((instances[n], st, s))
            keys.append((float(a), n))
    trajs = dict(zip(keys, integrate_jobs(jobs)))
    out_models = {}
    for n in models:
        rows = [compare(trajs[(float(a), n)], trajs[(float(a), "exact")]) for a in amps]
        status = [trajs[(float(a), n)].status for a in amps]
        ex_status = [trajs[(float(a), "exact")].status for a in amps]
        both_ok = ["ok" if s1 == "ok" and s2 == "ok" else "stopped" for s1, s2 in zip(status, ex_status)]
        max_err = [r["max_err"] for r in rows]
        rel = [r["rel_max_err"] for r in rows]
        out_models[n] = {
            "predicted_order": instances[n].error_order(),
            **fit_error_order(amps, max_err, rel, rtol, both_ok),
            "max_err": max_err,
            "rel_err": rel,
            "status": status,
            "metrics": {k: [r[k] for r in rows] for k in rows[0]},
        }
    return jsonable({
        "params": params.as_dict(), "amplitudes": amps, "shape": shape,
        "qdot0": [0.0, 0.0] if np.isscalar(qdot0) else list(qdot0),
        "t_end": t_end, "rtol": rtol, "atol": "rtol * a", "dt_out": dt_out,
        "reference": "exact", "exact_status": [trajs[(float(a), "exact")].status for a in amps],
        "rel_err_definition": "max_err / max |q_exact| over both angles and [0, t_end]",
        "models": out_models, "wall_time": time.perf_counter() - start,
    })


# -- backbone -----------------------------------------------------------------------
def _simulate_engine(name: str, params: ColumnParams, state0: ColumnState, t_end: float):
    """One engine run with its default settings; (trajectory or None, error message)."""
    from crossval.simulators import simulate
    try:
        return simulate(name, params, state0, RunSettings(t_end=t_end)), ""
    except Exception as exc:  # an engine that is missing or raises is reported, not fatal
        return None, f"{type(exc).__name__}: {exc}"


def backbone(params: ColumnParams, amplitudes, simulators=("exact", "paper", "consistent", "linear"),
             engine_amplitudes=None, t_end: float = BACKBONE_T_END,
             rtol: float = DEFAULT_RTOL, dt_out: float = DEFAULT_DT_OUT, shape="mode1") -> dict:
    """Frequency of q1 vs amplitude (backbone curves) for analytic models and engines.

    Every run starts at rest at q0 = a * shape, shape = the lower linear mode (1, v2/v1)
    (``lowest_mode_shape``) unless given, so q1 oscillates essentially in one mode and its
    zero-crossing frequency (``crossval.metrics.frequency_estimate``) is that mode's
    frequency at amplitude a; its measured amplitude (``oscillation_amplitude``) is
    reported beside it. The a -> 0 limit is the linear natural frequency omega_1.
    ``simulators`` may name analytic models and engines (``crossval.simulators.SIMULATORS``);
    engines run with their default settings, and only at ``engine_amplitudes`` (default:
    all amplitudes) since they are expensive. An engine that raises is reported with
    status "error" and its message.
    """
    amps = _amplitudes(amplitudes)
    eng_amps = amps if engine_amplitudes is None else _amplitudes(engine_amplitudes,
                                                                  "engine_amplitudes")
    shape_vec = lowest_mode_shape(params) if isinstance(shape, str) and shape == "mode1" else _shape(shape)
    t_end = check_real("t_end", t_end, lower=0.0, unit="s")
    from models.engines import ENGINES
    for name in simulators:
        if name not in MODELS and name not in ENGINES:
            raise ParameterError("simulators", name, "must be analytic models or engines: "
                                 + ", ".join(list(MODELS) + list(ENGINES)))
    models = [n for n in simulators if n in MODELS]
    engines = [n for n in simulators if n in ENGINES]
    start = time.perf_counter()
    jobs, keys = [], []
    for n in models:
        model = get_model(n)(params)
        for a in amps:
            jobs.append((model, _state(a, shape_vec, 0), _settings(t_end, rtol, a, dt_out)))
            keys.append((n, float(a)))
    runs = [(n, a, tr, "") for (n, a), tr in zip(keys, integrate_jobs(jobs))]
    for n in engines:
        for a in eng_amps:
            tr, err = _simulate_engine(n, params, _state(a, shape_vec, 0), t_end)
            runs.append((n, float(a), tr, err))
    results: dict[str, dict] = {
        n: {"kind": "engine" if n in engines else "model", "amplitudes": [], "frequency": [],
            "method": [], "amplitude_measured": [], "status": [], "message": [], "wall_time": []}
        for n in simulators}
    for n, a, tr, err in runs:
        r = results[n]
        r["amplitudes"].append(a)
        if tr is None:  # the engine raised: reported as an error entry, never as a number
            row = (None, None, None, "error", err, None)
        else:
            w, method = (frequency_estimate(tr.t, tr.q[:, 0]) if len(tr.t) >= 2
                         else (math.nan, "none"))
            row = (w, method, oscillation_amplitude(tr.t, tr.q[:, 0]), tr.status, tr.message,
                   tr.wall_time)
        for key, val in zip(("frequency", "method", "amplitude_measured", "status", "message",
                             "wall_time"), row):
            r[key].append(val)
    omegas = natural_frequencies(params)
    return jsonable({
        "params": params.as_dict(), "shape": shape_vec,
        "shape_kind": "mode1" if isinstance(shape, str) else "given",
        "t_end": t_end, "rtol": rtol, "dt_out": dt_out,
        "linear_frequency": omegas[0], "linear_frequencies": list(omegas),
        "frequency_definition": "zero crossings of q1, averaged over whole periods (rad/s)",
        "simulators": results, "wall_time": time.perf_counter() - start,
    })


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


# -- the whole study ------------------------------------------------------------------
DEFAULT_CONFIG: dict = {
    "load_fractions": [0.5],               # F as fractions of each variant's flutter load
    "gravity": [True, False],              # self-weight on (params.g) / off (g = 0)
    "t_end": DEFAULT_T_END,                # s, error measured over [0, t_end]
    "rtol": DEFAULT_RTOL,
    "dt_out": DEFAULT_DT_OUT,
    "shape": [1.0, 1.0],                   # q0 = a * shape for sweep, budget, validity
    "sweep_amplitudes": np.geomspace(0.002, 0.5, 10).tolist(),
    "models": ["paper", "consistent", "linear"],
    "budget_amplitude": 0.1,
    "validity_thresholds": [0.01, 0.10],
    "validity_a_max": VALIDITY_A_MAX,
    "backbone_amplitudes": [0.01, 0.05, 0.1, 0.2, 0.3],
    "backbone_t_end": BACKBONE_T_END,
    "include_engines": True,
    "engines": None,                       # None: every registered engine
    "engine_amplitudes": [0.05, 0.2],      # engines are expensive: two amplitudes
}


def resolve_config(config: dict | None) -> dict:
    """``DEFAULT_CONFIG`` updated with ``config`` (unknown keys and load fractions outside
    [0, 1) raise ParameterError): the configuration the study runs with."""
    cfg = copy.deepcopy(DEFAULT_CONFIG)
    for key, val in (config or {}).items():
        if key not in cfg:
            raise ParameterError("config", key, "unknown key; allowed: " + ", ".join(cfg))
        cfg[key] = val
    for frac in cfg["load_fractions"]:
        if check_real("load_fractions", frac, lower=0.0, strict=False, upper=1.0) >= 1.0:
            raise ParameterError("load_fractions", frac, "must be >= 0 and < 1 (below flutter)")
    return cfg


def _numbers(key, values, lower, upper, strict_upper=False, n=None) -> None:
    """Each of ``values`` a finite number in (lower, upper]; a non-empty list (of n)."""
    if not isinstance(values, (list, tuple)) or not values or (n is not None and len(values) != n):
        raise ParameterError(key, values, f"must be a non-empty list{f' of {n}' if n else ''} "
                             "of numbers")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ParameterError(key, v, "must be a number")
        x = check_real(key, v, lower=lower, upper=upper)
        if strict_upper and x >= upper:
            raise ParameterError(key, v, f"must be > {lower:g} and < {upper:g}")


def validate_config(config: dict | None) -> dict:
    """The study's configuration checked key by key before anything runs (``crossval.suite``
    calls it while validating a suite): ParameterError naming the key and its range."""
    from reference.models import MODELS
    cfg = resolve_config(config)
    for key in ("t_end", "backbone_t_end"):
        check_real(key, cfg[key], lower=0.0, unit="s")
    check_real("rtol", cfg["rtol"], lower=0.0, upper=0.1)
    check_real("dt_out", cfg["dt_out"], lower=0.0, upper=cfg["t_end"], unit="s")
    _numbers("sweep_amplitudes", cfg["sweep_amplitudes"], 0.0, math.pi)
    _numbers("backbone_amplitudes", cfg["backbone_amplitudes"], 0.0, math.pi)
    _numbers("engine_amplitudes", cfg["engine_amplitudes"], 0.0, math.pi)
    _numbers("validity_thresholds", cfg["validity_thresholds"], 0.0, 1.0, strict_upper=True)
    _numbers("shape", cfg["shape"], -10.0, 10.0, n=2)
    check_real("budget_amplitude", cfg["budget_amplitude"], lower=0.0, upper=math.pi)
    check_real("validity_a_max", cfg["validity_a_max"], lower=0.0, upper=math.pi)
    if not isinstance(cfg["load_fractions"], (list, tuple)) or not cfg["load_fractions"]:
        raise ParameterError("load_fractions", cfg["load_fractions"], "must be a non-empty list")
    if not isinstance(cfg["gravity"], (list, tuple)) or not cfg["gravity"] or not all(
            isinstance(g, bool) for g in cfg["gravity"]):
        raise ParameterError("gravity", cfg["gravity"], "must be a non-empty list of true/false")
    models = cfg["models"]
    if not isinstance(models, (list, tuple)) or not models or any(m not in MODELS or m == "exact"
                                                                   for m in models):
        raise ParameterError("models", models, "must be a non-empty list of the models "
                             f"{', '.join(m for m in MODELS if m != 'exact')}")
    if cfg["engines"] is not None:
        from models.engines import ENGINES
        if not isinstance(cfg["engines"], (list, tuple)) or any(e not in ENGINES
                                                                for e in cfg["engines"]):
            raise ParameterError("engines", cfg["engines"], "must be a list of the engines "
                                 f"{', '.join(ENGINES)}")
    return cfg


def run_truncation_study(params: ColumnParams, config: dict | None = None) -> TruncationStudy:
    """Sweep, backbone, budget and validity for every column variant of ``config``.

    A variant is (self-weight on/off, load fraction): g = params.g or 0, and
    F = fraction * flutter_load of that g (so F is below the flutter load and the linear
    modes are real). Returns the typed content of ``truncation.json`` (its ``as_dict()`` is
    what is written).
    """
    cfg = resolve_config(config)
    start = time.perf_counter()
    engines: list[str] = []
    if cfg["include_engines"]:
        from models.engines import ENGINES
        engines = list(ENGINES) if cfg["engines"] is None else list(cfg["engines"])
    variants = []
    for grav in cfg["gravity"]:
        base = params if grav else params.with_(g=0.0)
        F_fl = flutter_load(base.with_(F=0.0))
        for frac in cfg["load_fractions"]:
            p = base.with_(F=float(frac) * F_fl)
            common = dict(t_end=cfg["t_end"], shape=cfg["shape"], dt_out=cfg["dt_out"])
            sweep = amplitude_sweep(p, cfg["sweep_amplitudes"], models=cfg["models"],
                                    rtol=cfg["rtol"], **common)
            paper_sweep = None
            if "paper" in sweep["models"]:
                rel = [np.nan if v is None else v for v in sweep["models"]["paper"]["rel_err"]]
                paper_sweep = (sweep["amplitudes"], rel)
            variants.append(jsonable({
                "name": f"{'g' if grav else 'g0'}_F{frac:g}",
                "gravity": bool(grav), "load_fraction": float(frac), "flutter_load": F_fl,
                "params": p.as_dict(),
                "dimensionless": p.dimensionless(),
                "amplitude_sweep": sweep,
                "error_budget": error_budget(p, cfg["budget_amplitude"], rtol=cfg["rtol"], **common),
                "validity": validity_amplitudes(p, cfg["validity_thresholds"],
                                                a_max=cfg["validity_a_max"], sweep=paper_sweep,
                                                **common),
                "backbone": backbone(p, cfg["backbone_amplitudes"],
                                     simulators=["exact"] + list(cfg["models"]) + engines,
                                     engine_amplitudes=cfg["engine_amplitudes"],
                                     t_end=cfg["backbone_t_end"], rtol=cfg["rtol"],
                                     dt_out=cfg["dt_out"]),
            }))
    return TruncationStudy.from_dict(jsonable({
        "config": cfg, "base_params": params.as_dict(), "integrator": integrator_name(),
        "variants": variants, "wall_time": time.perf_counter() - start}), "truncation study")
