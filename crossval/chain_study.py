"""Engines on the N-link chain: trajectories against ``exact`` for that N, the
flutter onset (growth-rate sign at 0.97 and 1.03 x the N-link flutter load) and the cost per
simulated second vs N (the ``[chain]`` study's ``cost_engines``: ``crossval run chain``).
Numerics only; plots in ``crossval.plots_chain``.

Canonical chain run (``chain_case``): m = 1 kg, L = 1 m, k = 100 N m/rad per link, g = 0
(with self-weight, chains of N >= 4 default links buckle under their own weight: 2 gamma N^3
exceeds the heavy column's 7.84), F = 0.5 x the chain's flutter load, q0 = 0.05 rad on every
bar, 2 s, compared on a 0.01 s grid. Every engine at its default settings.

Flutter onset (``onset``): the state starts on the real part of one linear mode's eigenvector
(amplitude 1e-3 rad), so that the linear response is that mode alone: at 0.97 x the mode whose
frequency is nearest the coalescence (the one about to flutter), a neutral oscillation
(growth 0); at 1.03 x the growing mode, exp(Re(s) t) with Re(s) from
``reference.continuum.chain.eigenvalues_si``. Measured growth: least-squares slope of
log(window maxima of max_a |q_a|) over windows of one period (``metrics.error_growth_rate``).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

import numpy as np

from models.column import ColumnParams, ColumnState
from models.settings import RunSettings
from reference.continuum.chain import eigenvalues_si, flutter_load_si

#: the output grid of every comparison (s)
DT_OUT = 0.01


def chain_case(n_links: int, load_ratio: float = 0.5) -> tuple[ColumnParams, ColumnState]:
    """The canonical chain run's parameters and initial state (module docstring)."""
    base = ColumnParams(N=n_links, g=0.0)
    return base.with_(F=load_ratio * flutter_load_si(base)), ColumnState(q=(0.05,) * n_links)


@dataclass(frozen=True)
class ChainRun:
    """One engine run of the canonical chain against ``exact``.

    engine, n_links; error: rad, max over the grid and the links of |q - q_exact|;
    cpu_per_s: CPU s per simulated s of the engine run; status: the engine run's status.
    """

    engine: str
    n_links: int
    error: float
    cpu_per_s: float
    wall_per_s: float
    status: str


def _reference(params, state0, t_end):
    from reference.integrate import simulate_model
    return simulate_model("exact", params, state0,
                          RunSettings(t_end=t_end, dt=DT_OUT, rtol=1e-12, atol=1e-14))


def engine_settings(engine: str, t_end: float, setting: dict | None = None) -> RunSettings:
    """RunSettings of an engine run: its defaults, or ``setting`` (e.g. {"rtol": 1e-12} or
    {"dt": 1e-4}: the engine's floor); an adaptive engine outputs on the DT_OUT grid (its
    dense output), a fixed-step one on its own step grid."""
    from models.engines import get_engine
    setting = dict(setting or {})
    if get_engine(engine).step_kind == "adaptive" and "dt" not in setting:
        setting["dt"] = DT_OUT
    return RunSettings(t_end=t_end, **setting)


def run_against_exact(engine: str, n_links: int, t_end: float = 2.0,
                      setting: dict | None = None) -> ChainRun:
    """The canonical chain run of ``engine`` (default settings, or ``setting``) vs ``exact``,
    compared on the DT_OUT grid (cubic Hermite resampling of the engine's own samples)."""
    from crossval.metrics import resample
    from crossval.simulators import simulate
    params, state0 = chain_case(n_links)
    ref = _reference(params, state0, t_end)
    cpu, wall = time.process_time(), time.perf_counter()
    tr = simulate(engine, params, state0, engine_settings(engine, t_end, setting))
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    res = resample(tr, ref.t)
    m = len(res.t)
    err = float(np.max(np.abs(res.q - ref.q[:m]))) if m else math.nan
    return ChainRun(engine, n_links, err, cpu / t_end, wall / t_end, tr.status)


def mode_state(params: ColumnParams, amplitude: float = 1e-3,
               omega_target: float | None = None) -> tuple[ColumnState, complex]:
    """State on one linear mode (real part of its eigenvector, max |q| = amplitude) and its
    eigenvalue s: the most unstable one if any grows, else (all neutral) the one whose
    frequency is closest to ``omega_target`` (rad/s; default the lowest)."""
    from reference.continuum.chain import state_matrix_si
    n = params.N
    s, V = np.linalg.eig(state_matrix_si(params))
    upper = s.imag > 0
    s, V = s[upper], V[:, upper]
    if np.max(s.real) > 1e-9 * np.max(np.abs(s)):     # round-off of eig ~1e-15 |s|
        i = int(np.argmax(s.real))
    else:
        i = int(np.argmin(np.abs(s.imag - (omega_target or 0.0))))
    v = V[:, i]
    v = v / v[np.argmax(np.abs(v[:n]))]               # largest angle real and 1
    y = amplitude * v.real
    return ColumnState(q=tuple(y[:n]), qdot=tuple(y[n:])), complex(s[i])


@dataclass(frozen=True)
class Onset:
    """Growth rates (1/s) at 0.97 and 1.03 x the chain's flutter load: measured and linear."""

    engine: str
    n_links: int
    flutter_load: float
    rate_below: float
    rate_above: float
    predicted_below: float
    predicted_above: float


def growth_of(tr, omega: float) -> float:
    from crossval.metrics import error_growth_rate
    amp = np.max(np.abs(tr.q), axis=1)
    return float(error_growth_rate(tr.t, amp, window=2 * math.pi / omega, floor=1e-300))


def onset(engine: str, n_links: int, e_folds: float = 4.0) -> Onset:
    """Flutter-onset growth rates of ``engine`` (or an analytic model) for N links (g = 0)."""
    from crossval.simulators import simulate
    from reference.continuum.chain import flutter_coefficient
    base = ColumnParams(N=n_links, g=0.0)
    F = flutter_load_si(base)
    # frequency of the coalescence (continuum units -> rad/s, Eq. C6): the mode probed below
    omega_c = math.sqrt(flutter_coefficient(n_links).omega2 / (2.0 * n_links**4)) / base.time_scale
    rates, preds = [], []
    p_above = base.with_(F=1.03 * F)
    s_above = eigenvalues_si(p_above)
    t_end = e_folds / float(np.max(s_above.real))
    for ratio in (0.97, 1.03):
        p = base.with_(F=ratio * F)
        state0, s = mode_state(p, omega_target=omega_c)
        settings = (RunSettings(t_end=t_end, dt=DT_OUT) if engine in ("exact", "linear")
                    else engine_settings(engine, t_end))
        tr = simulate(engine, p, state0, settings)
        rates.append(growth_of(tr, abs(s.imag)))
        preds.append(float(s.real))
    return Onset(engine, n_links, F, rates[0], rates[1], preds[0], preds[1])


def engine_cost(engines, ns, t_end: float = 1.0, repeats: int = 2) -> dict:
    """CPU seconds per simulated second of each engine for each N (canonical chain, default
    settings; the best of ``repeats`` after one untimed warm-up run), with the ratio to the
    same engine at the smallest N measured in this run and the load average beside it. A
    benchmark: printed and stored, never asserted on."""
    from crossval import progress
    from crossval.simulators import simulate
    out = {"t_end": t_end, "ns": list(ns), "load_average_before": list(os.getloadavg()),
           "engines": {}}
    step = progress.steps(len(engines) * len(ns), "cost run")
    for eng in engines:
        rows = []
        warm_p, warm_s = chain_case(ns[0])   # untimed: imports, first-call setup, caches
        simulate(eng, warm_p, warm_s, engine_settings(eng, min(t_end, 0.1)))
        for n in ns:
            params, state0 = chain_case(n)
            best = math.inf
            for _ in range(repeats):
                cpu = time.process_time()
                tr = simulate(eng, params, state0, engine_settings(eng, t_end))
                best = min(best, (time.process_time() - cpu) / t_end)
            rows.append({"N": n, "cpu_per_s": best, "status": tr.status})
            step()
        base = rows[0]["cpu_per_s"]
        for r in rows:
            r["ratio"] = r["cpu_per_s"] / base
        # fitted exponent of cost ~ N^e over the measured N (>= 4, where per-step overhead fades)
        big = [r for r in rows if r["N"] >= 4]
        e = (float(np.polyfit(np.log([r["N"] for r in big]), np.log([r["cpu_per_s"] for r in big]), 1)[0])
             if len(big) >= 2 else math.nan)
        out["engines"][eng] = {"rows": rows, "exponent": e}
    step.close()
    out["load_average_after"] = list(os.getloadavg())
    return out
