"""The budget of a whole study: how long it may run and how many units of work it may do.

A study table of a suite may hold, beside its own keys, a ``budget`` table::

    [workprecision.budget]
    max_wall_time = 600      # s of wall clock for the whole study
    max_steps = 40           # units of work: what the study's progress counts (runs, cells, rows)

(a table of its own, so that it never meets a study's own keys -- the [map] study's
``max_steps`` is the step budget of each of its cell runs). ``crossval.studies.tables.
build_study`` takes it out of the study's table (it is not part of the study's config, its
result or its cache key: a study that finishes within its budget gives the same result with
any budget) into ``StudySpec.budget``; ``crossval.executor``
runs the study under ``enforce(budget)``. The budget is checked

* at every unit of work the study reports (``crossval.progress.steps``: each ``step()``
  calls ``checkpoint``), where it ends the study cleanly -- whatever the process or
  thread the study runs in (a pool worker, a Dask worker thread);
* by a timer (SIGALRM) at ``max_wall_time``, where the study runs in a process's main
  thread and no one else uses the alarm: it ends a study between two Python operations
  even inside a loop that reports nothing (a native call running at that moment finishes
  first).

A spent budget raises ``StudyBudgetSpent`` (a ``BaseException``, so no study's own
``except Exception`` can record it as a failure of one run); the executor stores the study
with status "budget" and the message saying which budget, when, and how far the study got
-- exit 1 for the command, never a partial result passed off as whole (the study's result
is None) and never reused from the cache.

A study whose own table does a budget key's job better lists that key in its registry entry
(``crossval.studies.registry.StudyType.budget_replaced``), and ``build_study`` refuses it
when the suite is read, naming the key to use instead. So for ``[map]``: its own
``max_wall_time`` keeps the map computed by then (the other cells "not finished", status
"budget"), where ``[map.budget]`` ``max_wall_time`` would end the study with no map; so
``[map.budget]`` takes ``max_steps`` only.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from dataclasses import dataclass

from models.column import ParameterError

#: the table of a study table that holds its budget, and the keys it may set
BUDGET_TABLE = "budget"
BUDGET_KEYS = ("max_wall_time", "max_steps")
#: the largest budgets accepted (a year of wall clock; 1e12 units of work)
MAX_WALL_TIME = 3.2e7
MAX_STEPS = 10 ** 12


class StudyBudgetSpent(BaseException):
    """A study's budget is spent; the message says which, when, and how far it got."""


@dataclass(frozen=True)
class StudyBudget:
    """max_wall_time: s of wall clock for the whole study (None: none); max_steps: the most
    units of work (``crossval.progress.steps`` units: runs, cells, rows; None: none)."""

    max_wall_time: float | None = None
    max_steps: int | None = None

    def __post_init__(self):
        t, n = self.max_wall_time, self.max_steps
        if t is not None and (isinstance(t, bool) or not isinstance(t, (int, float))
                              or not math.isfinite(t) or not 0 < t <= MAX_WALL_TIME):
            raise ParameterError("max_wall_time", t, f"must be a number of seconds > 0 and "
                                 f"<= {MAX_WALL_TIME:g}")
        if n is not None and (isinstance(n, bool) or not isinstance(n, int)
                              or not 1 <= n <= MAX_STEPS):
            raise ParameterError("max_steps", n, f"must be an integer >= 1 and <= {MAX_STEPS:.0e} "
                                 "(units of the study's work: runs, cells, rows)")
        if t is not None:
            object.__setattr__(self, "max_wall_time", float(t))

    @classmethod
    def from_table(cls, table) -> "StudyBudget | None":
        """The budget of a study's ``budget`` table (None when there is none); unknown keys
        and a value that is not a table are refused (ParameterError naming the key)."""
        if table is None:
            return None
        if not isinstance(table, dict):
            raise ParameterError(BUDGET_TABLE, table, "must be a table with max_wall_time "
                                 "and/or max_steps")
        for key in table:
            if key not in BUDGET_KEYS:
                raise ParameterError(key, table[key], f"unknown key; allowed: "
                                     f"{', '.join(BUDGET_KEYS)}")
        return cls(**table)

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in BUDGET_KEYS if getattr(self, k) is not None}


#: the budget being enforced in this process (one study at a time per process)
_ACTIVE: dict = {"budget": None, "start": 0.0, "units": 0, "unit": "step", "name": ""}


def _progress_text() -> str:
    units = _ACTIVE["units"]
    return f"after {units} {_ACTIVE['unit']}{'' if units == 1 else 's'} of work"


def _spent(why: str) -> StudyBudgetSpent:
    elapsed = time.perf_counter() - _ACTIVE["start"]
    return StudyBudgetSpent(f"study budget spent: {why}, at {elapsed:.3g} s, {_progress_text()}")


def checkpoint(k: int = 1, unit: str = "step") -> None:
    """Count ``k`` units of work of the running study; raise ``StudyBudgetSpent`` once its
    budget is spent. Free when no budget is enforced."""
    budget = _ACTIVE["budget"]
    if budget is None:
        return
    _ACTIVE["units"] += k
    _ACTIVE["unit"] = unit
    if budget.max_steps is not None and _ACTIVE["units"] > budget.max_steps:
        raise _spent(f"max_steps = {budget.max_steps} (units of work)")
    if (budget.max_wall_time is not None
            and time.perf_counter() - _ACTIVE["start"] > budget.max_wall_time):
        raise _spent(f"max_wall_time = {budget.max_wall_time:g} s")


def _alarm(signum, frame):
    budget = _ACTIVE["budget"]
    if budget is not None:
        raise _spent(f"max_wall_time = {budget.max_wall_time:g} s")


@contextlib.contextmanager
def enforce(budget: StudyBudget | None):
    """Run the body (one study) under ``budget`` (module docstring); nothing without one."""
    if budget is None:
        yield
        return
    _ACTIVE.update(budget=budget, start=time.perf_counter(), units=0, unit="step")
    timer = (budget.max_wall_time is not None
             and threading.current_thread() is threading.main_thread()
             and signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, None)
             and signal.getitimer(signal.ITIMER_REAL)[0] == 0.0)
    if timer:
        signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, budget.max_wall_time)
    try:
        yield
    finally:
        if timer:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, signal.SIG_DFL)
        _ACTIVE.update(budget=None)
