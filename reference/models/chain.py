"""The analytic models of the N-link chain (any N): the exact equations of motion and their
truncations, from one set of per-difference terms.

Chain of ``reference.continuum.chain`` (Eqs. C1-C4): bars of length L, joint j at
r_j = L sum_{i<=j} (sin q_i, cos q_i), masses M_j = 2m (j < N), m (j = N), springs k and
dampers c_j on the relative angles (joint 0 = A, q_0 = 0), follower F at the tip along the
last bar. Lagrange's equations, divided by m L^2 (w_k = k/(m L^2), w_g = g/L, w_F = F/(m L)):

    sum_b mu_max(a,b) c(q_a - q_b) q_b'' = - sum_b mu_max(a,b) s(q_a - q_b) q_b'^2          (C7)
                                           - w_k (K_s q)_a - (C_d q')_a / (m L^2)
                                           + w_g mu_a G(q_a) + w_F P(q_a - q_N)

with mu_a = 2 (N - a) + 1 and, for the exact model, c = cos, s = sin, G = sin, P = sin:
T = 1/2 sum_ab M_ab(q) q_a' q_b' with M_ab = m L^2 mu_max(a,b) cos(q_a - q_b) gives
d/dt dT/dq_a' - dT/dq_a = sum_b M_ab q_b'' + m L^2 sum_b mu_max(a,b) sin(q_a - q_b) q_b'^2
(the terms in q_a' q_b' sin cancel between the two parts). K_s = D^T D and C_d = D^T diag(c_j) D
with (D q)_j = q_j - q_{j-1}: the springs and the Rayleigh dissipation 1/2 sum c_j (q_j' - q_{j-1}')^2.

The third-order ("consistent") model truncates every term of (C7) to third order in the
angles and rates, term by term, because each depends on a single angle or difference:
c = 1 - d^2/2, s = d (times q'^2 already cubic), G = q - q^3/6, P = d - d^3/6. The linear
model keeps first order: c = 1, s = 0, G = q, P = d (Eq. C5). For N = 2 the terms are those
of ``reference.models.exact`` / ``consistent`` / ``linear`` (the tests compare the two paths).

The right-hand side solves the N x N system (C7) per state (``numpy.linalg.solve``, batched
over a trailing axis of states); the two-bar models keep their closed-form 2x2 inverse.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from models.column import ColumnParams
from reference.continuum.chain import chain_matrices, mass_coefficients


@dataclass(frozen=True)
class ChainTerms:
    """The four term functions of (C7), each elementwise on arrays.

    coupling   : c(d), even; M_ab / (m L^2 mu_max(a,b))
    gyroscopic : s(d), odd; factor of q_b'^2 in row a
    gravity    : G(q), per bar; times w_g mu_a
    follower   : P(d) with d = q_a - q_N; times w_F
    """

    coupling: Callable
    gyroscopic: Callable
    gravity: Callable
    follower: Callable


EXACT_TERMS = ChainTerms(coupling=np.cos, gyroscopic=np.sin, gravity=np.sin, follower=np.sin)
CONSISTENT_TERMS = ChainTerms(
    coupling=lambda d: 1.0 - 0.5 * d * d,
    gyroscopic=lambda d: d,
    gravity=lambda q: q - q**3 / 6.0,
    follower=lambda d: d - d**3 / 6.0)
LINEAR_TERMS = ChainTerms(
    coupling=lambda d: np.ones_like(d),
    gyroscopic=lambda d: np.zeros_like(d),
    gravity=lambda q: q,
    follower=lambda d: d)


def joint_damping(params: ColumnParams) -> np.ndarray:
    """c_j (N m s/rad) of the dampers at joints j = 0 (A) .. N-1, shape (N,): c1 at A, c2 at
    every interior joint (the two-bar column's c1 at A and c2 at B, extended)."""
    c = np.full(params.N, params.c2)
    c[0] = params.c1
    return c


def damping_matrix_si(params: ColumnParams) -> np.ndarray:
    """C_d = D^T diag(c_j) D (N m s/rad), shape (N, N); N = 2: [[c1 + c2, -c2], [-c2, c2]]
    (Eq. R2 of reference/derivation_damping.py)."""
    Dm = difference_matrix(params.N)
    return Dm.T @ np.diag(joint_damping(params)) @ Dm


def difference_matrix(n_links: int) -> np.ndarray:
    """D of (D q)_j = q_j - q_{j-1} with q_0 = 0, shape (N, N)."""
    return np.eye(n_links) - np.eye(n_links, k=-1)


class ChainDynamics:
    """y' = f(t, y) of (C7) for y = [q1..qN, q1'..qN'] of shape (2N,) or (2N, n).

    mu_max : (N, N) mu_max(a,b);  mu : (N,);  spring : (N, N) K_s;  damping : (N, N) C_d/(m L^2)
    """

    def __init__(self, params: ColumnParams, terms: ChainTerms):
        self.params = params
        self.terms = terms
        n = self.n_links = params.N
        mats = chain_matrices(n)
        self.mu = mass_coefficients(n)
        self.mu_max = mats.mass
        self.spring = mats.spring
        self.damping = damping_matrix_si(params) / (params.m * params.L**2)
        self.has_damping = bool(np.any(self.damping))
        self.w_k = params.k / (params.m * params.L**2)
        self.w_g = params.g / params.L
        self.w_F = params.F / (params.m * params.L)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) / (m L^2), shape (N, N) or (n, N, N) for q of shape (N,) or (N, n)."""
        d = q[:, None] - q[None, :]
        if q.ndim == 1:
            return self.mu_max * self.terms.coupling(d)
        return np.moveaxis(self.mu_max[..., None] * self.terms.coupling(d), -1, 0)

    def residual(self, y: np.ndarray) -> np.ndarray:
        """Right side of (C7), shape (N,) or (N, n)."""
        n = self.n_links
        q, w = y[:n], y[n:]
        t = self.terms
        d = q[:, None] - q[None, :]
        weights = self.mu_max if q.ndim == 1 else self.mu_max[..., None]
        gyro = np.einsum("ab...,b...->a...", weights * t.gyroscopic(d), w * w)
        mu = self.mu if q.ndim == 1 else self.mu[:, None]
        r = (-gyro - self.w_k * (self.spring @ q) + self.w_g * mu * t.gravity(q)
             + self.w_F * t.follower(q - q[-1]))
        if self.has_damping:
            r = r - self.damping @ w
        return r

    def rhs(self, t, y):
        y = np.asarray(y, dtype=float)
        n = self.n_links
        r = self.residual(y)
        A = self.mass_matrix(y[:n])
        if y.ndim == 1:
            acc = np.linalg.solve(A, r)
        else:
            acc = np.linalg.solve(A, r.T[..., None])[..., 0].T
        return np.concatenate([y[n:], acc])

    def energy(self, y) -> np.ndarray:
        """Exact T + U + V_g (J) of y (2N,) or (m, 2N) rows; conserved at F = 0 without
        damping (exact terms only)."""
        y = np.asarray(y, dtype=float)
        n = self.n_links
        q, w = y[..., :n], y[..., n:]
        p = self.params
        d = q[..., :, None] - q[..., None, :]
        T = 0.5 * p.m * p.L**2 * np.einsum("...a,...ab,...b->...", w, self.mu_max * np.cos(d), w)
        rel = q - np.concatenate([np.zeros_like(q[..., :1]), q[..., :-1]], axis=-1)
        U = 0.5 * p.k * np.sum(rel**2, axis=-1)
        Vg = p.m * p.g * p.L * np.sum(self.mu * np.cos(q), axis=-1)
        return T + U + Vg
