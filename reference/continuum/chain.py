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
    if isinstance(n_links, bool) or not isinstance(n_links, (int, np.integer)) or n_links < 1:
        from models.column import ParameterError
        raise ParameterError("N", n_links, "must be an integer >= 1 (number of links)")
    return int(n_links)


__all__ = ["ChainMatrices", "chain_matrices", "mass_coefficients", "load_coefficient",
           "follower_ratio", "flutter_coefficient", "P_SCAN_MAX"]
