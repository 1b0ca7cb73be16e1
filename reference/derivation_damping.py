"""SymPy derivation of the joint damping of the two-bar column.

Extends the derivation of ``reference/derivation.py`` (Eqs. D1-D10) by viscous rotational
dampers, c1 at A on the absolute rate of bar AB and c2 at B on the relative rate of the
bars (where the springs sit):

    D = c1/2 q1'^2 + c2/2 (q2' - q1')^2                                   (R1, Rayleigh)
    Q^D_i = -dD/dq_i'  =>  Q^D = -[[c1 + c2, -c2], [-c2, c2]] q' = -C_D q'  (R2)

Lagrange's equations with dissipation, d/dt dT/dq' - dT/dq + dV/dq + dD/dq' = Q^nc, give

    E^damped = E (D7) + C_D q' = 0                                          (R3)

Q^D is linear in the rates and independent of q, so the Maclaurin truncation (D8) leaves
it untouched: the consistent damped model is D9 + C_D q' (R4), and the linearization is

    M0 q'' + C_D q' + (K + K_F) q = 0                                       (R5)

Energy balance: d/dt (T + U + V_g) = Q^F . q' - 2 D (R6), so at F = 0 the mechanical energy
falls at the rate 2 D = c1 q1'^2 + c2 (q2' - q1')^2.

Linear stability of R5 (dimensionless: f = F L/k, gamma = m g L/k, zeta_i = c_i/sqrt(k m L^2),
s~ = s sqrt(m L^2/k)): the characteristic polynomial det(M0 s^2 + C_D s + K) is the quartic
a4 s^4 + a3 s^3 + a2 s^2 + a1 s + a0 (R7); with a4 > 0 every root has Re s < 0 iff all a_i > 0
and the Hurwitz determinant H3 = a1 a2 a3 - a0 a3^2 - a4 a1^2 > 0 (Routh-Hurwitz for a
quartic). A complex pair crosses the imaginary axis (flutter) where H3 = 0 (R8). Along a ray
zeta1 = eps, zeta2 = beta eps, a3 and a1 are O(eps), so H3 = eps^2 h(f, beta, gamma) + O(eps^4)
and the flutter load of vanishing damping is the root of h (R9), ``vanishing_damping_limit``:
at gamma = 0 it is (4 beta^2 + 33 beta + 4) / (12 beta^2 + 14 beta + 2), 41/28 at beta = 1
(Kirillov & Verhulst, ZAMM 2010), not Ziegler's 7/2 - sqrt 2: the destabilization paradox.

Mass-proportional damping C = alpha M0 (e.g. air drag on the masses, not a joint damper)
is the classical exception (R10): det(M0 (s^2 + alpha s) + K) = 0 gives
s^2 + alpha s + lambda_j = 0 with lambda_j the undamped eigenvalues of M0^-1 K, so the
flutter boundary of vanishing alpha is the undamped one (no paradox).
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp

from reference.derivation import (ALL_COORDS, PARAMS, QD, QDD, STATE, F, Q, derive, f_, g,
                                  gamma_, k, L, m, mass_matrix_of, residual_of,
                                  small_parameter_series)

c1, c2 = sp.symbols("c1 c2", nonnegative=True)
#: dimensionless dampers zeta_i = c_i / sqrt(k m L^2), ray parameters, Laplace variable
zeta1, zeta2 = sp.symbols("zeta1 zeta2", nonnegative=True)
beta, eps, alpha = sp.symbols("beta epsilon alpha", nonnegative=True)
s_ = sp.Symbol("s")
DAMPING = (c1, c2)


def rayleigh_dissipation() -> sp.Expr:
    """Eq. (R1): D = c1/2 q1'^2 + c2/2 (q2' - q1')^2."""
    return c1 / 2 * QD[0] ** 2 + c2 / 2 * (QD[1] - QD[0]) ** 2


def damping_forces() -> sp.Matrix:
    """Eq. (R2): Q^D_i = -dD/dq_i'."""
    D = rayleigh_dissipation()
    return sp.Matrix([-sp.diff(D, v) for v in QD])


def damping_matrix() -> sp.Matrix:
    """C_D = d^2 D / dq'^2 (R2), so Q^D = -C_D q'."""
    return sp.hessian(rayleigh_dissipation(), sp.Matrix(QD))


@functools.lru_cache(maxsize=None)
def damped_equations() -> dict:
    """R3 (exact) and R4 (consistent truncation of R3 to third order)."""
    dv = derive()
    exact = (dv.eom_exact - damping_forces()).applyfunc(sp.expand)
    return {"exact": exact, "consistent": small_parameter_series(exact, 3)}


@functools.lru_cache(maxsize=None)
def _lambdified(key: str):
    eom = damped_equations()[key]
    args = STATE + PARAMS + DAMPING
    return (sp.lambdify(args, list(mass_matrix_of(eom)), "numpy"),
            sp.lambdify(args, list(residual_of(eom)), "numpy"))


def numeric_rhs(key: str, params):
    """y' of the derived damped equations ``key`` ("exact": R3, "consistent": R4) solved by
    ``numpy.linalg.solve`` on the lambdified M and R (independent of reference/models);
    single state y of shape (4,)."""
    fM, fR = _lambdified(key)
    pv = (params.m, params.L, params.k, params.g, params.F, params.c1, params.c2)

    def rhs(t, y):
        y = np.asarray(y, dtype=float)
        M = np.array(fM(*y, *pv), dtype=float).reshape(2, 2)
        R = np.array(fR(*y, *pv), dtype=float)
        return np.concatenate([y[2:], np.linalg.solve(M, R)])
    return rhs


@functools.lru_cache(maxsize=None)
def _dissipation_function():
    return sp.lambdify(STATE + DAMPING, rayleigh_dissipation(), "numpy")


def dissipation(params, y):
    """Derived D (R1) in W/2 of states y = [q1, q2, q1', q2'] (..., 4); 2 D is the power lost."""
    y = np.asarray(y, dtype=float)
    return _dissipation_function()(y[..., 0], y[..., 1], y[..., 2], y[..., 3], params.c1,
                                   params.c2)


# -- linear stability (R5-R10) ---------------------------------------------------------
def _dimensionless_linear_matrices(damping: sp.Matrix):
    """(M0, C, K) of R5 per m L^2, sqrt(k m L^2), k: dimensionless, from the derivation."""
    dv = derive()
    sub = {F: f_ * k / L, g: gamma_ * k / (m * L)}
    M0 = sp.simplify(dv.M0 / (m * L**2))
    K = sp.simplify(((dv.K + dv.K_F) / k).subs(sub))
    return M0, damping, K


def characteristic_coefficients(damping: sp.Matrix | None = None) -> tuple[sp.Expr, ...]:
    """(a4, a3, a2, a1, a0) of det(M0 s~^2 + C s~ + K) (R7), dimensionless; default
    C = C_D / sqrt(k m L^2) = [[zeta1 + zeta2, -zeta2], [-zeta2, zeta2]]."""
    if damping is None:
        damping = damping_matrix().subs({c1: zeta1, c2: zeta2})
    M0, C, K = _dimensionless_linear_matrices(damping)
    poly = sp.Poly(sp.expand((M0 * s_**2 + C * s_ + K).det()), s_)
    coeffs = poly.all_coeffs()
    return tuple(sp.expand(c) for c in [0] * (5 - len(coeffs)) + coeffs)


def hurwitz_determinant(damping: sp.Matrix | None = None) -> sp.Expr:
    """H3 = a1 a2 a3 - a0 a3^2 - a4 a1^2 of the quartic R7 (R8)."""
    a4, a3, a2, a1, a0 = characteristic_coefficients(damping)
    return sp.expand(a1 * a2 * a3 - a0 * a3**2 - a4 * a1**2)


@functools.lru_cache(maxsize=None)
def vanishing_damping_limit() -> sp.Expr:
    """R9: f at which h(f, beta, gamma) = lim H3/eps^2 (zeta1 = eps, zeta2 = beta eps)
    vanishes; h is linear in f, so the limit is one rational function of beta and gamma."""
    H3 = hurwitz_determinant().subs({zeta1: eps, zeta2: beta * eps})
    h = sp.expand(sp.cancel(H3 / eps**2)).subs(eps, 0)
    (root,) = sp.solve(h, f_)
    return sp.factor(root)


def mass_proportional_limit() -> sp.Expr:
    """R10: lim alpha -> 0 of the flutter boundary H3 = 0 for C = alpha M0, as the
    condition on f (divided by alpha^2, alpha -> 0): its root is the undamped boundary."""
    dv = derive()
    M0 = sp.simplify(dv.M0 / (m * L**2))
    H3 = hurwitz_determinant(alpha * M0)
    return sp.factor(sp.expand(sp.cancel(H3 / alpha**2)).subs(alpha, 0))


__all__ = ["rayleigh_dissipation", "damping_forces", "damping_matrix", "damped_equations",
           "numeric_rhs", "dissipation", "characteristic_coefficients", "hurwitz_determinant",
           "vanishing_damping_limit", "mass_proportional_limit", "c1", "c2", "zeta1", "zeta2",
           "beta", "eps", "alpha", "s_", "ALL_COORDS", "Q", "QDD"]
