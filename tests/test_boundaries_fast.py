"""Engine stability boundaries, the fast part (default test run): the method validated on
exact, MuJoCo RK4 at a coarse step against RK4's stability function, the eps convergence of
the measured map, the integrators' predicted step maps, the CLI.

The predictions (``crossval/boundaries/predictions.py``, P1-P5) are stated in each test
BEFORE the measurement; the tolerances say where their error comes from.
"""

from __future__ import annotations

import json
import numpy as np
import pytest

from crossval.boundaries import loads, predictions
from crossval.boundaries.measured import FLUTTER, boundary, exact_load
from crossval.boundaries.step_map import Stepper, measure
from models.column import ColumnParams

DEFAULT = ColumnParams()
#: the damped case of the study: zeta = 0.01 at A and B, g = 0 (exact load 146.43 N)
DAMPED = ColumnParams(g=0.0, c1=0.1, c2=0.1)


def check(name: str, got, want, tol, why: str):
    """One assert helper: the field, the values, the tolerance and its reason."""
    assert abs(got - want) <= tol, (f"{name}: {got!r} vs {want!r} (|diff| {abs(got - want):.3e} "
                                    f"> {tol:.1e}; {why})")


def test_exact_flutter_load_matches_eigenvalue_analysis():
    # PREDICTION: exact's flow map is exp(wA) to DOP853's rtol 1e-12 (atol scaled to the
    # perturbation), so its lowest pair collides at the eigenvalue analysis' load; the
    # required bound is 1e-6 relative. Measured to ~2e-15: the collision function (L1) is
    # linear in F with the map's error ~1e-13 (Richardson in eps) over a slope O(1).
    F0 = exact_load(DEFAULT, FLUTTER)
    b = boundary(Stepper("exact"), DEFAULT, FLUTTER)
    assert b.criterion == "collision"          # no numerical dissipation resolved
    check("exact flutter load / F_fl", b.load / F0, 1.0, 1e-6, "the required bound: 1e-6 relative")
    check("exact flutter load / F_fl (tight)", b.load / F0, 1.0, 1e-11,
          "map error ~1e-13 with Richardson in eps, rtol 1e-12 flow; x100 margin")


def test_exact_damped_flutter_load_matches_hurwitz():
    # PREDICTION: with zeta = 0.01 the pair crosses the axis (Hopf) at (D1) = 146.4336 N;
    # load error = sigma error (~1e-13 / w ~ 1e-11 1/s) / (sigma' F_c = 0.034 1/s) ~ 3e-10
    F0 = exact_load(DAMPED, FLUTTER)
    b = boundary(Stepper("exact"), DAMPED, FLUTTER)
    check("exact damped flutter load / F_c", b.load / F0, 1.0, 1e-6, "the required bound: 1e-6 relative")


def test_mujoco_rk4_coarse_shift_is_rk4_stability_function_on_exact_eigenvalues():
    # PREDICTION (P3): RK4's step map is R(hA), its numerical eigenvalues ln R(h lambda)/h of
    # the exact ones; undamped, the boundary rises (stabilising) by dF/F ~ h^10 w^12 /
    # (144^2 kappa F), 4.3e-9 to leading order at h = 0.05 s (the largest step MuJoCo
    # accepts here, 0.5 sqrt(m L^2/k)); from R on the exact eigenvalues: 4.1651e-9.
    h = 0.05
    F0 = exact_load(DEFAULT, FLUTTER)
    lead = predictions.rk4_leading_shift(DEFAULT, F0, h)
    pred = loads.undamped_flutter(predictions.stability_function_at(predictions.RK4.R, DEFAULT, h),
                                  0.98 * F0, 1.02 * F0)
    assert pred.criterion == "sigma" and pred.load > F0
    check("predicted shift / leading term", (pred.load / F0 - 1) / lead, 1.0, 0.1,
          "next terms of ln R: relative O((h w)^2) ~ 0.15 at h w = 0.39, measured 0.036")
    got = boundary(Stepper("mujoco", "RK4", h), DEFAULT, FLUTTER)
    assert got.criterion == "sigma"            # dissipative at the collision, as predicted
    # finite-difference error: the map to ~1e-13 gives sigma to ~1e-12 1/s; past the
    # collision d sigma/dF = kappa / (2 d) with d = 2.7e-4 1/s, so the load to ~1e-15
    # relative; the two roots (measured, predicted) each to XTOL_REL = 1e-14
    check("MuJoCo RK4 shift - predicted shift", got.load / F0 - pred.load / F0, 0.0,
          3 * loads.XTOL_REL, "two brentq roots to 1e-14 relative + FD error ~1e-15")


def test_measured_map_eigenvalues_converge_in_eps():
    # PREDICTION (step_map docstring): without Richardson the error of the map is c3 eps^2
    # (cubic term) + u/eps; with it, c5 eps^4 + u/eps, smallest at eps* = (30 u)^(1/5) =
    # 1.3e-3. Measured against the predicted map R(hA)^K (MuJoCo RK4 is R(hA), P2).
    p = DEFAULT.with_(F=150.0)
    st = Stepper("mujoco", "RK4", 1e-3)
    pred = predictions.map_at(predictions.RK4(), DEFAULT, 1e-3)(150.0)
    ref = np.sort_complex(np.linalg.eigvals(pred.matrix))
    errs = {}
    for eps in (4e-2, 2e-2, 1e-2):
        mu = np.sort_complex(measure(st, p, eps=eps, richardson=False).multipliers)
        errs[eps] = np.max(np.abs(mu - ref))
    # eps^2: halving eps divides the error by 4 (cubic term dominant at these eps)
    check("error ratio eps 4e-2 -> 2e-2 (no Richardson)", errs[4e-2] / errs[2e-2], 4.0, 0.2,
          "O(eps^4) next term: relative (eps)^2 ~ 2e-3, x100 margin")
    check("error ratio eps 2e-2 -> 1e-2 (no Richardson)", errs[2e-2] / errs[1e-2], 4.0, 0.2,
          "as above")
    eps_star, rich = st.default_eps()
    assert rich and abs(eps_star - (30 * 1.1e-16) ** 0.2) < 1e-12
    mu = np.sort_complex(measure(st, p).multipliers)
    check("eigenvalue error at eps* with Richardson", float(np.max(np.abs(mu - ref))), 0.0, 1e-11,
          "c5 eps*^4 + u / eps* ~ 1e-13 per entry; x100 for eigenvalue conditioning")
    assert np.max(np.abs(mu - ref)) < errs[1e-2] / 1e3   # Richardson gains > 1000x


def test_stability_functions():
    # P1: the trapezoidal rule maps the imaginary axis onto the unit circle; RK4: |R(iy)|^2 =
    # 1 - y^6/72 + O(y^8)
    y = np.linspace(0.01, 2.0, 50)
    check("max ||R_trap(iy)| - 1|", float(np.max(np.abs(np.abs(predictions.Trapezoidal.R(1j * y)) - 1))),
          0.0, 1e-15, "round-off")
    # |R(iy)|^2 = (1 - y^2/2 + y^4/24)^2 + (y - y^3/6)^2 = 1 - y^6/72 + y^8/576 exactly
    r2 = np.abs(predictions.RK4.R(1j * y)) ** 2
    check("max ||R_RK4(iy)|^2 - (1 - y^6/72 + y^8/576)|",
          float(np.max(np.abs(r2 - (1 - y**6 / 72 + y**8 / 576)))), 0.0, 1e-14,
          "round-off of terms up to ~1.4 at y = 2")


def test_symplectic_euler_keeps_undamped_boundary_and_first_order_with_damping():
    # P4: semi-implicit Euler's multipliers satisfy mu + 1/mu = 2 - h^2 Lambda: on the unit
    # circle for real 0 < Lambda < 4/h^2, so the undamped flutter load is the exact one at
    # every h. P5: damped, dF/F = c1 h + O(h^2) with c1 from the modified equation
    for scheme in (predictions.SymplecticEulerExplicitDamping(),
                   predictions.SymplecticEulerImplicitDamping()):
        F0 = exact_load(DEFAULT, FLUTTER)
        b = loads.undamped_flutter(predictions.map_at(scheme, DEFAULT, 4e-3), 0.98 * F0, 1.02 * F0)
        check(f"{scheme.name}: undamped load / F_fl", b.load / F0, 1.0, 1e-12,
              "P4 says 0; round-off of the K-th power of the predicted map")
        Fc = exact_load(DAMPED, FLUTTER)
        c1 = predictions.first_order_coefficient(scheme, DAMPED, Fc)
        for h in (1e-3, 5e-4):
            got = loads.damped_flutter(predictions.map_at(scheme, DAMPED, h), 0.98 * Fc, 1.02 * Fc)
            check(f"{scheme.name}: (dF/F) / (c1 h) at h = {h}", (got.load / Fc - 1) / (c1 * h), 1.0,
                  0.02 * h / 1e-3, "the O(h^2) term, ~1e-3 relative at h = 1e-3 (measured)")
    # explicit damping (PyBullet) stabilises, implicit damping (MuJoCo) destabilises
    assert predictions.first_order_coefficient(predictions.SymplecticEulerExplicitDamping(), DAMPED,
                                               exact_load(DAMPED, FLUTTER)) > 0
    assert predictions.first_order_coefficient(predictions.SymplecticEulerImplicitDamping(), DAMPED,
                                               exact_load(DAMPED, FLUTTER)) < 0


def test_cli_engine_stability_json_and_bad_input(capsys):
    from crossval.cli import main
    rc = main(["stability", "--engine", "mujoco", "--integrator", "Euler", "--dt", "4e-3", "--json"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    out = json.loads(cap.out)
    assert {"flutter_load", "divergence_load", "method"} <= set(out)
    # P4: semi-implicit Euler keeps both undamped boundaries exactly
    check("cli flutter load / F_fl", out["flutter_load"] / out["exact_flutter_load"], 1.0, 1e-11,
          "P4 says 0; FD error of the map ~1e-13 over the collision function's slope")
    check("cli divergence load / F_div", out["divergence_load"] / out["exact_divergence_load"], 1.0,
          1e-11, "as above, at the real-axis collision (L3)")
    for bad, field in ((["--dt", "-1"], "--dt"), (["--rtol", "1e-3"], "--rtol"),
                       (["--integrator", "RK9"], "--integrator"), (["--dt", "0.2"], "--dt")):
        rc = main(["stability", "--engine", "mujoco", *bad])
        err = capsys.readouterr().err
        assert rc == 2 and field in err and len(err.strip().splitlines()) == 1, err
    assert main(["stability", "--dt", "1e-3"]) == 2 and "--dt" in capsys.readouterr().err


@pytest.mark.parametrize("engine,integrator,dt,params", [
    ("mujoco", "RK4", 1e-3, DEFAULT.with_(F=150.0)),
    ("mujoco", "implicit", 1e-3, DAMPED.with_(F=140.0)),
    ("pybullet", None, 1e-3, DAMPED.with_(F=140.0)),
    ("pybullet", None, 1e-3, ColumnParams(g=0.0, N=4, F=20.0))])
def test_step_hook_gives_the_bits_of_simulate(engine, integrator, dt, params):
    # the hook (one build per map) makes the same engine calls as simulate: same bits
    st = Stepper(engine, integrator, dt)
    a = measure(st, params, hook=True, window_steps=(10 * dt, 10))
    b = measure(st, params, hook=False, window_steps=(10 * dt, 10))
    assert np.array_equal(a.matrix, b.matrix), np.max(np.abs(a.matrix - b.matrix))


def test_exudyn_is_the_trapezoidal_rule_with_spectral_radius_one():
    # Exudyn is set up as Newmark beta = 1/4, gamma = 1/2 (TrapezoidalIndex2), the
    # generalized-alpha family member with spectral radius rho_inf = 1. PREDICTION (P1): its
    # undamped step map has every |mu| = 1 at any h omega; a generalized-alpha step with
    # rho_inf < 1 would damp the fast mode by a factor ~rho(h omega) per step. Read back from
    # the solver and measured at a coarse step (h omega_max = 0.37).
    from models.column import ColumnState
    from models.engines import get_engine
    from models.settings import RunSettings
    traj = get_engine("exudyn")().simulate(DEFAULT, ColumnState(q=(1e-3, 0.0), qdot=(0.0, 0.0)),
                                           RunSettings(t_end=0.04, dt=0.02))
    assert (traj.settings["newmark_beta"], traj.settings["newmark_gamma"]) == (0.25, 0.5)
    # one set of runs at eps = 1e-3 (no Richardson: cheap): map error eps^2/6 ~ 2e-7; a
    # rho_inf = 0.9 step would move |mu| by ~(1 - rho_inf)(h omega)^3 ~ 5e-3 here
    m = measure(Stepper("exudyn", None, 0.02), DEFAULT.with_(F=100.0), eps=1e-3, richardson=False)
    mods = np.abs(m.multipliers)
    check("Exudyn max ||mu| - 1| at dt = 0.02 s", float(np.max(np.abs(mods - 1))), 0.0, 2e-6,
          "cubic term eps^2/6 ~ 2e-7 of the map entries at eps = 1e-3, x10")
