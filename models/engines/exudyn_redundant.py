"""Exudyn build of the column in redundant coordinates: two planar rigid bodies.

Model (all Exudyn items; no equation of motion is typed in):

* body AB: ``NodeRigidBody2D`` + ``ObjectRigidBody2D`` with its reference point (centre
  of mass) at B, mass 2m, rotational inertia 0 (massless bar, point mass at B);
* body BC: the same at C, mass m, inertia 0;
* ``ObjectJointRevolute2D`` between ground and AB at A (local (0, -L) of AB) and between
  AB and BC at B (local (0, 0) of AB, (0, -L) of BC);
* torsional springs k as ``ObjectConnectorCoordinateSpringDamper`` on the rotation
  coordinates: ground - theta_AB (spring at A, absolute rotation of AB) and
  theta_AB - theta_BC (spring at B, relative rotation), zero offset: exactly linear
  springs, U = k/2 [q1^2 + (q2 - q1)^2] (Eq. 10 without truncation);
* joint dampers: the same connectors' ``damping`` = c1 (at A) and c2 (at B):
  Exudyn's force k (u1 - u0) + d (u1' - u0') is linear in the rate of the same coordinate
  difference, so the dissipation is c1/2 q1'^2 + c2/2 (q2' - q1')^2, the Rayleigh function
  of the models; it enters the implicit Newmark step (and its Jacobian) like the spring;
* self-weight: ``LoadMassProportional`` (0, -g) on each body;
* follower force: ``LoadForceVector`` at C with ``bodyFixed=True`` and local vector
  (0, -F), i.e. magnitude F along BC's own axis from C towards B (Eq. 28). With
  ``tip_load="dead"`` the vector is F times the C->B direction of the initial
  configuration, fixed in the world frame (``bodyFixed=False``).

Zero rotational inertia: the 6x6 mass matrix diag(2m, 2m, 0, m, m, 0) is singular,
but the saddle-point matrix [[M, C_q^T], [C_q, 0]] of the constrained system (the
structure of every implicit step's Newton matrix) is not: the four joint-constraint
rows have full rank, and M is positive definite on their null space, the tangent
space of the constraints, where it is the physical 2x2 mass matrix
m L^2 [[3, cos(q1 - q2)], [cos(q1 - q2), 1]] (exact form of Eq. 8). Exudyn solves it as
is (initial accelerations included); no fake inertia is added.

Coordinates: body rotations theta are counter-clockwise, the paper's angles clockwise
from the vertical, so q1 = -theta_AB, q2 = -theta_BC (absolute angles; no unwrapping
needed, Exudyn's rotation coordinate is continuous).

Solver: Exudyn's implicit Newmark rule with beta = 1/4, gamma = 1/2 (the trapezoidal,
average-acceleration rule; generalized-alpha with spectral radius rho_inf = 1 gives the
same beta, gamma with alpha_m = alpha_f = 1/2) and the joint constraints imposed at
velocity level (``TrapezoidalIndex2``). Second order; no numerical damping: its
amplification matrix for an undamped linear mode has both eigenvalues of modulus 1 at
every omega dt. Fixed step = ``settings.dt``; every step is an output sample.

Why index 2: the index-3 variant (``useIndex2Constraints=False``, rho_inf = 1) leaves an
undamped period-2 oscillation in the velocities of the two zero-inertia rotation
coordinates. It is harmless at small amplitude but grows in the flutter regime until
Newton fails (measured: F = 1.25 flutter load, q0 = (0.1, 0.1), index 3 fails at
t = 4.7 s with dt = 1e-3 and at t = 4.1 s with dt = 1e-4; index 2 runs the 10 s and
converges at order 2). The price of index 2 is a drift of the joint positions off the
position constraints: measured at most 1.3e-9 m over the 10 s study run at dt = 1e-4
(4e-7 m at 1.25 flutter load, where the motion grows to ~1 rad).

Convergence study (10 s, q0 = (0.1, 0.1), F = 0.5 flutter load of the default column,
g on; error = max over the run and over q1, q2 of |q - q_exact|, exact at rtol 1e-13;
times per simulated second on the shared 2-core box (wall time noisy, CPU time steadier;
~13 us of CPU per step). Reproduce with ``crossval ladder exudyn``.

    dt (s)    max |dq| (rad)   wall / CPU time per simulated s
    1e-3      9.17e-5          0.018 s / 0.013 s
    5e-4      2.29e-5          0.056 s / 0.027 s
    2e-4      3.67e-6          0.13 s  / 0.064 s
    1e-4      9.17e-7          0.24 s  / 0.13 s
    5e-5      2.30e-7          0.40 s  / 0.25 s
    fitted order 2.00 (declared 2: trapezoidal rule)

Default dt = 1e-4 s: 9.2e-7 rad, the ~1e-6 rad target (floor: 1e-5 rad at dt = 1e-4), at
~0.13 s of CPU per simulated second; each halving of the error costs 1.4x the time
(order 2), so 1e-4 is where the target is met without paying for more. The velocities
converge at the same order (max |dqdot| 1.2e-5 rad/s at dt = 1e-4).
"""

from __future__ import annotations

import math
import time

import numpy as np

import exudyn as exu
from exudyn.itemInterface import (LoadForceVector, LoadMassProportional, MarkerBodyMass,
                                  MarkerBodyPosition, MarkerBodyRigid, MarkerNodeCoordinate,
                                  NodePointGround, NodeRigidBody2D, ObjectConnectorCoordinateSpringDamper,
                                  ObjectGround, ObjectJointRevolute2D, ObjectRigidBody2D)

from models.column import (ColumnParams, ColumnState, ParameterError, chain_positions, chain_velocities,
                           follower_direction, node_positions, node_velocities)
from models.engines._exudyn_common import (SensorRecorder, check_max_steps, finish_trajectory,
                                           step_recorder,
                                           quiet_exudyn, quiet_simulation_settings, run_exudyn)
from models.engines.base import Engine, Floor
from models.settings import Budget, RunSettings
from models.trajectory import Trajectory

#: index of the rotation coordinate of each body in the system's ODE2 vector (x, y, theta)
_THETA_AB, _THETA_BC = 2, 5
#: steps between two checks of the state during a run (sensor recording): a run that leaves
#: the bounds stops stepping within this many steps (0.1 s at the default step); its samples
#: are cut at the first bad one after the run, as if every step were checked
CHECK_EVERY = 1000


class RedundantModel:
    """The Exudyn system of the column in ``state`` (built and assembled).

    A chain of N = params.N links is the same build repeated: one point-mass body per link at
    its far joint (2m inside, m at the tip), a revolute joint at each joint, a coordinate
    spring-damper on each relative rotation (k, c1 at A, c2 inside), self-weight on every
    body and the follower on the last. For N = 2 the items are created in the same order
    as the two-bar build always did (same item numbers, same results bit for bit).
    """

    def __init__(self, params: ColumnParams, state: ColumnState, tip_load: str):
        quiet_exudyn()
        p = params
        n = p.N
        if n == 2:
            q1, q2 = state.q
            w1, w2 = state.qdot
            _, B, C = node_positions(q1, q2, p.L)
            vB, vC = node_velocities(q1, q2, w1, w2, p.L)
            pos, vel = (B, C), (vB, vC)
        else:
            pos, vel = chain_positions(state.q, p.L), chain_velocities(state.q, state.qdot, p.L)
        self.SC = exu.SystemContainer()
        mbs = self.mbs = self.SC.AddSystem()

        ground = mbs.AddObject(ObjectGround())
        ground_node = mbs.AddNode(NodePointGround())
        # theta = -q (Exudyn counter-clockwise, paper clockwise from the vertical)
        self.nodes = [mbs.AddNode(NodeRigidBody2D(
            referenceCoordinates=[0.0, 0.0, 0.0], initialCoordinates=[r[0], r[1], -qa],
            initialVelocities=[v[0], v[1], -wa]))
            for r, v, qa, wa in zip(pos, vel, state.q, state.qdot)]
        masses = [p.mu * p.m] * (n - 1) + [p.m]            # mu m inside (2m), m at C
        inertias = [0.0] * (n - 1) + [p.J]                  # the tip's rotary inertia at C
        bodies = [mbs.AddObject(ObjectRigidBody2D(mass=mass, inertia=inertia, nodeNumber=node))
                  for mass, inertia, node in zip(masses, inertias, self.nodes)]
        self.node_AB, self.node_BC = self.nodes[-2], self.nodes[-1]   # two-bar names: the last two

        # revolute joints at A (ground - AB), at B (AB - BC), ...: markers of each joint
        # (parent end, child root), then the joints
        pairs = []
        for a, body in enumerate(bodies):
            parent = (mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0]))
                      if a == 0 else
                      mbs.AddMarker(MarkerBodyPosition(bodyNumber=bodies[a - 1],
                                                       localPosition=[0.0, 0.0, 0.0])))
            child = mbs.AddMarker(MarkerBodyPosition(bodyNumber=body, localPosition=[0.0, -p.L, 0.0]))
            pairs.append([parent, child])
        for pair in pairs:
            mbs.AddObject(ObjectJointRevolute2D(markerNumbers=pair))

        # linear torsional springs on the rotation coordinates: A absolute, the others relative
        coords = [mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))]
        coords += [mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=2))
                   for node in self.nodes]
        # the joint dampers c1, c2 are the same connectors' own linear damping on the same
        # coordinate differences (dissipation c1/2 theta_AB'^2 + c2/2 (theta_BC' - theta_AB')^2,
        # theta = -q: the Rayleigh D of the models); implicit, inside the Newmark step
        for a in range(n):
            mbs.AddObject(ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[coords[a], coords[a + 1]],
                stiffness=p.k if a == 0 else p.kappa * p.k,
                damping=p.c1 if a == 0 else p.c2, offset=0.0))

        # self-weight, y up
        for body in bodies:
            mbs.AddLoad(LoadMassProportional(markerNumber=mbs.AddMarker(MarkerBodyMass(bodyNumber=body)),
                                             loadVector=[0.0, -p.g, 0.0]))

        # tip load at C: follower = body-fixed (0, -F) in the last bar's frame (C -> B)
        self.marker_C = mbs.AddMarker(MarkerBodyRigid(bodyNumber=bodies[-1], localPosition=[0.0, 0.0, 0.0]))
        if tip_load == "follower":
            vec, body_fixed = [0.0, -p.F, 0.0], True
        else:
            d = follower_direction(state.q[-1])  # C->B of the initial configuration, kept fixed
            vec, body_fixed = [p.F * d[0], p.F * d[1], 0.0], False
        self.tip_load = mbs.AddLoad(LoadForceVector(markerNumber=self.marker_C, loadVector=vec,
                                                    bodyFixed=body_fixed))
        mbs.Assemble()
        self.ode2_BC = mbs.systemData.GetNodeLTGODE2(self.node_BC)
        if n != 2:  # a chain: the class data below describe the two-bar column
            self.ANGLE_INDEX = tuple(3 * a + 2 for a in range(n))
            self.TO_PAPER = -np.eye(n)

    def positions_BC(self) -> tuple[np.ndarray, np.ndarray]:
        """Exudyn's current positions of B and C (the last two bodies' reference points)."""
        return tuple(np.asarray(self.mbs.GetNodeOutput(n, exu.OutputVariableType.Position))[:2]
                     for n in (self.node_AB, self.node_BC))

    #: paper angles from the ODE2 vector: q = TO_PAPER y[ANGLE_INDEX], i.e. q_i = -theta_i
    ANGLE_INDEX = (_THETA_AB, _THETA_BC)
    TO_PAPER = -np.eye(2)

    @classmethod
    def to_paper(cls, q_exu, v_exu, a_exu):
        """Exudyn ODE2 coordinates, velocities, accelerations -> paper angles and rates
        (the two-bar column)."""
        i = list(cls.ANGLE_INDEX)
        return tuple(cls.TO_PAPER @ np.asarray(x)[i] for x in (q_exu, v_exu, a_exu))


class ExudynRedundantColumn(Engine):
    """Two planar rigid bodies, revolute joints, coordinate springs, body-fixed follower load;
    implicit Newmark trapezoidal rule (beta = 1/4, gamma = 1/2, index-2 constraints), fixed dt."""

    name = "exudyn"
    description = ("Exudyn, redundant coordinates: 2 rigid bodies (point masses, zero inertia), "
                   "revolute joints, coordinate springs, body-fixed follower load; "
                   "implicit trapezoidal Newmark (no numerical damping), fixed step")
    label = "Exudyn (redundant)"
    style = dict(color="#1f77b4", ls=(0, (6, 2)), marker="^", lw=1.5)
    distribution = "exudyn"
    step_kind = "fixed"
    order = 2.0
    default_dt = 1e-4
    floor = Floor("dt", 1e-4, 1e-5,
                  "trapezoidal rule, order 2: measured 9.2e-7 rad at dt = 1e-4 s (table above); "
                  "the accuracy floor 1e-5 rad leaves a factor 10")
    ladder = (4e-4, 2e-4, 1e-4)
    study_ladder = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1e-4)
    #: Newmark parameters of the trapezoidal rule (average acceleration): spectral radius 1,
    #: no numerical damping (generalized-alpha with rho_inf = 1 gives the same pair)
    NEWMARK_BETA, NEWMARK_GAMMA = 0.25, 0.5
    #: Newton tolerances of each implicit step (Exudyn's residual norms); far below the
    #: step's truncation error at every dt of the study
    NEWTON_RTOL, NEWTON_ATOL = 1e-10, 1e-10
    MAX_STEPS = 100_000_000
    #: chains of up to this many links (one rigid body and revolute joint per link)
    max_links = 256

    def simulation_settings(self, t_end: float, dt: float) -> "exu.SimulationSettings":
        """The Exudyn settings of a run (exposed so tests can read the scheme back)."""
        ss = quiet_simulation_settings(t_end)
        ti = ss.timeIntegration
        ti.numberOfSteps = max(1, int(round(t_end / dt)))
        ti.adaptiveStep = False                      # a fixed step: accuracy set by dt alone
        ga = ti.generalizedAlpha
        ga.useNewmark = True                         # Newmark with the trapezoidal parameters,
        ga.newmarkBeta, ga.newmarkGamma = self.NEWMARK_BETA, self.NEWMARK_GAMMA
        ga.useIndex2Constraints = True               # velocity-level joint constraints (see above)
        ga.computeInitialAccelerations = True
        ti.solverType = exu.DynamicSolverType.TrapezoidalIndex2
        ti.newton.relativeTolerance = self.NEWTON_RTOL
        ti.newton.absoluteTolerance = self.NEWTON_ATOL
        return ss

    def check_settings(self, settings: RunSettings) -> RunSettings:
        settings = self.resolve(settings)
        check_max_steps("dt", settings.dt, settings.t_end / settings.dt, self.MAX_STEPS)
        return settings

    def simulate(self, params: ColumnParams, state0: ColumnState,
                 settings: RunSettings, *, recording: str = "sensors") -> Trajectory:
        """``recording``: "sensors" (Exudyn's sensors store every step in C++; the state is
        checked every CHECK_EVERY steps and every sample after the run, see
        ``SensorRecorder``) or "callback" (a Python post-step function records and checks
        every step: the reference the sensor path is tested against, bit for bit)."""
        if recording not in ("sensors", "callback"):
            raise ParameterError("recording", recording, "must be 'sensors' or 'callback'")
        settings = self.check_settings(settings)
        dt, t_end = settings.dt, settings.t_end
        model = RedundantModel(params, state0, self.tip_load)
        mbs = model.mbs
        # fixed step: the step count is known (check_max_steps); only the optional
        # wall-clock budget applies
        budget = Budget.of(settings, max_steps=2**62)
        if recording == "callback":
            rec = step_recorder(mbs, model.ANGLE_INDEX, model.TO_PAPER, settings.max_angle,
                                budget=budget)
            mbs.SetPostStepUserFunction(rec)
        else:
            # the angle coordinates are the rotation (index 2) of each body's node
            rec = SensorRecorder(mbs, [(node, 2) for node in model.nodes], model.TO_PAPER,
                                 settings.max_angle, budget, CHECK_EVERY)
            rec.set_ode2_index(model.ANGLE_INDEX)
            mbs.Assemble()

        # whole steps of dt; a last shorter step if t_end is not a multiple of dt
        # (the restart is seamless: the Newmark rule carries only q, q', q'', and the
        # restart recomputes q'' from the state)
        n_full = int(math.floor(t_end / dt + 1e-9))
        segments = [(0.0, n_full * dt, n_full)]
        if t_end - n_full * dt > 1e-12 * t_end:
            segments.append((n_full * dt, t_end, 1))
        info = {"engine": self.name, "solver": "TrapezoidalIndex2", "order": self.order,
                "tip_load": self.tip_load, **settings.as_dict()}
        start = time.perf_counter()
        ok, message = True, ""
        for i, (t0, t1, n) in enumerate(segments):
            if n == 0:
                continue
            ss = self.simulation_settings(t1 - t0, (t1 - t0) / n)
            ss.timeIntegration.startTime = t0
            ss.timeIntegration.endTime = t1
            if recording == "sensors":
                SensorRecorder.sensor_settings(ss)
            ok, message = run_exudyn(lambda: mbs.SolveDynamic(
                ss, solverType=exu.DynamicSolverType.TrapezoidalIndex2,
                updateInitialValues=i + 1 < len(segments), storeSolver=True))
            if recording == "sensors":
                rec.collect()
            solver = mbs.sys.get("dynamicSolver")
            if solver is not None:   # the scheme as Exudyn's solver used it (its own
                # ``spectralRadius`` field reads 1 in Newmark mode whatever beta, gamma are)
                info.update(newmark_beta=solver.newmarkBeta, newmark_gamma=solver.newmarkGamma)
            if not ok or rec.t_fail is not None or getattr(rec, "stopped", False):
                break
            if recording == "sensors" and budget.exceeded:
                break
        if recording == "sensors":
            rec.finish()
            info.update(check_every=CHECK_EVERY, steps_taken=rec.steps_taken)
        wall = time.perf_counter() - start

        t, q, qdot, _ = rec.arrays()
        grid = settings.output_grid()[: len(t)]
        if len(t) and np.max(np.abs(t - grid)) < 1e-9 * dt:
            t = grid                                  # Exudyn's step times are the grid
        return finish_trajectory(self.name, rec, t, q, qdot, settings, info, ok, message, wall)

    def tip_force(self, params: ColumnParams, state: ColumnState):
        """C and the tip force from Exudyn's own load evaluation in ``state``.

        BC's node coordinates are the position of C, so the tip load's share of Exudyn's
        ODE2 right-hand side on those two coordinates IS the force vector: it is read as
        RHS(with the load) - RHS(load set to zero).
        """
        model = RedundantModel(params, state, self.tip_load)
        mbs = model.mbs
        ss = self.simulation_settings(1.0, 1.0)
        solver = exu.MainSolverImplicitSecondOrder()
        solver.InitializeSolver(mbs, ss)
        solver.ComputeODE2RHS(mbs)
        rhs_loaded = np.array(solver.GetSystemResidual())
        solver.FinalizeSolver(mbs, ss)
        mbs.SetLoadParameter(model.tip_load, "loadVector", [0.0, 0.0, 0.0])
        mbs.Assemble()
        solver.InitializeSolver(mbs, ss)
        solver.ComputeODE2RHS(mbs)
        rhs_unloaded = np.array(solver.GetSystemResidual())
        solver.FinalizeSolver(mbs, ss)
        xy = model.ode2_BC[:2]
        force = (rhs_loaded - rhs_unloaded)[xy]
        C = np.asarray(mbs.GetMarkerOutput(model.marker_C, exu.OutputVariableType.Position))[:2]
        return C, force
