"""The common result of every analytic model and every engine: a ``Trajectory``.

Angles are always the paper's absolute angles q1, q2 (q1..qN for a chain; rad) from the vertical,
rates in rad/s, time in s. A run that stopped early keeps the samples it had
and says why in ``status`` / ``message`` / ``t_fail``; samples are never padded
with NaN.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.settings import Budget

#: status values
OK = "ok"                # reached t_end
DIVERGED = "diverged"    # non-finite state or angle beyond the stated bound; stopped at t_fail
FAILED = "failed"        # the integrator or engine raised / refused; stopped at t_fail
BUDGET = "budget"        # stopped by its step or wall-clock budget (RunSettings); at t_fail
STATUSES = (OK, DIVERGED, FAILED, BUDGET)
#: statuses of a run that did not finish for a reason other than the column's own motion
FAILURES = (FAILED, BUDGET)


@dataclass(frozen=True)
class Trajectory:
    """Samples of one run.

    t     : (n,) s
    q     : (n, N) rad, absolute angles (q1, ..., qN); N = 2 for the paper's column
    qdot  : (n, N) rad/s
    source: model or engine name ("exact", "paper", "exudyn", ...)
    settings: the resolved settings (dt, rtol, method, ...) as a plain dict
    status: "ok" | "diverged" | "failed" | "budget"; message: why; t_fail: s, or None
    wall_time: s of wall-clock spent in the integrator/engine
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    source: str
    settings: dict = field(default_factory=dict)
    status: str = OK
    message: str = ""
    t_fail: float | None = None
    wall_time: float = 0.0

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        q = _samples(self.q, len(t))
        qd = _samples(self.qdot, len(t))
        if q.shape != qd.shape:
            raise ValueError(f"{self.source}: q {q.shape} and qdot {qd.shape} differ in shape")
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise ValueError(f"{self.source}: trajectory holds non-finite samples; "
                             "truncate at the last finite sample and set status='diverged'")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "qdot", qd)

    @property
    def ok(self) -> bool:
        return self.status == OK

    @property
    def y(self) -> np.ndarray:
        """(n, 2N) samples of [q1..qN, q1dot..qNdot]."""
        return np.hstack([self.q, self.qdot])

    @property
    def n_links(self) -> int:
        return self.q.shape[1]

    def csv_header(self) -> str:
        """``t,q1,...,qN,q1dot,...,qNdot``."""
        return csv_header(self.n_links)

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write ``t,q1,...,qN,q1dot,...,qNdot`` atomically (temp file + rename)."""
        data = np.column_stack([self.t, self.q, self.qdot])
        atomic_write(Path(path), lambda fh: np.savetxt(
            fh, data, delimiter=",", header=self.csv_header(), comments="", fmt="%.17g"))


def csv_header(n_links: int) -> str:
    """``t,q1,...,qN,q1dot,...,qNdot`` (N = 2: ``t,q1,q2,q1dot,q2dot``)."""
    return ",".join(["t"] + [f"q{i}" for i in range(1, n_links + 1)]
                    + [f"q{i}dot" for i in range(1, n_links + 1)])


def _samples(a, n: int) -> np.ndarray:
    """(n, N) float samples; a flat array is split into n rows (N = 2 when there are none)."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 2 and a.shape[0] == n:
        return a
    return a.reshape(n, -1) if n else a.reshape(0, 2)


def atomic_write(path: Path, writer, mode: str = "w", root=None) -> None:
    """Call ``writer(fh)`` on a temp file in ``path``'s folder, then rename it onto ``path``.

    A crash or Ctrl-C never leaves a half-written ``path``; no link is followed and nothing
    but a regular file is replaced (``crossval.paths.safe_atomic_write``, which this is).
    """
    from crossval.paths import safe_atomic_write
    safe_atomic_write(path, writer, mode=mode, root=root)


def bad_state_reason(y, max_angle: float) -> str:
    """Why one state [q1..qN, q1dot..qNdot] may not be kept: "non-finite state", "angle
    beyond the bound |q| <= max_angle rad", or "" when it is good. The per-step form of
    ``truncate_at_first_bad`` for engines that stop stepping at the first bad state."""
    if not all(math.isfinite(v) for v in y):
        return "non-finite state"
    if any(abs(v) > max_angle for v in y[: len(y) // 2]):
        return f"angle beyond the bound |q| <= {max_angle:g} rad"
    return ""


def _quick_good_state(n_q: int, max_angle: float):
    """``good(y)``: the per-step test of a fixed-step record loop, True exactly when
    ``bad_state_reason(y, max_angle)`` is "" (every |q_i| <= max_angle, which NaN fails,
    and every rate finite), written out for the two-bar column (the caller asks
    ``bad_state_reason`` for the reason of a state it fails)."""
    isfinite = math.isfinite
    lo, hi = -max_angle, max_angle
    if n_q == 2:
        return lambda y: lo <= y[0] <= hi and lo <= y[1] <= hi and isfinite(y[2]) and isfinite(y[3])
    return lambda y: all(lo <= v <= hi for v in y[:n_q]) and all(map(isfinite, y[n_q:]))


class FixedStepRecorder:
    """The record loop of an engine that steps on its output grid (MuJoCo, PyBullet, Drake).

    ``run(read, advance)``: at each grid time t_i, ``read()`` gives the absolute state
    [q1..qN, q1dot..qNdot]; a bad state (``bad_state_reason``) stops the run "diverged" at
    t_i, else it is kept; then the optional wall-clock budget of ``settings`` is checked
    (status "budget" at t_i) and ``advance(i)`` steps the engine from t_i to t_(i+1). An
    engine error raised by ``read`` or ``advance`` is the caller's to catch; ``failed``
    records it ("failed" after the last kept sample). ``trajectory`` returns what was kept.

    Arrays: ``Y`` (len(grid), 2N), its first ``filled`` rows kept.
    """

    def __init__(self, name: str, grid: np.ndarray, n_links: int, settings):
        self.name, self.grid, self.n_links, self.settings = name, grid, n_links, settings
        self.Y = np.empty((len(grid), 2 * n_links))
        self.filled, self.status, self.message, self.t_fail = 0, OK, "", None
        self.budget = Budget.of(settings, max_steps=2**62)  # steps known: the wall budget only
        self.start = time.perf_counter()

    def run(self, read, advance) -> None:
        grid, n, Y = self.grid, len(self.grid), self.Y
        max_angle, n_q = self.settings.max_angle, self.n_links
        good = _quick_good_state(n_q, max_angle)
        # without a wall-clock budget the step budget (2**62) cannot be spent: not counted
        timed = self.budget.max_wall_time is not None
        for i in range(n):
            y = read()
            if not good(y):
                self.status, self.t_fail = DIVERGED, float(grid[i])
                self.message = f"{bad_state_reason(y, max_angle)} at t = {grid[i]:.6g} s"
                return
            Y[i] = y
            self.filled = i + 1
            if i == n - 1:
                return
            if timed and self.budget.spent(grid[i]):
                self.status, self.t_fail = BUDGET, float(grid[i])
                self.message = (f"{self.name}: {self.budget.exceeded} at t = {grid[i]:.6g} s "
                                f"of {self.settings.t_end:g} s")
                return
            advance(i)

    def run_chunks(self, advance_many, chunk: int) -> None:
        """The record loop of an engine that steps many grid intervals in one native call.

        ``advance_many(i, k)`` steps the engine from t_i over the next ``k`` grid intervals
        and returns their end states, an array (k, 2N) of [q1..qN, q1dot..qNdot] at
        t_(i+1) .. t_(i+k); the first state is ``self.first``-row, set by the caller with
        ``start(y0)``. The bad-state check (``first_bad_sample``, the same reasons as
        ``bad_state_reason``) runs on each returned chunk: a run that leaves the bounds is
        cut at the first bad sample -- the same samples, status and t_fail as ``run``, which
        checks every step -- and stops stepping within ``chunk`` steps of it. The
        wall-clock budget is checked once per chunk (status "budget" at the last kept
        sample's time)."""
        grid, n = self.grid, len(self.grid)
        i = self.filled - 1                      # the last kept sample
        while i < n - 1:
            if self.budget.spent(grid[i]):
                self.status, self.t_fail = BUDGET, float(grid[i])
                self.message = (f"{self.name}: {self.budget.exceeded} at t = {grid[i]:.6g} s "
                                f"of {self.settings.t_end:g} s")
                return
            k = min(chunk, n - 1 - i)
            y = advance_many(i, k)
            if not self.keep(y):
                return
            i += k

    def keep(self, y) -> bool:
        """Append the samples y (k, 2N) after the kept ones, cut at the first bad one
        (status "diverged" at its time); False when the run stopped there."""
        j, reason = first_bad_sample(y, self.settings.max_angle)
        good = len(y) if j is None else j
        self.Y[self.filled:self.filled + good] = y[:good]
        self.filled += good
        if j is not None:
            t = self.grid[self.filled]
            self.status, self.t_fail = DIVERGED, float(t)
            self.message = f"{reason} at t = {t:.6g} s"
            return False
        return True

    def failed(self, engine_label: str, exc: BaseException) -> None:
        self.status = FAILED
        self.t_fail = float(self.grid[self.filled - 1]) if self.filled else 0.0
        self.message = f"{engine_label} error after t = {self.t_fail:.6g} s: {exc}"

    def trajectory(self, info: dict) -> "Trajectory":
        k, n = self.filled, self.n_links
        return Trajectory(t=self.grid[:k], q=self.Y[:k, :n], qdot=self.Y[:k, n:],
                          source=self.name, settings=info, status=self.status,
                          message=self.message, t_fail=self.t_fail,
                          wall_time=time.perf_counter() - self.start)


def first_bad_sample(y, max_angle: float) -> tuple[int | None, str]:
    """(index, reason) of the first non-finite or out-of-bound sample of y (m, 2N), or
    (None, "") when every sample is good."""
    y = np.asarray(y, dtype=float)
    finite = np.all(np.isfinite(y), axis=1)
    n = y.shape[1] // 2
    inside = np.all(np.abs(np.where(finite[:, None], y[:, :n], 0.0)) <= max_angle, axis=1)
    good = finite & inside
    if good.all():
        return None, ""
    i = int(np.argmin(good))
    return i, ("non-finite state" if not finite[i]
               else f"angle beyond the bound |q| <= {max_angle:g} rad")


def truncate_at_first_bad(t, y, max_angle: float):
    """Split raw samples t (m,), y (m, 2N) at the first non-finite or out-of-bound sample.

    Returns (t_good, y_good, t_fail or None, reason).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    i, reason = first_bad_sample(y, max_angle)
    if i is None:
        return t, y, None, ""
    return t[:i], y[:i], float(t[i]), reason
