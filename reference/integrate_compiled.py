"""One analytic-model run through the compiled DOP853 of the batch integrator.

``integrate_compiled(model, state0, settings)`` is ``reference.integrate.integrate`` for a
DOP853 run with an output grid (``settings.dt``), computed by the numba kernel of
``reference._batch_numba`` on one member instead of by ``scipy.integrate.solve_ivp``
with the model's Python right-hand side. Why: a suite's analytic runs (``crossval run``,
the golden figures) spent most of their time in that Python right-hand side (~10^4
evaluations per simulated second); the kernel is the same algorithm -- scipy's tableau,
initial step, error norm, step-size controller, dense output and bound event -- compiled,
~100x less time per run. It is not bit for bit the same run: the kernel sums the stages
in another order and evaluates the model's terms through numba's math, so trajectories
agree within round-off carried by the error control, ~1e-13 to 1e-11 rad over 10 s at
rtol 1e-10 (``tests/test_integrate_compiled.py`` measures it against ``integrate``).

Same statuses and messages as ``integrate`` (``reference.integrate.finish``): "diverged"
at the bound event's root or the first non-finite / out-of-bound sample, "budget" when
the step budget (accepted steps) or the wall-clock budget is spent (samples kept),
"failed" when the step size underflows. One difference in the step budget: the kernel
stops after its ``step_budget``-th accepted step, ``integrate`` one step later (its event
sees the step that exceeds the budget).

Returns None -- the caller then runs ``integrate`` -- for any run the kernel does not
compute as ``integrate`` would (``compiled_reason`` says why): another method, no output
grid, a wall-clock budget below ``MIN_WALL_BUDGET`` (``integrate`` checks the clock at
every right-hand side evaluation; the kernel's timer thread could not stop a run shorter
than its own start-up), numba missing, a chain (N != 2) or the general column (the kernel holds the paper
column's constants 3, 1, 2), a model whose ``rhs`` or ``residual`` is not the closed form
of ``TwoBarColumnModel`` (a subclass or an in-process replacement: those run as written),
or terms numba cannot compile. A coefficient changed in-process (e.g.
``reference.models.paper.FOLLOWER_CUBE``) is compiled in (``_batch_numba.term_key``).
"""

from __future__ import annotations

import time

import numpy as np

from models.column import ColumnState
from models.settings import RunSettings
from models.trajectory import BUDGET, DIVERGED, FAILED, OK, Trajectory
from reference.dop853 import CODE_BUDGET, CODE_DIVERGED, CODE_FAILED
from reference.integrate import DEFAULT_ATOL, DEFAULT_RTOL, ORDER, finish
from reference.models.base import CLOSED_FORM, COEFFICIENTS, TwoBarColumnModel

#: s: the smallest wall-clock budget the kernel is trusted to keep. Its budget is a flag
#: raised by a timer thread (``_batch_numba.run``) that wakes up ~3-4 ms late on a loaded
#: machine (measured) and cannot stop a run shorter than that; ``integrate`` reads the
#: clock at every evaluation. From 1 s the lateness is < 0.5 % of the budget; a smaller
#: budget (a test's 1e-9 s) goes through ``integrate``
MIN_WALL_BUDGET = 1.0
#: the message of solve_ivp's DOP853 when the step size underflows (as ``integrate`` reports)
STEP_UNDERFLOW = "Required step size is less than spacing between numbers."


def compiled_reason(model, settings: RunSettings) -> str | None:
    """Why the run of ``model`` under ``settings`` does not go through the compiled DOP853
    (None: it does)."""
    if settings.method != "DOP853":
        return f"method {settings.method} (the kernel is DOP853)"
    if settings.dt is None:
        return "no output grid (dt): the solver's own steps are the output"
    if settings.max_wall_time is not None and settings.max_wall_time < MIN_WALL_BUDGET:
        return (f"a wall-clock budget below {MIN_WALL_BUDGET:g} s: integrate checks it at every "
                "evaluation, the kernel's timer thread only after its own start-up")
    if not isinstance(model, TwoBarColumnModel):
        return f"{type(model).__name__} is not a TwoBarColumnModel"
    if model.chain is not None or model.params.N != 2:
        return f"a chain of N = {model.params.N} links"
    if model.params.general:
        return "the general column (the kernel holds the paper column's constants)"
    for name, fn in CLOSED_FORM.items():
        if getattr(type(model), name) is not fn or name in vars(model):
            return f"{type(model).__name__}.{name} is not the closed form of TwoBarColumnModel"
    try:
        import numba  # noqa: F401
    except ImportError:
        return "numba is not installed"
    return None


def integrate_compiled(model, state0: ColumnState, settings: RunSettings) -> Trajectory | None:
    """``reference.integrate.integrate(model, state0, settings)`` through the compiled DOP853
    (see the module docstring), or None when ``compiled_reason`` names a reason."""
    if compiled_reason(model, settings) is not None:
        return None
    from numba.core.errors import NumbaError

    from reference import _batch_numba as bn
    cls = type(model)
    rtol = settings.rtol if settings.rtol is not None else DEFAULT_RTOL
    atol = settings.atol if settings.atol is not None else DEFAULT_ATOL
    max_steps, max_wall_time = settings.step_budget, settings.max_wall_time
    grid = settings.output_grid()
    start = time.perf_counter()
    try:
        # the kernel specialized on the model's terms when it costs no compile here (on disk,
        # reference.kernel_cache), else the generic one through the terms' cfuncs
        y, n, code, t_fail, nfev, n_steps = bn.run(
            cls, state0.y[None, :], np.array([[getattr(model, w) for w in COEFFICIENTS]]),
            grid, np.array([rtol]), np.array([atol]), settings.max_angle, threads=1,
            specialize=bn.is_specialized(cls), max_steps=max_steps, max_wall_time=max_wall_time)
    except NumbaError:            # terms numba cannot compile: integrate runs them as written
        return None
    k, code, t_stop = int(n[0]), int(code[0]), float(t_fail[0])
    info = {"method": "DOP853", "order": ORDER["DOP853"], **settings.as_dict(),
            "max_steps": max_steps, "max_wall_time": max_wall_time, "rtol": rtol, "atol": atol,
            "steps": int(n_steps[0]), "nfev": int(nfev[0]), "backend": "numba"}
    status, message, t_end = OK, "", settings.t_end
    if code == CODE_DIVERGED:
        status, message = DIVERGED, (f"angle beyond the bound |q| <= {settings.max_angle:g} "
                                     f"rad at t = {t_stop:.6g} s")
    elif code == CODE_BUDGET:
        why = (f"step budget of {max_steps} steps spent" if n_steps[0] >= max_steps else
               f"wall-clock budget of {max_wall_time:g} s spent")
        status, message = BUDGET, f"DOP853: {why} at t = {t_stop:.6g} s of {t_end:g} s"
    elif code == CODE_FAILED:
        status, message = FAILED, f"DOP853 gave up at t = {t_stop:.6g} s: {STEP_UNDERFLOW}"
    else:
        t_stop = None
    return finish(model.name, grid[:k], y[0, :k], settings, info, status, message, t_stop,
                  start)
