"""Flutter of a linear circulatory system as the coalescence of two squared frequencies.

For M q'' + K(p) q = 0 with M symmetric positive definite and K(p) non-symmetric (the
follower load), q = v exp(i omega t) gives the pencil (K(p) - omega^2 M) v = 0. Flutter
starts at the lowest load p* where two real omega^2 meet and leave the real axis as a
complex-conjugate pair.

The eigenvalues themselves are ill-conditioned at a double root (a perturbation eps moves
them by ~sqrt(eps)), so the load is not located from them directly but from the
*discriminant* of the pair,

    h(p) = (mu_a - mu_b)^2 / |mu_max|^2,   mu = 1/omega^2, eigenvalues of K^-1 M,

minimized over neighbouring pairs among the lowest ``n_modes`` modes. h is smooth through
the coalescence (positive while the pair is real, -(2 Im mu)^2 after it), has a simple zero
at p*, and is perturbed only by O(eps): brentq on h locates p* to near round-off. mu = 1/omega^2
instead of omega^2 because the lowest modes are then the dominant eigenvalues, computed with
relative accuracy ~eps even for long chains whose stiffness spans ~N^4 in scale.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.optimize import brentq
from threadpoolctl import threadpool_limits

#: (M, K) at load p; both (n, n)
Pencil = Callable[[float], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Coalescence:
    """The flutter load of a pencil and the squared frequency where the pair meets.

    load    : p* (units of the pencil's load argument)
    omega2  : Re(omega^2) of the coalescing pair at p* (units of K/M)
    n_evals : pencil evaluations spent (scan + brentq)
    """

    load: float
    omega2: float
    n_evals: int


def lowest_modes(M: np.ndarray, K: np.ndarray, n_modes: int = 4) -> np.ndarray:
    """mu = 1/omega^2 of the ``n_modes`` lowest modes (largest |mu|), shape (n_modes,)."""
    mu = np.linalg.eigvals(np.linalg.solve(K, M))  # K^-1 M: LU + Hessenberg QR, ~3x cheaper than QZ
    return mu[np.argsort(-np.abs(mu))][:n_modes]


def discriminant(M: np.ndarray, K: np.ndarray, n_modes: int = 4) -> float:
    """h of the module docstring: > 0 all lowest pairs real and apart, < 0 a complex pair."""
    mu = lowest_modes(M, K, n_modes)
    mu = mu[np.lexsort((mu.imag, mu.real))]
    d2 = (np.diff(mu) ** 2).real
    return float(np.min(d2) / np.abs(mu[0]) ** 2) if len(d2) else 1.0


def is_stable(M: np.ndarray, K: np.ndarray, n_modes: int = 4) -> bool:
    """All of the lowest squared frequencies real and positive (no flutter, no divergence)."""
    mu = lowest_modes(M, K, n_modes)
    tol = 1e-10 * np.max(np.abs(mu))  # round-off of eig on a well-separated spectrum
    return bool(np.all(np.abs(mu.imag) <= tol) and np.all(mu.real > 0))


def flutter_load(pencil: Pencil, p_max: float, *, n_scan: int = 21, p_min: float = 0.0,
                 bracket: tuple[float, float] | None = None, n_modes: int = 4) -> Coalescence | None:
    """Lowest p in [p_min, p_max] where two of the lowest squared frequencies coalesce,
    with the system stable just below it; None if there is none on the scan.

    The scan (``n_scan`` equal steps) brackets the first sign change of the discriminant;
    ``bracket`` skips the scan when the caller knows one. brentq then solves h(p) = 0 to
    ~4 eps relative. BLAS runs single-threaded inside: for these (<= few hundred)^2 matrices
    OpenBLAS threads only spin against each other on a shared machine (measured ~30x slower).
    """
    with threadpool_limits(limits=1, user_api="blas"):
        return _flutter_load(pencil, p_max, n_scan, p_min, bracket, n_modes)


def _flutter_load(pencil, p_max, n_scan, p_min, bracket, n_modes):
    count = [0]

    def h(p):
        count[0] += 1
        return discriminant(*pencil(p), n_modes)

    if bracket is None:
        grid = np.linspace(p_min, p_max, n_scan)
        values = [h(p) for p in grid]
        idx = next((i for i in range(1, n_scan) if values[i] < 0 <= values[i - 1]), None)
        if idx is None:
            return None
        lo, hi = grid[idx - 1], grid[idx]
    else:
        lo, hi = bracket
    if not is_stable(*pencil(lo), n_modes):
        return None
    root = brentq(h, lo, hi, xtol=1e-14 * max(abs(hi), 1.0), rtol=4 * np.finfo(float).eps,
                  maxiter=200)
    mu = lowest_modes(*pencil(root), n_modes)
    mu = mu[np.lexsort((mu.imag, mu.real))]
    k = int(np.argmin((np.diff(mu) ** 2).real))
    omega2 = float(1.0 / (0.5 * (mu[k] + mu[k + 1])).real)
    return Coalescence(load=float(root), omega2=omega2, n_evals=count[0])
