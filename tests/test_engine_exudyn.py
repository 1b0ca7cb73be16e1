"""Engine-specific tests of the two Exudyn builds (``exudyn``, ``exudyn-tree``).

The common checks (order, floors, frequencies, equilibrium, energy, follower direction,
dead load) are in ``tests/test_engines.py``; here: the implicit scheme really has no
numerical damping, the coordinate conversion at hand-checked configurations, the tree's
generalized tip force, the status of diverging and failing runs, quiet runs, the
tree's dense output and tolerance handling, and bad settings.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.column import (DEFAULT_COLUMN, ColumnParams, ColumnState, ParameterError,
                           follower_direction, mechanical_energy, node_positions, node_velocities)
from models.engines.exudyn_redundant import ExudynRedundantColumn, RedundantModel
from models.engines.exudyn_tree import ExudynTreeColumn, TreeModel, T_JOINT_TO_PAPER
from models.settings import RunSettings
from reference.models import ExactModel
from reference.stability import flutter_load, natural_frequencies

Q0 = (0.1, 0.1)
HALF_FLUTTER = DEFAULT_COLUMN.with_(F=0.5 * flutter_load(DEFAULT_COLUMN))


# -- the implicit scheme has no numerical damping -------------------------------------
def newmark_spectral_radius(beta: float, gamma: float, Omega: float) -> float:
    """Spectral radius of the Newmark amplification matrix for x'' + w^2 x = 0, Omega = w dt.

    x1 (1 + beta O^2) = x0 (1 - (1/2 - beta) O^2) + u0,   u = dt v,
    u1 = u0 - O^2 [(1 - gamma) x0 + gamma x1].
    """
    O2 = Omega**2
    a11 = (1.0 - (0.5 - beta) * O2) / (1.0 + beta * O2)
    a12 = 1.0 / (1.0 + beta * O2)
    A = np.array([[a11, a12], [-O2 * (1.0 - gamma) - O2 * gamma * a11, 1.0 - O2 * gamma * a12]])
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def test_redundant_scheme_read_back_has_spectral_radius_one():
    """beta, gamma as Exudyn's solver used them (read back from the solver after a run) give an
    amplification matrix of spectral radius 1 at every omega dt: no numerical damping.
    Tolerance 1e-12: round-off of a 2x2 eigenvalue computation. The same check on a damped
    Newmark pair (gamma = 0.6) fails, so it can tell the difference."""
    tr = ExudynRedundantColumn().simulate(DEFAULT_COLUMN, ColumnState(q=Q0),
                                          RunSettings(t_end=0.01, dt=1e-3))
    assert tr.ok, tr.message
    beta, gamma = tr.settings["newmark_beta"], tr.settings["newmark_gamma"]
    for Omega in (1e-3, 0.1, 1.0, 10.0, 1e3):
        rho = newmark_spectral_radius(beta, gamma, Omega)
        assert abs(rho - 1.0) <= 1e-12, f"beta={beta}, gamma={gamma}: rho({Omega}) = {rho!r}"
    damped = newmark_spectral_radius(0.25 * (0.6 + 0.5) ** 2, 0.6, 10.0)
    assert damped < 1.0 - 1e-3, f"negative control: damped Newmark rho = {damped}"


class _DampedNewmark(ExudynRedundantColumn):
    """Negative control: Newmark with gamma = 0.55 (numerical damping, first order in energy)."""
    NEWMARK_GAMMA = 0.55
    NEWMARK_BETA = 0.25 * (0.55 + 0.5) ** 2


def _energy_error(engine, dt, params=DEFAULT_COLUMN, t_end=10.0):
    tr = engine.simulate(params, ColumnState(q=Q0), RunSettings(t_end=t_end, dt=dt))
    assert tr.ok, tr.message
    E = mechanical_energy(params, tr.y)
    return float(np.max(np.abs(E - E[0])))


def test_redundant_energy_error_is_second_order_and_bounded():
    """F = 0, g on, 10 s. The trapezoidal rule conserves the energy of the linearized
    (quadratic) system exactly; what is left comes from the nonlinear terms (relative size
    q0^2) at O((w dt)^2). Bound: (w_max dt)^2 q0^2 E_osc (measured ~1/35 of it at dt = 1e-3),
    and the error must fall at the declared order (band +-0.3). The damped Newmark variant
    drifts by orders of magnitude more: the bound tells them apart."""
    engine = ExudynRedundantColumn()
    E_osc = float(mechanical_energy(DEFAULT_COLUMN, ColumnState(q=Q0).y)
                  - mechanical_energy(DEFAULT_COLUMN, np.zeros(4)))
    w_max = max(natural_frequencies(DEFAULT_COLUMN))
    dts = (1e-3, 5e-4)
    errs = [_energy_error(engine, dt) for dt in dts]
    order = math.log(errs[0] / errs[1]) / math.log(dts[0] / dts[1])
    bound = (w_max * dts[0]) ** 2 * Q0[0] ** 2 * E_osc
    assert abs(order - engine.order) <= 0.3, f"energy error order {order:.2f}, errors {errs}"
    assert errs[0] <= bound, f"energy error {errs[0]:.3e} J > bound {bound:.3e} J at dt = {dts[0]}"
    damped = _energy_error(_DampedNewmark(), dts[0])
    assert damped > 100 * bound, f"negative control: damped energy error {damped:.3e} J"


# -- coordinate conversion ---------------------------------------------------------------
L_TEST = 1.5
_S3 = math.sqrt(3.0)
#: (q1, q2) -> (B, C) worked out by hand, in units of L
HAND_CHECKED = [
    ((0.0, 0.0), (0.0, 1.0), (0.0, 2.0)),
    ((math.pi / 2, math.pi / 2), (1.0, 0.0), (2.0, 0.0)),
    ((math.pi / 2, 0.0), (1.0, 0.0), (1.0, 1.0)),
    ((-math.pi / 2, math.pi), (-1.0, 0.0), (-1.0, -1.0)),
    ((math.pi / 6, -math.pi / 3), (0.5, _S3 / 2), (0.5 - _S3 / 2, _S3 / 2 + 0.5)),
]


@pytest.mark.parametrize("model_cls", [RedundantModel, TreeModel], ids=["exudyn", "exudyn-tree"])
@pytest.mark.parametrize("q,B_hand,C_hand", HAND_CHECKED)
def test_exudyn_positions_match_hand_checked_configurations(model_cls, q, B_hand, C_hand):
    """Exudyn's own B and C (node / marker positions) for a state given in the paper's angles
    equal the hand-worked positions and ``node_positions``; Exudyn's coordinates convert back
    to the same q and qdot; Exudyn's velocities of B and C equal ``node_velocities``.
    Tolerance 1e-12 m (or rad, rad/s): round-off of sin/cos and of the conversions."""
    params = ColumnParams(L=L_TEST)
    qdot = (0.7, -1.3)
    model = model_cls(params, ColumnState(q=q, qdot=qdot), "follower")
    B, C = model.positions_BC()
    _, B_ref, C_ref = node_positions(q[0], q[1], L_TEST)
    for name, got, hand, ref in (("B", B, B_hand, B_ref), ("C", C, C_hand, C_ref)):
        np.testing.assert_allclose(got, L_TEST * np.asarray(hand), rtol=0, atol=1e-12,
                                   err_msg=f"{model_cls.__name__}: {name} at q={q} (hand)")
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12,
                                   err_msg=f"{model_cls.__name__}: {name} at q={q} (node_positions)")
    d = model.mbs.systemData
    q_back, qdot_back, _ = model.to_paper(d.GetODE2Coordinates(), d.GetODE2Coordinates_t(),
                                          d.GetODE2Coordinates_tt())
    np.testing.assert_allclose(q_back, q, rtol=0, atol=1e-12, err_msg=f"q round trip at {q}")
    np.testing.assert_allclose(qdot_back, qdot, rtol=0, atol=1e-12, err_msg=f"qdot round trip at {q}")
    import exudyn as exu
    vB_ref, vC_ref = node_velocities(q[0], q[1], qdot[0], qdot[1], L_TEST)
    if model_cls is RedundantModel:
        v = [model.mbs.GetNodeOutput(n, exu.OutputVariableType.Velocity)[:2]
             for n in (model.node_AB, model.node_BC)]
    else:
        v = [model.mbs.GetMarkerOutput(mk, exu.OutputVariableType.Velocity)[:2]
             for mk in (model.marker_B, model.marker_C)]
    np.testing.assert_allclose(v[0], vB_ref, rtol=0, atol=1e-12, err_msg=f"velocity of B at {q}")
    np.testing.assert_allclose(v[1], vC_ref, rtol=0, atol=1e-12, err_msg=f"velocity of C at {q}")


@pytest.mark.parametrize("tip_load", ["follower", "dead"])
def test_tree_generalized_tip_force_is_JT_f(tip_load):
    """The tip load's share of Exudyn's joint-space right-hand side equals J^T f, with J the
    Jacobian of C with respect to the joint angles (from the paper's kinematics) and f the
    force along C->B: the load acts at C and only through the kinematics. In particular the
    follower force, which passes through B, gives no torque about joint B. Tolerance 1e-12 F L:
    round-off."""
    q = (0.3, -0.5)
    params = HALF_FLUTTER
    engine = ExudynTreeColumn(tip_load=tip_load)
    tau = engine.generalized_tip_force(params, ColumnState(q=q))
    L = params.L
    dC_dq = L * np.array([[math.cos(q[0]), math.cos(q[1])], [-math.sin(q[0]), -math.sin(q[1])]])
    J_theta = dC_dq @ T_JOINT_TO_PAPER
    want = J_theta.T @ (params.F * follower_direction(q[1]))
    np.testing.assert_allclose(tau, want, rtol=0, atol=1e-12 * params.F * L,
                               err_msg=f"generalized tip force ({tip_load})")


# -- status of diverging and failing runs --------------------------------------------------
def test_divergence_is_reported_with_the_crossing_time():
    """F = 500 N (far beyond flutter): both engines stop as "diverged" when |q| passes pi, at
    the first step past the crossing of ``exact`` (so within one step after it; 1e-6 s
    allowance for the engines' own error in the crossing time), with no sample beyond the
    bound and no NaN."""
    params = DEFAULT_COLUMN.with_(F=500.0)
    state0 = ColumnState(q=Q0)
    sol = solve_ivp(ExactModel(params).rhs, (0.0, 2.0), state0.y, method="DOP853", rtol=1e-12,
                    atol=1e-14, events=lambda t, y: math.pi - max(abs(y[0]), abs(y[1])))
    t_cross = float(sol.t_events[0][0])
    red = ExudynRedundantColumn().simulate(params, state0, RunSettings(t_end=2.0, dt=1e-3))
    tree_steps = ExudynTreeColumn().simulate(params, state0, RunSettings(t_end=2.0))
    tree_grid = ExudynTreeColumn().simulate(params, state0, RunSettings(t_end=2.0, dt=1e-3))
    last_step = tree_steps.t_fail - tree_steps.t[-1]
    for tr, h in ((red, 1e-3), (tree_steps, last_step), (tree_grid, last_step)):
        assert tr.status == "diverged", f"{tr.source}: {tr.status} {tr.message}"
        assert t_cross - 1e-6 <= tr.t_fail <= t_cross + h + 1e-6, (
            f"{tr.source}: t_fail {tr.t_fail} vs exact crossing {t_cross} (step {h:.3g})")
        assert np.all(np.isfinite(tr.q)) and np.max(np.abs(tr.q)) <= math.pi
        assert tr.t[-1] < tr.t_fail


class _StarvedNewton(ExudynRedundantColumn):
    """An Exudyn run that must fail: one Newton iteration per step, unreachable tolerance."""

    def simulation_settings(self, t_end, dt):
        ss = super().simulation_settings(t_end, dt)
        newton = ss.timeIntegration.newton
        newton.maxIterations, newton.useModifiedNewton = 1, False
        newton.relativeTolerance = newton.absoluteTolerance = 1e-30
        return ss


def test_exudyn_solver_failure_is_reported_as_failed():
    tr = _StarvedNewton().simulate(HALF_FLUTTER, ColumnState(q=Q0), RunSettings(t_end=1.0, dt=1e-2))
    assert tr.status == "failed" and tr.t_fail == 0.0, (tr.status, tr.t_fail, tr.message)
    assert "Exudyn" in tr.message and len(tr.t) == 1


def test_runs_are_quiet_and_write_no_files(tmp_path, monkeypatch, capfd):
    """No console output from Exudyn (also when its solver fails) and no solution/sensor files
    in the working directory."""
    monkeypatch.chdir(tmp_path)
    capfd.readouterr()
    for engine, status in ((ExudynRedundantColumn(), "ok"), (ExudynTreeColumn(), "ok"),
                           (_StarvedNewton(), "failed")):
        tr = engine.simulate(HALF_FLUTTER, ColumnState(q=Q0), RunSettings(t_end=0.2, dt=1e-3))
        assert tr.status == status, tr.message
    out, err = capfd.readouterr()
    assert out == "" and err == "", f"console output: {out!r} {err!r}"
    assert list(tmp_path.iterdir()) == [], f"files written: {list(tmp_path.iterdir())}"


# -- fixed-step output grid --------------------------------------------------------------------
def test_redundant_last_partial_step_lands_on_t_end(exact_dense):
    """t_end not a multiple of dt: the run ends with one shorter step exactly at t_end; its
    error is of the size of the full steps' (at most twice the largest earlier error, as the
    error grows smoothly along the run)."""
    t_end, dt = 0.1005, 1e-3
    tr = ExudynRedundantColumn().simulate(HALF_FLUTTER, ColumnState(q=Q0),
                                          RunSettings(t_end=t_end, dt=dt))
    # sample times are k dt: their differences equal dt up to round-off of the products
    assert tr.ok and tr.t[-1] == t_end and np.allclose(np.diff(tr.t[:-1]), dt, rtol=1e-9, atol=0)
    err = np.max(np.abs(tr.q - exact_dense(HALF_FLUTTER, t_end=t_end)(tr.t)[:2].T), axis=1)
    assert err[-1] <= 2 * np.max(err[:-1]), f"last sample error {err[-1]:.3e} vs {np.max(err[:-1]):.3e}"


# -- adaptive tree: tolerance, dense output -----------------------------------------------------
def test_tree_order_in_tolerance_and_floor(exact_dense):
    """rtol ladder 1e-4 ... 1e-12 over the canonical 10 s run: slope within +-0.15 of the
    declared order 1 (tolerance proportionality of DOPRI5 with local extrapolation; measured
    0.97), and the issue's floor, 1e-8 rad at rtol 1e-12 (measured 7e-10)."""
    engine = ExudynTreeColumn()
    ref = exact_dense(HALF_FLUTTER)
    rtols = [1e-4, 1e-6, 1e-8, 1e-10, 1e-12]
    errs = []
    for rtol in rtols:
        tr = engine.simulate(HALF_FLUTTER, ColumnState(q=Q0), RunSettings(t_end=10.0, dt=0.01, rtol=rtol))
        assert tr.ok, tr.message
        errs.append(float(np.max(np.abs(tr.q - ref(tr.t)[:2].T))))
    slope = np.polyfit(np.log(rtols), np.log(errs), 1)[0]
    assert abs(slope - engine.order) <= 0.15, f"order in rtol {slope:.3f}; errors {errs}"
    assert errs[-1] <= 1e-8, f"floor: {errs[-1]:.3e} rad at rtol 1e-12"


def test_tree_dense_output_adds_no_visible_error(exact_dense):
    """The quintic Hermite interpolation onto the output grid has error O(h^6), below the
    integration error: the error on a 0.01 s grid is at most 1.5x the error at the accepted
    steps themselves (measured 1.00-1.05x for rtol 1e-6 ... 1e-12)."""
    engine = ExudynTreeColumn()
    ref = exact_dense(HALF_FLUTTER, t_end=5.0)
    for rtol in (1e-6, 1e-9):
        steps = engine.simulate(HALF_FLUTTER, ColumnState(q=Q0), RunSettings(t_end=5.0, rtol=rtol))
        grid = engine.simulate(HALF_FLUTTER, ColumnState(q=Q0), RunSettings(t_end=5.0, dt=0.01, rtol=rtol))
        e_steps = np.max(np.abs(steps.q - ref(steps.t)[:2].T))
        e_grid = np.max(np.abs(grid.q - ref(grid.t)[:2].T))
        e_grid_rate = np.max(np.abs(grid.qdot - ref(grid.t)[2:].T))
        e_steps_rate = np.max(np.abs(steps.qdot - ref(steps.t)[2:].T))
        assert e_grid <= 1.5 * e_steps, f"rtol {rtol}: grid {e_grid:.3e} vs steps {e_steps:.3e}"
        assert e_grid_rate <= 1.5 * e_steps_rate, (
            f"rtol {rtol}: rates on grid {e_grid_rate:.3e} vs at steps {e_steps_rate:.3e}")


def test_tree_flags_states_beyond_the_error_weight_range():
    """Exudyn's signed error weight atol + rtol*y vanishes at y = -atol/rtol. With atol = rtol
    the canonical run (joint rates up to ~0.87 rad/s) comes within a factor 2 of it and the
    trajectory says so; with the default atol = 100 rtol it does not."""
    engine = ExudynTreeColumn()
    flagged = engine.simulate(HALF_FLUTTER, ColumnState(q=Q0),
                              RunSettings(t_end=2.0, rtol=1e-6, atol=1e-6))
    default = engine.simulate(HALF_FLUTTER, ColumnState(q=Q0), RunSettings(t_end=2.0))
    assert flagged.ok and "signed error weight" in flagged.message, flagged.message
    assert default.ok and default.message == "", default.message


# -- bad settings ----------------------------------------------------------------------------
# the last two: 1e8 and 1e9 output samples, refused by RunSettings' output-size check (#15)
# before the engine's own step limit would see them
@pytest.mark.parametrize("engine,settings,field", [
    (ExudynTreeColumn(), lambda: RunSettings(t_end=1.0, rtol=1e-15), "rtol"),
    (ExudynTreeColumn(), lambda: RunSettings(t_end=1.0, rtol=1e-8, atol=1e-16), "atol"),
    (ExudynTreeColumn(), lambda: RunSettings(t_end=100.0, dt=1e-6), "dt"),
    (ExudynRedundantColumn(), lambda: RunSettings(t_end=100.0, dt=1e-7), "dt"),
])
def test_bad_settings_raise_parameter_error(engine, settings, field):
    with pytest.raises(ParameterError) as exc:
        engine.simulate(HALF_FLUTTER, ColumnState(q=Q0), settings())
    assert exc.value.field == field and field in str(exc.value)


@pytest.mark.parametrize("cls", [ExudynRedundantColumn, ExudynTreeColumn])
def test_bad_tip_load_raises(cls):
    with pytest.raises(ParameterError) as exc:
        cls(tip_load="sideways")
    assert exc.value.field == "tip_load"


# -- the redundant engine's study ladder (slow) ------------------------------------------------
@pytest.mark.slow
def test_redundant_order_over_the_study_ladder(exact_dense):
    """dt ladder 1e-3 ... 1e-4 of the module docstring: slope within +-0.1 of the declared
    order 2 (trapezoidal rule; measured 2.00), and the floor 1e-5 rad at dt = 1e-4."""
    engine = ExudynRedundantColumn()
    ref = exact_dense(HALF_FLUTTER)
    dts = [1e-3, 5e-4, 2e-4, 1e-4]
    errs = []
    for dt in dts:
        tr = engine.simulate(HALF_FLUTTER, ColumnState(q=Q0), RunSettings(t_end=10.0, dt=dt))
        assert tr.ok, tr.message
        errs.append(float(np.max(np.abs(tr.q - ref(tr.t)[:2].T))))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - engine.order) <= 0.1, f"order in dt {slope:.3f}; errors {errs}"
    assert errs[-1] <= 1e-5, f"floor: {errs[-1]:.3e} rad at dt 1e-4"
