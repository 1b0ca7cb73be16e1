"""Exudyn build of the column in minimal coordinates: an ``ObjectKinematicTree``.

Model (all Exudyn items; no equation of motion is typed in):

* ``NodeGenericODE2`` with the two joint coordinates theta = (theta1, theta2) of an
  ``ObjectKinematicTree`` with two ``RevoluteZ`` joints: link 0 (bar AB) jointed to
  the ground at A, link 1 (bar BC) jointed to link 0 at B (joint offset (0, L) in link
  0's frame); link masses 2m and m with their centres of mass at the far end of each
  bar ((0, L) in the link frame), zero inertia tensors (massless bars, point masses;
  the tree's joint-space mass matrix is then the physical one, T^T m L^2 [[3, c], [c, 1]] T
  with c = cos(q1 - q2) and q = T theta, positive definite: no fake inertia is needed);
* torsional springs: the tree's joint P control with zero offsets and zero D,
  tau = P (u_o - theta) = -k theta, i.e. exactly linear springs on the joint angles.
  The tree's joint angles are relative angles, so theta1 is the absolute angle of AB
  (spring at A) and theta2 the angle of BC relative to AB (spring at B);
* joint dampers: the tree's joint D control, D = (c1, c2) with zero velocity
  offsets, tau = D (v_o - theta') = -c theta': linear in the joint rates, theta1' = -q1',
  theta2' = -(q2' - q1'), i.e. the Rayleigh D of the models; explicit (a term of the
  right-hand side DOPRI5 integrates);
* self-weight: the tree's ``gravity`` (0, -g, 0);
* follower force: ``LoadForceVector`` with ``bodyFixed=True``, local vector (0, -F), on a
  ``MarkerKinematicTreeRigid`` at C (link 1, local (0, L)): magnitude F along BC from C
  towards B (Eq. 28). ``tip_load="dead"``: F times the C->B direction of the initial
  configuration, fixed in the world frame.

Coordinates: Exudyn's revolute-z angles are counter-clockwise, the paper's absolute
angles clockwise from the vertical, so q1 = -theta1 and q2 = -(theta1 + theta2).

Solver: Exudyn's explicit DOPRI5 (Dormand-Prince 5(4)) with automatic step size. The
error of each step is estimated from the embedded 4th-order solution and the step is
chosen so that the estimate, in Exudyn's weighted RMS norm over positions and
velocities (weights atol + rtol * y, see below), is about 1; the 5th-order solution is propagated (local
extrapolation). Step h ~ tol^(1/5) while the propagated local error is O(h^6) =
O(tol^(6/5)); summed over the ~1/h steps of a fixed interval the global error is
O(tol^(6/5) / tol^(1/5)) = O(tol): tolerance proportionality (Hairer, Norsett & Wanner I,
Sec. II.4). The declared ``order`` is therefore 1 (error ~ rtol^1, with atol tied to
rtol, see below); measured 0.97 (table).

Exudyn's error weight is atol + rtol * max(y_start, y_end) with a *signed* max (not
|y|; verified: a unit oscillator with atol = rtol rejects steps once its amplitude
reaches 1, and the threshold moves to 10 with atol = 10 rtol). The weight vanishes at
y = -atol/rtol, which makes the controller reject steps for nothing. The default atol is
therefore ``ATOL_PER_RTOL`` * rtol = 100 rtol, which keeps the weight between 0.5 atol
and 1.5 atol for any |theta|, |theta'| < 50 (rad, rad/s), far beyond the motions of a
non-diverged run; in effect ``rtol`` sets an absolute tolerance of 100 rtol. A run whose
state leaves that range says so in its message.

Output: every accepted step (t, theta, theta', theta'') is recorded by Exudyn's own
sensors (``storeInternal``, in C++; a post-step function only counts the steps against the
step budget and reads the state every ``CHECK_EVERY`` steps, and every sample is checked
after the run: the record of a check after every step, bit for bit the record of the
per-step Python recorder kept as ``recording="callback"``). With ``settings.dt`` the samples are placed on the dt grid by the piecewise
quintic Hermite interpolant of (q, q', q'') at the step ends (``scipy`` ``BPoly``), whose
error O(h^6) in q (O(h^5) in q') stays below the integration error; without dt the
accepted steps themselves are returned. The initial acceleration, which Exudyn's
explicit solver does not store, is Exudyn's own M^-1 f at t = 0.

Convergence study (10 s, q0 = (0.1, 0.1), F = 0.5 flutter load of the default column,
g on, output grid dt = 0.01 s; error = max over the grid and over q1, q2 of
|q - q_exact|, exact at rtol 1e-13; wall time on the shared 2-core box, noisy).
Reproduce with ``crossval ladder exudyn-tree``.

    rtol      atol      max |dq| (rad)   accepted steps   wall / CPU time per simulated s
    1e-4      1e-2      4.55e-2            96             0.0007 s / 0.0010 s
    1e-6      1e-4      5.10e-4           193             0.0010 s / 0.0017 s
    1e-8      1e-6      5.37e-6           458             0.0016 s / 0.0032 s
    1e-10     1e-8      6.45e-8          1116             0.0033 s / 0.0076 s
    1e-12     1e-10     7.32e-10         2774             0.0066 s / 0.018 s
    fitted order 0.97 (declared 1: tolerance proportionality)

The global error is ~6x atol throughout. With atol = rtol instead (weight at risk once a
rate reaches 1 rad/s; the canonical run peaks at 0.87) the errors are 100x smaller at
the same rtol (6.5e-12 at 1e-12, order 0.99) at 2.6x the steps: for a given error the
cost is the same, only the meaning of the knob moves. The error on the 0.01 s output
grid equals the error at the accepted steps to within 5 % (dense output adds nothing
visible). Default rtol = 1e-10 (atol 1e-8): 6.5e-8 rad, well below the ~1e-6 rad target,
because the cost is negligible (~1100 steps, milliseconds per simulated second); a
looser default would save nothing worth having.

Floor: rtol = 1e-12 gives 7.3e-10 rad (required: within 1e-8 rad).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from scipy.interpolate import BPoly

import exudyn as exu
from exudyn.itemInterface import (LoadForceVector, MarkerKinematicTreeRigid, NodeGenericODE2,
                                  ObjectKinematicTree)

from models.column import ColumnParams, ColumnState, ParameterError, follower_direction
from models.engines._exudyn_common import (SensorRecorder, check_max_steps, finish_trajectory,
                                           step_recorder, quiet_exudyn,
                                           quiet_simulation_settings, run_exudyn)
from models.engines.base import Engine, Floor
from models.settings import Budget, RunSettings
from models.trajectory import Trajectory

#: joint angles -> paper angles: q = T theta (q1 = -theta1, q2 = -(theta1 + theta2))
T_JOINT_TO_PAPER = np.array([[-1.0, 0.0], [-1.0, -1.0]])
T_PAPER_TO_JOINT = np.linalg.inv(T_JOINT_TO_PAPER)


def joint_to_paper(n_links: int) -> np.ndarray:
    """q = T theta for a chain of N links: q_a = -(theta_1 + ... + theta_a), shape (N, N)
    (N = 2: ``T_JOINT_TO_PAPER``)."""
    return T_JOINT_TO_PAPER.copy() if n_links == 2 else -np.tril(np.ones((n_links, n_links)))


def paper_to_joint(n_links: int) -> np.ndarray:
    """Inverse of ``joint_to_paper`` (N = 2: ``T_PAPER_TO_JOINT``)."""
    return T_PAPER_TO_JOINT if n_links == 2 else np.linalg.inv(joint_to_paper(n_links))


class TreeModel:
    """The Exudyn kinematic tree of the column in ``state`` (built, and assembled unless
    ``assemble`` is False: a caller that adds items -- sensors -- assembles once itself)."""

    def __init__(self, params: ColumnParams, state: ColumnState, tip_load: str,
                 assemble: bool = True):
        quiet_exudyn()
        p = params
        n = p.N
        if n != 2:  # a chain: the class data below describe the two-bar column
            self.TO_PAPER = joint_to_paper(n)
            self.ANGLE_INDEX = tuple(range(n))
        to_joint = paper_to_joint(n)
        theta0 = to_joint @ np.asarray(state.q)
        omega0 = to_joint @ np.asarray(state.qdot)
        self.SC = exu.SystemContainer()
        mbs = self.mbs = self.SC.AddSystem()
        self.node = mbs.AddNode(NodeGenericODE2(
            numberOfODE2Coordinates=n, referenceCoordinates=[0.0] * n,
            initialCoordinates=list(theta0), initialCoordinates_t=list(omega0)))
        zero_inertia = np.zeros((3, 3))
        self.tree = mbs.AddObject(ObjectKinematicTree(
            nodeNumber=self.node,
            gravity=[0.0, -p.g, 0.0],
            jointTypes=[exu.JointType.RevoluteZ] * n,
            linkParents=list(range(-1, n - 1)),
            jointTransformations=exu.Matrix3DList([np.eye(3)] * n),
            # A, then every joint at the tip of its parent link (B on AB, ...)
            jointOffsets=exu.Vector3DList([[0.0, 0.0, 0.0]] + [[0.0, p.L, 0.0]] * (n - 1)),
            # point masses; the tip body's rotary inertia J about z (the joint axis) at C
            linkInertiasCOM=exu.Matrix3DList([zero_inertia] * (n - 1)
                                             + [np.diag([0.0, 0.0, p.J])]),
            linkCOMs=exu.Vector3DList([[0.0, p.L, 0.0]] * n),                   # masses at the tips
            linkMasses=[p.mu * p.m] * (n - 1) + [p.m],                          # mu m (2m), m at C
            jointForceVector=[0.0] * n,
            jointPositionOffsetVector=[0.0] * n,
            jointVelocityOffsetVector=[0.0] * n,
            jointPControlVector=[p.k] + [p.kappa * p.k] * (n - 1),               # k, kappa k
            jointDControlVector=[p.c1] + [p.c2] * (n - 1)))                      # dampers
        self.marker_B = mbs.AddMarker(MarkerKinematicTreeRigid(
            objectNumber=self.tree, linkNumber=n - 2, localPosition=[0.0, p.L, 0.0]))
        self.marker_C = mbs.AddMarker(MarkerKinematicTreeRigid(
            objectNumber=self.tree, linkNumber=n - 1, localPosition=[0.0, p.L, 0.0]))
        if tip_load == "follower":
            vec, body_fixed = [0.0, -p.F, 0.0], True
        else:
            d = follower_direction(state.q[-1])
            vec, body_fixed = [p.F * d[0], p.F * d[1], 0.0], False
        self.tip_load = mbs.AddLoad(LoadForceVector(markerNumber=self.marker_C, loadVector=vec,
                                                    bodyFixed=body_fixed))
        if assemble:
            mbs.Assemble()

    def positions_BC(self) -> tuple[np.ndarray, np.ndarray]:
        """Exudyn's current positions of B and C (markers on links 0 and 1)."""
        return tuple(np.asarray(self.mbs.GetMarkerOutput(mk, exu.OutputVariableType.Position))[:2]
                     for mk in (self.marker_B, self.marker_C))

    #: paper angles from the ODE2 vector (theta1, theta2): q = T_JOINT_TO_PAPER theta
    ANGLE_INDEX = (0, 1)
    TO_PAPER = T_JOINT_TO_PAPER

    @classmethod
    def to_paper(cls, theta, omega, alpha):
        """Joint angles, rates, accelerations -> paper angles and rates."""
        return tuple(cls.TO_PAPER @ np.asarray(x)[list(cls.ANGLE_INDEX)] for x in (theta, omega, alpha))


class ExudynTreeColumn(Engine):
    """Kinematic tree with two revolute joints, joint P-control springs, tree gravity and a
    body-fixed follower load; explicit DOPRI5 with automatic step size."""

    name = "exudyn-tree"
    description = ("Exudyn, minimal coordinates: ObjectKinematicTree (2 revolute joints, "
                   "P-control springs, tree gravity), body-fixed follower load at C; "
                   "explicit DOPRI5 with automatic step size")
    label = "Exudyn (kinematic tree)"
    style = dict(color="#17becf", ls=(0, (2, 1)), marker="<", lw=1.5)
    distribution = "exudyn"
    step_kind = "adaptive"
    order = 1.0
    default_rtol = 1e-10
    floor = Floor("rtol", 1e-12, 1e-8,
                  "DOPRI5, tolerance-proportional (error ~6 atol with atol = 100 rtol): "
                  "measured 7.3e-10 rad at rtol 1e-12; the accuracy floor is 1e-8 rad")
    ladder = (1e-6, 1e-7, 1e-8, 1e-9)
    study_ladder = (1e-4, 1e-6, 1e-8, 1e-10, 1e-12)
    #: the default atol = 100 rtol = 1e-8 is 1e-5 of a 1e-3 rad amplitude: rtol 1e-12 there
    small_amplitude_settings = {"rtol": 1e-12}
    #: default atol = ATOL_PER_RTOL * rtol (Exudyn's signed error weight, see the docstring)
    ATOL_PER_RTOL = 100.0
    #: below this, DOPRI5 steps hit round-off before the tolerance
    MIN_RTOL = 1e-14
    MIN_STEP = 1e-12
    MAX_STEPS = 10_000_000
    #: the sensor path reads the state every this many accepted steps (a run that leaves
    #: the bounds stops stepping within that many steps; its record is cut at the first bad
    #: sample whatever it is): ~1 s of the canonical run at the default rtol, and a read every
    #: 100 steps costs < 1 % of the steps' own time
    CHECK_EVERY = 100
    #: chains of up to this many links (one RevoluteZ joint per link of the tree)
    max_links = 256

    def check_settings(self, settings: RunSettings) -> RunSettings:
        settings = self.resolve(settings)
        if settings.rtol < self.MIN_RTOL:
            raise ParameterError("rtol", settings.rtol,
                                 f"must be >= {self.MIN_RTOL:g} and <= 0.1 for {self.name}")
        if settings.atol is not None and settings.atol < self.MIN_RTOL:
            raise ParameterError("atol", settings.atol,
                                 f"must be >= {self.MIN_RTOL:g} and <= 0.1 for {self.name}")
        if settings.dt is not None:
            check_max_steps("dt", settings.dt, settings.t_end / settings.dt, self.MAX_STEPS)
        return settings

    def tolerances(self, settings: RunSettings) -> tuple[float, float]:
        rtol = settings.rtol
        atol = settings.atol if settings.atol is not None else self.ATOL_PER_RTOL * rtol
        return rtol, atol

    def simulation_settings(self, t_end: float, rtol: float, atol: float,
                            time_scale: float) -> "exu.SimulationSettings":
        ss = quiet_simulation_settings(t_end)
        ti = ss.timeIntegration
        ti.solverType = exu.DynamicSolverType.DOPRI5
        ti.automaticStepSize = True
        ti.relativeTolerance = rtol
        ti.absoluteTolerance = atol
        ti.numberOfSteps = 1                          # maximum step = t_end: the controller decides
        ti.initialStepSize = min(t_end, 1e-3 * time_scale)
        ti.minimumStepSize = self.MIN_STEP
        ti.explicit.computeEndOfStepAccelerations = True   # q'' for the dense output
        return ss

    def simulate(self, params: ColumnParams, state0: ColumnState,
                 settings: RunSettings, *, recording: str = "sensors") -> Trajectory:
        """``recording``: "sensors" (Exudyn's sensors store q, q', q'' of every accepted step
        in C++; a post-step function charges the step budget after every step and checks
        the state every ``CHECK_EVERY`` steps, every sample is checked after the run, see
        ``SensorRecorder``) or "callback" (a Python post-step function records and checks
        every step: the reference the sensor path is tested against, bit for bit)."""
        if recording not in ("sensors", "callback"):
            raise ParameterError("recording", recording, "must be 'sensors' or 'callback'")
        settings = self.check_settings(settings)
        rtol, atol = self.tolerances(settings)
        model = TreeModel(params, state0, self.tip_load, assemble=False)
        mbs = model.mbs
        ss = self.simulation_settings(settings.t_end, rtol, atol, params.time_scale)
        budget = Budget.of(settings)
        if recording == "callback":
            mbs.Assemble()
            rec = step_recorder(mbs, model.ANGLE_INDEX, model.TO_PAPER, settings.max_angle,
                                accelerations=True, budget=budget)
            mbs.SetPostStepUserFunction(rec)
        else:
            rec = SensorRecorder(mbs, [(model.node, i) for i in model.ANGLE_INDEX],
                                 model.TO_PAPER, settings.max_angle, budget, self.CHECK_EVERY,
                                 accelerations=True)
            rec.set_ode2_index(model.ANGLE_INDEX)
            SensorRecorder.sensor_settings(ss)
            mbs.Assemble()
        info = {"engine": self.name, "solver": "DOPRI5", "order": self.order,
                "tip_load": self.tip_load, **settings.as_dict(), "rtol": rtol, "atol": atol}

        start = time.perf_counter()
        alpha0 = self._initial_acceleration(mbs, ss)
        ok, message = run_exudyn(lambda: mbs.SolveDynamic(
            ss, solverType=exu.DynamicSolverType.DOPRI5, storeSolver=False))
        if recording == "sensors":
            rec.collect()
            rec.finish()
            info.update(check_every=self.CHECK_EVERY, steps_taken=rec.steps_taken)
        wall = time.perf_counter() - start

        if len(rec.t):
            rec.set_acceleration(0, alpha0)
        t_steps, q, qdot, qddot = rec.arrays()
        info["accepted_steps"] = max(len(t_steps) - 1, 0)
        to_joint = paper_to_joint(params.N)
        theta_max = max(float(np.max(np.abs(q @ to_joint.T), initial=0.0)),
                        float(np.max(np.abs(qdot @ to_joint.T), initial=0.0)))
        grid = settings.output_grid()
        if grid is not None and len(t_steps) >= 2:
            grid = grid[grid <= t_steps[-1] * (1 + 1e-14)]
            q_of_t = BPoly.from_derivatives(t_steps, np.stack([q, qdot, qddot], axis=1))
            t, q, qdot = grid, q_of_t(grid), q_of_t.derivative()(grid)
        elif grid is not None:
            t, q, qdot = t_steps[:1], q[:1], qdot[:1]
        else:
            t = t_steps
        traj = finish_trajectory(self.name, rec, t, q, qdot, settings, info, ok, message, wall)
        if theta_max > 0.5 * atol / rtol:
            traj = replace(traj, message=(traj.message + "; " if traj.message else "") +
                           f"joint state reached {theta_max:.3g}, where Exudyn's signed error "
                           f"weight atol + rtol*y loses accuracy control (atol/rtol = {atol / rtol:g})")
        return traj

    @staticmethod
    def _initial_acceleration(mbs, ss) -> np.ndarray:
        """theta''(0) = M^-1 f from Exudyn's own mass matrix and ODE2 right-hand side."""
        solver = exu.MainSolverExplicit()
        solver.InitializeSolver(mbs, ss)
        solver.ComputeMassMatrix(mbs)
        solver.ComputeODE2RHS(mbs)
        alpha = np.linalg.solve(solver.GetSystemMassMatrix(), solver.GetSystemResidual())
        solver.FinalizeSolver(mbs, ss)
        return alpha

    def tip_force(self, params: ColumnParams, state: ColumnState):
        """C and the tip force from Exudyn's own pose of the load's marker in ``state``:
        C = marker position, force = marker rotation matrix times the body-fixed load
        vector (for the dead load: the world vector itself), both as Exudyn evaluates them."""
        model = TreeModel(params, state, self.tip_load)
        mbs = model.mbs
        C = np.asarray(mbs.GetMarkerOutput(model.marker_C, exu.OutputVariableType.Position))
        load = mbs.GetLoad(model.tip_load)
        vec = np.asarray(load["loadVector"], dtype=float)
        if load["bodyFixed"]:
            R = np.asarray(mbs.GetMarkerOutput(model.marker_C,
                                               exu.OutputVariableType.RotationMatrix)).reshape(3, 3)
            vec = R @ vec
        return C[:2], vec[:2]

    def generalized_tip_force(self, params: ColumnParams, state: ColumnState) -> np.ndarray:
        """The tip load's share of Exudyn's ODE2 right-hand side on (theta1, theta2):
        RHS(with the load) - RHS(load set to zero). For tests: it must equal J_C^T f."""
        model = TreeModel(params, state, self.tip_load)
        mbs = model.mbs
        ss = self.simulation_settings(1.0, 1e-6, 1e-6, params.time_scale)
        out = []
        for _ in range(2):
            solver = exu.MainSolverExplicit()
            solver.InitializeSolver(mbs, ss)
            solver.ComputeODE2RHS(mbs)
            out.append(np.array(solver.GetSystemResidual()))
            solver.FinalizeSolver(mbs, ss)
            mbs.SetLoadParameter(model.tip_load, "loadVector", [0.0, 0.0, 0.0])
            mbs.Assemble()
        return out[0] - out[1]
