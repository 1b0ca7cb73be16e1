"""Helpers shared by the two Exudyn builds of the column (``exudyn``, ``exudyn-tree``).

Only plumbing lives here: quiet simulation settings, a post-step recorder that stores
every accepted Exudyn step in the paper's angles and stops the solver when the state
leaves the bounds, and the conversion of the record into a ``Trajectory``. The
dynamics are always Exudyn's own (bodies, joints, springs, loads); nothing here
evaluates an equation of motion.

Sign convention at the boundary: Exudyn rotations are counter-clockwise about +z,
the paper's angles are measured from the vertical, clockwise positive
(B = L (sin q1, cos q1)), so a body or link whose local +y axis points from its
joint along the bar has Exudyn rotation theta = -q.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

import exudyn as exu

from models.column import ParameterError
from models.settings import RunSettings
from models.trajectory import (BUDGET, DIVERGED, FAILED, OK, Trajectory, bad_state_reason,
                               first_bad_sample)


def quiet_exudyn() -> None:
    """Silence Exudyn's console output (solver statistics, step information)."""
    exu.config.printToConsole = False


def quiet_simulation_settings(t_end: float) -> "exu.SimulationSettings":
    """SimulationSettings that write no files, no sensor output and print nothing."""
    ss = exu.SimulationSettings()
    ss.timeIntegration.endTime = t_end
    ss.timeIntegration.verboseMode = 0
    ss.timeIntegration.verboseModeFile = 0
    ss.solution.file.write = False          # default would create ./solution/coordinatesSolution
    ss.solution.sensors.active = False
    ss.solution.restart.write = False
    ss.show.computationTime = False
    ss.show.statistics = False
    ss.show.globalTimers = False
    return ss


class StepRecorder:
    """Exudyn post-step user function: record each accepted step, stop at divergence.

    The paper's angles are a linear map of two ODE2 coordinates of the Exudyn system,
    q = T y[index] (likewise the rates and accelerations), given by the engine. Exudyn
    calls the function after every accepted step (and once for the initial state);
    returning False stops the solver after that step. A step whose state is non-finite
    or has |q| > max_angle is not stored; its time is ``t_fail``. Kept lean (plain floats,
    raw values converted once at the end): it runs once per step.
    """

    def __init__(self, mbs, index, T, max_angle: float, accelerations: bool = False,
                 budget=None):
        self._data = mbs.systemData
        self._i, self._j = (int(k) for k in index)
        self.T = np.asarray(T, dtype=float).reshape(2, 2)
        (self._t11, self._t12), (self._t21, self._t22) = self.T.tolist()
        self.max_angle = max_angle
        self.accelerations = accelerations
        self.t: list[float] = []
        self._raw: list[tuple[float, ...]] = []
        self.t_fail: float | None = None
        self.reason = ""
        #: ``models.settings.Budget`` or None: stops the solver (status "budget") when spent
        self.budget = budget

    def __call__(self, mbs, t: float) -> bool:
        if self.t and t <= self.t[-1]:      # initial call of a continued run: already stored
            return True
        d = self._data
        i, j = self._i, self._j
        y, v = d.GetODE2Coordinates(), d.GetODE2Coordinates_t()
        y1, y2, v1, v2 = float(y[i]), float(y[j]), float(v[i]), float(v[j])
        q1 = self._t11 * y1 + self._t12 * y2
        q2 = self._t21 * y1 + self._t22 * y2
        reason = bad_state_reason((q1, q2, v1, v2), self.max_angle)
        if reason:
            self.t_fail, self.reason = float(t), reason
            return False
        if self.accelerations:
            a = d.GetODE2Coordinates_tt()
            self._raw.append((y1, y2, v1, v2, float(a[i]), float(a[j])))
        else:
            self._raw.append((y1, y2, v1, v2))
        self.t.append(float(t))
        if self.budget is not None and self.budget.spent(t):
            return False
        return True

    def arrays(self):
        """(t, q, qdot, qddot) in the paper's angles; qddot is None without accelerations."""
        n = len(self.t)
        raw = np.asarray(self._raw, dtype=float).reshape(n, 6 if self.accelerations else 4)
        q, qdot = raw[:, 0:2] @ self.T.T, raw[:, 2:4] @ self.T.T
        qddot = raw[:, 4:6] @ self.T.T if self.accelerations else None
        return np.asarray(self.t, dtype=float), q, qdot, qddot

    def set_acceleration(self, k: int, accel_exudyn) -> None:
        """Replace the accelerations (Exudyn coordinates) stored for sample ``k``."""
        a = np.asarray(accel_exudyn, dtype=float)
        self._raw[k] = self._raw[k][:4] + (float(a[self._i]), float(a[self._j]))


class ChainStepRecorder(StepRecorder):
    """``StepRecorder`` for a chain of N links: q = T y[index] with an N x N map T (the
    two-bar recorder keeps its unrolled 2 x 2 arithmetic; this one works on arrays)."""

    def __init__(self, mbs, index, T, max_angle: float, accelerations: bool = False,
                 budget=None):
        self._data = mbs.systemData
        self.budget = budget
        self._idx = np.asarray(index, dtype=int)
        self.n = len(self._idx)
        self.T = np.asarray(T, dtype=float).reshape(self.n, self.n)
        self.max_angle = max_angle
        self.accelerations = accelerations
        self.t: list[float] = []
        self._raw: list[np.ndarray] = []
        self.t_fail: float | None = None
        self.reason = ""

    def __call__(self, mbs, t: float) -> bool:
        if self.t and t <= self.t[-1]:
            return True
        d = self._data
        y = np.asarray(d.GetODE2Coordinates())[self._idx]
        v = np.asarray(d.GetODE2Coordinates_t())[self._idx]
        reason = bad_state_reason(np.concatenate([self.T @ y, self.T @ v]), self.max_angle)
        if reason:
            self.t_fail, self.reason = float(t), reason
            return False
        row = [y, v]
        if self.accelerations:
            row.append(np.asarray(d.GetODE2Coordinates_tt())[self._idx])
        self._raw.append(np.concatenate(row))
        self.t.append(float(t))
        if self.budget is not None and self.budget.spent(t):
            return False
        return True

    def arrays(self):
        n, k = len(self.t), self.n
        raw = np.asarray(self._raw, dtype=float).reshape(n, (3 if self.accelerations else 2) * k)
        q, qdot = raw[:, :k] @ self.T.T, raw[:, k:2 * k] @ self.T.T
        qddot = raw[:, 2 * k:] @ self.T.T if self.accelerations else None
        return np.asarray(self.t, dtype=float), q, qdot, qddot

    def set_acceleration(self, k: int, accel_exudyn) -> None:
        a = np.asarray(accel_exudyn, dtype=float)[self._idx]
        self._raw[k] = np.concatenate([self._raw[k][:2 * self.n], a])


class SensorRecorder:
    """Records a fixed-step run with Exudyn's own sensors, in C++, without a Python call per
    sample; the same samples, status and t_fail as ``StepRecorder``.

    One ``SensorNode`` (``storeInternal``, written at every step: ``writePeriod`` 0) per
    node and variable (coordinates, velocities) holding an angle; ``coords`` gives, per
    paper angle's raw coordinate, (node number, index in that node's coordinates). q = T y
    as in ``StepRecorder``, with the same arithmetic (the raw values, then one matrix
    product at the end).

    With ``accelerations`` a third sensor per node stores the accelerations (Exudyn's
    end-of-step values, as ``StepRecorder`` reads them), returned as qddot by ``arrays``.

    Stopping: a post-step function that counts steps and charges the budget (``Budget.spent``)
    after every step, exactly as ``StepRecorder`` does -- a step budget stops the solver at
    the same step, with the same samples -- and every ``check_every`` steps reads the current
    angles: a non-finite angle or |q| > max_angle stops the solver there. After the run every
    stored sample (rates included) is checked (``first_bad_sample``) and the record cut at
    the first bad one, whose time is ``t_fail``: the trajectory of a check after every step,
    whatever ``check_every`` is. What ``check_every`` sets is only how much stepping a bad
    run wastes: a run that blows up -- leaves the bound and stays out, or turns non-finite
    -- stops stepping within ``check_every`` steps of the step where it did (one more for a
    non-finite rate, which reaches the angles at the next step); an excursion beyond
    max_angle shorter than that, which comes back inside, may step on until a later check
    finds the state out, or to t_end: time lost, the same record. With ``check_every`` = 1
    the solver stops at the bad step itself, as ``StepRecorder`` does. Call ``collect()``
    after each ``SolveDynamic`` (a continued run restarts the sensors' storage), then
    ``finish()``.
    """

    def __init__(self, mbs, coords, T, max_angle: float, budget=None, check_every: int = 1000,
                 accelerations: bool = False):
        from exudyn.itemInterface import SensorNode
        self.mbs, self.max_angle, self.budget = mbs, max_angle, budget
        self.check_every = int(check_every)
        self.accelerations = accelerations
        self.T = np.asarray(T, dtype=float)
        nodes = list(dict.fromkeys(node for node, _ in coords))
        self._cols = [(nodes.index(node), j) for node, j in coords]
        kinds = (exu.OutputVariableType.Coordinates, exu.OutputVariableType.Coordinates_t)
        if accelerations:
            kinds += (exu.OutputVariableType.Coordinates_tt,)
        self._sensors = [[mbs.AddSensor(SensorNode(nodeNumber=node, storeInternal=True,
                                                   writeToFile=False, outputVariableType=kind))
                          for node in nodes] for kind in kinds]
        self.t: np.ndarray = np.empty(0)
        self._raw = np.empty((0, len(kinds) * len(coords)))
        self.t_fail: float | None = None
        self.reason = ""
        self._seen_bad: tuple[float, str] | None = None
        self._t_stop: float | None = None
        self._calls = 0
        mbs.SetPostStepUserFunction(self)

    @staticmethod
    def sensor_settings(ss) -> None:
        """Sensors on, stored in memory at every step, never written to a file."""
        ss.solution.sensors.active = True
        ss.solution.sensors.writePeriod = 0.0

    def __call__(self, mbs, t: float) -> bool:
        self._calls += 1
        if self._calls % self.check_every == 0:
            reason = self._angles_bad()
            if reason:
                self._seen_bad, self._t_stop = (float(t), reason), float(t)
                return False
        if self.budget is not None and self.budget.spent(t):
            self._t_stop = float(t)
            return False
        return True

    def _angles_bad(self) -> str:
        """Why the current angles (q = T y) may not be kept, or "". Only the angles are read
        (kept lean: with ``check_every`` = 1 it runs after every step); a non-finite rate
        makes the angles non-finite one step later, and every sample -- rates included --
        is checked after the run."""
        y = self._coordinates()
        if self._two:
            y1, y2 = float(y[self._ode2[0]]), float(y[self._ode2[1]])
            q = (self._t11 * y1 + self._t12 * y2, self._t21 * y1 + self._t22 * y2)
            if abs(q[0]) <= self.max_angle and abs(q[1]) <= self.max_angle:
                return ""                 # (a NaN compares False: it falls through)
        else:
            q = self.T @ np.asarray(y, float)[self._ode2]
        return bad_state_reason(tuple(q) + (0.0,) * len(q), self.max_angle)

    def set_ode2_index(self, index) -> None:
        """The raw coordinates' indices in the ODE2 vector (for the check during the run)."""
        self._ode2 = [int(i) for i in index]
        self._coordinates = self.mbs.systemData.GetODE2Coordinates
        self._two = len(self._ode2) == 2
        if self._two:
            (self._t11, self._t12), (self._t21, self._t22) = self.T.tolist()

    def collect(self) -> None:
        """Append the samples the sensors stored during the last solver call."""
        mbs = self.mbs
        data = [[np.asarray(mbs.GetSensorStoredData(s)) for s in row] for row in self._sensors]
        t = data[0][0][:, 0]
        raw = np.column_stack([data[kind][k][:, 1 + j] for kind in range(len(data))
                               for k, j in self._cols])
        keep = t > self.t[-1] if len(self.t) else np.ones(len(t), bool)
        if self._t_stop is not None:
            keep &= t <= self._t_stop
        self.t = np.concatenate([self.t, t[keep]])
        self._raw = np.vstack([self._raw, raw[keep]])

    def finish(self) -> None:
        """Cut the record at its first bad sample (t_fail, reason)."""
        n = len(self._cols)
        y = np.hstack([self._raw[:, :n] @ self.T.T, self._raw[:, n:2 * n]])
        i, reason = first_bad_sample(y, self.max_angle)
        if i is not None:
            self.t_fail, self.reason = float(self.t[i]), reason
            self.t, self._raw = self.t[:i], self._raw[:i]
        elif self._seen_bad is not None:
            self.t_fail, self.reason = self._seen_bad

    @property
    def steps_taken(self) -> int:
        """Calls of the post-step function so far (Exudyn calls it after every step)."""
        return self._calls

    @property
    def stopped(self) -> bool:
        return self.t_fail is not None or self._seen_bad is not None

    def arrays(self):
        """(t, q, qdot, qddot) in the paper's angles, shapes (m,), (m, N) x 3; qddot is None
        without accelerations."""
        n = len(self._cols)
        raw = self._raw
        qddot = raw[:, 2 * n:3 * n] @ self.T.T if self.accelerations else None
        return self.t.copy(), raw[:, :n] @ self.T.T, raw[:, n:2 * n] @ self.T.T, qddot

    def set_acceleration(self, k: int, accel_exudyn) -> None:
        """Replace the accelerations (Exudyn's ODE2 vector) stored for sample ``k``."""
        n = len(self._cols)
        self._raw[k, 2 * n:3 * n] = np.asarray(accel_exudyn, dtype=float)[self._ode2]


def step_recorder(mbs, index, T, max_angle: float, accelerations: bool = False,
                  budget=None) -> StepRecorder:
    """The two-bar ``StepRecorder`` for 2 coordinates, ``ChainStepRecorder`` otherwise."""
    cls = StepRecorder if len(index) == 2 else ChainStepRecorder
    return cls(mbs, index, T, max_angle, accelerations, budget)


def run_exudyn(solve: Callable[[], bool]) -> tuple[bool, str]:
    """Call ``solve()`` (an Exudyn solver run); return (success, message) instead of raising."""
    try:
        ok = bool(solve())
    except Exception as exc:  # Exudyn raises its own error types on solver failure
        return False, f"Exudyn solver error: {' '.join(str(exc).split())[:300]}"
    return ok, "" if ok else "Exudyn solver returned failure (Newton or step-size control)"


def finish_trajectory(source: str, rec: StepRecorder, t, q, qdot, settings: RunSettings,
                      info: dict, solver_ok: bool, solver_message: str,
                      wall_time: float) -> Trajectory:
    """Trajectory from the recorded samples with the right status.

    diverged: the recorder saw a non-finite state or |q| > max_angle (t_fail = that step);
    failed  : the Exudyn solver raised or gave up (t_fail = last accepted step);
    ok      : t_end reached.
    """
    status, message, t_fail = OK, "", None
    last = rec.t[-1] if len(rec.t) else 0.0
    if rec.t_fail is not None:
        status, t_fail = DIVERGED, rec.t_fail
        message = f"{rec.reason} at t = {rec.t_fail:.6g} s"
    elif rec.budget is not None and rec.budget.exceeded:
        status, t_fail = BUDGET, float(last)
        message = f"{source}: {rec.budget.exceeded} at t = {last:.6g} s of {settings.t_end:g} s"
    elif not solver_ok:
        status, t_fail = FAILED, float(last)
        message = f"{solver_message} (last accepted step at t = {last:.6g} s)"
    elif last < settings.t_end * (1.0 - 1e-12):
        status, t_fail = FAILED, float(last)
        message = f"Exudyn stopped early at t = {last:.6g} s"
    return Trajectory(t=t, q=q, qdot=qdot, source=source, settings=info, status=status,
                      message=message, t_fail=t_fail, wall_time=wall_time)


def check_max_steps(field: str, value: float, n_steps: float, limit: int) -> None:
    """Refuse a run that would need more than ``limit`` solver steps."""
    if not math.isfinite(n_steps) or n_steps > limit:
        raise ParameterError(field, value, f"gives {n_steps:.3g} steps; at most {limit:.0e} "
                             "steps per run are allowed (raise the step or shorten t_end)")
