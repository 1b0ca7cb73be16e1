"""The linearized N-link chain and its mapping to the continuous column.

N rigid massless bars of length L, absolute angles q1..qN from the vertical, torsional
springs k on the relative angles at A and at every interior joint (q0 = 0: A is clamped
through its spring), lumped masses 2m at every interior joint and m at the tip (each bar's
2m split to its two ends, as the paper lumps the two-bar column), self-weight, and the
follower force F at the tip along the last bar (tip -> previous joint).

With joint j at r_j = L sum_{i<=j} (sin q_i, cos q_i) (y up) and masses M_j, the exact
kinetic energy, potentials and follower work give (derivation in
``reference.models.chain`` and its SymPy check in the tests)

    M_ab(q) = m L^2 mu_max(a,b) cos(q_a - q_b),  mu_a = sum_{j>=a} M_j / m = 2 (N - a) + 1  (C1)
    V_g     = m g L sum_a mu_a cos q_a                                                   (C2)
    U       = k/2 sum_a (q_a - q_{a-1})^2                                                (C3)
    Q_a     = F L sin(q_a - q_N)                   (follower, generalized force)         (C4)

Linearized about q = 0 and divided by k (mass by m L^2), with f = F L / k, gamma = m g L / k:

    M0 q'' + [K_s - gamma diag(mu) + f K_f] q = 0,                                      (C5)
    M0_ab = mu_max(a,b),  K_s = tridiag(-1, 2, -1) with K_s[N,N] = 1,
    K_f = -I + e e_N^T with its last row zero (non-symmetric: circulatory)

For N = 2: M0 = [[3, 1], [1, 1]], K = [[2 - 3 gamma - f, -1 + f], [-1, 1 - gamma]], the
two-bar column of ``reference.stability``.

Continuum mapping (bars of length l = L = L_total / N): EI = k L, mass per length 2m / L,
so the load coefficient is p = F L_total^2 / EI = f N^2, and rho A omega^2 L_total^4 / EI =
2 N^4 (omega^2 m L^2 / k).                                                             (C6)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from models.column import check_links
from reference.continuum.coalescence import Coalescence, flutter_load

#: scan range of the load coefficient p = F L_total^2 / EI: the chain's flutter coefficient
#: rises from 8.34 (N = 2) towards Beck's 20.05 from below, so [0, 2 x 20.05] brackets it
P_SCAN_MAX = 40.0


def mass_coefficients(n_links: int) -> np.ndarray:
    """mu_a = 2 (N - a) + 1, a = 1..N (Eq. C1): the mass outboard of joint a-1 over m, shape (N,)."""
    _check_links(n_links)
    return 2.0 * (n_links - np.arange(1, n_links + 1)) + 1.0


@dataclass(frozen=True)
class ChainMatrices:
    """Eq. (C5) per unit of m L^2 (mass) and k (stiffness); every array has shape (N, N).

    mass      : M0_ab = mu_max(a,b), symmetric positive definite
    spring    : K_s, symmetric tridiagonal (relative-angle springs, q0 = 0)
    gravity   : diag(mu); enters as -gamma * gravity (self-weight destabilizes)
    follower  : K_f; enters as +f * follower (non-symmetric, circulatory)
    """

    mass: np.ndarray
    spring: np.ndarray
    gravity: np.ndarray
    follower: np.ndarray

    def stiffness(self, f: float, gamma: float) -> np.ndarray:
        """K_s - gamma diag(mu) + f K_f (Eq. C5)."""
        return self.spring - gamma * self.gravity + f * self.follower


def chain_matrices(n_links: int) -> ChainMatrices:
    """The dimensionless matrices of Eq. (C5) for N = ``n_links`` >= 1."""
    mu = mass_coefficients(n_links)
    idx = np.arange(n_links)
    mass = mu[np.maximum.outer(idx, idx)]
    spring = 2.0 * np.eye(n_links) - np.eye(n_links, k=1) - np.eye(n_links, k=-1)
    spring[-1, -1] = 1.0
    follower = -np.eye(n_links)
    follower[:, -1] += 1.0
    follower[-1, :] = 0.0
    return ChainMatrices(mass=mass, spring=spring, gravity=np.diag(mu), follower=follower)


def load_coefficient(f: float, n_links: int) -> float:
    """p = F L_total^2 / EI = f N^2 (Eq. C6)."""
    return f * n_links**2


def follower_ratio(p: float, n_links: int) -> float:
    """f = F L / k of a load coefficient p (inverse of ``load_coefficient``)."""
    return p / n_links**2


def flutter_coefficient(n_links: int, gamma: float = 0.0) -> Coalescence | None:
    """Flutter of the linear chain in continuum units: ``load`` = p* = f* N^2 and ``omega2``
    = rho A omega^2 L_total^4 / EI at the coalescence (Eq. C6); None if the chain has no
    flutter load reached from a stable state for p <= ``P_SCAN_MAX``."""
    mats = chain_matrices(n_links)

    def pencil(p):
        return mats.mass, mats.stiffness(follower_ratio(p, n_links), gamma)

    res = flutter_load(pencil, P_SCAN_MAX)
    if res is None:
        return None
    return Coalescence(load=res.load, omega2=res.omega2 * 2.0 * n_links**4, n_evals=res.n_evals)


def _check_links(n_links) -> int:
    if not isinstance(n_links, (int, np.integer)):  # no floats here: library callers pass ints
        from models.column import ParameterError
        raise ParameterError("N", n_links, "must be an integer >= 1 (number of links)")
    return check_links(n_links)


__all__ = ["ChainMatrices", "chain_matrices", "mass_coefficients", "load_coefficient",
           "follower_ratio", "flutter_coefficient", "P_SCAN_MAX"]


# -- SI: the chain of a ColumnParams (any N) -------------------------------------------------
def linear_matrices_si(params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, C, K) of M q'' + C q' + K q = 0 in SI for ``params`` (N = params.N links): m L^2 M0,
    the joint dampers D^T diag(c_j) D (c1 at A, c2 at every interior joint) and
    k [K_s - gamma diag(mu) + f K_f] (Eq. C5)."""
    from reference.models.chain import damping_matrix_si
    mats = chain_matrices(params.N)
    return (params.m * params.L**2 * mats.mass, damping_matrix_si(params),
            params.k * mats.stiffness(params.f, params.gamma))


def state_matrix_si(params) -> np.ndarray:
    """A of y' = A y, y = [q1..qN, q1'..qN'] (1/s units), shape (2N, 2N)."""
    M, C, K = linear_matrices_si(params)
    n = params.N
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -np.linalg.solve(M, K)
    A[n:, n:] = -np.linalg.solve(M, C)
    return A


def eigenvalues_si(params) -> np.ndarray:
    """Eigenvalues s (1/s) of the 2N x 2N state matrix, sorted by imaginary then real part."""
    s = np.linalg.eigvals(state_matrix_si(params))
    return s[np.lexsort((s.real, s.imag))]


#: |Re s| below this fraction of max |s| is round-off of eig on an undamped spectrum (~1e-13)
_RE_TOL = 1e-9


def _max_growth(params) -> float:
    s = eigenvalues_si(params)
    return float(np.max(s.real) / np.max(np.abs(s)))


def flutter_load_si(params) -> float | None:
    """Lowest F (N) at which the linear chain of ``params`` (its N, gamma, dampers) flutters
    from a stable state; None if it has none for F L_total^2/EI <= ``P_SCAN_MAX``.

    Undamped: the coalescence of two squared frequencies (``flutter_coefficient``). Damped:
    the lowest load where the largest growth rate max Re(s) of the state matrix crosses zero
    with an oscillating pair, by a scan over p and brentq (Re s is smooth there: a simple
    pair crosses the imaginary axis)."""
    if not params.damped:
        res = flutter_coefficient(params.N, params.gamma)
        return None if res is None else follower_ratio(res.load, params.N) * params.k / params.L
    to_F = params.k / params.L / params.N**2      # F = p k / (L N^2)
    grid = np.linspace(0.0, P_SCAN_MAX, 161)
    g = [_max_growth(params.with_(F=p * to_F)) for p in grid]
    for i in range(1, len(grid)):
        if g[i - 1] < 0 <= g[i]:
            p = brentq(lambda x: _max_growth(params.with_(F=x * to_F)), grid[i - 1], grid[i],
                       xtol=1e-13, rtol=4 * np.finfo(float).eps)
            return p * to_F if classify(params.with_(F=grid[i] * to_F)) == "flutter" else None
    return None


def classify(params) -> str:
    """"stable", "flutter" (a growing oscillation) or "divergence" (a real growing mode),
    from all 2N eigenvalues."""
    s = eigenvalues_si(params)
    scale = np.max(np.abs(s))
    unstable = s[s.real > _RE_TOL * scale]
    if not len(unstable):
        return "stable"
    return "flutter" if np.any(np.abs(unstable.imag) > _RE_TOL * scale) else "divergence"
