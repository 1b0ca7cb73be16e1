"""The linear map of an engine's steps about the upright equilibrium, measured from the engine.

For a fixed-step engine the state after K steps of size h from y0 is Phi(y0); for an adaptive
engine (or an analytic model) Phi is its flow over a window of length w = K h at its tolerance
(K = 1 there). The upright column y = 0 is an equilibrium of every engine, so Phi(0) = 0 and
the linear map is its Jacobian, measured by central differences of the engine's own runs:

    S[:, j] = (Phi(+eps_j e_j) - Phi(-eps_j e_j)) / (2 eps_j)        (SM1)

with eps_j = eps (angles, rad) and eps / T (rates, rad/s), T = sqrt(m L^2 / k), so both
halves of the state are perturbed alike. Only the engine's own stepping runs: its
``simulate``, or for MuJoCo and PyBullet the step hook of their build classes (``_Hook``: one
build per map, the same calls as ``simulate``, checked bit for bit). The engine is never
given an equation.

Choice of eps (round-off / truncation balance). Phi is odd (the column is symmetric about
the vertical: Phi(-y) = -Phi(y)), so the central difference cancels every even term and its
truncation error is the cubic term, relative c3 eps^2 with c3 ~ 1/6 (sin q = q - q^3/6, the
follower direction likewise). Richardson in eps, S = (4 S(eps/2) - S(eps)) / 3, removes it
too, leaving c5 eps^4 (c5 ~ 1/120). Round-off: the engines carry positions of size L (body
origins, site positions) and the follower direction from their differences, so a
perturbation eps is resolved to ~eta / eps relative, eta = u = 1.1e-16 for a step computed
to round-off. Engines whose step solves a nonlinear system to a tolerance (Exudyn's Newton:
absolute residual ``NEWTON_ATOL`` = 1e-10, read from the engine class) resolve it only to
eta = that tolerance: their map stops being linear below ~1e-4 rad (measured: Exudyn's growth
rates at F = 150 N move by 2e-5 1/s between eps = 1e-4 and 1e-5 without Richardson, and by
4e-10 with its Newton tolerance set to 1e-14). The sum c5 eps^4 + eta / eps is smallest at

    eps* = (eta / (4 c5))^(1/5) = (30 eta)^(1/5):  1.3e-3 rad (eta = u), 0.020 rad (1e-10),

with an error ~ 1e-13 (eta = u) and ~ 6e-9 (1e-10) in the map's entries (``default_eps``).
Without Richardson the optimum would be eps = (3 u)^(1/3) ~ 7e-6 with an error ~ 3e-11,
measured as a common bias of +7e-12 on every engine's flutter load: Richardson is worth its
second set of runs. ``tests/test_boundaries_fast.py`` shows the eigenvalues converge in eps.

Choice of K (the window w = K h). The growth rate is sigma = ln|mu| / w, so an error delta in
the map's entries gives an error ~ delta / w in sigma: a long window is better, as long as
the fastest mode's phase omega_max w stays below pi (the principal logarithm must not alias
it onto a slower one) and the motion stays linear (it does: the map is of a linear
perturbation). The cost of a map is 8N runs of K steps, so w is no longer than the error
needs: with the map's error ~1e-13 (eta = u) a phase omega_max w = 0.25 rad gives sigma to
~1e-13 / 0.014 s ~ 1e-11 1/s; an engine resolved to a Newton tolerance (~6e-9) takes 1 rad
(``PHASE_PER_WINDOW``). omega_max comes from the column's linear frequencies (a choice of K
only; the map itself is the engine's).

Shapes: states y are (2N,) = [q1..qN, q1dot..qNdot] in the paper's absolute angles; S is
(2N, 2N); eigenvalues (2N,).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from models.column import ColumnParams, ColumnState
from models.settings import RunSettings

#: smallest atol handed to an adaptive engine (Exudyn's DOPRI5 refuses less: its steps
#: hit round-off first)
ATOL_MIN = 1.0e-14
#: unit round-off of float64
UNIT_ROUNDOFF = 1.1e-16
#: phase of the fastest linear mode over one window (rad), for a step resolved to round-off
#: and to a Newton tolerance: < pi, so no aliasing (module docstring)
PHASE_PER_WINDOW = {"roundoff": 0.25, "newton": 1.0}
#: analytic models are measured with this integrator and tolerance (adaptive flow map)
MODEL_METHOD, MODEL_RTOL = "DOP853", 1.0e-12


class StepMapError(RuntimeError):
    """An engine run of the finite differences did not finish (its status and message)."""


def fastest_frequency(params: ColumnParams) -> float:
    """Largest |Im s| (rad/s) of the column's linear eigenvalues at F = 0 and at ``params``'
    load (both: the highest frequency falls towards flutter); used only to choose K."""
    from reference.continuum.chain import eigenvalues_si
    return float(max(np.max(np.abs(eigenvalues_si(params.with_(F=0.0)).imag)),
                     np.max(np.abs(eigenvalues_si(params).imag))))


def window(params: ColumnParams, dt: float | None, kind: str = "roundoff") -> tuple[float, int]:
    """(w, K): the window length (s) and steps per window; K = 1 for adaptive runs (dt None);
    kind: "roundoff" or "newton" (``Stepper.window_kind``)."""
    w = PHASE_PER_WINDOW[kind] / fastest_frequency(params)
    if dt is None:
        return w, 1
    K = max(1, int(math.floor(w / dt)))
    return K * dt, K


@dataclass(frozen=True)
class Stepper:
    """How one simulator is run for the finite differences.

    name: a model (``exact``, ...) or engine name; integrator: the engine's integrator (None:
    its default); dt: fixed step (s) or None for an adaptive engine / model; rtol: tolerance
    of an adaptive one (None: its default; models: MODEL_RTOL).
    """

    name: str
    integrator: str | None = None
    dt: float | None = None
    rtol: float | None = None

    def engine(self):
        from models.engines import get_engine
        from reference.models import MODELS
        if self.name in MODELS:
            return None
        cls = get_engine(self.name)
        return cls(integrator=self.integrator) if cls.integrators else cls()

    @property
    def fixed(self) -> bool:
        eng = self.engine()
        return eng is not None and eng.step_kind == "fixed"

    def resolved_dt(self) -> float | None:
        eng = self.engine()
        if eng is None or eng.step_kind != "fixed":
            return None
        return self.dt if self.dt is not None else eng.default_dt

    def resolved_rtol(self) -> float | None:
        eng = self.engine()
        if eng is None:
            return self.rtol or MODEL_RTOL
        if eng.step_kind == "fixed":
            return None
        return self.rtol or eng.default_rtol

    def noise_floor(self) -> float:
        """eta: the relative resolution of the engine's step, u, or the absolute Newton
        tolerance of an implicit engine's step (class data ``NEWTON_ATOL``)."""
        eng = self.engine()
        tol = getattr(type(eng), "NEWTON_ATOL", None) if eng is not None else None
        return max(UNIT_ROUNDOFF, tol or 0.0)

    def default_eps(self) -> tuple[float, bool]:
        """(eps, richardson): eps* = (30 eta)^(1/5) with Richardson in eps (module docstring)."""
        return (30.0 * self.noise_floor()) ** 0.2, True

    @property
    def window_kind(self) -> str:
        return "roundoff" if self.noise_floor() < 1e-15 else "newton"

    def sigma_resolution(self, params: ColumnParams) -> float:
        """The error (1/s) of a growth rate from the map, x 10: (eta / eps + truncation) / w,
        truncation eps^2 / 6 (or eps^4 / 120 with Richardson); at least 1e-8."""
        eps, rich = self.default_eps()
        trunc = eps**4 / 120 if rich else eps**2 / 6
        w, _ = window(params, self.resolved_dt(), self.window_kind)
        return max(1e-8, 10 * (self.noise_floor() / eps + trunc) / w)

    def label(self) -> str:
        eng = self.engine()
        integ = self.integrator or (eng.default_integrator if eng is not None else MODEL_METHOD)
        return f"{self.name}/{integ}" if integ else self.name

    def run(self, params: ColumnParams, y0: np.ndarray, t_end: float, eps: float) -> np.ndarray:
        """The state (2N,) after ``t_end`` s from ``y0`` (raises StepMapError if the run failed).

        Adaptive runs get atol = rtol x eps x 1e-2 (at least ATOL_MIN): the error control
        then sees the perturbation, not the engine's default atol (sized for 0.1 rad)."""
        from reference.integrate import simulate_model
        from reference.models import MODELS
        state = ColumnState.from_y(np.asarray(y0, dtype=float))
        dt = self.resolved_dt()
        if self.name in MODELS:
            rtol = self.resolved_rtol()
            settings = RunSettings(t_end=t_end, dt=t_end, rtol=rtol, atol=rtol * eps * 1e-2,
                                   method=MODEL_METHOD)
            traj = simulate_model(self.name, params, state, settings)
        else:
            eng = self.engine()
            if dt is None:
                rtol = self.resolved_rtol()
                settings = RunSettings(t_end=t_end, dt=t_end, rtol=rtol,
                                       atol=max(ATOL_MIN, rtol * eps * 1e-2))
            else:
                settings = RunSettings(t_end=t_end, dt=dt)
            traj = eng.simulate(params, state, settings)
        if not traj.ok:
            raise StepMapError(f"{self.label()}: {traj.status} ({traj.message})")
        if abs(traj.t[-1] - t_end) > 1e-9 * t_end:
            raise StepMapError(f"{self.label()}: ended at t = {traj.t[-1]:g}, not {t_end:g} s")
        return traj.y[-1].copy()


class _Hook:
    """The step hook of an engine build that offers one (MuJoCo's ``MujocoColumnBuild``,
    PyBullet's ``PyBulletColumnBuild``: ``set_state``, the engine's own step, and the state
    read back): one build per map instead of one per run. It steps exactly as the engine's
    ``simulate`` does (same calls in the same order; ``tests/test_boundaries_fast.py``
    checks the two give the same bits)."""

    def __init__(self, stepper: "Stepper", params: ColumnParams, dt: float):
        self.name, self.dt = stepper.name, dt
        state = ColumnState.from_y(np.zeros(2 * params.N))
        eng = stepper.engine()
        if self.name == "mujoco":
            from models.engines.mujoco_column import MujocoColumnBuild
            self.build = MujocoColumnBuild(params, state, dt, eng.integrator, eng.tip_load,
                                           follower_path=eng.follower_path)
        else:
            from models.engines.pybullet_column import PyBulletColumnBuild
            self.build = PyBulletColumnBuild(params, state, dt, eng.tip_load)

    def run(self, y0: np.ndarray, K: int) -> np.ndarray:
        b = self.build
        b.set_state(ColumnState.from_y(y0))
        if self.name == "mujoco":
            for _ in range(K):
                b.step()
            return np.asarray(b.absolute_state(), dtype=float)
        n = len(y0) // 2
        for i in range(K):
            theta, _ = b.joint_state()
            b.apply_loads(theta)
            b.step(self.dt, self.dt)
        return np.asarray(b.absolute_state() if n == 2 else
                          np.concatenate([np.cumsum(b.joint_state()[0]),
                                          np.cumsum(b.joint_state()[1])]), dtype=float)

    def close(self):
        if self.name == "pybullet":
            self.build.close()


#: engines whose build class offers a step hook (``_Hook``)
HOOKED = ("mujoco", "pybullet")


@dataclass(frozen=True)
class StepMap:
    """The measured linear map of one window.

    matrix: (2N, 2N), y(w) = matrix @ y(0); window: w (s); steps: K; eps: angle perturbation
    (rad); source: the stepper's label.
    """

    matrix: np.ndarray
    window: float
    steps: int
    eps: float
    source: str
    load: float = field(default=float("nan"))

    @property
    def multipliers(self) -> np.ndarray:
        """Eigenvalues mu (2N,) of the map, sorted by argument then modulus."""
        mu = np.linalg.eigvals(self.matrix)
        return mu[np.lexsort((np.abs(mu), np.angle(mu)))]

    @property
    def rates(self) -> np.ndarray:
        """Numerical eigenvalues lambda = ln(mu) / w (1/s), (2N,): Re = sigma_num = ln|mu| / w,
        Im = the numerical frequency (principal branch: |Im| < pi / w)."""
        mu = self.multipliers
        return np.log(mu.astype(complex)) / self.window


def measure(stepper: Stepper, params: ColumnParams, *, eps: float | None = None,
            richardson: bool | None = None,
            window_steps: tuple[float, int] | None = None, hook: bool = True) -> StepMap:
    """The linear map (SM1) of ``stepper`` about y = 0 at ``params`` (its load F); eps and
    richardson default to ``Stepper.default_eps``; hook=False runs every perturbation
    through ``simulate`` even where the engine offers a step hook."""
    e0, r0 = stepper.default_eps()
    eps = e0 if eps is None else eps
    richardson = r0 if richardson is None else richardson
    if richardson:
        a = _measure(stepper, params, eps, window_steps, hook)
        b = _measure(stepper, params, eps / 2, window_steps, hook)
        return StepMap((4 * b.matrix - a.matrix) / 3, a.window, a.steps, eps, a.source, a.load)
    return _measure(stepper, params, eps, window_steps, hook)


def _measure(stepper, params, eps, window_steps, hook: bool = True) -> StepMap:
    n = params.N
    dt = stepper.resolved_dt()
    w, K = window_steps or window(params, dt, stepper.window_kind)
    T = params.time_scale
    S = np.empty((2 * n, 2 * n))
    h = _Hook(stepper, params, dt) if hook and dt is not None and stepper.name in HOOKED else None
    try:
        for j in range(2 * n):
            e = eps if j < n else eps / T
            y = np.zeros(2 * n)
            y[j] = e
            if h is not None:
                plus, minus = h.run(y, K), h.run(-y, K)
                if not (np.all(np.isfinite(plus)) and np.all(np.isfinite(minus))):
                    raise StepMapError(f"{stepper.label()}: non-finite state after {K} steps")
            else:
                plus = stepper.run(params, y, w, eps)
                minus = stepper.run(params, -y, w, eps)
            S[:, j] = (plus - minus) / (2.0 * e)
    finally:
        if h is not None:
            h.close()
    return StepMap(S, w, K, eps, stepper.label(), params.F)
