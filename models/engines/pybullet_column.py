"""PyBullet build of the column: a reduced-coordinate (Featherstone) multibody.

Build (PyBullet DIRECT mode, ``useMaximalCoordinates=False``, one physics client per run)
-----------------------------------------------------------------------------------------
* The paper's plane (x right, y up) is PyBullet's x-z plane (x right, z up); gravity is
  ``setGravity(0, 0, -g)``. Converted only at this adapter boundary:
  paper (x, y) <-> PyBullet (x, 0, z) (``plane_to_world`` / ``world_to_plane``).
* Fixed base (base mass 0) at A; link 0 (bar AB) hinged to the base at A, link 1 (bar BC)
  hinged to link 0 at B, both by revolute joints about PyBullet's +y axis (normal to the
  plane of motion). Rotation by theta about +y takes z-up to (sin theta, 0, cos theta), so a
  positive joint angle tilts the bar towards +x, like the paper's q.
* Centres of mass at B (link 0, mass 2m) and at C (link 1, mass m); the bars are massless:
  no collision or visual shape, so PyBullet computes a ZERO local inertia diagonal (read
  back in the tests) -- the links are exact point masses, nothing added. The mass m at A
  sits on the fixed base and never moves, so it is left out.
* Joint angles: theta1 = q1 (AB from the vertical), theta2 = q2 - q1 (BC relative to AB), so
  q1 = theta1, q2 = theta1 + theta2 (``joint_to_absolute``), and the same for the rates.
* Springs: joint torques from the current joint angles each step, tau_A = -k theta1,
  tau_B = -k theta2 (TORQUE_CONTROL; PyBullet clears joint torques after every step).
* Tip load: ``applyExternalForce`` on link 1 at C in WORLD_FRAME, force F along C->B taken
  from the links' CURRENT pose (``getLinkStates(computeForwardKinematics=1)``) before every
  step. Pitfall (PhysicsServerCommandProcessor::processApplyExternalForceCommand): for a
  multibody link in WORLD_FRAME the server uses ``pos - link.m_cachedWorldTransform.origin``
  as the lever arm, and that cache is only refreshed by forward kinematics -- after
  ``stepSimulation`` it still holds the pose at the START of the last step, which would add
  a spurious O(dt) torque F x (C_now - C_prev) that still converges at order 1 and so hides
  in a ladder. Asking for the pose with ``computeForwardKinematics=1`` refreshes the cache,
  and the force is then applied exactly at the centre of mass C. (LINK_FRAME would rotate
  the force by the same stale basis.) ``tip_load="dead"``: fixed world direction C->B of
  the INITIAL configuration, applied at the current C.

PyBullet defaults that are not part of this physics, switched off (each proved off, by
read-back and by behaviour, in ``tests/test_engine_pybullet.py``)
------------------------------------------------------------------------------------------
* default joint velocity motors (they hold the joint at zero velocity): VELOCITY_CONTROL
  with force 0 -- this also removes PyBullet's joint friction, which is that motor;
* linear and angular damping of the multibody (default 0.04 each): 0;
* joint damping: 0 unless the column has dampers (read back by ``getJointInfo``). With
  c1, c2 > 0 it is PyBullet's own ``jointDamping`` = (c1, c2) of the two joints:
  Bullet subtracts c theta' from the joint torque with the rate at the start of the step
  (explicit, linear in the JOINT rate, theta2' = q2' - q1' at B): checked in the tests to be
  the torque -c theta' applied through TORQUE_CONTROL to the last digit, and linear in c and
  in theta' -- the Rayleigh D = c1/2 q1'^2 + c2/2 (q2' - q1')^2 of the models;
* the joint-velocity clamp ``btMultiBody::m_maxCoordinateVelocity`` (default 100 rad/s):
  ``MAX_JOINT_VELOCITY``; ``getJointInfo``'s maxVelocity field does not report it, hence
  a behavioural test;
* sleeping (freezes a body whose motion stays below a threshold for 2 s): disabled;
* sub-stepping: ``numSubSteps = 0``, so each ``stepSimulation`` is one step of exactly
  ``fixedTimeStep = dt`` (no interpolation of a fixed internal step); no real-time stepping;
* contacts and self-collision: there are no collision shapes at all, so there are no
  contact points, no broad-phase pairs (``deterministicOverlappingPairs`` moot) and no
  contact ERP / split impulse; joints carry no limits (lower > upper), so in reduced
  coordinates no constraint row exists for the solver's ERP/CFM to act on (the contact
  defaults still reported by ``getDynamicsInfo``, e.g. lateral friction 0.5, act on nothing).
The gyroscopic term stays on: it is physics (and zero here, the inertias being zero).

Time stepping: Bullet's multibody step is semi-implicit (symplectic) Euler,
v_{n+1} = v_n + h a(q_n, v_n), q_{n+1} = q_n + h v_{n+1}, first order, so ``order = 1``.
The test suite checks that identity step by step against the exact equations of motion.

Convergence study (``crossval ladder pybullet``; default column, F = 0.5 x
flutter load = 99.70 N, g = 9.81, q0 = (0.1, 0.1) rad, 10 s, error = max over the dt grid
and both angles of |q - q_exact|, ``exact`` by DOP853 at rtol 1e-13; the errors are
reproducible to all digits shown, the wall times are from a 2-core machine shared with
other jobs and varied by up to 2x between runs -- about 9-17 us per step):

    dt (s)     max |q - q_exact| (rad)   local order   wall / simulated s (s)
    4e-3       2.779e-03                  -             0.005
    2e-3       1.207e-03                  1.20          0.007
    1e-3       5.580e-04                  1.11          0.011
    5e-4       2.676e-04                  1.06          0.026
    2.5e-4     1.309e-04                  1.03          0.043
    1e-4       5.169e-05                  1.01          0.092
    fitted order (least squares over the ladder): 1.08

The error is the integrator's alone: the engine's velocity update equals h times the exact
acceleration to ~1e-13 relative at every step (tests). With the stale lever arm of the
pitfall above (force applied at the right point without refreshing the cache) the error at
dt = 1e-3 s would be 2.4e-2 rad instead of 5.6e-4 rad, still converging at order ~1.1.

``default_dt = 1e-4`` s: the project's accuracy floor for this engine is 2e-4 rad at
1e-4 s over 10 s; at 1e-4 s it reaches 5.2e-5 rad (0.05 % of the 0.1 rad amplitude, four
times inside the floor) for about 0.1-0.17 s of wall time per simulated second. The next
coarser step (2e-4 s, ~1.0e-4 rad) would halve the cost but leave only a factor 2 to the
floor.
"""

from __future__ import annotations

import math
from itertools import accumulate

import numpy as np

from models.column import ColumnParams, ColumnState, ParameterError
from models.engines.base import Engine, Floor
from models.settings import RunSettings
from models.trajectory import FixedStepRecorder, Trajectory


def _import_pybullet_quietly():
    """Import pybullet with file descriptor 2 sent to /dev/null: its C module prints a
    "pybullet build time: ..." banner to stderr on import, which would be a second line
    beside the CLI's one-line error messages. Python-level errors still raise normally."""
    import importlib
    import os
    import sys
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    try:
        sys.stderr.flush()
        saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    except (OSError, ValueError, AttributeError):  # no usable fd 2: import plainly
        return importlib.import_module("pybullet")
    try:
        os.dup2(devnull, 2)
        return importlib.import_module("pybullet")
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


p = _import_pybullet_quietly()

#: PyBullet link indices of bar AB (centre of mass at B) and bar BC (centre of mass at C)
LINK_AB, LINK_BC = 0, 1
JOINTS = (LINK_AB, LINK_BC)
#: revolute axis, normal to PyBullet's x-z plane of motion
JOINT_AXIS = (0.0, 1.0, 0.0)
#: joint-velocity clamp written into PyBullet (its default is 100 rad/s); far above any
#: rate of the column before |q| reaches max_angle
MAX_JOINT_VELOCITY = 1.0e12
#: largest accepted step as a fraction of the time scale sqrt(m L^2/k). The highest linear
#: frequency of the column (F = 0, g = 0) is omega_max = 1.830 / time_scale, and
#: semi-implicit Euler is unstable for omega dt > 2, i.e. dt > 1.093 time_scale; half the
#: time scale keeps every accepted step inside that limit with a margin of 2.
MAX_DT_OVER_TIME_SCALE = 0.5


# -- adapter boundary: paper plane <-> PyBullet world, joint <-> absolute angles -------
def plane_to_world(v) -> list[float]:
    """Paper-plane 2-vector (x right, y up) -> PyBullet world 3-vector (x, 0, z up)."""
    return [float(v[0]), 0.0, float(v[1])]


def world_to_plane(v) -> np.ndarray:
    """PyBullet world 3-vector (x, y, z up) -> paper-plane 2-vector (x, y up)."""
    return np.array([v[0], v[2]], dtype=float)


def joint_to_absolute(theta, theta_dot):
    """PyBullet joint angles/rates -> the paper's absolute ones: q1 = th1, q2 = th1 + th2
    (a chain: the cumulative sums)."""
    if len(theta) != 2:
        return tuple(np.cumsum(theta)), tuple(np.cumsum(theta_dot))
    q = (theta[0], theta[0] + theta[1])
    qdot = (theta_dot[0], theta_dot[0] + theta_dot[1])
    return q, qdot


def absolute_to_joint(q, qdot):
    """Inverse of ``joint_to_absolute``: th1 = q1, th2 = q2 - q1 (the relative angle at B;
    a chain: the differences q_i - q_{i-1})."""
    if len(q) != 2:
        return tuple(np.diff(q, prepend=0.0)), tuple(np.diff(qdot, prepend=0.0))
    return (q[0], q[1] - q[0]), (qdot[0], qdot[1] - qdot[0])


def check_inputs(params, state0, settings=None) -> None:
    """Raise ParameterError naming the field before PyBullet is started."""
    if not isinstance(params, ColumnParams):
        raise ParameterError("params", params, "must be a ColumnParams")
    if not isinstance(state0, ColumnState):
        raise ParameterError("state0", state0, "must be a ColumnState")
    if settings is None:
        return
    if not isinstance(settings, RunSettings):
        raise ParameterError("settings", settings, "must be a RunSettings")
    if settings.dt is None:
        raise ParameterError("dt", None, "must be set: PyBullet steps with a fixed dt "
                             "(PyBulletColumn.resolve fills in default_dt)")
    dt_max = MAX_DT_OVER_TIME_SCALE * params.time_scale
    if settings.dt > dt_max:
        raise ParameterError("dt", settings.dt,
                             f"must be > 0 and <= {MAX_DT_OVER_TIME_SCALE:g} sqrt(m L^2/k) = "
                             f"{dt_max:g} s (semi-implicit Euler is unstable beyond "
                             f"~1.09 sqrt(m L^2/k))")


class PyBulletColumnBuild:
    """The column as a PyBullet multibody in its own DIRECT client, set to ``state``.

    Use as a context manager (or call ``close``): the client is always disconnected.
    """

    def __init__(self, params: ColumnParams, state: ColumnState, dt: float,
                 tip_load: str = "follower"):
        self.params = params
        self.tip_load_kind = tip_load
        n = params.N
        #: PyBullet link = joint indices of the chain (JOINTS for the two-bar column) and the
        #: last two links, whose centres of mass are B and C (the follower's direction)
        self.joints = JOINTS if n == 2 else tuple(range(n))
        self.link_B, self.link_C = (LINK_AB, LINK_BC) if n == 2 else (n - 2, n - 1)
        self.client = p.connect(p.DIRECT)
        if self.client < 0:
            raise p.error("pybullet.connect(DIRECT) failed")
        try:
            self.body = self._build(dt)
            self.set_state(state)
            # dead load: C->B of the initial configuration, fixed in the world frame
            self.dead_direction = self._current_c_to_b()
        except BaseException:
            self.close()
            raise

    # -- construction --------------------------------------------------------------
    def _build(self, dt: float) -> int:
        cid, P = self.client, self.params
        p.setPhysicsEngineParameter(fixedTimeStep=dt, numSubSteps=0, physicsClientId=cid)
        p.setRealTimeSimulation(0, physicsClientId=cid)
        p.setGravity(0.0, 0.0, -P.g, physicsClientId=cid)
        # link frames at the joints (A, then B); linkPositions are relative to the parent
        # link frame, inertial frames (centres of mass) a bar length L up each link frame
        n = P.N   # a chain of N links: the same link repeated, 2m inside, m at the tip
        body = p.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=-1,
            basePosition=[0.0, 0.0, 0.0], baseOrientation=[0.0, 0.0, 0.0, 1.0],
            linkMasses=[P.mu * P.m] * (n - 1) + [P.m],   # mu m at B (2m), m at C
            linkCollisionShapeIndices=[-1] * n, linkVisualShapeIndices=[-1] * n,
            linkPositions=[[0.0, 0.0, 0.0]] + [[0.0, 0.0, P.L]] * (n - 1),
            linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * n,
            linkInertialFramePositions=[[0.0, 0.0, P.L]] * n,
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * n,
            linkParentIndices=list(range(n)),  # 0 = the base, i = link i - 1
            linkJointTypes=[p.JOINT_REVOLUTE] * n,
            linkJointAxis=[list(JOINT_AXIS)] * n,
            useMaximalCoordinates=False,
            physicsClientId=cid)
        if body < 0:
            raise p.error("pybullet.createMultiBody failed")
        # body-wide settings (linkIndex -1): damping, velocity clamp, sleeping
        p.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0,
                         maxJointVelocity=MAX_JOINT_VELOCITY,
                         activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING,
                         physicsClientId=cid)
        if P.J > 0.0:   # the tip body's rotary inertia J about the hinge axis y (at C)
            p.changeDynamics(body, self.link_C, localInertiaDiagonal=[0.5 * P.J, P.J, 0.5 * P.J],
                             physicsClientId=cid)
        dampers = (P.c1,) + (P.c2,) * (n - 1)
        for j, c in zip(self.joints, dampers):   # joint dampers (0 unless the column has them)
            p.changeDynamics(body, j, jointDamping=c, physicsClientId=cid)
        p.setJointMotorControlArray(body, list(self.joints), p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * n, forces=[0.0] * n,
                                    physicsClientId=cid)
        return body

    def close(self) -> None:
        if getattr(self, "client", -1) >= 0:
            try:
                p.disconnect(physicsClientId=self.client)
            except p.error:
                pass
            self.client = -1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- state ---------------------------------------------------------------------
    def set_state(self, state: ColumnState) -> None:
        theta, theta_dot = absolute_to_joint(state.q, state.qdot)
        for j in self.joints:
            p.resetJointState(self.body, j, theta[j], theta_dot[j], physicsClientId=self.client)

    def joint_state(self):
        """(theta, theta_dot) of the joints as PyBullet reports them."""
        js = p.getJointStates(self.body, list(self.joints), physicsClientId=self.client)
        if len(js) == 2:
            return (js[0][0], js[1][0]), (js[0][1], js[1][1])
        return tuple(s[0] for s in js), tuple(s[1] for s in js)

    def absolute_state(self) -> tuple[float, float, float, float]:
        """[q1, q2, q1dot, q2dot] in the paper's absolute angles."""
        q, qdot = joint_to_absolute(*self.joint_state())
        return q + qdot

    def _link_com_positions(self):
        """World positions of the links' centres of mass, B and C (3-tuples), from the
        engine's forward kinematics -- which also refreshes its cached link transforms."""
        ls = p.getLinkStates(self.body, [self.link_B, self.link_C], computeForwardKinematics=1,
                             physicsClientId=self.client)
        return ls[0][0], ls[1][0]

    def link_world_positions(self):
        """B and C as world 3-vectors (arrays)."""
        B, C = self._link_com_positions()
        return np.array(B), np.array(C)

    def node_positions(self):
        """B and C as paper-plane 2-vectors."""
        B, C = self._link_com_positions()
        return world_to_plane(B), world_to_plane(C)

    def _current_c_to_b(self) -> tuple[float, float, float]:
        B, C = self._link_com_positions()
        d = (B[0] - C[0], B[1] - C[1], B[2] - C[2])
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        return (d[0] / n, d[1] / n, d[2] / n)

    # -- loads -----------------------------------------------------------------------
    def tip_load(self):
        """(C, force) as world 3-tuples, from the links' current pose: the follower force
        F along C->B (Eq. 28), or the dead load F along the initial C->B. Plain floats (no
        numpy) because this runs every step."""
        B, C = self._link_com_positions()
        if self.tip_load_kind == "dead":
            d = self.dead_direction
        else:
            d = (B[0] - C[0], B[1] - C[1], B[2] - C[2])
            n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            d = (d[0] / n, d[1] / n, d[2] / n)
        F = self.params.F
        return C, (F * d[0], F * d[1], F * d[2])

    def spring_torques(self, theta) -> list[float]:
        """tau_A = -k theta1 (spring to ground), tau_B = -k theta2 = -k (q2 - q1) (Eq. 10);
        every joint of a chain likewise on its relative angle."""
        stiff = self.spring_stiffnesses(len(theta))
        return [-kj * th for kj, th in zip(stiff, theta)]

    def spring_stiffnesses(self, n: int = 2) -> tuple[float, ...]:
        """The joints' spring stiffnesses (N m/rad): k at A, kappa k at every other joint."""
        k = self.params.k
        return (k,) + (self.params.kappa * k,) * (n - 1)

    def apply_loads(self, theta) -> None:
        """Spring torques and tip load for the next step (PyBullet clears both after it)."""
        cid = self.client
        p.setJointMotorControlArray(self.body, list(self.joints), p.TORQUE_CONTROL,
                                    forces=self.spring_torques(theta), physicsClientId=cid)
        C, force = self.tip_load()
        p.applyExternalForce(self.body, self.link_C, force, C, p.WORLD_FRAME, physicsClientId=cid)

    def step(self, h: float, current_h: float | None = None) -> None:
        if current_h is not None and h != current_h:
            p.setPhysicsEngineParameter(fixedTimeStep=h, physicsClientId=self.client)
        p.stepSimulation(physicsClientId=self.client)

    def local_loop(self, steps, dt: float):
        """(read, advance) of the record loop: ``joint_state``, ``apply_loads`` and ``step``
        with their PyBullet calls written out on local names (the Python around those calls
        was a third of a step's time), the two-bar column's angles unrolled. The same calls
        with the same arguments in the same order, and the absolute angles summed in the
        same order as ``np.cumsum``, so the same trajectory to the last bit
        (tests/test_engine_identity.py, against ``stepping="methods"``). ``steps[i]``: the
        step from grid time i to i + 1 (s); ``dt`` the step the build was made with."""
        cid, body, joints = self.client, self.body, list(self.joints)
        get_joints, set_torques = p.getJointStates, p.setJointMotorControlArray
        push, step, TORQUE, WORLD = p.applyExternalForce, p.stepSimulation, p.TORQUE_CONTROL, p.WORLD_FRAME
        stiff = self.spring_stiffnesses(len(joints))
        tip_load, link_C = self.tip_load, self.link_C
        theta = [0.0] * len(joints)

        if len(joints) == 2:
            k_A, k_B = stiff

            def read():
                (t1, w1, *_), (t2, w2, *_) = get_joints(body, joints, physicsClientId=cid)
                theta[0], theta[1] = t1, t2
                return (t1, t1 + t2, w1, w1 + w2)

            def torques():
                return [-k_A * theta[0], -k_B * theta[1]]
        else:
            def read():
                js = get_joints(body, joints, physicsClientId=cid)
                theta[:] = [s[0] for s in js]
                return tuple(accumulate(theta)) + tuple(accumulate(s[1] for s in js))

            def torques():
                return [-kj * th for kj, th in zip(stiff, theta)]

        def advance(i):
            set_torques(body, joints, TORQUE, forces=torques(), physicsClientId=cid)
            C, force = tip_load()
            push(body, link_C, force, C, WORLD, physicsClientId=cid)
            h = steps[i]
            if h != (steps[i - 1] if i else dt):
                p.setPhysicsEngineParameter(fixedTimeStep=h, physicsClientId=cid)
            step(physicsClientId=cid)

        return read, advance


class PyBulletColumn(Engine):
    """The column as a PyBullet reduced-coordinate multibody (see the module docstring)."""

    name = "pybullet"
    description = ("PyBullet Featherstone multibody: two revolute links with point masses "
                   "2m at B and m at C, spring joint torques, follower force at C")
    label = "PyBullet"
    style = dict(color="#2ca02c", ls=(0, (8, 2, 2, 2)), marker=">", lw=1.5)
    distribution = "pybullet"
    step_kind = "fixed"
    order = 1  # semi-implicit Euler
    default_dt = 1.0e-4
    floor = Floor("dt", 1e-4, 2e-4,
                  "semi-implicit Euler, order 1: measured 5.2e-5 rad at dt = 1e-4 s (table "
                  "above); the accuracy floor 2e-4 rad leaves a factor 4")
    ladder = (4e-4, 2e-4, 1e-4)
    study_ladder = (2e-3, 1e-3, 5e-4, 2.5e-4, 1e-4)
    #: chains of up to this many links (one revolute link per bar)
    max_links = 256

    def simulate(self, params: ColumnParams, state0: ColumnState,
                 settings: RunSettings, *, stepping: str = "local") -> Trajectory:
        """``stepping``: "local" (the per-step calls on local names,
        ``PyBulletColumnBuild.local_loop``) or
        "methods" (``joint_state``, ``apply_loads``, ``step`` called each step: the
        reference the local loop is tested against, bit for bit)."""
        if stepping not in ("local", "methods"):
            raise ParameterError("stepping", stepping, "must be 'local' or 'methods'")
        check_inputs(params, state0)
        if not isinstance(settings, RunSettings):
            raise ParameterError("settings", settings, "must be a RunSettings")
        settings = self.resolve(settings)
        check_inputs(params, state0, settings)
        grid = settings.output_grid()
        info = {"engine": self.name, "order": self.order, "tip_load": self.tip_load,
                "integrator": "semi-implicit Euler (Bullet btMultiBody)", **settings.as_dict()}
        n = len(grid)
        n_links = params.N
        rec = FixedStepRecorder(self.name, grid, n_links, settings)
        build = None
        try:
            build = PyBulletColumnBuild(params, state0, settings.dt, self.tip_load)
            # steps of exactly dt on the grid 0, dt, 2 dt, ...; only a last partial step to
            # t_end (when t_end is not a multiple of dt) is shorter
            steps = [settings.dt] * (n - 1)
            if n >= 2 and grid[-1] - grid[-2] < settings.dt * (1 - 1e-9):
                steps[-1] = float(grid[-1] - grid[-2])
            if stepping == "local":
                read, advance = build.local_loop(steps, settings.dt)
            else:
                joints = {}

                def read():
                    theta, theta_dot = joints["now"] = build.joint_state()
                    if n_links == 2:
                        return (theta[0], theta[0] + theta[1], theta_dot[0],
                                theta_dot[0] + theta_dot[1])
                    return tuple(np.cumsum(theta)) + tuple(np.cumsum(theta_dot))

                def advance(i):
                    build.apply_loads(joints["now"][0])
                    build.step(steps[i], steps[i - 1] if i else settings.dt)

            rec.run(read, advance)
        except p.error as exc:
            rec.failed("PyBullet", exc)
        finally:
            if build is not None:
                build.close()
        return rec.trajectory(info)

    def tip_force(self, params: ColumnParams, state: ColumnState):
        """(C, force) in the paper's plane, exactly as ``apply_loads`` hands them to
        ``applyExternalForce`` in configuration ``state`` (converted from the world frame)."""
        check_inputs(params, state)
        dt = MAX_DT_OVER_TIME_SCALE * params.time_scale  # unused: nothing is stepped
        with PyBulletColumnBuild(params, state, dt, self.tip_load) as build:
            C, force = build.tip_load()
        return world_to_plane(C), world_to_plane(force)


# -- convergence study (numbers of the module docstring) ------------------------------
STUDY_DTS = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1e-4)


def convergence_study(dts=STUDY_DTS, *, t_end: float = 10.0, q0=(0.1, 0.1),
                      load_fraction: float = 0.5, params: ColumnParams | None = None,
                      reference_rtol: float = 1e-13):
    """Error of the PyBullet run against ``exact`` for each dt.

    Returns (rows, fitted_order); row = dict(dt, error (max |q - q_exact| over the grid and
    both angles, rad), wall_per_s (wall time per simulated second, s), status).
    """
    from reference.integrate import simulate_model
    from reference.stability import flutter_load

    base = params if params is not None else ColumnParams()
    P = base.with_(F=load_fraction * flutter_load(base))
    state0 = ColumnState(q=tuple(q0))
    engine = PyBulletColumn()
    rows = []
    for dt in dts:
        settings = RunSettings(t_end=t_end, dt=dt)
        ref = simulate_model("exact", P, state0, RunSettings(t_end=t_end, dt=dt,
                                                             rtol=reference_rtol))
        run = engine.simulate(P, state0, settings)
        m = min(len(run.t), len(ref.t))
        err = float(np.max(np.abs(run.q[:m] - ref.q[:m])))
        rows.append({"dt": dt, "error": err, "wall_per_s": run.wall_time / t_end,
                     "status": run.status})
    logs = np.log([[r["dt"], r["error"]] for r in rows])
    order = float(np.polyfit(logs[:, 0], logs[:, 1], 1)[0])
    return rows, order
