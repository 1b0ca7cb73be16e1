"""Time integration of the analytic models into a ``Trajectory``.

Adaptive: scipy ``solve_ivp`` (DOP853, order 8; Radau, order 5; RK45, order 5)
with settable rtol/atol. Fixed step: the classical fourth-order Runge-Kutta
scheme the paper plans for its step-by-step integration (Sec. 4).

A run whose state becomes non-finite or whose angle leaves |q| <= max_angle is
stopped there and returned with status "diverged" and the time it happened;
an integrator that gives up is returned with status "failed"; a run beyond its step
budget (``RunSettings.step_budget`` accepted steps) or its optional wall-clock budget
(``max_wall_time``) is stopped and returned with status "budget"
(``models.settings.Budget``).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from models.column import ColumnState
from models.settings import Budget, RunSettings
from models.trajectory import BUDGET, DIVERGED, FAILED, OK, Trajectory, truncate_at_first_bad
from reference.models.base import AnalyticModel

#: convergence order of each integrator (declared metadata, checked by tests)
ORDER = {"DOP853": 8, "Radau": 5, "RK45": 5, "RK4": 4}

DEFAULT_RTOL = 1e-10
DEFAULT_ATOL = 1e-12


def rk4_step(fun, t, y, h):
    """One classical RK4 step (order 4); y may be (4,) or a batch (4, n)."""
    k1 = fun(t, y)
    k2 = fun(t + 0.5 * h, y + 0.5 * h * k1)
    k3 = fun(t + 0.5 * h, y + 0.5 * h * k2)
    k4 = fun(t + h, y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4(fun, y0, t_grid, max_angle=np.inf, budget=None):
    """Integrate with RK4 on ``t_grid`` (one step per interval).

    Returns (t, Y) with Y of shape (len(t), 4), stopping after the first sample
    that is non-finite or beyond ``max_angle`` (that sample included, so the
    caller can report the time of failure). With a ``Budget``, also stops (its last
    sample kept) when the budget is spent; ``budget.exceeded`` then says which.
    """
    t_grid = np.asarray(t_grid, dtype=float)
    ys = np.empty((len(t_grid), len(y0)))
    y = np.asarray(y0, dtype=float)
    ys[0] = y
    with np.errstate(all="ignore"):
        for i in range(1, len(t_grid)):
            y = rk4_step(fun, t_grid[i - 1], y, t_grid[i] - t_grid[i - 1])
            ys[i] = y
            if not np.all(np.isfinite(y)) or np.max(np.abs(y[: len(y) // 2])) > max_angle:
                return t_grid[: i + 1], ys[: i + 1]
            if budget is not None and budget.spent(t_grid[i]):
                return t_grid[: i + 1], ys[: i + 1]
    return t_grid, ys


def _bound_events(max_angle, n_links=2):
    def ev(i):
        def event(t, y):
            return max_angle - abs(y[i])
        event.terminal = True
        event.direction = -1
        return event
    return [ev(i) for i in range(n_links)]


#: right-hand side evaluations one step may cost before the step budget counts them: DOP853
#: evaluates 12 stages per accepted step; 4x that leaves room for rejected steps
EVALS_PER_STEP = 50


class _BudgetSpent(Exception):
    """The budget ran out inside one step of solve_ivp (its events see accepted steps only)."""


def _budgeted(rhs, budget):
    """``rhs`` that also enforces ``budget`` between accepted steps: the wall-clock budget
    at every evaluation, the step budget as EVALS_PER_STEP evaluations per step -- a run
    whose steps are all rejected (a huge initial rate, a stiff start) still ends."""
    cap = budget.max_steps * EVALS_PER_STEP

    def f(t, y):
        f.n += 1
        if t == t:                      # not NaN (a step size gone NaN)
            f.t_last = float(t)
        if f.n > cap:
            raise _BudgetSpent(f"step budget of {budget.max_steps} steps spent ({cap} "
                               "right-hand side evaluations, in steps not accepted)")
        if (budget.max_wall_time is not None and f.n % 16 == 0
                and time.perf_counter() - budget.start > budget.max_wall_time):
            raise _BudgetSpent(f"wall-clock budget of {budget.max_wall_time:g} s spent")
        return rhs(t, y)
    f.n, f.t_last = 0, 0.0
    return f


def integrate(model: AnalyticModel, state0: ColumnState, settings: RunSettings) -> Trajectory:
    """Integrate ``model`` from ``state0`` over [0, settings.t_end].

    The output grid is the uniform ``settings.dt`` grid when given (for RK4 it is
    also the step, and then required), else the adaptive integrator's own steps.
    """
    method = settings.method
    y0 = state0.y
    info = {"method": method, "order": ORDER[method], **settings.as_dict()}
    start = time.perf_counter()
    status, message, t_fail = OK, "", None
    budget = Budget(settings.step_budget, settings.max_wall_time)
    info.update(max_steps=settings.step_budget, max_wall_time=settings.max_wall_time)
    if method == "RK4":
        grid = settings.output_grid()
        if grid is None:
            from models.column import ParameterError
            raise ParameterError("dt", None, "is required for the fixed-step RK4 integrator")
        # a fixed-step run's length is known: the output-size check of RunSettings bounds
        # it; only the optional wall-clock budget applies
        budget.max_steps = len(grid)
        t, Y = rk4(model.rhs, y0, grid, settings.max_angle, budget)
        if budget.exceeded:
            status, t_fail = BUDGET, float(t[-1])
            message = f"RK4: {budget.exceeded} at t = {t_fail:.6g} s of {settings.t_end:g} s"
    else:
        rtol = settings.rtol if settings.rtol is not None else DEFAULT_RTOL
        atol = settings.atol if settings.atol is not None else DEFAULT_ATOL
        info.update(rtol=rtol, atol=atol)
        rhs = _budgeted(model.rhs, budget)
        try:
            with np.errstate(all="ignore"):
                sol = solve_ivp(rhs, (0.0, settings.t_end), y0, method=method, rtol=rtol,
                                atol=atol, t_eval=settings.output_grid(),
                                events=_bound_events(settings.max_angle, len(y0) // 2) + [budget])
        except _BudgetSpent as exc:   # spent inside one step (rejected steps, a stiff start)
            n = len(y0) // 2
            return Trajectory(t=np.array([0.0]), q=np.array([y0[:n]]), qdot=np.array([y0[n:]]),
                              source=model.name, settings=info, status=BUDGET,
                              message=f"{method}: {exc} at t = {rhs.t_last:.6g} s of "
                              f"{settings.t_end:g} s", t_fail=rhs.t_last,
                              wall_time=time.perf_counter() - start)
        t, Y = sol.t, sol.y.T
        info["steps"] = max(budget.steps, 0)
        if sol.status == 1 and not len(sol.t_events[2]):  # a bound event
            t_ev = min((te[0] for te in sol.t_events if len(te)), default=sol.t[-1])
            status, t_fail = DIVERGED, float(t_ev)
            message = f"angle beyond the bound |q| <= {settings.max_angle:g} rad at t = {t_ev:.6g} s"
        elif sol.status == 1:  # the budget
            status, t_fail = BUDGET, float(sol.t_events[2][0])
            message = f"{method}: {budget.exceeded} at t = {t_fail:.6g} s of {settings.t_end:g} s"
        elif sol.status == -1:
            status, t_fail = FAILED, float(sol.t[-1]) if len(sol.t) else 0.0
            message = f"{method} gave up at t = {t_fail:.6g} s: {sol.message}"
    return finish(model.name, t, Y, settings, info, status, message, t_fail, start)


def finish(source: str, t, Y, settings: RunSettings, info: dict, status: str, message: str,
           t_fail, start: float) -> Trajectory:
    """The ``Trajectory`` of an integrator's raw samples t (m,), Y (m, 2N): cut at the first
    non-finite or out-of-bound sample (then "diverged"), "failed" if an "ok" run ended before
    t_end; wall time counted from ``start`` (``time.perf_counter``). Shared by ``integrate``
    and ``reference.integrate_compiled`` so that both report a run the same way."""
    t, Y, t_bad, reason = truncate_at_first_bad(t, Y, settings.max_angle)
    if t_bad is not None and status in (OK, BUDGET):
        status, t_fail = DIVERGED, t_bad
        message = f"{reason} at t = {t_bad:.6g} s"
    elif status == OK and t[-1] < settings.t_end * (1 - 1e-12):
        status, t_fail = FAILED, float(t[-1])
        message = f"stopped early at t = {t[-1]:.6g} s"
    n = Y.shape[1] // 2
    return Trajectory(t=t, q=Y[:, :n], qdot=Y[:, n:], source=source, settings=info,
                      status=status, message=message, t_fail=t_fail,
                      wall_time=time.perf_counter() - start)


def simulate_model(name: str, params, state0: ColumnState, settings: RunSettings,
                   compiled: bool = False) -> Trajectory:
    """Build the named analytic model for ``params`` and integrate it.

    ``compiled``: a DOP853 run with an output grid goes through the compiled DOP853 of the
    batch integrator (``reference.integrate_compiled``: scipy's algorithm and controller,
    one member) when the model allows it, else -- and by default -- through ``integrate``.
    """
    from models.column import check_state_matches
    from reference.models import get_model
    check_state_matches(params, state0)
    model = get_model(name)(params)
    if compiled:
        from reference.integrate_compiled import integrate_compiled
        traj = integrate_compiled(model, state0, settings)
        if traj is not None:
            return traj
    return integrate(model, state0, settings)
