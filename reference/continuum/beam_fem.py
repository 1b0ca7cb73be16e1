"""Euler-Bernoulli beam finite elements (Hermite cubics) for Beck's column.

Element of length h with nodal dofs (w_1, w_1', w_2, w_2') and cubic Hermite shape functions;
the three element matrices are the exact integrals of the shape functions (standard, e.g.
Przemieniecki 1968, Cook et al. 2002 Sec. 16.3):

    mass       rho A h / 420 [[156, 22h, 54, -13h], [22h, 4h^2, 13h, -3h^2], ...]     (F1)
    bending    EI / h^3      [[12, 6h, -12, 6h], [6h, 4h^2, -6h, 2h^2], ...]           (F2)
    geometric  1 / (30 h)    [[36, 3h, -36, 3h], [3h, 4h^2, -3h, -h^2], ...]           (F3)

(F3) is int N_i' N_j' dx, the second variation of the work -P/2 int w'^2 dx of the axial
compression P: it enters as -P K_g. The follower load at the tip, -P (sin w', cos w'), adds
the generalized force -P w'(L) on the tip displacement dof (the dead load has none), i.e.
+P in row w_tip, column w'_tip of the stiffness: non-symmetric, circulatory             (F4)

    M w'' + (K_b - P K_g + P K_f) w = 0,   clamp at x = 0 (w = w' = 0 removed).

Convergence (theory): for conforming cubic elements the eigenvalue error of a fourth-order
problem is O(h^{2(k+1-m)}) = O(h^4) (k = 3 polynomial degree, m = 2 derivatives in the
energy; Strang & Fix 1973, Ch. 6). The flutter load is a smooth function of the pair of
discrete eigenvalues that coalesce, so its error is expected to be O(h^4) = O(n_el^-4) too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from reference.continuum.coalescence import Coalescence, flutter_load


class HermiteBeamElement:
    """Element matrices (F1)-(F3) per unit of rho A, EI and P, shape (4, 4) each."""

    n_dofs: ClassVar[int] = 4
    #: polynomial degree and energy order: the theory behind the expected rate
    degree: ClassVar[int] = 3
    energy_order: ClassVar[int] = 2

    @classmethod
    def expected_order(cls) -> int:
        """2 (k + 1 - m): the eigenvalue (and flutter-load) convergence order in 1/n_el."""
        return 2 * (cls.degree + 1 - cls.energy_order)

    @staticmethod
    def mass(h: float) -> np.ndarray:
        return h / 420.0 * np.array([
            [156.0, 22 * h, 54.0, -13 * h],
            [22 * h, 4 * h * h, 13 * h, -3 * h * h],
            [54.0, 13 * h, 156.0, -22 * h],
            [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])

    @staticmethod
    def bending(h: float) -> np.ndarray:
        return 1.0 / h**3 * np.array([
            [12.0, 6 * h, -12.0, 6 * h],
            [6 * h, 4 * h * h, -6 * h, 2 * h * h],
            [-12.0, -6 * h, 12.0, -6 * h],
            [6 * h, 2 * h * h, -6 * h, 4 * h * h]])

    @staticmethod
    def geometric(h: float) -> np.ndarray:
        return 1.0 / (30.0 * h) * np.array([
            [36.0, 3 * h, -36.0, 3 * h],
            [3 * h, 4 * h * h, -3 * h, -h * h],
            [-36.0, -3 * h, 36.0, -3 * h],
            [3 * h, -h * h, -3 * h, 4 * h * h]])


@dataclass(frozen=True)
class BeamMatrices:
    """Assembled, clamped matrices of (F4) per unit of rho A, EI, P (L = 1); each has shape
    (2 n_el, 2 n_el), dofs (w_1, w_1', ..., w_n, w_n') of the free nodes 1..n_el.

    mass, bending, geometric : symmetric
    follower                 : a single 1 at (w_tip, w'_tip)
    """

    mass: np.ndarray
    bending: np.ndarray
    geometric: np.ndarray
    follower: np.ndarray

    def stiffness(self, p: float) -> np.ndarray:
        """K_b - p K_g + p K_f with p = P L^2 / EI."""
        return self.bending + p * (self.follower - self.geometric)


def assemble(n_elements: int, element: type[HermiteBeamElement] = HermiteBeamElement) -> BeamMatrices:
    """Uniform mesh of ``n_elements`` on [0, 1], clamped at 0, follower load at 1."""
    if isinstance(n_elements, bool) or not isinstance(n_elements, (int, np.integer)) or n_elements < 1:
        from models.column import ParameterError
        raise ParameterError("n_elements", n_elements, "must be an integer >= 1")
    h = 1.0 / n_elements
    n = 2 * (n_elements + 1)
    out = {name: np.zeros((n, n)) for name in ("mass", "bending", "geometric")}
    for e in range(n_elements):
        sl = slice(2 * e, 2 * e + 4)
        for name in out:
            out[name][sl, sl] += getattr(element, name)(h)
    follower = np.zeros((n, n))
    follower[n - 2, n - 1] = 1.0
    free = slice(2, n)
    return BeamMatrices(**{k: v[free, free] for k, v in out.items()}, follower=follower[free, free])


def flutter_coefficient(n_elements: int) -> Coalescence | None:
    """Flutter of the FE model: ``load`` = P* L^2/EI, ``omega2`` = rho A omega^2 L^4/EI;
    None if none for p <= 40 (a single element: its two modes stay ~1000 apart in omega^2)."""
    mats = assemble(n_elements)
    return flutter_load(lambda p: (mats.mass, mats.stiffness(p)), 40.0)
