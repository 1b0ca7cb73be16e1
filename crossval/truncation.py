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
* ``error_budget``, ``validity_amplitudes`` (``crossval.truncation_limits``): the ``paper``
  model's error attributed to its four truncated terms (hybrid models), and the amplitude
  at which its relative error first exceeds given thresholds.
* the settings and their validation: ``crossval.truncation_config`` (its DEFAULT_CONFIG,
  resolve_config and validate_config are this study module's).
* ``run_truncation_study``: all of it, from one config dict, per column variant (load as a
  fraction of that variant's flutter load, self-weight on or off).

All analytic runs go through ``integrate_jobs`` (the one integration call: the batch
integrator ``reference.batch`` when available, else ``reference.integrate`` run by run).
Errors are measured over [0, t_end] on the output grid dt_out, with DOP853 at rtol and
atol = rtol * a.
"""

from __future__ import annotations

import math
import time
from typing import Iterable, Sequence

import numpy as np

from crossval.serialize import jsonable
from crossval.truncation_config import (BACKBONE_T_END, DEFAULT_CONFIG, DEFAULT_DT_OUT,  # noqa: F401
                                        DEFAULT_RTOL, DEFAULT_T_END, FIT_A_MAX,
                                        FIT_REL_CAP, FIT_REL_FLOOR_FACTOR, VALIDITY_A_MAX,
                                        VALIDITY_RTOL, VALIDITY_XTOL_REL, resolve_config,
                                        validate_config)
from crossval.study_results import TruncationStudy
from crossval.metrics import compare, fit_loglog_slope, frequency_estimate, oscillation_amplitude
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


# -- the whole study ------------------------------------------------------------------
def run_truncation_study(params: ColumnParams, config: dict | None = None) -> TruncationStudy:
    """Sweep, backbone, budget and validity for every column variant of ``config``.

    A variant is (self-weight on/off, load fraction): g = params.g or 0, and
    F = fraction * flutter_load of that g (so F is below the flutter load and the linear
    modes are real). Returns the typed content of ``truncation.json`` (its ``as_dict()`` is
    what is written).
    """
    from crossval.truncation_limits import error_budget, validity_amplitudes
    cfg = resolve_config(config)
    start = time.perf_counter()
    engines: list[str] = []
    if cfg["include_engines"]:
        from models.engines import ENGINES
        engines = list(ENGINES) if cfg["engines"] is None else list(cfg["engines"])
    from crossval import progress
    variants = []
    step = progress.steps(len(cfg["gravity"]) * len(cfg["load_fractions"]), "column variant")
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
            step()
    step.close()
    return TruncationStudy.from_dict(jsonable({
        "config": cfg, "base_params": params.as_dict(), "integrator": integrator_name(),
        "variants": variants, "wall_time": time.perf_counter() - start}), "truncation study")
