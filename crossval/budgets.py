"""Budgets known before a run starts: what a run will cost, checked against what it may spend.

An explicit Runge-Kutta method is stable only while h |lambda| stays inside its stability
region, for every eigenvalue lambda of the Jacobian; so over a run of length t_end it needs
at least ``t_end * |lambda|_max / R`` steps, whatever the tolerance, where R bounds the
extent of the region (DOP853 reaches about 6 on the negative real axis and less along the
imaginary axis; RK45 about 3.3; ``STABILITY_EXTENT`` takes 7 for all, so the estimate is a
LOWER bound of the steps, never more). When that lower bound already exceeds the step
budget, the run can only end in status budget after spending it (a stiff c1 = 1e7, or
m = 1e-6 with k = 1e6, or t_end = 1e300): with the default budget it is refused before it
starts, naming the time scale and what to do instead (a budget the user gives is honoured:
the run ends in status budget). |lambda|_max is taken from the column
linearized about the upright state (``reference.stability.eigenvalues``, damping
included; for N links the chain's), at the run's load.

Memory: ``check_bytes`` refuses an allocation above ``MAX_BYTES`` before it is made, naming
what it would hold.

Wall clock: a single run (``crossval simulate``, ``crossval postflutter``) that is given no
``--max-wall-time`` gets ``DEFAULT_RUN_WALL_TIME``; a whole study gets the budget of its
table (``crossval.study_budget``).
"""

from __future__ import annotations

import math

from models.column import ColumnParams, ParameterError

#: bound of the extent of an explicit method's stability region along any direction
#: (DOP853 ~ 6 on the negative real axis, RK45 ~ 3.3): a lower bound of steps per |lambda| t
STABILITY_EXTENT = 7.0
#: the integrators this applies to (implicit ones -- Radau, BDF, LSODA -- handle stiffness)
EXPLICIT_METHODS = ("DOP853", "RK45", "RK23")
#: the most bytes one array of a command may take (a quarter of this machine's 24 GiB would
#: leave the rest to the other processes; 4 GiB is below that with room)
MAX_BYTES = 4 * 2 ** 30
#: the most links ``crossval stability`` takes: the flutter-load search of an N-link chain
#: solves a 2N x 2N eigenproblem per trial load; measured on this 2-core machine (loaded),
#: one run took 15 s at N = 128, 72 s at N = 256 and 200 s at N = 512 (4.6x, then 2.8x per
#: doubling) -- N = 128 keeps an answer within seconds to a minute
STABILITY_MAX_LINKS = 128


#: s, wall-clock budget of a single run given none. The step budget (1e6 accepted steps of
#: an adaptive run; each engine's step limit for fixed steps) bounds the steps, not what one
#: step costs: this ends what it cannot see -- steps far dearer than measured (a Newton
#: iteration that barely converges, a loop of rejected steps), with status budget and the
#: samples computed so far. Its size: a legitimate run within the step budget costs at most
#: ~6 min on a quiet machine (Pinocchio's 1e6 steps at ~0.36 ms per step, ``crossval bench
#: engines``), ~25 min on a machine 4x slower; 1 h leaves a further factor ~2.5 for a shared
#: machine. A longer run (e.g. Exudyn near its 1e8-step limit) gives --max-wall-time itself.
DEFAULT_RUN_WALL_TIME = 3600.0


def run_wall_time(given: float | None) -> float:
    """The wall-clock budget of a single run: the one given, else DEFAULT_RUN_WALL_TIME."""
    return DEFAULT_RUN_WALL_TIME if given is None else given


def fastest_rate(params: ColumnParams) -> float:
    """|lambda|_max (1/s) of the column linearized about the upright state at its load."""
    import numpy as np
    from reference.stability import eigenvalues      # any column (N, dampers)
    s = np.asarray(eigenvalues(params))
    return float(np.max(np.abs(s))) if s.size and np.all(np.isfinite(s)) else math.inf


def min_explicit_steps(params: ColumnParams, t_end: float) -> float:
    """The least number of steps an explicit method needs over ``t_end`` (module docstring)."""
    return t_end * fastest_rate(params) / STABILITY_EXTENT


def check_step_budget(params: ColumnParams, t_end: float, method: str, max_steps: int,
                      field: str = "t_end") -> None:
    """ParameterError before the run when an explicit ``method`` cannot finish ``t_end``
    within ``max_steps`` steps (``min_explicit_steps``)."""
    if method not in EXPLICIT_METHODS:
        return
    try:
        need = min_explicit_steps(params, t_end)
    except (ImportError, AttributeError, ValueError, ArithmeticError):
        return                                     # no linear model: the budget still holds
    if need > max_steps:
        rate = fastest_rate(params)
        raise ParameterError(field, t_end, f"the column's fastest time scale 1/|lambda| = "
                             f"{1 / rate:.3g} s needs at least {need:.3g} steps of an explicit "
                             f"method ({method}) over {t_end:g} s, above the step budget of "
                             f"{max_steps:g}: give a shorter run, an implicit integrator "
                             "(Radau), or --max-steps to run it into a budget of your own")


def check_bytes(what: str, field: str, value, n_bytes: float) -> None:
    """ParameterError naming ``field`` when ``what`` would take more than MAX_BYTES."""
    if not n_bytes <= MAX_BYTES:
        raise ParameterError(field, value, f"{what} would take {n_bytes / 2 ** 30:.3g} GiB, "
                             f"above the limit of {MAX_BYTES / 2 ** 30:g} GiB per array")
