"""SymPy derivation of the general two-bar column: mass ratio mu, spring ratio kappa, tip
rotary inertia J (with the joint dampers of ``reference/derivation_damping.py``).

The paper's column (``reference/derivation.py``, Eqs. D1-D10) has 2m at B, m at C, springs
k at A and B and point masses. The general column keeps the kinematics (D1) and changes the
energies:

    T = 1/2 [mu m |v_B|^2 + m |v_C|^2 + J q2'^2]                                       (G1)
    U = k/2 [q1^2 + kappa (q2 - q1)^2],   V_g = m g (mu y_B + y_C)                       (G2)

(J: rotary inertia of the tip body about C, which turns with bar BC at q2'; the mass at A
never moves). The follower force F at C along C -> B and the Rayleigh dissipation
D = c1/2 q1'^2 + c2/2 (q2' - q1')^2 are the paper column's (D6, R1). Lagrange's equations
(Eq. 13 with R3) give

    m L^2 [(mu + 1) q1'' + cos d q2'' + sin d q2'^2] + k ((1 + kappa) q1 - kappa q2)
          - (mu + 1) m g L sin q1 - F L sin d + (c1 + c2) q1' - c2 q2' = 0
    (m L^2 + J) q2'' + m L^2 [cos d q1'' - sin d q1'^2] + k kappa (q2 - q1)
          - m g L sin q2 + c2 (q2' - q1') = 0,            d = q1 - q2             (G3)

their consistent third-order truncation (D8 applied to G3: G4) and the linearization

    M0 = m L^2 [[mu + 1, 1], [1, 1 + J/(m L^2)]],
    K + K_F = [[k (1 + kappa) - (mu + 1) m g L - F L, -k kappa + F L], [-k kappa, k kappa - m g L]].  (G5)

At mu = 2, kappa = 1, J = 0 they are D7, D9 and D10 (tests/test_general_column.py checks the
reduction and, independently, G3 against ``sympy.physics.mechanics.LagrangesMethod``).

For the Hopf normal form (``reference/hopf.py``) the module also gives the vector field's
Taylor coefficients at the upright equilibrium: y' = A y + f3(y) + O(|y|^5) with
y = [q1, q2, q1', q2'] (the even orders vanish: the equations are odd under q -> -q), from
M(q) = M0 + M2(q) + ..., R(q, q') = R1 + R3 + ... as f3 = M0^-1 (R3 - M2 M0^-1 R1)     (G6)
and its multilinear forms B(u, v) = d^2 f/dy^2 [u, v], C(u, v, w) = d^3 f/dy^3 [u, v, w]
(``VectorField``), evaluated numerically from the lambdified parts (SI).
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp

from reference.derivation import (ALL_COORDS, QD, QDD, STATE, F, Q, eps, g, generalized_forces,
                                  k, kinematics, L, lagrange_equations, m, mass_matrix_of,
                                  residual_of, time_derivative)
from reference.derivation_damping import c1, c2, damping_forces

#: the general column's symbols: mass ratio B/C, spring ratio B/A, tip rotary inertia (kg m^2)
mu, kappa, J = sp.symbols("mu kappa J", positive=True)
#: every parameter of the lambdified functions, in this order (SI)
GENERAL_PARAMS = (m, L, k, g, F, c1, c2, mu, kappa, J)
#: the paper's column
PAPER_VALUES = {mu: 2, kappa: 1, J: 0}


def param_values(params) -> tuple[float, ...]:
    """The numbers of ``GENERAL_PARAMS`` from a ``ColumnParams``."""
    return (params.m, params.L, params.k, params.g, params.F, params.c1, params.c2,
            params.mu, params.kappa, params.J)


def energies() -> dict:
    """T (G1), U and V_g (G2), the follower's generalized forces (D6) of the general column."""
    r = kinematics(+1)
    v = {n: r[n].applyfunc(time_derivative) for n in r}
    T = sp.expand((mu * m * (v["B"].T * v["B"])[0] + m * (v["C"].T * v["C"])[0]
                   + J * QD[1] ** 2) / 2)
    T = sp.trigsimp(T)
    U = k / 2 * (Q[0] ** 2 + kappa * (Q[1] - Q[0]) ** 2)
    Vg = m * g * (mu * r["B"][1] + r["C"][1])
    f3 = F * (r["B"] - r["C"]) / L
    Qf = generalized_forces({"C": f3}, r).applyfunc(sp.simplify)
    return {"positions": r, "T": T, "U": U, "Vg": Vg, "Q_follower": Qf}


@functools.lru_cache(maxsize=None)
def general_equations() -> dict:
    """"exact": G3 (rows E_i = 0, dampers included), "consistent": G4 (D8 of G3). Derived
    once per machine (``derive_general_equations``, a few seconds of SymPy): kept on disk
    by ``reference.symbolic_cache``, keyed by the source of the modules deriving it."""
    from reference.symbolic_cache import cached_expressions
    return cached_expressions("general_equations", _deriving_modules(), derive_general_equations)


def _deriving_modules(paper: bool = False) -> tuple:
    """The modules whose source the derived equations depend on (the cache key): this one,
    the derivation and the dampers'; with ``paper``, also the paper model's term functions
    (``model_equations("paper")``)."""
    import sys

    import reference.derivation
    import reference.derivation_damping
    modules = (sys.modules[__name__], reference.derivation, reference.derivation_damping)
    if paper:
        import reference.models.base
        import reference.models.paper
        modules += (reference.models.paper, reference.models.base)
    return modules


def derive_general_equations() -> dict:
    """What ``general_equations`` returns, derived here (no cache)."""
    e = energies()
    eom = lagrange_equations(e["T"], e["U"] + e["Vg"], e["Q_follower"])
    eom = (eom - damping_forces()).applyfunc(lambda x: sp.trigsimp(sp.expand(x)))
    return {"exact": eom, "consistent": maclaurin(eom, 3)}


def linear_matrices() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """(M0, C, K + K_F) of G5 (SI, symbolic): E ~ M0 q'' + C q' + K q at first order."""
    eom = general_equations()["exact"]
    zero = {s: 0 for s in ALL_COORDS}
    M0 = sp.simplify(mass_matrix_of(eom).subs(zero))
    C = sp.simplify(eom.jacobian(sp.Matrix(QD)).subs(zero))
    K = sp.simplify(eom.jacobian(sp.Matrix(Q)).subs(zero))
    return M0, C, K


# -- the vector field's Taylor coefficients (G6) ------------------------------------------
def homogeneous_parts(expr, order: int, coords=STATE) -> list:
    """[P_0, ..., P_order]: the homogeneous parts of degree n of the Maclaurin series of
    ``expr`` in ``coords``, P_n = (1/n!) d^n/de^n expr(e x) at e = 0 (differentiation, no
    series expansion: the derivatives of sin and cos at 0 are exact numbers)."""
    scaled = sp.sympify(expr).subs({s: eps * s for s in coords}, simultaneous=True)
    out, d = [], scaled
    for n in range(order + 1):
        out.append(sp.expand(d.subs(eps, 0) / sp.factorial(n)))
        d = sp.diff(d, eps)
    return out


def maclaurin(expr, order: int):
    """D8 by differentiation: the Maclaurin truncation of ``expr`` (matrix elementwise) to total
    degree ``order`` in (q, q', q''); equal to ``reference.derivation.small_parameter_series``."""
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: maclaurin(e, order))
    return sp.expand(sum(homogeneous_parts(expr, order, ALL_COORDS)))


def taylor_parts(eom) -> dict:
    """M0, M1, M2 (parts of M(q) by degree) and R0 .. R3 (parts of R(q, q')) of ``eom``."""
    eom = sp.Matrix(eom)
    M = mass_matrix_of(eom)
    R = residual_of(eom)
    Mp = [[homogeneous_parts(M[i, j], 2) for j in range(2)] for i in range(2)]
    Rp = [homogeneous_parts(R[i], 3) for i in range(2)]
    mat = lambda n: sp.Matrix(2, 2, lambda i, j: Mp[i][j][n])  # noqa: E731
    vec = lambda n: sp.Matrix([Rp[0][n], Rp[1][n]])  # noqa: E731
    return {"M0": mat(0), "M1": mat(1), "M2": mat(2), "R0": vec(0), "R1": vec(1),
            "R2": vec(2), "R3": vec(3)}


@functools.lru_cache(maxsize=None)
def lambdified_parts(key: str):
    """The Taylor parts of the model ``key`` (``model_equations``) as numpy functions of
    (y, params): "M0", "M1", "M2" -> (2, 2) lists, "R1", "R2", "R3" -> 2-lists, of
    (q1, q2, q1', q2', *GENERAL_PARAMS); complex y allowed."""
    return {name: sp.lambdify(STATE + GENERAL_PARAMS, list(expr), "numpy")
            for name, expr in model_taylor_parts(key).items()}


@functools.lru_cache(maxsize=None)
def model_taylor_parts(key: str) -> dict:
    """``taylor_parts(model_equations(key))``, derived once per machine (kept on disk by
    ``reference.symbolic_cache``, keyed by the source of the modules deriving them)."""
    from reference.symbolic_cache import cached_expressions
    if key not in ("exact", "consistent", "paper"):
        model_equations(key)   # raises the KeyError naming the models
    return cached_expressions(f"taylor_parts_{key}", _deriving_modules(paper=key == "paper"),
                              lambda: taylor_parts(model_equations(key)))


class VectorField:
    """y' = A y + f2(y) + f3(y) + ... of the model ``key`` at ``params`` (G6), numerically:
    a1 = M0^-1 R1, f2 = M0^-1 (R2 - M1 a1), f3 = M0^-1 (R3 - M2 a1 - M1 M0^-1 (R2 - M1 a1))
    for the acceleration rows (the rate rows are q', linear). y: (4,), real or complex."""

    def __init__(self, key: str, params):
        self.fns = lambdified_parts(key)
        self.pv = param_values(params)
        self.M0 = self._eval("M0", (0.0,) * 4, (2, 2)).real
        self.M0inv = np.linalg.inv(self.M0)

    def _eval(self, name, y, shape):
        vals = self.fns[name](*y, *self.pv)
        return np.array([complex(v) for v in vals]).reshape(shape)

    def parts(self, y):
        """(a1, f2, f3) of the acceleration rows at the state y (each (2,), complex)."""
        y = tuple(complex(v) for v in y)
        R1, R2, R3 = (self._eval(n, y, (2,)) for n in ("R1", "R2", "R3"))
        M1, M2 = (self._eval(n, y, (2, 2)) for n in ("M1", "M2"))
        a1 = self.M0inv @ R1
        b2 = R2 - M1 @ a1
        f2 = self.M0inv @ b2
        f3 = self.M0inv @ (R3 - M2 @ a1 - M1 @ (self.M0inv @ b2))
        return a1, f2, f3

    def quadratic(self, y) -> np.ndarray:
        """f2(y) as a 4-vector (rate rows 0)."""
        return np.concatenate([np.zeros(2), self.parts(y)[1]])

    def cubic(self, y) -> np.ndarray:
        """f3(y) as a 4-vector (rate rows 0)."""
        return np.concatenate([np.zeros(2), self.parts(y)[2]])

    def trilinear(self, u, v, w) -> np.ndarray:
        """C(u, v, w) = d^3 f/dy^3 (0)[u, v, w] by polarization of the homogeneous cubic f3
        (f3(y) = C(y, y, y)/6): C = P(u+v+w) - P(u+v) - P(u+w) - P(v+w) + P(u) + P(v) + P(w),
        exact for a cubic up to round-off."""
        P = self.cubic
        u, v, w = (np.asarray(x, dtype=complex) for x in (u, v, w))
        return P(u + v + w) - P(u + v) - P(u + w) - P(v + w) + P(u) + P(v) + P(w)

    def bilinear(self, u, v) -> np.ndarray:
        """B(u, v) = d^2 f/dy^2 (0)[u, v] = P2(u+v) - P2(u) - P2(v) (f2(y) = B(y, y)/2)."""
        P = self.quadratic
        u, v = (np.asarray(x, dtype=complex) for x in (u, v))
        return P(u + v) - P(u) - P(v)


@functools.lru_cache(maxsize=None)
def model_equations(key: str) -> sp.Matrix:
    """The equations E = 0 of the model ``key`` with dampers: "exact" (G3), "consistent" (G4),
    "paper" (Eq. 41 as printed, at mu = 2, kappa = 1, J = 0, plus the dampers R2)."""
    if key in ("exact", "consistent"):
        return general_equations()[key]
    if key == "paper":
        from reference.derivation import model_class_equations
        from reference.models.paper import PaperModel
        return (model_class_equations(PaperModel) - damping_forces()).applyfunc(sp.expand)
    raise KeyError(f"unknown model {key!r}: exact, consistent or paper")


@functools.lru_cache(maxsize=None)
def lambdified_linear():
    """(M0, C, K + K_F) of G5 as numpy functions of ``GENERAL_PARAMS`` (each a (2, 2) list)."""
    return tuple(sp.lambdify(GENERAL_PARAMS, list(mat), "numpy") for mat in linear_matrices())


def state_matrix(params) -> np.ndarray:
    """A of y' = A y + ... (G5), SI, from the derivation (4, 4)."""
    fM, fC, fK = lambdified_linear()
    pv = param_values(params)
    M0 = np.array(fM(*pv), dtype=float).reshape(2, 2)
    C = np.array(fC(*pv), dtype=float).reshape(2, 2)
    K = np.array(fK(*pv), dtype=float).reshape(2, 2)
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -np.linalg.solve(M0, K)
    A[2:, 2:] = -np.linalg.solve(M0, C)
    return A


@functools.lru_cache(maxsize=None)
def _lambdified_eom(key: str):
    eom = general_equations()[key]
    return (sp.lambdify(STATE + GENERAL_PARAMS, list(mass_matrix_of(eom)), "numpy"),
            sp.lambdify(STATE + GENERAL_PARAMS, list(residual_of(eom)), "numpy"))


def numeric_rhs(key: str, params):
    """y' of G3 ("exact") or G4 ("consistent") by ``numpy.linalg.solve`` on the lambdified
    M and R (independent of reference/models); y of shape (4,)."""
    fM, fR = _lambdified_eom(key)
    pv = param_values(params)

    def rhs(t, y):
        y = np.asarray(y, dtype=float)
        M = np.array(fM(*y, *pv), dtype=float).reshape(2, 2)
        R = np.array(fR(*y, *pv), dtype=float)
        return np.concatenate([y[2:], np.linalg.solve(M, R)])
    return rhs


__all__ = ["mu", "kappa", "J", "GENERAL_PARAMS", "PAPER_VALUES", "param_values", "energies",
           "general_equations", "derive_general_equations", "linear_matrices", "taylor_parts",
           "lambdified_parts", "model_taylor_parts", "VectorField", "model_equations", "homogeneous_parts",
           "maclaurin", "lambdified_linear",
           "state_matrix", "numeric_rhs", "QDD"]
