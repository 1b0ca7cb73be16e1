"""A ladder over the step: the numerical flutter load per step, the shift from exact, its
fitted order and sign, beside the prediction of the integrator the engine claims.

``run_ladder(engine, integrator, params, steps)`` measures (``measured.boundary``) and predicts
(``predictions.map_at`` through the same root finder) the load at every step. The order is
the least-squares slope of log|dF/F| against log dt over the rungs whose shift is resolved
(above ``resolution``); None when fewer than two are (a method that keeps the boundary).
"""

from __future__ import annotations

import math

import numpy as np

from crossval.boundaries import predictions
from crossval.boundaries.measured import FLUTTER, boundary, boundary_of, exact_load
from crossval.boundaries.step_map import Stepper, window
from crossval.records import Record, optional
from models.column import ColumnParams

#: relative load below which a shift is not resolved, for maps measured to round-off: the
#: measured loads of the methods that keep the boundary (exact, PyBullet) land within
#: 2e-15 of it, the predicted maps' own round-off (K-th matrix powers, RK4 at dt = 0.01 s)
#: reaches 5e-14: 2e-13 leaves a margin of 4 over that
RESOLUTION_ROUNDOFF = 2.0e-13
#: the same for an engine resolved to a Newton tolerance eta (step_map): the map's error
#: ~ 6e-9 (eta = 1e-10 at eps* = 0.02) moves a load by ~ that over the boundary function's
#: slope, measured up to ~2e-8 on Exudyn; x 5
RESOLUTION_NEWTON = 1.0e-7


#: (engine, integrator, case) -> the cause of a measured departure from the claimed scheme's
#: prediction, found and checked by tests/test_boundaries_slow.py
DEPARTURE_CAUSES = {
    ("exudyn", None, "damped"): (
        "Exudyn's Newton stops at an absolute residual of 1e-10 (NEWTON_ATOL): at the "
        "perturbations of the map (eps* = 0.02 rad) each implicit step keeps an error not "
        "proportional to the state, which accumulates over the window's steps as a small "
        "growth and lowers the damped load, the more the smaller dt (more steps); with the "
        "Newton tolerance at 1e-13 the trapezoidal prediction (no shift) is recovered "
        "(tests/test_boundaries_slow.py)"),
}
#: the same cause behind Exudyn's chain and paradox figures (its Newton tolerance): the
#: chains' coefficient low by more the more bodies, the paradox shift ~ 1/zeta
NEWTON_NOTE = ("Exudyn's figures below its ~1e-7 resolution carry its Newton tolerance (absolute "
               "residual 1e-10), see the damped departure")


def resolution(stepper: Stepper) -> float:
    """Relative load resolution of ``stepper``'s measured loads (see the constants)."""
    return RESOLUTION_ROUNDOFF if stepper.noise_floor() < 1e-15 else RESOLUTION_NEWTON


class Rung(Record):
    """One step of a ladder: loads in N, shifts relative to the exact load."""

    dt: float                           # s
    steps_per_window: int               # K
    load: float                         # the engine's numerical flutter load, N
    shift: float                        # (load - exact) / exact
    criterion: str                      # "collision" or "sigma" (crossval.boundaries.loads)
    evaluations: int                    # maps measured by the root finder
    predicted_load: float               # from the claimed scheme's linear step map, N
    predicted_shift: float
    departure: float                    # shift - predicted_shift


class Ladder(Record):
    """One engine and integrator over a ladder of steps, undamped or damped."""

    engine: str
    integrator: str | None
    case: str                           # "undamped" (default column) or "damped"
    params: dict
    exact_load: float                   # the linear analysis, N
    scheme: str                         # the claimed scheme (crossval.boundaries.predictions)
    scheme_equation: str                # which prediction (P1..P5) of predictions.py applies
    predicted_order: float | None       # None: no shift at any step
    predicted_coefficient: float | None  # c of dF/F = c dt^p (leading term; 1/s^p)
    resolution: float                   # relative load below which a shift is not resolved
    rungs: tuple[Rung, ...]
    fitted_order: float | None          # from the measured shifts above ``resolution``
    fitted_order_predicted: float | None  # the same fit on the predicted shifts
    sign: int                           # +1 stabilising (load rises), -1, 0 (not resolved)
    default_dt: float | None = optional()
    note: str | None = optional()


def fit_order(dts, shifts, floor: float) -> float | None:
    """Least-squares slope of log|shift| vs log dt over the |shift| > floor points."""
    pts = [(math.log(h), math.log(abs(s))) for h, s in zip(dts, shifts) if abs(s) > floor]
    if len(pts) < 2:
        return None
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def _sign(shifts, floor) -> int:
    big = [s for s in shifts if abs(s) > floor]
    if not big:
        return 0
    return int(np.sign(big[0])) if all(np.sign(s) == np.sign(big[0]) for s in big) else 0


def leading_coefficient(scheme, params: ColumnParams, F0: float) -> float | None:
    """c of the leading term dF/F = c h^p of ``scheme`` (P2, P3, P5); None where P1/P4 say 0."""
    order = scheme.predicted_order(params.damped)
    if order is None:
        return None
    if isinstance(scheme, predictions.RK4):
        return predictions.rk4_leading_shift(params, F0, 1.0)
    return predictions.first_order_coefficient(scheme, params, F0)


def run_ladder(engine: str, integrator: str | None, params: ColumnParams, steps, case: str,
               note: str | None = None) -> Ladder:
    """Measure and predict the flutter load at each step of ``steps`` (s)."""
    scheme = predictions.claimed_scheme(engine, integrator)
    F0 = exact_load(params, FLUTTER)
    res = resolution(Stepper(engine, integrator, steps[0]))
    rungs = []
    for h in steps:
        st = Stepper(engine, integrator, h)
        b = boundary(st, params, FLUTTER)
        pb = boundary_of(predictions.map_at(scheme, params, h, st.window_kind), params,
                         FLUTTER, F0, st.sigma_resolution(params))
        _, K = window(params, h, st.window_kind)
        rungs.append(Rung(dt=h, steps_per_window=K, load=b.load, shift=b.load / F0 - 1.0,
                          criterion=b.criterion, evaluations=b.evaluations,
                          predicted_load=pb.load, predicted_shift=pb.load / F0 - 1.0,
                          departure=(b.load - pb.load) / F0))
    shifts = [r.shift for r in rungs]
    cls = _engine_class(engine)
    return Ladder(engine=engine, integrator=integrator, case=case, params=params.as_dict(),
                  exact_load=F0, scheme=scheme.name, scheme_equation=scheme.equation,
                  predicted_order=scheme.predicted_order(params.damped),
                  predicted_coefficient=leading_coefficient(scheme, params, F0),
                  resolution=res, rungs=tuple(rungs),
                  fitted_order=fit_order(steps, shifts, res),
                  fitted_order_predicted=fit_order(steps, [r.predicted_shift for r in rungs], res),
                  sign=_sign(shifts, res),
                  default_dt=getattr(cls, "default_dt", None), note=note)


def _engine_class(name):
    from models.engines import get_engine
    return get_engine(name)


def step_within(ladder: Ladder, rel: float = 1e-3) -> dict:
    """The largest step at which the load is within ``rel`` of exact: from the ladder's own
    rungs ('measured': the largest rung within), and from the leading law c h^p solved for
    |c| h^p = rel ('law', None when the scheme keeps the boundary)."""
    within = [r.dt for r in ladder.rungs if abs(r.shift) <= rel]
    law = None
    if ladder.predicted_order and ladder.predicted_coefficient:
        law = (rel / abs(ladder.predicted_coefficient)) ** (1.0 / ladder.predicted_order)
    return {"largest_rung_within": max(within) if within else None,
            "all_rungs_within": len(within) == len(ladder.rungs), "law": law}
