"""Run settings shared by analytic integrators and engines, validated at construction."""

from __future__ import annotations

import math
from dataclasses import dataclass

from models.column import ParameterError, check_real

#: integrators available for the analytic models
METHODS = ("DOP853", "Radau", "RK45", "RK4")


@dataclass(frozen=True, kw_only=True)
class RunSettings:
    """How long and how finely to simulate.

    t_end     : s, duration (> 0)
    dt        : s, fixed step of fixed-step integrators/engines and the output grid;
                None: the integrator's own grid (adaptive) or the engine's default step
    rtol, atol: tolerances of adaptive integrators/engines; None: the solver's default
    method    : integrator of the analytic models (DOP853, Radau, RK45, RK4)
    max_angle : rad, a run whose |q1| or |q2| exceeds it is stopped as diverged
    """

    t_end: float
    dt: float | None = None
    rtol: float | None = None
    atol: float | None = None
    method: str = "DOP853"
    max_angle: float = math.pi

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
        return {"t_end": self.t_end, "dt": self.dt, "rtol": self.rtol, "atol": self.atol,
                "method": self.method, "max_angle": self.max_angle}
