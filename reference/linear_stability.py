"""One linear-stability API for every column the project models.

    state_matrix(params)   A of y' = A y about the straight column, (2N, 2N), SI
    eigenvalues(params)    its eigenvalues s (1/s), sorted by imaginary then real part
    classify(params)       "stable", "flutter" or "divergence"
    flutter_load(params)   the lowest F (N) of flutter from a stable column, or None
    report(params, damping_limit=None)
                           everything ``crossval stability`` prints, with the Hopf normal
                           form (``reference.hopf``) wherever the flutter is a Hopf point

``params`` picks the case; the implementations stay where their derivations are:

* the two-bar column without dampers (the paper's and the general mu, kappa, J):
  ``reference.stability`` (S1, S2: the coalescence of two squared frequencies);
* with joint dampers: ``reference.damped_stability`` (Hurwitz boundary R7-R9, closed forms
  D1, D2 for the paper's column);
* the N-link chain (N != 2, damped or not): ``reference.continuum.chain`` (Eq. C5).
"""

from __future__ import annotations

import numpy as np

from models.column import ColumnParams, ParameterError
from reference import damped_stability as ds
from reference import stability as st
from reference.continuum import chain as ch

STABLE, FLUTTER, DIVERGENCE = st.STABLE, st.FLUTTER, st.DIVERGENCE


def state_matrix(params: ColumnParams) -> np.ndarray:
    """A (1/s units), shape (2N, 2N): y = [q1..qN, q1'..qN']."""
    if params.N != 2:
        return ch.state_matrix_si(params)
    return ds.state_matrix(params) if params.damped else st.state_matrix(params)


def eigenvalues(params: ColumnParams) -> np.ndarray:
    """Eigenvalues s (1/s) of ``state_matrix``, sorted by imaginary then real part, (2N,)."""
    if params.N != 2:
        return ch.eigenvalues_si(params)
    return ds.eigenvalues(params) if params.damped else st.eigenvalues(params)


def classify(params: ColumnParams) -> str:
    if params.N != 2:
        return ch.classify(params)
    return ds.classify(params)        # = the undamped classification at c1 = c2 = 0


def flutter_load(params: ColumnParams) -> float | None:
    if params.N != 2:
        return ch.flutter_load_si(params)
    return ds.flutter_load(params)    # the damped Hurwitz boundary, or the undamped one


def report(params: ColumnParams, damping_limit: float | None = None) -> dict:
    """``crossval stability`` for any column: the two-bar report (undamped fields of
    ``reference.stability`` with the damped ones of ``reference.damped_stability`` merged
    over them) or the chain's; then the chain/continuum keys (n_links, load_coefficient,
    flutter_load_coefficient) and, for a damped two-bar column, ``hopf`` (H1-H4 of
    ``reference.hopf``, exact model; ``hopf_models``: l1 of each model) or None."""
    if params.N == 2:
        out = st.stability_report(params)
        out.update(ds.report_fields(params, damping_limit))
        out.update(hopf_fields(params))
    else:
        if damping_limit is not None:
            raise ParameterError("damping_limit", damping_limit, "is derived for the two-bar "
                                 "column only (N = 2)")
        s = ch.eigenvalues_si(params)
        osc = sorted((z for z in s if z.imag > 1e-12 * max(1.0, abs(z))), key=lambda z: z.imag)
        out = {
            "params": params.as_dict(),
            "dimensionless": {"f": params.f, "gamma": params.gamma, "time_scale": params.time_scale},
            "classification": ch.classify(params),
            "flutter_load": ch.flutter_load_si(params),
            "frequencies": [float(z.imag) for z in osc],
            "growth_rates": [float(z.real) for z in osc],
            "eigenvalues": [[float(z.real), float(z.imag)] for z in s],
            "units": {"loads": "N", "frequencies": "rad/s", "growth_rates": "1/s"},
        }
    fl = out["flutter_load"]
    out["n_links"] = params.N
    out["load_coefficient"] = params.load_coefficient
    out["flutter_load_coefficient"] = None if fl is None else params.with_(F=fl).load_coefficient
    out["units"] = {**out["units"], "load_coefficient": "P L_total^2 / EI, L_total = N L, EI = k L"}
    return out


def hopf_fields(params: ColumnParams) -> dict:
    """{"hopf": ..., "hopf_models": ...} of a damped two-bar column with a flutter load (None
    otherwise: an undamped flutter is a coalescence, not a Hopf point)."""
    from reference import hopf
    if not params.damped or params.N != 2 or ds.flutter_load(params.with_(F=0.0)) is None:
        return {"hopf": None}
    models = ("exact", "consistent") + (() if params.general else ("paper",))
    try:
        points = {m: hopf.hopf_point(params, m) for m in models}
    except ParameterError as exc:     # e.g. no oscillatory critical pair: said, not hidden
        return {"hopf": None, "hopf_note": str(exc)}
    return {"hopf": points["exact"].json_fields(),
            "hopf_models": {m: {"l1": h.l1, "criticality": h.criticality,
                                "amplitude_q2": h.amplitude_q2} for m, h in points.items()}}


__all__ = ["state_matrix", "eigenvalues", "classify", "flutter_load", "report", "hopf_fields",
           "STABLE", "FLUTTER", "DIVERGENCE"]
