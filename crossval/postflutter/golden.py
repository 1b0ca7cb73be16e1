"""Golden figures beyond flutter (the ``postflutter`` group of ``crossval golden``): recompute,
compare (``crossval golden postflutter``), rewrite deliberately (``--update``).

Figures (default column, self-weight on, initial state at rest at (0.01, 0.01) rad, 200-s runs,
late window [100, 200] s, DOP853 through the batch path at rtol FIG_RTOL; its compiled
kernel is keyed on the model's coefficients, so an in-process change of one is seen):

  amp_q1/<model>, amp_q2/<model>   settled amplitude at 1.05 F_fl (exact, paper, consistent)
  rel_err_q1/<model>               (A_model - A_exact) / A_exact of q1 at 1.05 F_fl
  modulation/exact                 envelope frequency of q1 at 1.05 F_fl (rad/s)

At 1.2 F_fl the motion is chaotic: two runs 1e-9 rad apart separate to 3e-4 rad within 30 s
and to O(1) by 40 s (exact, rtol 1e-10 vs 1e-12: 2e-10 rad at 2 s, 3e-7 at 5 s, 2e-3 at 20 s,
3.5 at 30 s, measured), so the late-window maximum of
ONE run moves by ~1 % between any two tolerances (0.5767 ... 0.5840 rad over rtol 1e-9 ...
1e-13) and is no regression figure. Two kinds of figure are robust there:

  first_q1/<model>, first_q2/<model>   max |q| over the first excursion [0, T_FIRST] s at
                                       1.2 F_fl (its peak at 1.85 s, while two orbits
                                       1e-10 apart are still 2e-10 apart): deterministic
  first_rel_err_q1/<model>             the paper's / consistent model's error on first_q1
  ens_q1/<model>, ens_q2/<model>       late-window max |q| at 1.2 F_fl averaged over an
                                       ensemble of ENS_K runs from a0 + k ENS_STEP: a
                                       statistic of the chaotic motion, not of one orbit
  ens_rel_err_q1/<model>               the model's error on ens_q1 (ratio of means - 1)

Tolerance of a deterministic figure: SAFETY x its measured integration contribution (the
figure recomputed at PROBE_RTOL, stored under ``measured``), with a relative floor REL_FLOOR
(the parabola-refined sample maximum on the fixed DT_OUT grid is deterministic, so the floor
covers only round-off and patch releases of numpy/scipy). The grid is part of the figure's
definition, not a source of noise: its effect (the figure on the PROBE_DT_OUT grid) is stored
under ``grid_sensitivity`` for the reader, not added to the tolerance.
Tolerance of an ensemble figure: ENS_SIGMAS x the standard deviation of the difference of two
independent ensemble means, sqrt(2) x the standard error of a mean (any change of round-off
decorrelates every member, so a recomputation is a new ensemble). The standard error is
pooled over the figure's ensemble and the ENS_PROBE_RTOLS ensembles (each rtol gives
independent orbits): the late-window maxima have a skewed, sometimes two-humped
distribution with rare low outliers (an orbit that stays near a sticky region for the whole
window), so one ensemble of 32 can under-estimate its own spread 5-fold (measured for
ens_q2/paper). The build refuses the figure if any probe ensemble (the ENS_PROBE_RTOLS and
the PROBE_DT_OUT grid) already differs by more than the tolerance. The reason is stored beside
every figure. Rule: |new - golden| <= abs + rel |golden|.
"""

from __future__ import annotations

import math
from pathlib import Path

from models.column import DEFAULT_COLUMN

FIG_RTOL, FIG_ATOL = 1e-10, 1e-12
PROBE_RTOL, PROBE_ATOL = 1e-12, 1e-14
SAFETY = 10.0
REL_FLOOR = 1e-6
T_END = 200.0
A0 = 0.01
MODELS = ("exact", "paper", "consistent")
#: the chaotic load, its first-excursion window (s) and the ensemble
CHAOTIC_RATIO = 1.2
T_FIRST = 5.0
#: members: the standard error of a mean is then ~0.2 % of the value (measured sd ~1 %)
ENS_K = 32
#: rad between members' a0: >> the 1e-9 that already decorrelates a late window, << a0
#: (the whole ensemble spans 3.1e-5 rad of a0 = 0.01)
ENS_STEP = 1e-6
#: normal quantile of the ensemble tolerance: a false alarm 6e-5 of the time
ENS_SIGMAS = 4.0
DT_OUT = 0.01
PROBE_DT_OUT = 0.005
#: tolerances of the independent probe ensembles (the figure's own is FIG_RTOL)
ENS_PROBE_RTOLS = (1e-9, 1e-11, 1e-12, 1e-13)


def compute(rtol: float = FIG_RTOL, atol: float = FIG_ATOL, dt_out: float = DT_OUT,
            models=MODELS) -> dict[str, float]:
    """Every figure of ``models`` (exact is always computed: the errors need it)."""
    return compute_detail(rtol, atol, dt_out, models)[0]


def _run(model, params, states, t_end, rtol, atol, dt_out, what):
    from crossval.postflutter.runs import run_long_batch
    trs = run_long_batch(model, params, states, t_end, dt=dt_out, rtol=rtol, atol=atol)
    for tr in trs:
        if not tr.ok:
            raise RuntimeError(f"golden figure run {model} {what}: {tr.status} at t = "
                               f"{tr.t_fail} s ({tr.message})")
    return trs


def compute_detail(rtol: float = FIG_RTOL, atol: float = FIG_ATOL, dt_out: float = DT_OUT,
                   models=MODELS) -> tuple[dict[str, float], dict[str, float]]:
    """(figures, standard errors of the ensemble figures) at the given settings."""
    import numpy as np

    from crossval.postflutter.measures import Window, late_window, window_amplitude
    from crossval.postflutter.runs import measure
    from reference.stability import flutter_load

    models = tuple(dict.fromkeys(("exact", *models)))
    F_fl = flutter_load(DEFAULT_COLUMN)
    p105 = DEFAULT_COLUMN.with_(F=1.05 * F_fl)
    p_ch = DEFAULT_COLUMN.with_(F=CHAOTIC_RATIO * F_fl)
    late, first = late_window(T_END), Window(0.0, T_FIRST)
    ens_a0 = A0 + ENS_STEP * np.arange(ENS_K)
    out: dict[str, float] = {}
    se: dict[str, float] = {}
    means: dict[str, np.ndarray] = {}
    for model in models:
        tr = _run(model, p105, [A0, A0, 0.0, 0.0], T_END, rtol, atol, dt_out, "at 1.05 F_fl")[0]
        m = measure(tr)
        out[f"amp_q1/{model}"] = float(m.amplitude[0])
        out[f"amp_q2/{model}"] = float(m.amplitude[1])
        if model == "exact":
            out["modulation/exact"] = float(m.modulation)
        tr = _run(model, p_ch, [A0, A0, 0.0, 0.0], T_FIRST, rtol, atol, dt_out,
                  f"at {CHAOTIC_RATIO:g} F_fl (first excursion)")[0]
        a = window_amplitude(tr.t, tr.q, first)
        out[f"first_q1/{model}"], out[f"first_q2/{model}"] = float(a[0]), float(a[1])
        trs = _run(model, p_ch, [[a, a, 0.0, 0.0] for a in ens_a0], T_END, rtol, atol, dt_out,
                   f"at {CHAOTIC_RATIO:g} F_fl (ensemble)")
        amps = np.array([window_amplitude(t.t, t.q, late) for t in trs])       # (K, 2)
        means[model] = amps
        for j in range(2):
            out[f"ens_q{j + 1}/{model}"] = float(amps[:, j].mean())
            se[f"ens_q{j + 1}/{model}"] = float(amps[:, j].std(ddof=1) / np.sqrt(ENS_K))
    for model in models[1:]:
        out[f"rel_err_q1/{model}"] = out[f"amp_q1/{model}"] / out["amp_q1/exact"] - 1.0
        out[f"first_rel_err_q1/{model}"] = out[f"first_q1/{model}"] / out["first_q1/exact"] - 1.0
        r = out[f"ens_q1/{model}"] / out["ens_q1/exact"]
        out[f"ens_rel_err_q1/{model}"] = r - 1.0
        # independent ensembles: relative standard errors add in quadrature
        se[f"ens_rel_err_q1/{model}"] = float(r * np.hypot(
            se[f"ens_q1/{model}"] / out[f"ens_q1/{model}"], se["ens_q1/exact"] / out["ens_q1/exact"]))
    return out, se


#: the results folder of the committed post-flutter study (``crossval run postflutter``)
STUDY_RESULTS = Path(__file__).resolve().parents[2] / "reports" / "postflutter"


def stored_figures(results_dir=STUDY_RESULTS) -> dict[str, float]:
    """The golden figures as the ``[postflutter]`` study (``golden = true``) computed and
    stored them in the results folder ``results_dir`` (read and validated through
    ``crossval.results.load_results``); ``GoldenFileError`` in one line when the folder has
    no such study or the study stored no figures."""
    from crossval.golden import GoldenFileError
    from crossval.results import load_results
    res = load_results(results_dir)
    study = res.studies["postflutter"] if res.asked("postflutter") else None
    if study is None or study.golden is None:
        raise GoldenFileError(f"{results_dir}: no [postflutter] study with golden = true stored "
                              "(run `crossval run postflutter`)")
    return dict(study.golden)


def build(values: dict[str, float], se: dict[str, float], probe_rtol: dict[str, float],
          probe_grid: dict[str, float], ens_probes: list[tuple[dict, dict]]) -> dict:
    """The golden figures (``{"figures": {id: fields}}``) from the figures (and the standard
    errors ``se`` of the ensemble figures), their recomputation at PROBE_RTOL and on the
    PROBE_DT_OUT grid, and the (figures, standard errors) of the independent probe
    ensembles ``ens_probes``."""
    figs = {}
    for name, v in values.items():
        d_rtol, d_grid = abs(v - probe_rtol[name]), abs(v - probe_grid[name])
        if name not in se:
            figs[name] = {"kind": "deterministic", "value": v, "measured": d_rtol,
                          "grid_sensitivity": d_grid, "abs": SAFETY * d_rtol, "rel": REL_FLOOR,
                          "reason": (f"{SAFETY:g} x the measured integration contribution (figure at "
                                     f"rtol {FIG_RTOL:g} vs {PROBE_RTOL:g}: {d_rtol:.2e}) plus a "
                                     f"relative floor {REL_FLOOR:g} for round-off and patch "
                                     "releases (the window maximum is deterministic on a fixed "
                                     f"grid; on a {PROBE_DT_OUT:g}-s grid it moves {d_grid:.2e})")}
            continue
        pooled = math.sqrt(sum(e[name] ** 2 for e in [se, *(p[1] for p in ens_probes)])
                           / (1 + len(ens_probes)))
        tol = ENS_SIGMAS * math.sqrt(2.0) * pooled
        moves = [abs(v - p[0][name]) for p in ens_probes] + [d_grid]
        said = (f"{', '.join(f'{m:.2e}' for m in moves[:-1])} (rtol "
                f"{', '.join(f'{r:g}' for r in ENS_PROBE_RTOLS)}), {d_grid:.2e} "
                f"({PROBE_DT_OUT:g}-s grid)")
        if max(moves) > tol:
            raise RuntimeError(f"ensemble figure {name}: a probe ensemble moved it by "
                               f"{max(moves):.3e} ({said}), beyond {ENS_SIGMAS:g} sigma = "
                               f"{tol:.3e}; enlarge ENS_K, do not widen the tolerance")
        figs[name] = {"kind": "ensemble", "value": v, "measured": max(moves),
                      "grid_sensitivity": d_grid, "standard_error": pooled,
                      "abs": tol, "rel": REL_FLOOR,
                      "reason": (f"{ENS_SIGMAS:g} x sqrt(2) x the standard error {pooled:.2e} "
                                 f"of a mean over {ENS_K} chaotic runs, pooled over "
                                 f"{1 + len(ens_probes)} independent ensembles (a recomputation "
                                 "after any round-off change is an independent ensemble); "
                                 f"the probe ensembles moved it by {said}")}
    return {"figures": figs}


def figures() -> dict[str, dict]:
    """Every figure with its tolerance, measured as ``build`` says (the figures, the probe
    ensembles at ENS_PROBE_RTOLS, the PROBE_DT_OUT grid): what ``crossval golden postflutter
    --update`` writes."""
    values, se = compute_detail()
    ens = {rt: compute_detail(rt, rt * 1e-2) for rt in ENS_PROBE_RTOLS}
    probe = ens[PROBE_RTOL][0] if PROBE_RTOL in ens else compute(PROBE_RTOL, PROBE_ATOL)
    return build(values, se, probe, compute(dt_out=PROBE_DT_OUT), list(ens.values()))["figures"]
