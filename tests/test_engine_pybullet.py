"""Engine-specific tests of the PyBullet build (models/engines/pybullet_column.py).

The common engine checks (order, accuracy floor, frequencies, energy, tip force, dead vs
follower) are in tests/test_engines.py; here: every PyBullet default that is not part of
the physics is off (read back from PyBullet, and shown by behaviour, with a control run in
which the default is switched back on so each check can fail), the joint <-> absolute
angle conversion at hand-checked configurations, the step being exactly semi-implicit
Euler of the exact equations of motion, and the error handling.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

import models.engines.pybullet_column as pbc
from models.column import (ColumnParams, ColumnState, ParameterError, follower_direction,
                           node_positions, node_velocities)
from models.engines import get_engine
from models.engines.pybullet_column import (PyBulletColumn,
                                            PyBulletColumnBuild, absolute_to_joint,
                                            joint_to_absolute, plane_to_world)
from models.settings import RunSettings
from reference.models import get_model
from reference.stability import flutter_load

EPS = np.finfo(float).eps
DEFAULT = ColumnParams()
LOADED = DEFAULT.with_(F=0.5 * flutter_load(DEFAULT))


def assert_close(field, actual, expected, tol, case):
    """One assert helper for engine-vs-expected comparisons: names field, case, error."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    err = float(np.max(np.abs(actual - expected))) if actual.size else 0.0
    assert err <= tol, (f"{field} [{case}]: max |error| = {err:.3e} > tol {tol:.1e}; "
                        f"actual {actual.ravel()[:6]}, expected {expected.ravel()[:6]}")


# -- the build's settings, read back from PyBullet ------------------------------------
def test_build_read_back_from_pybullet():
    P = ColumnParams(m=1.3, L=0.7, k=80.0, g=9.81)
    dt = 2e-3
    with PyBulletColumnBuild(P, ColumnState(q=(0.2, -0.1)), dt) as b:
        cid, body = b.client, b.body
        eng = p.getPhysicsEngineParameters(physicsClientId=cid)
        assert eng["fixedTimeStep"] == dt
        assert eng["numSubSteps"] == 0, "sub-stepping would split/interpolate the step"
        assert eng["useRealTimeSimulation"] == 0
        assert (eng["gravityAccelerationX"], eng["gravityAccelerationY"],
                eng["gravityAccelerationZ"]) == (0.0, 0.0, -P.g)
        base = p.getDynamicsInfo(body, -1, physicsClientId=cid)
        assert base[0] == 0.0, "base mass 0 = fixed base at A"
        assert p.getNumJoints(body, physicsClientId=cid) == 2
        for j, mass in ((0, 2.0 * P.m), (1, P.m)):
            info = p.getDynamicsInfo(body, j, physicsClientId=cid)
            assert info[0] == mass, f"link {j} mass"
            # massless bars: zero inertia about the centre of mass (point mass)
            assert info[2] == (0.0, 0.0, 0.0), f"link {j} local inertia diagonal {info[2]}"
            # centre of mass a bar length up the link frame (at B, resp. C)
            assert info[3] == (0.0, 0.0, P.L), f"link {j} inertial frame position {info[3]}"
            joint = p.getJointInfo(body, j, physicsClientId=cid)
            assert joint[2] == p.JOINT_REVOLUTE
            assert joint[13] == (0.0, 1.0, 0.0), "axis normal to the x-z plane of motion"
            assert joint[6] == 0.0, f"joint {j} damping {joint[6]}"
            assert joint[7] == 0.0, f"joint {j} friction {joint[7]}"
            assert joint[8] > joint[9], f"joint {j} has limits [{joint[8]}, {joint[9]}]"
        # the joint at B sits at link 0's centre of mass (B): no offset
        assert p.getJointInfo(body, 1, physicsClientId=cid)[14] == (0.0, 0.0, 0.0)
        # no collision shapes at all: no contacts, no self-collision, no broad phase pairs
        for j in (-1, 0, 1):
            assert p.getCollisionShapeData(body, j, physicsClientId=cid) == ()
        p.stepSimulation(physicsClientId=cid)
        assert p.getContactPoints(physicsClientId=cid) == ()


# -- defaults off, by behaviour (each with a control that re-enables the default) -----
def _reenable(name):
    def motor(cid, body):  # PyBullet's default: a velocity motor holding zero velocity
        p.setJointMotorControlArray(body, [0, 1], p.VELOCITY_CONTROL,
                                    targetVelocities=[0, 0], forces=[10.0, 10.0],
                                    physicsClientId=cid)

    def damping(cid, body):  # btMultiBody's default linear/angular damping
        p.changeDynamics(body, -1, linearDamping=0.04, angularDamping=0.04,
                         physicsClientId=cid)

    def joint_damping(cid, body):
        for j in (0, 1):
            p.changeDynamics(body, j, jointDamping=0.1, physicsClientId=cid)

    def velocity_clamp(cid, body):  # btMultiBody's default m_maxCoordinateVelocity
        p.changeDynamics(body, -1, maxJointVelocity=100.0, physicsClientId=cid)

    return {"motor": motor, "damping": damping, "joint_damping": joint_damping,
            "velocity_clamp": velocity_clamp}[name]


def _free_spin(rate, steps, dt, control=None):
    """Rigid rotation of the column about A with no load at all (g = 0, no springs or tip
    force applied): an exact solution with constant rate, theta2 = 0."""
    P = ColumnParams(g=0.0)
    with PyBulletColumnBuild(P, ColumnState(q=(0.0, 0.0), qdot=(rate, rate)), dt) as b:
        if control is not None:
            _reenable(control)(b.client, b.body)
        for _ in range(steps):
            p.stepSimulation(physicsClientId=b.client)
        theta, theta_dot = b.joint_state()
        # read back: the torque the joint motors applied in the last step
        motor_torques = [s[3] for s in p.getJointStates(b.body, [0, 1],
                                                        physicsClientId=b.client)]
    return np.array(theta), np.array(theta_dot), motor_torques


SPIN_RATE = 150.0   # rad/s, above PyBullet's default joint-velocity clamp of 100 rad/s
SPIN_STEPS, SPIN_DT = 200, 1e-3


@pytest.mark.parametrize("control", [None, "motor", "damping", "joint_damping",
                                     "velocity_clamp"])
def test_no_motor_damping_or_velocity_clamp(control):
    theta, theta_dot, motor_torques = _free_spin(SPIN_RATE, SPIN_STEPS, SPIN_DT, control)
    if control in (None, "motor"):
        assert (motor_torques == [0.0, 0.0]) == (control is None), (
            f"{control}: joint motor torques read back {motor_torques}")
    # round-off only: the joint accelerations of a rigid free rotation are zero up to the
    # cancellation of centripetal terms, ~ eps * rate^2, i.e. a rate change ~ eps rate^2 h
    # per step, accumulated over the steps (factor 100 for the number of operations)
    tol = 100 * EPS * SPIN_RATE ** 2 * SPIN_DT * SPIN_STEPS
    change = float(np.max(np.abs(theta_dot - (SPIN_RATE, 0.0))))
    if control is None:
        assert change <= tol, f"free spin rate changed by {change:.3e} rad/s (> {tol:.1e})"
        # and the angle advanced as rate * time (semi-implicit Euler is exact here)
        assert_close("theta1", theta[0], SPIN_RATE * SPIN_STEPS * SPIN_DT,
                     1e3 * EPS * SPIN_RATE * SPIN_STEPS * SPIN_DT, "free spin")
    else:
        # the control proves the check above would see this default: it changes the
        # rate by far more than round-off (motor/clamp: tens of rad/s, damping: > 1 %)
        assert change > 1e6 * tol, f"{control}: re-enabled default not detected ({change:.3e})"


@pytest.mark.parametrize("enable_sleeping", [False, True])
def test_no_sleeping(enable_sleeping):
    """A slow rotation (joint-rate motion below Bullet's sleep threshold) for longer than
    its 2-s sleep timeout keeps turning; the control with sleeping enabled freezes."""
    rate, dt, steps = 1e-3, 1e-3, 3000
    P = ColumnParams(g=0.0)
    with PyBulletColumnBuild(P, ColumnState(q=(0.0, 0.0), qdot=(rate, rate)), dt) as b:
        if enable_sleeping:
            p.changeDynamics(b.body, -1, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING,
                             physicsClientId=b.client)
        for _ in range(steps):
            p.stepSimulation(physicsClientId=b.client)
        theta, _ = b.joint_state()
    expected = rate * steps * dt
    if enable_sleeping:
        assert theta[0] < 0.9 * expected, "control: sleeping enabled did not freeze the body"
    else:
        # round-off of the position update q += h v over the steps
        assert_close("theta1", theta[0], expected, 1e3 * EPS * expected, "slow spin")


def test_loads_last_one_step_only():
    """PyBullet clears joint torques and external forces after each step, so re-applying
    them every step (as the engine does) does not accumulate them."""
    P = ColumnParams(g=0.0)
    with PyBulletColumnBuild(P, ColumnState(q=(0.0, 0.0)), 1e-3) as b:
        p.setJointMotorControlArray(b.body, [0, 1], p.TORQUE_CONTROL, forces=[1.0, 0.5],
                                    physicsClientId=b.client)
        p.applyExternalForce(b.body, 1, (1.0, 0.0, 0.0), (0.0, 0.0, 2.0 * P.L),
                             p.WORLD_FRAME, physicsClientId=b.client)
        p.stepSimulation(physicsClientId=b.client)
        _, rate1 = b.joint_state()
        p.stepSimulation(physicsClientId=b.client)
        _, rate2 = b.joint_state()
    assert max(abs(r) for r in rate1) > 1e-4, "the loads did act in the first step"
    # no load in the second step: the rates are those of a free motion from a state only
    # 1e-3 s away from rest; its velocity-squared terms change them by ~ h rate^2 ~ 3e-10
    assert_close("joint rates after an unloaded step", rate2, rate1, 1e-9, "second step")


# -- joint <-> absolute angles, hand-checked ------------------------------------------
S3 = math.sqrt(3.0)
# (q1, q2, B/L, C/L) with B, C worked out by hand from B = L(sin q1, cos q1),
# C = B + L(sin q2, cos q2) (paper plane, y up)
HAND_CASES = [
    ((0.0, 0.0), (0.0, 1.0), (0.0, 2.0)),
    ((math.pi / 2, math.pi / 2), (1.0, 0.0), (2.0, 0.0)),
    ((math.pi / 6, -math.pi / 3), (0.5, S3 / 2), (0.5 - S3 / 2, S3 / 2 + 0.5)),
    ((-math.pi / 4, math.pi / 4), (-1 / math.sqrt(2), 1 / math.sqrt(2)), (0.0, math.sqrt(2))),
    ((math.pi / 3, math.pi), (S3 / 2, 0.5), (S3 / 2, -0.5)),
]


@pytest.mark.parametrize("q, B_hand, C_hand", HAND_CASES)
def test_link_positions_match_node_positions(q, B_hand, C_hand):
    P = ColumnParams(L=1.7)
    qdot = (0.7, -1.3)
    state = ColumnState(q=q, qdot=qdot)
    theta, theta_dot = absolute_to_joint(q, qdot)
    assert theta == (q[0], q[1] - q[0]) and theta_dot == (qdot[0], qdot[1] - qdot[0])
    with PyBulletColumnBuild(P, state, 1e-3) as b:
        th, thd = b.joint_state()
        B, C = b.node_positions()
        ls = p.getLinkStates(b.body, [0, 1], computeLinkVelocity=1,
                             computeForwardKinematics=1, physicsClientId=b.client)
        vB, vC = (np.array([s[6][0], s[6][2]]) for s in ls)
        assert all(abs(s[6][1]) == 0.0 for s in ls), "motion leaves the x-z plane"
    case = f"q = {q}"
    # round-off of sin/cos and of the forward kinematics, ~ eps * L per bar
    tol = 10 * EPS * 2 * P.L
    assert_close("joint angles", th, theta, 10 * EPS, case)
    assert_close("absolute angles", joint_to_absolute(th, thd)[0], q, 10 * EPS, case)
    assert_close("absolute rates", joint_to_absolute(th, thd)[1], qdot, 10 * EPS, case)
    assert_close("B vs hand", B, P.L * np.array(B_hand), tol, case)
    assert_close("C vs hand", C, P.L * np.array(C_hand), tol, case)
    _, B_ref, C_ref = node_positions(q[0], q[1], P.L)
    assert_close("B vs node_positions", B, B_ref, tol, case)
    assert_close("C vs node_positions", C, C_ref, tol, case)
    vB_ref, vC_ref = node_velocities(*q, *qdot, P.L)
    # velocities: the same round-off times the rates (|qdot| <= 1.3 rad/s), factor 10
    assert_close("velocity of B", vB, vB_ref, tol * 10, case)
    assert_close("velocity of C", vC, vC_ref, tol * 10, case)


def test_plane_world_mapping():
    assert plane_to_world((2.0, 3.0)) == [2.0, 0.0, 3.0]
    np.testing.assert_array_equal(pbc.world_to_plane((2.0, 0.0, 3.0)), [2.0, 3.0])


# -- one step = semi-implicit Euler of the exact equations of motion -------------------
def _step_identity_errors(traj, accel):
    """Largest deviations of the trajectory from v_{n+1} = v_n + h a(q_n, v_n) and
    q_{n+1} = q_n + h v_{n+1}, and the round-off tolerances of the two checks."""
    y, h = traj.y, np.diff(traj.t)[:, None]
    a_engine = (y[1:, 2:] - y[:-1, 2:]) / h
    v_engine = (y[1:, :2] - y[:-1, :2]) / h
    a_ref = accel(y[:-1])
    err_a = float(np.max(np.abs(a_engine - a_ref)))
    err_v = float(np.max(np.abs(v_engine - y[1:, 2:])))
    # round-off: a difference of two doubles divided by h (eps |v| / h, eps |q| / h) plus
    # the round-off of the engine's articulated-body solve (eps |a|), with a factor 100
    # for the number of operations
    h_min = float(h.min())
    tol_a = 100 * EPS * (np.max(np.abs(y[:, 2:])) / h_min + np.max(np.abs(a_ref)))
    tol_v = 100 * EPS * (np.max(np.abs(y[:, :2])) / h_min + np.max(np.abs(y[:, 2:])))
    return err_a, tol_a, err_v, tol_v


def _exact_accel(params):
    model = get_model("exact")(params)
    return lambda y: model.rhs(0.0, y.T).T[:, 2:]


STEP_STATE = ColumnState(q=(0.1, -0.2), qdot=(0.5, -1.0))


def test_every_step_is_semi_implicit_euler_of_exact_eom():
    """Springs, masses, gravity and the follower force, applied each step from the current
    pose, make Bullet's step exactly v += h a_exact(q, v); q += h v_new -- so the engine's
    error is the integrator's alone and ``order = 1`` is that of semi-implicit Euler."""
    traj = PyBulletColumn().simulate(LOADED, STEP_STATE, RunSettings(t_end=1.0, dt=1e-3))
    assert traj.ok, traj.message
    err_a, tol_a, err_v, tol_v = _step_identity_errors(traj, _exact_accel(LOADED))
    assert err_a <= tol_a, f"velocity update vs h a_exact: {err_a:.3e} > {tol_a:.1e}"
    assert err_v <= tol_v, f"position update vs h v_new: {err_v:.3e} > {tol_v:.1e}"


def test_step_identity_detects_a_stale_lever_arm(monkeypatch):
    """Control for the check above: the known applyExternalForce pitfall (WORLD_FRAME lever
    arm taken from a link transform cached at the start of the previous step, i.e. no
    forward-kinematics refresh before the force call) breaks the identity by far more
    than round-off."""
    def stale_tip_load(self):
        th, _ = self.joint_state()
        q, _ = joint_to_absolute(th, (0.0, 0.0))
        _, _, C = node_positions(q[0], q[1], self.params.L)
        return (plane_to_world(C),
                plane_to_world(self.params.F * follower_direction(q[1])))

    monkeypatch.setattr(PyBulletColumnBuild, "tip_load", stale_tip_load)
    traj = PyBulletColumn().simulate(LOADED, STEP_STATE, RunSettings(t_end=0.2, dt=1e-3))
    err_a, tol_a, _, _ = _step_identity_errors(traj, _exact_accel(LOADED))
    assert err_a > 1e3 * tol_a, f"stale lever arm not detected: {err_a:.3e} vs tol {tol_a:.1e}"


def test_dead_load_is_fixed_in_the_world_frame():
    """tip_load='dead': the same step identity with the generalized force of a constant
    world force F (-sin q2(0), -cos q2(0)) at C, Q_i = f . dC/dq_i."""
    P = LOADED
    traj = PyBulletColumn(tip_load="dead").simulate(P, STEP_STATE,
                                                    RunSettings(t_end=0.3, dt=1e-3))
    assert traj.ok, traj.message
    f = P.F * follower_direction(STEP_STATE.q[1])
    unloaded = get_model("exact")(P.with_(F=0.0))

    def accel(y):
        q1, q2 = y[:, 0], y[:, 1]
        Q1 = P.L * (f[0] * np.cos(q1) - f[1] * np.sin(q1))
        Q2 = P.L * (f[0] * np.cos(q2) - f[1] * np.sin(q2))
        c = np.cos(q1 - q2)
        mL2 = P.m * P.L ** 2
        # inverse of M / (m L^2) = [[3, c], [c, 1]] (exact form of Eq. 32)
        da1 = (Q1 - c * Q2) / (3.0 - c * c) / mL2
        da2 = (3.0 * Q2 - c * Q1) / (3.0 - c * c) / mL2
        return unloaded.rhs(0.0, y.T).T[:, 2:] + np.column_stack([da1, da2])

    err_a, tol_a, _, _ = _step_identity_errors(traj, accel)
    assert err_a <= tol_a, f"dead load: velocity update {err_a:.3e} > {tol_a:.1e}"


def test_partial_last_step_lands_on_t_end():
    settings = RunSettings(t_end=0.0105, dt=1e-3)
    traj = PyBulletColumn().simulate(LOADED, STEP_STATE, settings)
    assert traj.ok
    np.testing.assert_array_equal(traj.t, settings.output_grid())
    err_a, tol_a, err_v, tol_v = _step_identity_errors(traj, _exact_accel(LOADED))
    assert err_a <= tol_a and err_v <= tol_v, (err_a, tol_a, err_v, tol_v)


# -- settings, divergence, failure ----------------------------------------------------
@pytest.mark.parametrize("field, kwargs", [
    ("dt", dict(settings=RunSettings(t_end=1.0, dt=0.06))),      # > 0.5 sqrt(m L^2/k) = 0.05 s
    ("settings", dict(settings={"t_end": 1.0, "dt": 1e-3})),
    ("params", dict(params={"m": 1.0})),
    ("state0", dict(state0=(0.1, 0.1))),
])
def test_bad_input_raises_parameter_error(field, kwargs, monkeypatch):
    connects = []
    monkeypatch.setattr(pbc.p, "connect", lambda *a, **k: connects.append(1) or -1)
    args = dict(params=DEFAULT, state0=ColumnState(q=(0.1, 0.1)),
                settings=RunSettings(t_end=1.0, dt=1e-3))
    args.update(kwargs)
    with pytest.raises(ParameterError) as exc:
        PyBulletColumn().simulate(**args)
    assert exc.value.field == field
    assert not connects, "PyBullet was started before the input was checked"


def test_bad_tip_load_and_default_dt():
    with pytest.raises(ParameterError) as exc:
        PyBulletColumn(tip_load="sideways")
    assert exc.value.field == "tip_load"
    assert get_engine("pybullet") is PyBulletColumn
    engine = PyBulletColumn()
    assert engine.resolve(RunSettings(t_end=1.0)).dt == PyBulletColumn.default_dt
    assert engine.resolve(RunSettings(t_end=1e-5)).dt == 1e-5


def test_flutter_run_stops_as_diverged():
    P = DEFAULT.with_(F=1.3 * flutter_load(DEFAULT))
    settings = RunSettings(t_end=20.0, dt=1e-3, max_angle=1.0)
    traj = PyBulletColumn().simulate(P, ColumnState(q=(0.1, 0.1)), settings)
    assert traj.status == "diverged", traj.status
    assert traj.t_fail is not None and traj.t_fail < settings.t_end
    assert np.all(np.abs(traj.q) <= settings.max_angle)
    # the failing step is the one after the last kept sample; times are k dt: round-off only
    assert np.isclose(traj.t_fail, traj.t[-1] + settings.dt, rtol=0, atol=1e-12)
    assert "bound" in traj.message


def test_pybullet_error_is_failed_and_client_disconnected(monkeypatch):
    clients = []
    real_connect, real_step = p.connect, p.stepSimulation
    calls = {"n": 0}

    def connect(*a, **k):
        cid = real_connect(*a, **k)
        clients.append(cid)
        return cid

    def step(*a, **k):
        calls["n"] += 1
        if calls["n"] > 10:
            raise p.error("injected failure")
        return real_step(*a, **k)

    monkeypatch.setattr(pbc.p, "connect", connect)
    monkeypatch.setattr(pbc.p, "stepSimulation", step)
    traj = PyBulletColumn().simulate(DEFAULT, ColumnState(q=(0.1, 0.1)),
                                     RunSettings(t_end=1.0, dt=1e-3))
    assert traj.status == "failed" and "injected failure" in traj.message
    assert len(traj.t) == 11 and traj.t_fail == traj.t[-1]
    assert len(clients) == 1
    assert not p.getConnectionInfo(clients[0])["isConnected"], "client left connected"
    # and a normal run disconnects as well
    clients.clear()
    monkeypatch.setattr(pbc.p, "stepSimulation", real_step)
    assert PyBulletColumn().simulate(DEFAULT, ColumnState(q=(0.1, 0.1)),
                                     RunSettings(t_end=0.01, dt=1e-3)).ok
    assert len(clients) == 1 and not p.getConnectionInfo(clients[0])["isConnected"]


# -- convergence study (the module docstring's table) ----------------------------------
@pytest.mark.slow
def test_convergence_study_order_and_default_dt_error():
    rows, order = pbc.convergence_study()
    assert all(r["status"] == "ok" for r in rows)
    # band: the coarse end of the ladder is still pre-asymptotic (local orders 1.2 -> 1.0)
    assert abs(order - PyBulletColumn.order) <= 0.15, f"fitted order {order:.3f}"
    finest = rows[-1]
    assert finest["dt"] == PyBulletColumn.default_dt
    # the project's accuracy floor for this engine: 2e-4 rad at dt = 1e-4 s over 10 s
    assert finest["error"] <= 2e-4, f"error at default dt {finest['error']:.3e} rad"
