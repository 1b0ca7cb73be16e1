"""Engine-specific tests of the MuJoCo build (models/engines/mujoco_column.py).

The common tests (order, floor, frequencies, equilibrium, energy, follower direction, dead
load, bad settings) are in tests/test_engines.py; here: the build read back from MuJoCo,
every MuJoCo default that would bias the physics switched off (each with a control run that
switches it back on, so the check can fail), the follower-force path (site motor vs the
world-frame ``xfrc_applied``), and the bias of the smallest inertia MuJoCo accepts.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.column import DEFAULT_COLUMN, ColumnState, ParameterError
from models.engines import get_engine
from models.engines.ladder import Q0, canonical_params, convergence_ladder, error_vs_exact
from models.engines.mujoco_column import (I_MIN, MujocoColumn, MujocoColumnBuild, absolute_to_joint,
                                          joint_to_absolute, mjcf)
from models.settings import RunSettings
from reference.models import ExactModel

PARAMS = canonical_params()


def test_registered():
    assert get_engine("mujoco") is MujocoColumn
    assert MujocoColumn().order == MujocoColumn.integrators["RK4"] == 4


def test_build_read_back_from_mujoco():
    """What MuJoCo compiled is the paper's column and nothing else."""
    m = mujoco.MjModel.from_xml_string(mjcf(PARAMS, 1e-3))
    P = PARAMS
    np.testing.assert_array_equal(m.body_mass, [0.0, 2 * P.m, P.m])          # world, B, C
    np.testing.assert_array_equal(m.body_ipos[1:], [[0, 0, P.L]] * 2)         # masses at B, C
    np.testing.assert_array_equal(m.body_inertia[1:], np.full((2, 3), I_MIN))
    np.testing.assert_array_equal(m.body_pos[1:], [[0, 0, 0], [0, 0, P.L]])  # hinges at A, B
    np.testing.assert_array_equal(m.jnt_axis, [[0, 1, 0]] * 2)
    np.testing.assert_array_equal(m.jnt_stiffness, [P.k, P.k])
    for field in ("dof_damping", "dof_armature", "dof_frictionloss", "qpos_spring"):
        np.testing.assert_array_equal(getattr(m, field), [0.0, 0.0], err_msg=field)
    assert not m.jnt_limited.any() and m.ngeom == 0
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP
    assert m.opt.density == 0 and m.opt.viscosity == 0 and not m.opt.wind.any()
    np.testing.assert_array_equal(m.opt.gravity, [0, 0, -P.g])
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.nu == 1 and not m.actuator_ctrllimited[0] and not m.actuator_forcelimited[0]
    np.testing.assert_array_equal(m.actuator_gear[0], [0, 0, -1, 0, 0, 0])


@pytest.mark.parametrize("q", [(0.1, 0.1), (0.4, -0.9), (-1.2, 0.7)])
def test_joint_coordinates_are_relative(q):
    """qpos = (q1, q2 - q1); MuJoCo's B and C equal the paper's node positions (Eq. 1-3)."""
    from models.column import node_positions
    build = MujocoColumnBuild(PARAMS, ColumnState(q=q, qdot=(0.3, -0.2)), 1e-3)
    np.testing.assert_allclose(build.data.qpos, [q[0], q[1] - q[0]], atol=1e-15)
    np.testing.assert_allclose(build.absolute_state(), [*q, 0.3, -0.2], atol=1e-15)
    _, B, C = node_positions(*q, PARAMS.L)
    np.testing.assert_allclose(build.data.xpos[2][[0, 2]], B, atol=1e-14)
    np.testing.assert_allclose(build.data.site_xpos[0][[0, 2]], C, atol=1e-14)
    th, om = absolute_to_joint(np.array(q), np.array([0.3, -0.2]))
    np.testing.assert_allclose(np.concatenate(joint_to_absolute(th, om)), [*q, 0.3, -0.2])


# -- defaults off, by behaviour (each control re-enables one default) ----------------------
PLANE_AT_TIP = '<geom type="plane" size="5 5 0.1" pos="0 0 1.985" euler="3.14159265 0 0"/>'
CONTROLS = {
    "joint damping": {"joint": {"damping": "0.05"}},
    "armature": {"joint": {"armature": "0.01"}},
    "frictionloss": {"joint": {"frictionloss": "0.05"}},
    "springref": {"joint": {"springref": "0.01"}},
    "joint limits": {"joint": {"limited": "true", "range": "-0.05 0.05"}},
    "mass from geoms (density 1000)": {"bar_geom": True},
    "contacts (tip sphere against a plane)": {"tip_geom": True, "world": PLANE_AT_TIP,
                                              "flag": {"contact": "enable"}},
    "control clamping": {"actuator": 'ctrllimited="true" ctrlrange="-1 1"'},
    "fluid medium (air on a 2 cm tip sphere)": {"tip_geom": 'fluidshape="ellipsoid"',
                                                "option": {"density": "1.2", "viscosity": "1.8e-5"}},
}
T_SHORT = 1.0


def _short_run(overrides=None):
    """1 s of the canonical case at dt = 1e-3 (RK4: error ~2e-10 rad against exact)."""
    tr = MujocoColumn().simulate(PARAMS, ColumnState(q=Q0), RunSettings(t_end=T_SHORT, dt=1e-3),
                                 overrides=overrides)
    assert tr.ok, tr.message
    return tr


def test_default_build_matches_exact_over_one_second(exact_dense):
    """Baseline of the controls: RK4 at dt = 1e-3 over 1 s is ~2e-10 rad from exact (order 4,
    ~1.7e-9 over 10 s); 1e-8 bounds it with margin."""
    err = error_vs_exact(_short_run(), exact_dense(PARAMS, Q0, t_end=T_SHORT))
    assert err <= 1e-8, f"mujoco: {err:.3e} rad from exact over 1 s"


@pytest.mark.parametrize("control", list(CONTROLS))
def test_each_biasing_default_is_off(control, exact_dense):
    """Re-enabling each default moves the trajectory by more than 100x the 1e-8 rad bound of
    the baseline (so the baseline test would catch it). The weakest is air drag on a 2 cm
    sphere at the tip (~7e-6 rad over 1 s); the others move it by 1e-4 rad or more."""
    ref = exact_dense(PARAMS, Q0, t_end=T_SHORT)
    change = error_vs_exact(_short_run(CONTROLS[control]), ref)
    assert change > 1e2 * 1e-8, f"{control}: re-enabled default not detected ({change:.3e} rad)"


def test_geoms_and_plane_without_contacts_change_nothing():
    """The contact control's geometry with contacts disabled (the build's setting): the run is
    the baseline to round-off (the tip sphere carries no mass: the inertial is explicit)."""
    base = _short_run()
    same = _short_run({"tip_geom": True, "world": PLANE_AT_TIP})
    assert np.max(np.abs(same.q - base.q)) <= 1e-14


# -- the follower-force path ----------------------------------------------------------------
def frozen_force_rk4(params, q0, dt, n_steps):
    """Theory of the xfrc_applied path: classical RK4 of the exact equations in which the tip
    force is the WORLD vector F along C->B of the step's start, applied at the moving C of
    each stage. Its generalized force is J_C(q)^T f(q_n) = F L (sin(q1 - q2n), sin(q2 - q2n))
    instead of the follower's F L (sin(q1 - q2), 0)."""
    unloaded = ExactModel(params.with_(F=0.0))
    mL2, FL = params.m * params.L**2, params.F * params.L

    def rhs(y, q2n):
        d = unloaded.rhs(0.0, y)
        c = math.cos(y[0] - y[1])
        Q = FL * np.array([math.sin(y[0] - q2n), math.sin(y[1] - q2n)])
        d[2:] += np.linalg.solve(mL2 * np.array([[3.0, c], [c, 1.0]]), Q)
        return d

    y = ColumnState(q=q0).y
    out = [y]
    for _ in range(n_steps):
        q2n = y[1]
        k1 = rhs(y, q2n)
        k2 = rhs(y + 0.5 * dt * k1, q2n)
        k3 = rhs(y + 0.5 * dt * k2, q2n)
        k4 = rhs(y + dt * k3, q2n)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(y)
    return np.array(out)


def test_world_frame_xfrc_path_is_rk4_with_the_force_frozen_over_each_step(exact_dense):
    """Why the follower goes through the site motor. Prediction: xfrc_applied is written once
    before mj_step and held over MuJoCo's four RK4 stages, so MuJoCo computes exactly
    ``frozen_force_rk4``; freezing the direction perturbs the force by O(h) within a step,
    O(h^2) per step, O(h) globally: order 1 instead of 4. Measured: the MuJoCo xfrc run equals
    the frozen-force RK4 to round-off (~5e-16 rad over 2000 steps; 1e-12 allows the growth of
    round-off), 2.8e-3 rad from exact, while the actuator path at the same dt is 3e-10 rad
    from exact (RK4's own error)."""
    dt, t_end = 1e-3, 2.0
    xfrc = MujocoColumn(follower_path="xfrc").simulate(PARAMS, ColumnState(q=Q0),
                                                       RunSettings(t_end=t_end, dt=dt))
    motor = MujocoColumn().simulate(PARAMS, ColumnState(q=Q0), RunSettings(t_end=t_end, dt=dt))
    theory = frozen_force_rk4(PARAMS, Q0, dt, len(xfrc.t) - 1)
    ref = exact_dense(PARAMS, Q0, t_end=t_end)
    err_xfrc, err_motor = error_vs_exact(xfrc, ref), error_vs_exact(motor, ref)
    assert np.max(np.abs(xfrc.q - theory[:, :2])) <= 1e-12
    assert err_motor <= 1e-5 * err_xfrc, (err_motor, err_xfrc)


@pytest.mark.slow
def test_xfrc_path_drops_rk4_to_order_one():
    """The ladder of the control: xfrc path with RK4 at dt 4e-4, 2e-4, 1e-4 -> order 1 +- 0.1
    (the actuator path shows 4 on its ladder, tests/test_engine_ladders.py)."""
    rows, order = convergence_ladder(MujocoColumn(follower_path="xfrc"), (4e-4, 2e-4, 1e-4))
    assert abs(order - 1.0) <= 0.1, (order, rows)


# -- the smallest accepted inertia and its bias ------------------------------------------
@pytest.mark.parametrize("inertia", [0.0, 0.5 * I_MIN, 0.99 * I_MIN])
def test_inertia_below_mjminval_is_rejected(inertia):
    with pytest.raises(ValueError, match="mjMINVAL"):
        mujoco.MjModel.from_xml_string(mjcf(PARAMS, 1e-3, inertia=inertia))
    mujoco.MjModel.from_xml_string(mjcf(PARAMS, 1e-3, inertia=I_MIN))  # the smallest accepted


def exact_with_inertia(params, inertia, q0, t_end, t_eval):
    """Theory: a rotational inertia I on each link adds I to each diagonal entry of the mass
    matrix in absolute angles (the links turn at q1', q2'): M_I = m L^2 [[3, c], [c, 1]] + I 1.
    Integrated by DOP853 at rtol 1e-13."""
    base = ExactModel(params)
    mL2 = params.m * params.L**2

    def rhs(t, y):
        d = base.rhs(t, y)
        c = math.cos(y[0] - y[1])
        M = mL2 * np.array([[3.0, c], [c, 1.0]])
        d[2:] = np.linalg.solve(M + inertia * np.eye(2), M @ d[2:])
        return d

    sol = solve_ivp(rhs, (0, t_end), ColumnState(q=q0).y, method="DOP853", rtol=1e-13,
                    atol=1e-15, t_eval=t_eval)
    return sol.y[:2].T


def test_bias_of_the_smallest_inertia():
    """Theory: the inertia I enters the mass matrix linearly, so the trajectory bias is
    S I + O(I^2), with S from ``exact_with_inertia``. Measured over 2 s at dt = 1e-3 (RK4
    error 3e-10 rad, nearly identical in all runs, cancels in the differences): bias(1e-6) /
    bias(1e-7) = 10 to 1e-3 (linear; the O(I^2) term is ~1e-6 relative), S = 0.740 rad per
    kg m^2 agrees with theory to 1e-6 (measured 2e-9: the RK4 error of the sensitivity is
    (omega dt)^4 ~ 1e-8 relative), and the bias of I_MIN = 1e-15 is S x 1e-15 = 7.4e-16 rad,
    seven orders below the engine's 1e-8 rad floor."""
    t_end, dt = 2.0, 1e-3
    runs = {i: MujocoColumn().simulate(PARAMS, ColumnState(q=Q0), RunSettings(t_end=t_end, dt=dt),
                                       inertia=i) for i in (I_MIN, 1e-7, 1e-6)}
    bias = {i: float(np.max(np.abs(runs[i].q - runs[I_MIN].q))) for i in (1e-7, 1e-6)}
    assert abs(bias[1e-6] / bias[1e-7] / 10 - 1) <= 1e-3, bias
    S_engine = bias[1e-6] / 1e-6
    t = runs[I_MIN].t
    q0_theory = exact_with_inertia(PARAMS, 0.0, Q0, t_end, t)
    S_theory = float(np.max(np.abs(exact_with_inertia(PARAMS, 1e-6, Q0, t_end, t) - q0_theory))) / 1e-6
    assert abs(S_engine / S_theory - 1) <= 1e-6, (S_engine, S_theory)
    assert S_engine * I_MIN <= 1e-13, f"bias of I_MIN: {S_engine * I_MIN:.2e} rad"


# -- options and bad input -----------------------------------------------------------------
def test_bad_integrator_and_follower_path():
    with pytest.raises(ParameterError, match="integrator"):
        MujocoColumn(integrator="RK45")
    with pytest.raises(ParameterError, match="follower_path"):
        MujocoColumn(follower_path="world")


def test_too_large_step_is_refused_before_mujoco_starts():
    with pytest.raises(ParameterError, match="dt"):
        MujocoColumn().simulate(DEFAULT_COLUMN, ColumnState(q=Q0), RunSettings(t_end=1.0, dt=0.06))


def test_flutter_run_stops_as_diverged():
    """Above the flutter load the motion grows until |q| > max_angle: status diverged with its
    time, the samples before it kept (no NaN)."""
    from reference.stability import flutter_load
    P = DEFAULT_COLUMN.with_(F=1.3 * flutter_load(DEFAULT_COLUMN))
    tr = MujocoColumn().simulate(P, ColumnState(q=Q0), RunSettings(t_end=30.0, dt=1e-3, max_angle=1.0))
    assert tr.status == "diverged" and 0 < tr.t_fail < 30.0 and np.all(np.abs(tr.q) <= 1.0)


def test_partial_last_step_lands_on_t_end(exact_dense):
    tr = MujocoColumn().simulate(PARAMS, ColumnState(q=Q0), RunSettings(t_end=0.0105, dt=1e-3))
    assert tr.t[-1] == pytest.approx(0.0105, abs=1e-15)
    assert error_vs_exact(tr, exact_dense(PARAMS, Q0, t_end=0.0105)) <= 1e-12


@pytest.mark.parametrize("c1,c2", [(0.5, 0.0), (0.0, 0.5)])
def test_joint_dampers_are_the_columns_c1_c2(c1, c2, exact_dense):
    """The dampers go through MuJoCo's joint ``damping`` (c1 on qpos[0] = q1, c2 on qpos[1] =
    q2 - q1): read back, and over 1 s at dt = 1e-3 the run equals the damped ``exact`` to
    RK4's error (~2e-10 rad; 1e-8 as in the undamped baseline), while the same run against
    the UNDAMPED exact differs by > 1e-4 rad (the damper is really there)."""
    P = PARAMS.with_(c1=c1, c2=c2)
    m = mujoco.MjModel.from_xml_string(mjcf(P, 1e-3))
    np.testing.assert_array_equal(m.dof_damping, [c1, c2])
    tr = MujocoColumn().simulate(P, ColumnState(q=Q0), RunSettings(t_end=T_SHORT, dt=1e-3))
    assert error_vs_exact(tr, exact_dense(P, Q0, t_end=T_SHORT)) <= 1e-8
    assert error_vs_exact(tr, exact_dense(PARAMS, Q0, t_end=T_SHORT)) > 1e-4
