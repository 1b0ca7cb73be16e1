"""Golden figures of the N-link chain and Beck's continuum (the ``chain`` group of
``crossval golden``), each with its tolerance and the reason for it.

``crossval golden chain`` compares, ``crossval golden chain --update`` rewrites the file
deliberately (``crossval.golden_groups``). Fast figures (continuum, chain and FEM
coefficients, error laws, Richardson limits: ~2 s) run in the default tests; the engine
figures are slow.
"""

from __future__ import annotations

#: (rel tolerance, reason) per kind of figure
TOL = {
    "beck": (1e-11, "root of (B3) by brentq (4 eps) at the maximum of p(Omega) (flat: Omega to "
                    "1e-10 gives p to ~1e-20): reproducible to ~1e-14; 1e-11 covers libm"),
    "chain": (1e-10, "brentq on the discriminant of mu = 1/omega^2 (K^-1 M eigenvalues, "
                     "relative error ~eps cond, cond ~N^2 for the lowest modes): ~1e-13 at "
                     "N = 160; 1e-10 covers LAPACK/BLAS builds"),
    "fem": (1e-8, "as the chain, but K of 2 n_el Hermite dofs has cond ~(2 n_el)^4 ~ 3e8 at 64 "
                  "elements: eig's backward error eps cond ~3e-9 relative (measured: QZ vs "
                  "K^-1 M paths differ by 4e-10 at n = 64)"),
    "law": (1e-6, "least-squares slope/intercept in log-log over the fitted points: the "
                  "coefficients' and Beck's tolerances propagated through the fit (see "
                  "law_tolerance); 1e-6 where that bound is smaller"),
    "richardson": (1e-8, "nested differences amplify the inputs' errors by ~(2^r + 1)/(2^r - 1) "
                         "per column: < 10 x the coefficients' tolerance"),
    "engine": (0.1, "deterministic engine integration at its floor setting on the canonical "
                    "chain run: reproducible to all digits on one build; 10 % flags a changed "
                    "build or step while leaving room for engine versions (the bound that "
                    "matters, the floor, is tested in tests/test_engine_chains.py)"),
    "onset": (1e-3, "growth rate fitted over windows of a 4-e-fold run: reproducible to ~1e-9 "
                    "on one build; 1e-3 leaves room for engine versions"),
}


#: absolute floor of the engine figures: Pinocchio's error is round-off (~1e-16: it runs the
#: exact equations with exact's integrator and tolerances, same steps), where a relative
#: tolerance means nothing; 1e-12 is 1 % of the smallest other engine's error (~9e-11)
ENGINE_ABS = 1e-12


def _fig(kind, value, slow=False):
    rel, reason = TOL[kind]
    return {"value": float(value), "rel": rel, "abs": ENGINE_ABS if kind == "engine" else 0.0,
            "reason": reason + ("; abs 1e-12: round-off-level errors (Pinocchio ~1e-16)"
                                if kind == "engine" else ""), "slow": slow}


def law_tolerance(series, beck: float) -> tuple[float, float]:
    """(rel tol of the order, rel tol of the constant) of ``series.law``, propagated.

    The law is fitted as log|c_n - beck| = log|C| - p log n (least squares over ``law.ns``).
    A coefficient known to rel tolerance t_c, and Beck's value to t_b, shift log|c_n - beck|
    by at most d_n = (t_c |c_n| + t_b |beck|) / |c_n - beck|: the error c_n - beck is a small
    difference of large numbers, so d_n grows as the error falls (FEM: ~0.24 at n = 64, where
    the error is 8e-7 of a coefficient of 20). The fit is linear in the logs, theta = P y with
    P the pseudo-inverse of [log n, 1], so |d theta_j| <= sum_n |P_jn| d_n (worst case)."""
    import numpy as np
    t_c, t_b = TOL[series.name][0], TOL["beck"][0]
    ns = np.asarray(series.law.ns, dtype=float)
    c = np.array([series.coefficient(int(n)) for n in series.law.ns])
    d = (t_c * np.abs(c) + t_b * abs(beck)) / np.abs(c - beck)
    p = np.linalg.pinv(np.column_stack([np.log(ns), np.ones_like(ns)]))
    d_slope, d_intercept = np.abs(p) @ d
    return float(d_slope / abs(series.law.order)), float(d_intercept)


def _law_fig(value, rel_propagated):
    rel, reason = TOL["law"]
    return {"value": float(value), "rel": max(rel, rel_propagated), "abs": 0.0,
            "reason": f"{reason}: propagated bound {rel_propagated:.2g}", "slow": False}


def golden_figures(slow: bool = False) -> dict:
    """id -> figure dict (value, rel, abs, reason, slow); the slow ones only with ``slow``."""
    from reference.continuum.study import continuum_study
    st = continuum_study()
    out = {"continuum/beck": _fig("beck", st.beck)}
    for s in (st.chain, st.fem):
        kind = s.name
        for n, c in zip(s.ns, s.coefficients):
            out[f"{kind}/n{n}/coefficient"] = _fig(kind, c)
        rel_order, rel_constant = law_tolerance(s, st.beck)
        out[f"{kind}/law/order"] = _law_fig(s.law.order, rel_order)
        out[f"{kind}/law/constant"] = _law_fig(s.law.constant, rel_constant)
        out[f"{kind}/richardson"] = _fig("richardson", s.extrapolated)
    if slow:
        from crossval.chain_study import onset, run_against_exact
        from models.engines import ENGINES, get_engine
        for eng in ENGINES:
            fl = get_engine(eng).floor
            for n in (4, 8):
                run = run_against_exact(eng, n, setting={fl.setting: fl.value})
                out[f"engines/n{n}/{eng}/max_err"] = _fig("engine", run.error, slow=True)
            o = onset(eng, 4)
            out[f"onset/n4/{eng}/rate_above"] = _fig("onset", o.rate_above, slow=True)
    return out
