"""Running one case of a suite: every simulator, the metrics of every pair, the case status.

``run_case(case)`` runs inside a worker and returns ``{"record": ..., "arrays": ...}``: the
JSON-able case record (stored in ``cache/cases/<case>.json`` and summarized in run.json)
and the trajectories on the case's output grid (``trajectories/<case>.npz``; layout in
``crossval.results``).

Per case: every simulator runs (one that raises is recorded as "error" with its message; the
others go on), then ``crossval.metrics.compare`` for every pair of ``suite.metric_pairs`` on
the common grid of step ``dt_out`` over the span both runs cover. Case status:

* "error"    a simulator raised, its integrator gave up (status "failed") or it ran out of
             its step or wall-clock budget (status "budget"); fails the suite unless the
             case says ``expect_error = true``;
* "flutter"  the linear classification is flutter (F above the flutter load) and the exact
             motion grows (measured growth rate > 0); not a failure;
* "diverged" a simulator stopped beyond the angle bound or with a non-finite state;
* "ok"       otherwise.

Growth rate of a supercritical case (``measure_growth``): ``metrics.growth_rate`` (least-
squares slope of log half-period peaks) of q1 and of q2 of the ``exact`` run, averaged, over
the linear-growth window: the time interval in which the running maximum of max(|q1|, |q2|)
lies in [lo, hi]. Defaults: lo = 10 x the initial amplitude a0 = max_j sqrt(q_j0^2 +
(qdot_j0/omega)^2) (omega: frequency of the flutter pair). The decaying partner -sigma of the
flutter pair starts about as large as the growing one; once the envelope has grown tenfold
their ratio is ~ 10^-2 x 1/4 or less, so it no longer biases the peaks. hi = 0.1 rad: the cubic
terms change the motion by ~ hi^2 ~ 1 %. Compared with the largest real part of the linear
eigenvalues, ``reference.stability.modal_summary``.
"""

from __future__ import annotations

import math
import time
import traceback

import numpy as np

from crossval.serialize import jsonable
from crossval.suite import CaseSpec, metric_pairs
from models.engines import ENGINES
from models.trajectory import DIVERGED, FAILURES

#: case statuses (cases.csv)
CASE_OK, CASE_FLUTTER, CASE_DIVERGED, CASE_ERROR = "ok", "flutter", "diverged", "error"
#: simulator status of a simulator that raised (besides Trajectory's ok/diverged/failed)
SIM_ERROR = "error"

#: growth-window defaults (see the module docstring)
GROWTH_LO_FACTOR = 10.0
GROWTH_HI = 0.1  # rad


def initial_amplitude(q0, qdot0, omega: float) -> float:
    """Amplitude (rad) of the linear oscillation started from (q0, qdot0) at frequency omega:
    max_j sqrt(q_j0^2 + (qdot_j0 / omega)^2)."""
    return float(max(math.hypot(q, w / omega) for q, w in zip(q0, qdot0)))


def measure_growth(t, q, a0: float, window: tuple[float, float] | None) -> dict:
    """Growth rate (1/s) of an oscillation that grows: ``metrics.growth_rate`` of q1 and q2 over
    the linear-growth window (module docstring), averaged.

    The window is the time interval in which the running maximum of max(|q1|, |q2|) lies in
    [lo, hi]; default lo = GROWTH_LO_FACTOR x a0 (``initial_amplitude``), hi = GROWTH_HI."""
    from crossval.metrics import growth_rate, half_period_peaks
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    env = np.max(np.abs(q), axis=1)
    running = np.maximum.accumulate(env)
    if window is None:
        lo, hi = GROWTH_LO_FACTOR * a0, GROWTH_HI
        rule = (f"lo = {GROWTH_LO_FACTOR:g} x the initial amplitude {a0:.3g} rad, "
                f"hi = {GROWTH_HI:g} rad")
    else:
        lo, hi = window
        rule = "growth_window of the suite"
    sel = (running >= lo) & (running <= hi)
    out = {"window_q": [lo, hi], "window_rule": rule, "window_t": None, "rate_q1": None,
           "rate_q2": None, "measured": None, "n_peaks": 0, "initial_amplitude": a0,
           "envelope_end": float(env[-1])}
    if np.count_nonzero(sel) >= 3:
        ts, qs = t[sel], q[sel]
        rates = [growth_rate(ts, qs[:, j]) for j in (0, 1)]
        finite = [r for r in rates if np.isfinite(r)]
        out.update(window_t=[float(ts[0]), float(ts[-1])], rate_q1=rates[0], rate_q2=rates[1],
                   n_peaks=int(len(half_period_peaks(ts, qs[:, 0])[0])),
                   measured=float(np.mean(finite)) if finite else None)
    # does the motion grow? the measured rate, or (not measurable) the envelope at the end
    # against lo
    out["grows"] = (bool(out["measured"] > 0) if out["measured"] is not None
                    else bool(running[-1] > lo))
    return out


def simulator_settings(case: CaseSpec, name: str):
    """The settings handed to simulator ``name``: the suite's; an adaptive engine without a
    ``dt`` gets the case's output grid (for a fixed-step engine dt would be its step, so a
    fixed-step engine without ``dt`` keeps its own default step)."""
    from dataclasses import replace

    from models.engines import get_engine
    settings = case.settings[name]
    if name in ENGINES and settings.dt is None and get_engine(name).step_kind == "adaptive":
        settings = replace(settings, dt=min(case.dt_out, settings.t_end))
    return settings


def stored_samples(traj, dt_out: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) of ``traj`` on the case's output grid 0, dt_out, ... within its span, plus its
    last sample: the compact form kept in ``trajectories/<case>.npz``. Grid points that are
    samples of the run are copied exactly (the cubic Hermite interpolant of
    ``metrics.resample`` passes through its nodes); others are interpolated, O(h^4)."""
    from crossval.metrics import resample
    if len(traj.t) < 2:
        return traj.t, traj.y
    n = int(math.floor((traj.t[-1] - traj.t[0]) / dt_out + 1e-9))
    grid = traj.t[0] + dt_out * np.arange(n + 1)
    if traj.t[-1] - grid[-1] > 1e-9 * dt_out:
        grid = np.append(grid, traj.t[-1])
    r = resample(traj, grid)
    # exact copies where the grid meets the run's own samples
    idx = np.clip(np.searchsorted(traj.t, r.t - 1e-9 * dt_out), 0, len(traj.t) - 1)
    hit = np.abs(traj.t[idx] - r.t) <= 1e-9 * dt_out
    y = np.hstack([r.q, r.qdot])
    y[hit] = traj.y[idx[hit]]
    return r.t, y


# -- the parts of run_case -------------------------------------------------------------------
def _run_simulators(case: CaseSpec) -> tuple[dict[str, dict], dict]:
    """(simulator infos, trajectories): every simulator of the case; one that raises is an
    "error" entry with its message and the others go on."""
    from crossval.simulators import simulate
    sims: dict[str, dict] = {}
    trajs = {}
    for name in case.simulators:
        t0 = time.perf_counter()
        try:
            traj = simulate(name, case.params, case.state0, simulator_settings(case, name))
        except Exception as exc:  # an engine that raises: error for this simulator only
            sims[name] = {"status": SIM_ERROR, "message": f"{type(exc).__name__}: {exc}",
                          "traceback": traceback.format_exc(limit=4), "t_fail": None,
                          "wall_time": time.perf_counter() - t0, "n_samples": 0,
                          "settings": jsonable(case.settings[name].as_dict())}
            continue
        sims[name] = {"status": traj.status, "message": traj.message, "t_fail": traj.t_fail,
                      "wall_time": time.perf_counter() - t0, "engine_wall_time": traj.wall_time,
                      "n_samples": int(len(traj.t)), "settings": jsonable(traj.settings)}
        trajs[name] = traj
    return sims, trajs


def _compare_pairs(case: CaseSpec, trajs: dict) -> tuple[list[dict], list[dict]]:
    """(metric rows, comparison errors) of every pair of ``metric_pairs`` that both ran."""
    from crossval.metrics import METRIC_UNITS, common_grid, compare
    rows, errors = [], []
    for a, b in metric_pairs(case.simulators):
        if a not in trajs or b not in trajs or len(trajs[a].t) < 2 or len(trajs[b].t) < 2:
            continue
        try:
            grid = common_grid([trajs[a], trajs[b]], case.dt_out)
            values = compare(trajs[a], trajs[b], grid)
        except Exception as exc:
            errors.append({"a": a, "b": b, "message": f"{type(exc).__name__}: {exc}"})
            continue
        for metric, value in values.items():
            rows.append({"case": case.name, "a": a, "b": b, "metric": metric,
                         "value": jsonable(value), "unit": METRIC_UNITS.get(metric, "")})
    return rows, errors


def _growth(case: CaseSpec, trajs: dict) -> tuple[str, dict | None, float | None]:
    """(linear classification, measured growth or None, linear growth rate or None)."""
    from reference.stability import FLUTTER, classify, modal_summary  # any column (N, dampers)
    classification = classify(case.params)
    if classification != FLUTTER:
        return classification, None, None
    ms = modal_summary(case.params)
    i = int(np.argmax(ms.growth_rates))
    growth = None
    ref = trajs.get("exact")
    if ref is not None and len(ref.t) >= 3:
        a0 = initial_amplitude(case.state0.q, case.state0.qdot, ms.frequencies[i])
        growth = measure_growth(ref.t, ref.q, a0, case.growth_window)
    return classification, growth, float(ms.growth_rates[i])


def _case_status(sims: dict, errors: list, classification: str, growth: dict | None) -> str:
    from reference.stability import FLUTTER
    statuses = [s["status"] for s in sims.values()]
    if SIM_ERROR in statuses or any(st in FAILURES for st in statuses) or errors:
        return CASE_ERROR
    if classification == FLUTTER and growth is not None and growth["grows"]:
        return CASE_FLUTTER
    if DIVERGED in statuses:
        return CASE_DIVERGED
    return CASE_OK


def case_arrays(case: CaseSpec, sims: dict, trajs: dict) -> dict[str, np.ndarray]:
    """The arrays of ``trajectories/<case>.npz`` (layout in ``crossval.results``)."""
    arrays = {}
    for name in case.simulators:
        tr = trajs.get(name)
        t_s, y_s = (stored_samples(tr, case.dt_out) if tr is not None
                    else (np.zeros(0), np.zeros((0, 2 * case.params.N))))
        tf = sims[name]["t_fail"]
        arrays.update({f"{name}__t": t_s, f"{name}__y": y_s,
                       f"{name}__status": np.array(sims[name]["status"]),
                       f"{name}__message": np.array(sims[name]["message"]),
                       f"{name}__t_fail": np.array(np.nan if tf is None else float(tf))})
    return arrays


def _record(case: CaseSpec, **fields) -> dict:
    """A case record: the case's own fields, then ``fields`` (in the stored order)."""
    p = case.params
    head = {"case": case.name, "description": case.description, "status": fields.pop("status"),
            "classification": fields.pop("classification"), "resolved": case.content(),
            "f": p.f, "gamma": p.gamma, "flutter_load": case.flutter_load,
            "load_ratio": case.load_ratio}
    return {**head, **fields}


def run_case(case: CaseSpec) -> dict:
    """Run every simulator of ``case`` and compare them; returns {"record": ..., "arrays": ...}.

    Runs inside a worker. A simulator that raises is recorded as "error" (message kept) and
    the others go on; a pair whose comparison raises is recorded in ``record["errors"]``.
    """
    start = time.perf_counter()
    sims, trajs = _run_simulators(case)
    rows, errors = _compare_pairs(case, trajs)
    classification, growth, linear_rate = _growth(case, trajs)
    t_fails = [s["t_fail"] for s in sims.values()
               if s["status"] == DIVERGED and s["t_fail"] is not None]
    record = _record(
        case, status=_case_status(sims, errors, classification, growth),
        classification=classification, simulators=sims, metrics=rows, errors=errors,
        growth=growth, growth_rate_linear=linear_rate,
        growth_rate_measured=growth["measured"] if growth else None,
        t_fail=min(t_fails) if t_fails else None, wall_time=time.perf_counter() - start)
    return {"record": jsonable(record), "arrays": case_arrays(case, sims, trajs)}


def case_failure_record(case: CaseSpec, payload: dict) -> dict:
    """A whole-case error (an exception outside the simulators): record it, run no metrics."""
    sims = {s: {"status": SIM_ERROR, "message": payload["exception"], "t_fail": None,
                "wall_time": 0.0, "n_samples": 0, "settings": {}} for s in case.simulators}
    rec = _record(case, status=CASE_ERROR, classification=None, simulators=sims, metrics=[],
                  errors=[{"a": None, "b": None, "message": payload["exception"],
                           "traceback": payload["traceback"]}],
                  growth=None, growth_rate_linear=None, growth_rate_measured=None,
                  t_fail=None, wall_time=0.0)
    return {"record": jsonable(rec), "arrays": case_arrays(case, sims, {})}
