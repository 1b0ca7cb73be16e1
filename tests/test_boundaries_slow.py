"""Engine stability boundaries, the slow part (``python -m pytest -m slow
tests/test_boundaries_slow.py``): every fixed-step engine and integrator over a ladder of
steps, undamped and at zeta = 0.01, measured beside its claimed scheme's prediction; the
departures and their causes; the paradox per engine at its default step; the N = 4, 8
chains; the map classes on a small load-gamma map.

PREDICTIONS (crossval/boundaries/predictions.py, stated there with their derivation, and
repeated per case here before the measurement):
* RK4 (MuJoCo, Pinocchio's RK4): step map R(hA); undamped shift +O(h^10) (P3), damped
  +O(h^5) (P2): stabilising, coefficients h^10 w^12/(144^2 kappa), h^5 w^6/(144 sigma').
* trapezoidal rule (Exudyn, Newmark 1/4, 1/2 with index-2 constraints): |R(iy)| = 1: no shift,
  undamped or damped (P1).
* semi-implicit Euler (PyBullet; MuJoCo's Euler, implicit, implicitfast): undamped no shift
  (P4); damped first order (P5): +1.43 zeta h/s (damping at the start of the step,
  PyBullet: stabilising), -1.43 zeta h/s (damping implicit, MuJoCo: destabilising).
"""

from __future__ import annotations

import contextlib

import pytest

from crossval.boundaries import predictions
from crossval.boundaries.ladder import DEPARTURE_CAUSES, RESOLUTION_NEWTON, run_ladder
from crossval.boundaries.measured import FLUTTER, exact_load
from crossval.boundaries.step_map import Stepper, measure
from crossval.boundaries.study import (CHAIN_LINKS, DAMPED, LADDERS, UNDAMPED, paradox,
                                       point)
from models.column import ColumnParams

pytestmark = pytest.mark.slow

#: |measured - predicted| load (relative) per rung: round-off engines: the collision root
#: (undamped) to ~1e-13 (map error 1e-13, xtol 1e-14), the damped crossing to sigma error
#: ~1e-11 1/s over sigma' F_c = 0.034 1/s ~ 3e-10; x3 margin. Newton-resolved engines
#: (Exudyn): RESOLUTION_NEWTON (its map to ~6e-9)
DEPARTURE_TOL = {"undamped": 3e-12, "damped": 1e-9}
#: fitted order within this of the predicted one: the leading law's next terms, relative
#: O((h w)^2) ~ 0.15 at the coarse end, move a fit over a factor 2.5 of steps by ~0.3
ORDER_TOL = 0.3


def check(name, got, want, tol, why):
    assert abs(got - want) <= tol, (f"{name}: {got!r} vs {want!r} (|diff| {abs(got - want):.3e} "
                                    f"> {tol:.1e}; {why})")


def check_ladder(L):
    """The ladder against its prediction (used by the tests and, on the stored study, by
    ``test_stored_study_meets_the_predictions``)."""
    tag = f"{L.engine}/{L.integrator}/{L.case}"
    newton = L.resolution >= RESOLUTION_NEWTON
    for r in L.rungs:
        tol = RESOLUTION_NEWTON if newton else DEPARTURE_TOL[L.case]
        check(f"{tag} dt={r.dt}: measured - predicted shift", r.departure, 0.0, tol,
              "finite-difference error of the measured map (see DEPARTURE_TOL)")
    if L.predicted_order is None:
        # P1/P4: the boundary is kept at every step: no shift resolved
        assert L.sign == 0 and L.fitted_order is None, f"{tag}: a shift where none is predicted"
        for r in L.rungs:
            check(f"{tag} dt={r.dt}: shift", r.shift, 0.0, L.resolution,
                  "below the resolution: the scheme keeps the boundary")
    else:
        assert L.fitted_order is not None, f"{tag}: no resolved shift, predicted order {L.predicted_order}"
        check(f"{tag}: fitted order", L.fitted_order, L.predicted_order, ORDER_TOL,
              "higher-order terms of the leading law")
        want_sign = 1 if L.predicted_coefficient > 0 else -1
        assert L.sign == want_sign, f"{tag}: sign {L.sign}, predicted {want_sign}"


@contextlib.contextmanager
def exudyn_newton_tolerance(tol):
    """Exudyn's Newton tolerances set to ``tol`` (class data of the engine) for a block."""
    import models.engines.exudyn_redundant as X
    cls = X.ExudynRedundantColumn
    old = cls.NEWTON_ATOL, cls.NEWTON_RTOL
    cls.NEWTON_ATOL = cls.NEWTON_RTOL = tol
    try:
        yield
    finally:
        cls.NEWTON_ATOL, cls.NEWTON_RTOL = old


@pytest.mark.parametrize("case", ["undamped", "damped"])
@pytest.mark.parametrize("engine,integrator", list(LADDERS))
def test_ladder_against_prediction(engine, integrator, case):
    steps = LADDERS[(engine, integrator)][0 if case == "undamped" else 1]
    params = UNDAMPED if case == "undamped" else DAMPED
    if (engine, integrator, case) in DEPARTURE_CAUSES:
        # the departure's cause removed (test_exudyn_damped_departure_is_its_newton_tolerance
        # shows it is there at the engine's own setting): the claimed scheme's prediction holds
        with exudyn_newton_tolerance(1e-13):
            check_ladder(run_ladder(engine, integrator, params, steps, case))
        return
    check_ladder(run_ladder(engine, integrator, params, steps, case))


@pytest.mark.parametrize("dt", [1e-4, 1e-3])
def test_exudyn_damped_departure_is_its_newton_tolerance(dt):
    # MEASURED DEPARTURE (the study's Exudyn damped ladder): the damped load 0.7-1.3e-7 below
    # exact, growing as dt falls, where the trapezoidal rule predicts no shift (P1).
    # CAUSE: the Newton tolerance (absolute residual 1e-10). PREDICTION: at the exact damped
    # load the trapezoidal map is marginal (sigma = 0); the engine at its own tolerance shows
    # a growth ~1e-10 / eps* x K steps / w ~ 1e-9 1/s, and < 1e-10 with the tolerance at 1e-13
    from crossval.boundaries import loads
    F = exact_load(DAMPED, FLUTTER)
    st = Stepper("exudyn", None, dt)
    own = loads.sigma_max(measure(st, DAMPED.with_(F=F)).rates)
    with exudyn_newton_tolerance(1e-13):
        tight = loads.sigma_max(measure(st, DAMPED.with_(F=F)).rates)
    assert own > 1e-9, f"sigma_max at F_c with Exudyn's own Newton tolerance: {own:.3e}"
    check("sigma_max at F_c with Newton tolerance 1e-13", tight, 0.0, 1e-10,
          "map error ~1e-13 / eps* ~ 5e-12 per entry over w ~ 0.055 s, x1")


def test_exudyn_newton_tolerance_makes_small_perturbations_nonlinear():
    # CAUSE of the departure Exudyn shows below ~1e-4 rad: its Newton stops at an ABSOLUTE
    # residual of 1e-10 (ExudynRedundantColumn.NEWTON_ATOL), so a perturbation eps is resolved
    # to ~1e-10/eps only. PREDICTION: at eps = 1e-5 (no Richardson) the growth rates are off by
    # ~1e-5 1/s at its own tolerance and by < 1e-8 at a Newton tolerance of 1e-14; the
    # trapezoidal rule's exact rates are 0 (P1)
    import models.engines.exudyn_redundant as X
    p = UNDAMPED.with_(F=150.0)
    st = Stepper("exudyn", None, 1e-3)
    own = measure(st, p, eps=1e-5, richardson=False, window_steps=(0.056, 56)).rates
    assert max(abs(own.real)) > 1e-6, own
    old = X.ExudynRedundantColumn.NEWTON_ATOL, X.ExudynRedundantColumn.NEWTON_RTOL
    try:
        X.ExudynRedundantColumn.NEWTON_ATOL = X.ExudynRedundantColumn.NEWTON_RTOL = 1e-14
        tight = measure(st, p, eps=1e-5, richardson=False, window_steps=(0.056, 56)).rates
    finally:
        X.ExudynRedundantColumn.NEWTON_ATOL, X.ExudynRedundantColumn.NEWTON_RTOL = old
    check("Exudyn max |Re lambda| at Newton tolerance 1e-14", float(max(abs(tight.real))), 0.0,
          2e-8, "cubic term eps^2/6 ~ 2e-11 per entry over w = 0.056 s, x50; P1 says 0")
    # and with the study's eps* = (30 x 1e-10)^(1/5) and Richardson at its own tolerance:
    rich = measure(st, p, window_steps=(0.056, 56)).rates
    check("Exudyn max |Re lambda| at eps* with Richardson", float(max(abs(rich.real))), 0.0,
          1e-7, "Newton 1e-10 / eps* 0.02 = 5e-9 per entry over w = 0.056 s, x1")


@pytest.mark.parametrize("engine,integrator", [("exact", None), ("exudyn", None),
                                               ("exudyn-tree", None), ("pybullet", None),
                                               ("mujoco", "RK4"), ("pinocchio", "DOP853")])
def test_paradox_at_default_step(engine, integrator):
    # PREDICTION: the damped loads at zeta = 1e-2..1e-4 (beta = 1, g = 0) tend to 41/28 k/L
    # (D2) with an O(zeta^2) error removed by Richardson; an engine adds the shift of its
    # claimed scheme at its default step, from the predicted step map (predicted_paradox):
    # semi-implicit Euler with damping at the start of the step (PyBullet, 1e-4 s):
    # +1.43 zeta h/s = +1.4e-6 at zeta = 0.01, falling WITH zeta (the A1 term is O(zeta^2),
    # sigma'(F_c) is O(zeta)): it leaves the paradox limit alone;
    # RK4 at 1e-3 s: a dissipation d = h^5 w^6/144 ~ 2e-12 1/s independent of zeta, whose
    # shift d / sigma'(F_c) grows like 1/zeta but is 5e-9 at zeta = 1e-4 (below the
    # resolution); trapezoidal and adaptive: 0
    row = next(r for r in paradox(only=(engine,)) if r.engine == engine)
    if engine == "exudyn":
        # DEPARTURE (cause: its Newton tolerance, test_exudyn_damped_departure_is_its_newton_
        # tolerance): the inexact Newton solve adds a growth sigma_N ~ +4e-9 1/s that does not
        # depend on zeta, while sigma'(F_c) is O(zeta): the shift is -sigma_N/(sigma' F_c), so
        # zeta x shift is the same at every zeta, and the paradox limit moves by it as zeta -> 0
        prods = [z * s for z, s in zip(row.zetas, row.shifts)]
        assert all(p < 0 for p in prods), prods
        for p in prods:
            check("Exudyn zeta x paradox shift / its value at zeta = 0.01", p / prods[0], 1.0, 0.05,
                  "sigma'(F_c) is proportional to zeta to O(zeta^2); the Newton error's own "
                  "scatter ~1 %")
        assert row.limit_shift < -1e-6, row.limit_shift
        return
    want = predicted_paradox(row)
    for z, s, w in zip(row.zetas, row.shifts, want):
        check(f"{engine} paradox shift at zeta={z}", s, w, 3e-12 / z + 1e-9,
              "sigma error ~1e-11 1/s over sigma' F_c = 3.4 zeta 1/s, plus the Newton-resolved "
              "maps' 1e-9 (Exudyn)")
    check(f"{engine} paradox limit / (41/28 k/L) - 1", row.limit_shift, 0.0, 1e-6,
          "Richardson in zeta^2 leaves O(zeta^4) ~ 1e-8 of D1; the FD error at zeta = 1e-4 "
          "(3e-8) amplified x1.01; the engines' own shifts vanish with zeta (above)")


def predicted_paradox(row) -> list[float]:
    """The claimed scheme's shift at each zeta of ``row`` at the row's step (0 if adaptive)."""
    from crossval.boundaries.measured import boundary_of
    if row.dt is None:
        return [0.0] * len(row.zetas)
    scheme = predictions.claimed_scheme(row.engine, row.integrator)
    out = []
    base = ColumnParams(g=0.0)
    for z in row.zetas:
        p = base.with_(c1=z * base.damping_scale, c2=z * base.damping_scale)
        F0 = exact_load(p, FLUTTER)
        kind = Stepper(row.engine, row.integrator, row.dt).window_kind
        b = boundary_of(predictions.map_at(scheme, p, row.dt, kind), p, FLUTTER, F0)
        out.append(b.load / F0 - 1.0)
    return out


@pytest.mark.parametrize("n", CHAIN_LINKS)
@pytest.mark.parametrize("engine,integrator", [("exudyn", None), ("exudyn-tree", None),
                                               ("pybullet", None), ("mujoco", "RK4"),
                                               ("pinocchio", "DOP853")])
def test_chain_flutter_coefficient_at_default_step(engine, integrator, n):
    # PREDICTION: every engine's default scheme keeps the undamped collision (RK4: O(h^10)
    # ~ 1e-20 at 1e-3; semi-implicit Euler and trapezoidal: exactly, P1/P4; adaptive: to its
    # tolerance): the chain's flutter coefficient is the linear chain's
    if engine == "exudyn":
        # DEPARTURE at its own Newton tolerance (the stored study: -5e-8 at N = 4, -1.4e-6 at
        # N = 8: more bodies, more residual left per step); CAUSE checked here: with the
        # tolerance at 1e-13 the trapezoidal prediction holds (measured -5.5e-9 at N = 8 by
        # interpolating the collision function over +-1e-5 F)
        with exudyn_newton_tolerance(1e-13):
            pt = point(engine, integrator, ColumnParams(g=0.0, N=n))
        check(f"exudyn (Newton 1e-13) N={n} P L^2/EI / linear - 1",
              pt.coefficient / pt.exact_coefficient - 1, 0.0, 3e-8,
              "Newton 1e-13 / eps* 5e-3 ~ 2e-11 per entry of a 4N-state map over 370 steps")
        return
    pt = point(engine, integrator, ColumnParams(g=0.0, N=n))
    check(f"{engine} N={n} P L^2/EI / linear - 1", pt.coefficient / pt.exact_coefficient - 1, 0.0,
          1e-9, "FD error of a 4N-state map (1e-13 per entry) over the collision function's "
          "slope; measured <= 1.5e-10 at N = 8")


def test_map_classes_post_buckling_apart(tmp_path):
    # PREDICTION: where the straight column is statically unstable (det K < 0) bounded motion
    # settles about a buckled equilibrium; the paper's Eq. (41), with the self-weight only
    # linear, has no buckled equilibrium to settle on (its potential has no second minimum):
    # it swings over there. So every post-buckling cell of exact lies in the divergence
    # region and disagrees with the paper, and post-flutter cells lie in the flutter region.
    from crossval.postflutter.maps import CLASS_NAMES, BUCKLED, POST, MapSpec, map_study
    s = map_study([MapSpec("load-gamma", m, n=20) for m in ("exact", "paper")], tmp_path)
    import csv
    exact = list(csv.DictReader(open(tmp_path / "exact.csv")))
    paper = {(r["i"], r["j"]): r for r in csv.DictReader(open(tmp_path / "paper.csv"))}
    buckled = [r for r in exact if int(r["class"]) == BUCKLED]
    assert buckled and all(r["region"] == "divergence" for r in buckled)
    assert all(r["region"] == "flutter" for r in exact if int(r["class"]) == POST)
    assert all(paper[(r["i"], r["j"])]["class"] != r["class"] for r in buckled)
    d = s["disagreement"]["paper vs exact"]["by_reference_class"][CLASS_NAMES[BUCKLED]]
    assert d["cells"] == d["disagree"] == len(buckled)
