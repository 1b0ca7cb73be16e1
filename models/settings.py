"""Run settings shared by analytic integrators and engines, validated at construction."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from models.column import ParameterError, check_real

#: integrators available for the analytic models
METHODS = ("DOP853", "Radau", "RK45", "RK4")

#: step budget of an adaptive run when the settings give none: a run that needs more ends
#: with status "budget" (not a hang). The default suite and its studies need at most ~6e4
#: accepted steps per run (Radau at rtol 1e-13 over 10 s); 1e6 leaves a factor ~15 and
#: bounds a run of the fastest valid column (f or 1/T large) to a few minutes.
DEFAULT_MAX_STEPS = 1_000_000

#: most values (samples x columns, float64) one run may output: 5e7 values = 400 MB;
#: checked before anything is allocated
MAX_OUTPUT_VALUES = 50_000_000
#: columns of a stored trajectory: t, q1, q2, q1dot, q2dot
OUTPUT_COLUMNS = 5


def check_output_size(field: str, value, n_samples: float, n_columns: int = OUTPUT_COLUMNS,
                      what: str = "output samples") -> None:
    """Refuse an output of ``n_samples`` x ``n_columns`` values beyond MAX_OUTPUT_VALUES
    (ParameterError naming ``field``), before anything is allocated."""
    total = n_samples * n_columns
    if not math.isfinite(total) or total > MAX_OUTPUT_VALUES:
        raise ParameterError(field, value, f"gives {n_samples:.3g} {what} x {n_columns} columns "
                             f"= {total:.3g} values, above the output limit of "
                             f"{MAX_OUTPUT_VALUES:.3g} values ({8 * MAX_OUTPUT_VALUES / 1e6:.0f} "
                             f"MB of float64); raise dt or shorten t_end")


class Budget:
    """Step and wall-clock budget of one run, and the terminal event that enforces it.

    ``solve_ivp`` calls each event once per accepted step (plus the root search on the
    dense output once it has changed sign): ``event`` counts those step calls and, when
    the budget is spent, returns ``t_stop - t`` from then on, with t_stop the time of the
    step that spent it -- a sign change the root search locates at t_stop exactly, so the
    run ends there with the samples it had (status "budget", never a hang).
    """

    terminal = True
    direction = -1

    def __init__(self, max_steps: int, max_wall_time: float | None):
        self.max_steps, self.max_wall_time = int(max_steps), max_wall_time
        self.steps = -1                      # the first call is solve_ivp's at t0
        self.start = time.perf_counter()
        self.t_stop: float | None = None
        self.exceeded = ""                   # "" or why the budget is spent

    @classmethod
    def of(cls, settings: "RunSettings", max_steps: int | None = None) -> "Budget":
        """The budget of ``settings`` (``max_steps`` overrides its step budget)."""
        return cls(settings.step_budget if max_steps is None else max_steps,
                   settings.max_wall_time)

    def spent(self, t: float) -> bool:
        """Count one step ending at ``t``; True (and ``exceeded`` set) once the budget is spent."""
        if self.t_stop is not None:
            return True
        self.steps += 1
        if self.steps > self.max_steps:
            self.exceeded = f"step budget of {self.max_steps} steps spent"
        elif (self.max_wall_time is not None
              and time.perf_counter() - self.start > self.max_wall_time):
            self.exceeded = f"wall-clock budget of {self.max_wall_time:g} s spent"
        else:
            return False
        self.t_stop = float(t)
        return True

    def __call__(self, t, y):
        """The event function (solve_ivp reads ``terminal`` and ``direction`` from it)."""
        if self.t_stop is None and not self.spent(t):
            return 1.0
        return self.t_stop - t


@dataclass(frozen=True, kw_only=True)
class RunSettings:
    """How long and how finely to simulate.

    t_end     : s, duration (> 0)
    dt        : s, fixed step of fixed-step integrators/engines and the output grid;
                None: the integrator's own grid (adaptive) or the engine's default step
    rtol, atol: tolerances of adaptive integrators/engines; None: the solver's default
    method    : integrator of the analytic models (DOP853, Radau, RK45, RK4)
    max_angle : rad, a run whose |q1| or |q2| exceeds it is stopped as diverged
    max_steps : step budget of an adaptive run (accepted steps); None: DEFAULT_MAX_STEPS
    max_wall_time: s, optional wall-clock budget of a run; None: none
    A run beyond either budget ends with status "budget" (``models.trajectory.BUDGET``).
    The output grid (t_end / dt + 1 samples) is checked against MAX_OUTPUT_VALUES here.
    """

    t_end: float
    dt: float | None = None
    rtol: float | None = None
    atol: float | None = None
    method: str = "DOP853"
    max_angle: float = math.pi
    max_steps: int | None = None
    max_wall_time: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "t_end", check_real("t_end", self.t_end, lower=0.0, unit="s"))
        if self.dt is not None:
            dt = check_real("dt", self.dt, lower=0.0, unit="s")
            if dt > self.t_end:
                raise ParameterError("dt", self.dt, f"must be > 0 and <= t_end = {self.t_end:g} s")
            object.__setattr__(self, "dt", dt)
        if self.rtol is not None:
            object.__setattr__(self, "rtol", check_real("rtol", self.rtol, lower=0.0, upper=0.1))
        if self.atol is not None:
            object.__setattr__(self, "atol", check_real("atol", self.atol, lower=0.0, upper=0.1))
        if self.method not in METHODS:
            raise ParameterError("method", self.method, f"must be one of {', '.join(METHODS)}")
        object.__setattr__(self, "max_angle",
                           check_real("max_angle", self.max_angle, lower=0.0, unit="rad"))
        if self.max_steps is not None:
            n = check_real("max_steps", self.max_steps, lower=1.0, strict=False, upper=1e12)
            if n != int(n):
                raise ParameterError("max_steps", self.max_steps,
                                     "must be an integer >= 1 and <= 1e+12")
            object.__setattr__(self, "max_steps", int(n))
        if self.max_wall_time is not None:
            object.__setattr__(self, "max_wall_time", check_real(
                "max_wall_time", self.max_wall_time, lower=0.0, unit="s"))
        if self.dt is not None:
            check_output_size("dt", self.dt, self.t_end / self.dt + 1.0)

    @property
    def step_budget(self) -> int:
        """The step budget in force: ``max_steps`` or DEFAULT_MAX_STEPS."""
        return DEFAULT_MAX_STEPS if self.max_steps is None else self.max_steps

    def output_grid(self):
        """Uniform grid 0, dt, 2 dt, ..., t_end (t_end included) or None."""
        import numpy as np
        if self.dt is None:
            return None
        n = int(math.floor(self.t_end / self.dt + 1e-9))
        t = np.arange(n + 1) * self.dt
        if self.t_end - t[-1] > 1e-12 * self.t_end:
            t = np.append(t, self.t_end)
        return t

    def as_dict(self) -> dict:
        d = {"t_end": self.t_end, "dt": self.dt, "rtol": self.rtol, "atol": self.atol,
             "method": self.method, "max_angle": self.max_angle}
        # the budgets only when set, so that the content (and hashes) of settings without
        # them stay what they were
        if self.max_steps is not None:
            d["max_steps"] = self.max_steps
        if self.max_wall_time is not None:
            d["max_wall_time"] = self.max_wall_time
        return d
