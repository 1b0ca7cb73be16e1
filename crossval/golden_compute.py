"""Computing the golden figures (``compute_figures``): the suite figures exactly as
``crossval run`` computes them, the truncation-study figures as ``run_truncation_study``
does, the stability loads; with ``probe`` the same at far tighter integration (to measure
the tolerances)."""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, replace
from typing import Sequence

from crossval.golden_specs import SUITE, FigureSpec, golden_specs, study_setup, study_variants
from crossval.study_results import AmplitudeSweep, ErrorBudget, Validity
from models.trajectory import OK

#: probe integration (tolerance measurement): every analytic model at this rtol / atol
PROBE_RTOL, PROBE_ATOL = 1e-13, 1e-15
#: validity probe: brentq evaluations at this rtol instead of truncation.VALIDITY_RTOL
PROBE_VALIDITY_RTOL = 1e-12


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
    from crossval import truncation_limits as lim
    _, params, cfg = study_setup()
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
            budget = ErrorBudget.from_dict(lim.error_budget(p, cfg["budget_amplitude"], rtol=rtol,
                                                           **common))
            for s in bud_specs:
                out.values[s.id] = budget_figure(budget, s)
                out.details[s.id] = {"amplitude": budget.amplitude, "status": budget.status}
        if val_specs:
            rel = [np.nan if v is None else v for v in sweep.models["paper"].rel_err]
            validity = Validity.from_dict(lim.validity_amplitudes(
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
                                     undamped_report)
    _, params, _ = study_setup()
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
            value = undamped_report(col)["flutter_upper_load"]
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
