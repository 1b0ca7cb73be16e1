"""An example plug-in engine: the column as a planar chain of point masses, equations of
motion assembled from the bodies' Jacobians, stepped by its own classical RK4.

Bodies: link i (i = 1..n) is a massless bar of length L_i hinged to the previous one; its
point mass m_i sits at its tip, at x_i = sum_{j<=i} L_j (sin q_j, cos q_j) (absolute angles
q_j from the vertical; x right, y up). With J_i = d x_i / d q (2 x n; column j is
L_j (cos q_j, -sin q_j) for j <= i, else 0) and dJ_i/dt q' = -sum_{j<=i} L_j (sin q_j,
cos q_j) q_j'^2, d'Alembert's principle gives

    M q'' = Q - sum_i m_i J_i^T (dJ_i/dt q'),      M = sum_i m_i J_i^T J_i,

with Q the generalized forces of the loads on the bodies: the weights (0, -m_i g) at x_i;
joint springs k_i and dampers c_i on the relative angles q_i - q_{i-1} (torque -k_i
(q_i - q_{i-1}) - c_i (q_i' - q_{i-1}')); and the tip force, applied at the last mass along
the unit vector from the tip towards the previous node of the CURRENT configuration
(follower), or along that direction at t = 0 (dead load). The joint torque tau_i between
links i-1 and i contributes +tau_i to Q_i and -tau_i to Q_{i-1}.
"""

from __future__ import annotations

import time

import numpy as np

from models.column import ColumnParams, ColumnState
from models.engines.base import Engine, Floor
from models.settings import RunSettings
from models.trajectory import DIVERGED, OK, Trajectory

__version__ = "0.1.0"


class PointMassChain:
    """The bodies and joints of the column, and its state derivative (any number of links)."""

    def __init__(self, params: ColumnParams, tip_load: str = "follower", q0=None):
        self.L = np.array([params.L, params.L])
        self.m = np.array([2.0 * params.m, params.m])
        self.k = np.array([params.k, params.k])
        self.c = np.array([getattr(params, "c1", 0.0), getattr(params, "c2", 0.0)])
        self.g, self.F = params.g, params.F
        self.n = len(self.L)
        self.dead = None
        if tip_load == "dead":
            self.dead = self.tip_direction(np.asarray(q0, dtype=float))

    def positions(self, q) -> np.ndarray:
        """(n, 2) positions of the point masses (the link tips)."""
        return np.cumsum(self.L[:, None] * np.column_stack([np.sin(q), np.cos(q)]), axis=0)

    def tip_direction(self, q) -> np.ndarray:
        """Unit vector from the tip towards the previous node (the tip bar's axis)."""
        x = self.positions(q)
        prev = x[-2] if self.n > 1 else np.zeros(2)
        d = prev - x[-1]
        return d / np.linalg.norm(d)

    def rhs(self, y) -> np.ndarray:
        n = self.n
        q, w = y[:n], y[n:]
        # column j of every J_i (j <= i): L_j (cos q_j, -sin q_j); dJ_i/dt q' sums a_j, j <= i
        cols = self.L[:, None] * np.column_stack([np.cos(q), -np.sin(q)])          # (n, 2)
        a = -self.L[:, None] * np.column_stack([np.sin(q), np.cos(q)]) * (w**2)[:, None]
        below = np.tril(np.ones((n, n)))           # below[i, j] = 1 if link j carries mass i
        Jdot_w = below @ a                          # (n, 2): dJ_i/dt q' of each mass
        # M = sum_i m_i J_i^T J_i and Q = sum_i J_i^T (weight_i - m_i dJ_i/dt q')
        Mw = self.m[:, None] * below               # m_i [j <= i]
        M = (Mw.T @ below) * (cols @ cols.T)
        f = np.column_stack([np.zeros(n), -self.m * self.g]) - self.m[:, None] * Jdot_w
        Q = np.einsum("ij,jk,ik->j", below, cols, f)
        d = self.dead if self.dead is not None else self.tip_direction(q)
        Q += cols @ (self.F * d)                    # J_tip^T f: the tip mass depends on all links
        rel, rel_w = np.diff(q, prepend=0.0), np.diff(w, prepend=0.0)
        tau = -self.k * rel - self.c * rel_w        # joint i between links i-1 and i
        Q += tau
        Q[:-1] -= tau[1:]
        return np.concatenate([w, np.linalg.solve(M, Q)])


class PointMassChainEngine(Engine):
    """The example plug-in engine (see the module docstring)."""

    name = "example-plugin"
    label = "example plug-in (point-mass chain, RK4)"
    style = dict(color="#bcbd22", ls=(0, (3, 1, 1, 1, 1, 1)), marker="p", lw=1.5)
    description = ("example plug-in: point-mass chain from its own Jacobians (weights, joint "
                   "springs/dampers, follower force at the tip), classical RK4")
    distribution = "crossval-example-plugin"
    step_kind = "fixed"
    order = 4.0
    default_dt = 1e-3
    #: RK4 is stable for omega dt < 2.8; omega_max = 1.83 / sqrt(m L^2/k)
    max_dt_over_time_scale = 0.5
    floor = Floor("dt", 1e-3, 1e-8, "classical RK4, order 4: ~2e-9 rad at dt = 1e-3 s over the "
                  "canonical 10 s (the same scheme as MuJoCo's RK4 on the same equations)")
    ladder = (4e-3, 2e-3, 1e-3)

    def simulate(self, params: ColumnParams, state0: ColumnState,
                 settings: RunSettings) -> Trajectory:
        settings = self.validated(params, state0, settings)  # types, defaults, dt limit
        chain = PointMassChain(params, self.tip_load, state0.q)
        grid = settings.output_grid()
        Y = np.empty((len(grid), 4))
        y = np.asarray(state0.y, dtype=float)
        status, message, t_fail, filled = OK, "", None, 0
        start = time.perf_counter()
        for i, t in enumerate(grid):
            if not np.all(np.isfinite(y)) or np.max(np.abs(y[:2])) > settings.max_angle:
                status, t_fail = DIVERGED, float(t)
                message = f"state non-finite or |q| > {settings.max_angle:g} rad at t = {t:.6g} s"
                break
            Y[i], filled = y, i + 1
            if i + 1 < len(grid):
                h = grid[i + 1] - t
                k1 = chain.rhs(y)
                k2 = chain.rhs(y + 0.5 * h * k1)
                k3 = chain.rhs(y + 0.5 * h * k2)
                k4 = chain.rhs(y + h * k3)
                y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return Trajectory(t=grid[:filled], q=Y[:filled, :2], qdot=Y[:filled, 2:], source=self.name,
                          settings={"engine": self.name, "integrator": "RK4", "order": self.order,
                                    "tip_load": self.tip_load, **settings.as_dict()},
                          status=status, message=message, t_fail=t_fail,
                          wall_time=time.perf_counter() - start)

    def tip_force(self, params: ColumnParams, state: ColumnState):
        chain = PointMassChain(params, self.tip_load, state.q)
        q = np.asarray(state.q, dtype=float)
        d = chain.dead if chain.dead is not None else chain.tip_direction(q)
        return chain.positions(q)[-1], params.F * d


__all__ = ["PointMassChain", "PointMassChainEngine"]
