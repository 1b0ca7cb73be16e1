"""Numerical flutter and divergence loads: where a linear map's growth rate crosses zero.

Input: ``map_at(F) -> StepMap`` (measured from an engine, ``step_map.measure``, or predicted
from an integrator's linear step map, ``predictions``); its numerical eigenvalues
lambda = ln(mu) / w (``StepMap.rates``).

Undamped column. Below the flutter load the two lowest modes are oscillations iw1, iw2; at
the flutter load they collide (a 1:1 resonance: a double eigenvalue, a Krein collision) and
split into iw +- sigma with sigma ~ sqrt(F - F_fl). A method without numerical dissipation
keeps Re lambda = 0 on the whole stable side, so sigma_num alone has no sign change there:
the load is the collision of the two upper-half-plane eigenvalues lambda_a, lambda_b of
the lowest pair, found as the zero of

    Delta(F) = Re((lambda_a - lambda_b) / 2)^2                                    (L1)

(-(w1 - w2)^2 / 4 below, sigma^2 above: linear in F through the collision). A dissipative
method (RK4: sigma_num = -d < 0 on the stable side) moves the boundary to where the split
sigma outgrows d: the zero of sigma_max(F) = max Re lambda above the collision (L2). Which
one applies is decided at the collision from sigma_max there against the map's resolution
``SIGMA_RESOLUTION`` (``undamped_flutter``).

Damped column: the pair crosses the imaginary axis (a Hopf crossing, sigma' finite): the zero
of sigma_max(F) (L2) directly.

Divergence: after the flutter interval the unstable pair iw + sigma, -iw + sigma re-collides
on the real axis and splits into two real rates; the zero of Re((l1 - l2)/2)^2 of the two
eigenvalues with the largest real parts (-w^2 before, > 0 after) (L3).

Every root: scipy's brentq to ``XTOL_REL`` x the bracket's load, far below the finite-
difference error of the measured maps (the error of the load is what the tests compare).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.optimize import brentq

#: relative load tolerance of every root (brentq xtol / F): below the maps' own error
#: (~1e-14 .. 1e-13 with Richardson in eps, step_map) and above float64's 2.2e-16 spacing
XTOL_REL = 1.0e-14
#: |sigma_num| (1/s) at the collision below which a method counts as marginal there: the
#: error of sigma from the map, ~ delta / w with delta ~ 3e-11 and w ~ 0.05 s (step_map),
#: times a margin of 10
SIGMA_RESOLUTION = 1.0e-8
#: relative distance below the collision at which the stable side's sigma_max is read: the
#: two pairs are apart there by ~sqrt(1e-2) = 10 % of their frequency. Closer, the nearly
#: double eigenvalue amplifies the map's error delta ~ 1e-11 by 1/separation (measured on
#: exact: sigma_max = 1.4e-5 1/s at 1e-6 below, from round-off alone)
BELOW_COLLISION = 1.0e-2


class BoundaryNotFound(RuntimeError):
    """No sign change of the boundary function in the bracket (says which and where)."""


def _upper(rates: np.ndarray) -> np.ndarray:
    """Eigenvalues with Im > 0 sorted by frequency (the oscillating modes)."""
    up = rates[rates.imag > 1e-9 * max(1.0, float(np.max(np.abs(rates))))]
    return up[np.argsort(up.imag)]


def collision(rates: np.ndarray) -> float:
    """(L1): Re((lambda_a - lambda_b)/2)^2 of the two lowest upper-half-plane eigenvalues
    (1/s^2); a single upper eigenvalue (the pair merged onto one frequency by round-off)
    gives the square of its rate split from its conjugate partner's... i.e. sigma^2."""
    up = _upper(rates)
    if len(up) >= 2:
        d = (up[0] - up[1]) / 2.0
        return float((d * d).real)
    # the lower pair is gone from the upper half plane: real eigenvalues (divergence)
    return float("nan")


def sigma_max(rates: np.ndarray) -> float:
    """(L2): the largest growth rate max Re lambda (1/s)."""
    return float(np.max(rates.real))


def real_collision(rates: np.ndarray) -> float:
    """(L3): Re((l1 - l2)/2)^2 of the two eigenvalues with the largest real parts."""
    r = rates[np.argsort(-rates.real)][:2]
    d = (r[0] - r[1]) / 2.0
    return float((d * d).real)


@dataclass(frozen=True)
class Boundary:
    """A numerical boundary: load (N), the criterion used ("collision", "sigma", "real
    collision"), the evaluations spent, and sigma_max at the collision (1/s, NaN if unused)."""

    load: float
    criterion: str
    evaluations: int
    sigma_at_collision: float = float("nan")


def _root(fun, lo, hi, what) -> tuple[float, int]:
    flo, fhi = fun(lo), fun(hi)
    if not (math.isfinite(flo) and math.isfinite(fhi)) or flo * fhi > 0:
        raise BoundaryNotFound(f"{what}: no sign change on [{lo:.8g}, {hi:.8g}] N "
                               f"(values {flo:.3g}, {fhi:.3g})")
    root, res = brentq(fun, lo, hi, xtol=XTOL_REL * abs(hi), rtol=4 * np.finfo(float).eps,
                       full_output=True)
    return float(root), res.function_calls + 2


def undamped_flutter(map_at: Callable, lo: float, hi: float,
                     resolution: float = SIGMA_RESOLUTION) -> Boundary:
    """The numerical flutter load in [lo, hi] (N) of an undamped column (L1, then L2 if the
    method is dissipative or anti-dissipative at the collision)."""
    cache: dict[float, np.ndarray] = {}

    def rates(F):
        if F not in cache:
            cache[F] = map_at(F).rates
        return cache[F]

    Fc, n = _root(lambda F: collision(rates(F)), lo, hi, "collision of the lowest pair")
    # sigma_max BELOW the collision, where the two pairs are still apart: at the collision
    # itself sigma grows like sqrt(F - F_c), so the root's own tolerance would show up as
    # sqrt(kappa XTOL_REL F) ~ 1e-7 1/s there
    below = Fc * (1.0 - BELOW_COLLISION)
    s = sigma_max(rates(below))
    if abs(s) <= resolution:
        return Boundary(Fc, "collision", n + 1, s)
    if s < 0:
        # dissipative: the boundary lies above the collision, where sigma_max = -d0 +
        # sqrt(kappa (F - F_c)) rises like a square root from the flat -d0 of the stable
        # side; (max(sigma_max + d0, 0))^2 - d0^2 is linear there (brentq converges in a
        # few steps instead of ~50) and vanishes exactly where sigma_max does
        # from the collision on (the flat stable side would reduce brentq to bisection),
        # unless the root's own tolerance already puts sigma_max >= 0 there (tiny d0)
        d0 = -s

        def fun(F):
            return max(sigma_max(rates(F)) + d0, 0.0) ** 2 - d0 * d0
        start = Fc if fun(Fc) < 0 else below
        F, m = _root(fun, start, hi, "sigma_max = 0")
    else:  # anti-dissipative: below the collision
        F, m = _root(lambda F: sigma_max(rates(F)), lo, Fc, "sigma_max = 0")
    return Boundary(F, "sigma", n + m, s)


def damped_flutter(map_at: Callable, lo: float, hi: float) -> Boundary:
    """The numerical flutter load in [lo, hi] (N) of a damped column (L2)."""
    F, n = _root(lambda F: sigma_max(map_at(F).rates), lo, hi, "sigma_max = 0")
    return Boundary(F, "sigma", n)


def divergence(map_at: Callable, lo: float, hi: float) -> Boundary:
    """The numerical divergence load in [lo, hi] (N): the real-axis collision (L3)."""
    F, n = _root(lambda F: real_collision(map_at(F).rates), lo, hi, "real-axis collision")
    return Boundary(F, "real collision", n)
