"""Beck's column (1952): the clamped-free Euler-Bernoulli beam under a tangential
(follower) tip load, solved from its characteristic equation.

    EI w'''' + P w'' + rho A w_tt = 0,   w(0) = w'(0) = 0,   w''(L) = 0,   w'''(L) = 0   (B1)

The free-end shear condition is EI w''' = 0 (not EI w''' + P w' = 0 as under a dead load):
the follower load stays tangent, so it has no transverse component in the deflected frame.
With xi = x/L, p = P L^2/EI, Omega^2 = rho A omega^2 L^4/EI and w = W(xi) exp(i omega t),

    W'''' + p W'' - Omega^2 W = 0,   W = A cos(l1 xi) + B sin(l1 xi) + C cosh(l2 xi) + D sinh(l2 xi)
    l1^2 = (p + sqrt(p^2 + 4 Omega^2)) / 2,   l2^2 = (-p + sqrt(p^2 + 4 Omega^2)) / 2            (B2)

so l1^2 - l2^2 = p and l1 l2 = Omega. The clamp gives C = -A, D = -(l1/l2) B; the two
free-end conditions then have a non-trivial solution iff

    Delta(p, Omega) = p^2 + 2 Omega^2 + 2 Omega^2 cos l1 cosh l2 + p Omega sin l1 sinh l2 = 0   (B3)

(at p = 0 this is the cantilever's 1 + cos b cosh b = 0, b^2 = Omega). ``boundary_matrix``
keeps the 4x4 system of (B1) itself so that tests can check (B3) against it.

For 0 <= p < p* the two lowest roots Omega_1(p) < Omega_2(p) of (B3) are real; they meet at
p* (Beck's flutter load) and leave as a complex pair. On the root curve of (B3) in the
(Omega, p) plane, p(Omega) is a smooth function between the two cantilever frequencies with
its maximum at the meeting point, so

    p* = max_Omega p(Omega),   p(Omega): the root of Delta(., Omega) = 0 by brentq         (B4)

found with a bounded scalar maximization. At a smooth maximum an error delta in Omega costs
only ~delta^2 in p, so p* comes out to ~1e-12 relative even with Omega to ~1e-7.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

#: the two lowest cantilever frequencies Omega at p = 0 (roots of 1 + cos b cosh b, Omega = b^2),
#: only used to bracket the root curve; the tests solve them independently
_BRACKET_OMEGA = (3.0, 25.0)


def wavenumbers(p: float, omega: float) -> tuple[float, float]:
    """(l1, l2) of Eq. (B2)."""
    root = math.sqrt(p * p + 4.0 * omega * omega)
    return math.sqrt(0.5 * (p + root)), math.sqrt(0.5 * (root - p))


def characteristic(p: float, omega: float) -> float:
    """Delta(p, Omega) of Eq. (B3) divided by cosh(l2) (same roots, bounded growth)."""
    l1, l2 = wavenumbers(p, omega)
    w2 = omega * omega
    return ((p * p + 2.0 * w2) / math.cosh(l2) + 2.0 * w2 * math.cos(l1)
            + p * omega * math.sin(l1) * math.tanh(l2))


def boundary_matrix(p: float, omega: float) -> np.ndarray:
    """The 4x4 matrix of (B1): rows W(0), W'(0), W''(1), W'''(1) of the four solutions
    cos(l1 xi), sin(l1 xi), cosh(l2 xi), sinh(l2 xi). det = 0 iff Omega is a frequency at p."""
    l1, l2 = wavenumbers(p, omega)
    c, s, ch, sh = math.cos(l1), math.sin(l1), math.cosh(l2), math.sinh(l2)
    return np.array([
        [1.0, 0.0, 1.0, 0.0],
        [0.0, l1, 0.0, l2],
        [-l1**2 * c, -l1**2 * s, l2**2 * ch, l2**2 * sh],
        [l1**3 * s, -l1**3 * c, l2**3 * sh, l2**3 * ch],
    ])


def frequencies(p: float, n: int = 2, omega_max: float = 80.0, n_scan: int = 800) -> list[float]:
    """The lowest ``n`` real roots Omega of (B3) at load p (scan + brentq); fewer if the
    lowest pair has already coalesced (p > p*)."""
    grid = np.linspace(1e-3, omega_max, n_scan)
    vals = [characteristic(p, w) for w in grid]
    roots = []
    for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
        if fa * fb < 0:
            roots.append(brentq(lambda w: characteristic(p, w), a, b, xtol=1e-14,
                                rtol=4 * np.finfo(float).eps))
            if len(roots) == n:
                break
    return roots


def load_on_root_curve(omega: float, p_max: float = 40.0, n_scan: int = 161) -> float:
    """p(Omega) of Eq. (B4): the lowest p >= 0 with Delta(p, Omega) = 0 (nan if none <= p_max)."""
    grid = np.linspace(0.0, p_max, n_scan)
    vals = [characteristic(p, omega) for p in grid]
    for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
        if fa == 0.0:
            return float(a)
        if fa * fb < 0:
            return brentq(lambda p: characteristic(p, omega), a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    return math.nan


@dataclass(frozen=True)
class BeckFlutter:
    """Beck's flutter point: p* = P L^2/EI and Omega* = omega L^2 sqrt(rho A / EI) there."""

    coefficient: float
    omega: float

    @property
    def omega2(self) -> float:
        return self.omega**2


def flutter() -> BeckFlutter:
    """Beck's flutter point by Eq. (B4)."""
    lo, hi = _BRACKET_OMEGA
    grid = np.linspace(lo + 0.6, hi - 3.0, 40)  # inside (Omega_1(0), Omega_2(0)) = (3.52, 22.03)
    loads = [load_on_root_curve(w) for w in grid]
    i = int(np.nanargmax(loads))
    res = minimize_scalar(lambda w: -load_on_root_curve(w),
                          bounds=(grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]),
                          method="bounded", options={"xatol": 1e-10})
    return BeckFlutter(coefficient=float(-res.fun), omega=float(res.x))


def flutter_coefficient() -> float:
    """Beck's flutter coefficient P* L^2 / EI (the literature's 20.05)."""
    return flutter().coefficient


def report() -> dict:
    """What ``crossval stability --continuum`` prints, JSON-able (dimensionless)."""
    b = flutter()
    return {
        "model": "Beck's continuous column (clamped-free Euler-Bernoulli beam, tangential tip load)",
        "equation": "Eq. (B3) of reference/continuum/beck.py",
        "flutter_coefficient": b.coefficient,
        "flutter_omega": b.omega,
        "flutter_omega2": b.omega2,
        "literature_flutter_coefficient": 20.05,
        "cantilever_frequencies_p0": frequencies(0.0),
        "units": {"flutter_coefficient": "P L^2 / EI",
                  "flutter_omega": "omega L^2 sqrt(rho A / EI)"},
    }
