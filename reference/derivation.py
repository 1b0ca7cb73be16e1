"""SymPy derivation of the two-bar column's equations of motion (reference/DERIVATION.md).

From the kinematics (paper Eqs. 1-6), the energies (Eqs. 8-12) and the generalized
forces (Eqs. 14, 27-29) this module derives, with Lagrange's equations (Eq. 13),

* the EXACT equations of motion (Eq. D7), and
* their consistent third-order truncation (Eq. D9): every term of D7 expanded in the
  amplitude, q -> eps q, q' -> eps q', q'' -> eps q'', to O(eps^3) (Eq. D8),

and the intermediate quantities the paper prints (T, U, W, V, the Lagrange terms
(19)-(26), F^nc (29)-(30), M (32), C (36), K (37), K_U (39), K_W (40), Eq. (41)).
``compare_with_paper()`` compares every printed equation (1)-(43) with the derivation,
term by term; ``measure_effects()`` measures what each disagreement does to the
dynamics; ``python -m reference.derivation --write-errata`` writes reference/ERRATA.md
from those two (nothing in that file is typed by hand but the prose).

Frame. We use x right, y UP, gravity along -y, A at the origin, so that
B = L (sin q1, cos q1), C = B + L (sin q2, cos q2) (the column stands up). The paper's
Eqs. (2)-(3) print r = L (sin q i - cos q j); with the destabilising self-weight of
Eqs. (11), (22), (40) the paper's j must point ALONG gravity (down). The mapping is

    paper (i, j)  <->  ours (x, -y):   x = x_paper,  y = -y_paper,  same angles q1, q2,

under which Eqs. (2)-(6) and (28) are ours (erratum E1 of ERRATA.md). The follower
force at C is F along C -> B in both readings.

Everything symbolic is cached (``functools.lru_cache``), so tests pay the derivation
once per process; ``lambdify``-ed functions give numbers.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import sympy as sp

# -- symbols ------------------------------------------------------------------------
m, L, k, g, F = sp.symbols("m L k g F", positive=True)
q1, q2 = sp.symbols("q1 q2", real=True)
q1d, q2d = sp.symbols("q1dot q2dot", real=True)
q1dd, q2dd = sp.symbols("q1ddot q2ddot", real=True)
eps = sp.Symbol("epsilon", positive=True)
lam = sp.Symbol("lambda")
#: dimensionless groups: f = F L/k, gamma = m g L/k, Lam = lambda m L^2/k (lambda = omega^2)
f_, gamma_, Lam_ = sp.symbols("f gamma Lambda", real=True)

Q, QD, QDD = (q1, q2), (q1d, q2d), (q1dd, q2dd)
STATE = Q + QD
PARAMS = (m, L, k, g, F)
ALL_COORDS = Q + QD + QDD

#: lumped masses: 2m at B, m at C (Hyp. 3; the mass m at A never moves, Eqs. 1, 4)
NODE_MASSES = {"A": m, "B": 2 * m, "C": m}

ERRATA_PATH = Path(__file__).with_name("ERRATA.md")


# -- the small tools -----------------------------------------------------------------
def time_derivative(expr):
    """d/dt of an expression in (q, q', q'') by the chain rule (q'' is the highest)."""
    return sum(sp.diff(expr, a) * b for a, b in zip(Q + QD, QD + QDD))


def small_parameter_series(expr, order: int):
    """Eq. (D8): substitute q -> eps q, q' -> eps q', q'' -> eps q'', keep eps^0..eps^order,
    set eps = 1 (a Maclaurin truncation in the amplitude, total degree <= order)."""
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: small_parameter_series(e, order))
    scaled = sp.sympify(expr).subs({s: eps * s for s in ALL_COORDS}, simultaneous=True)
    ser = sp.series(scaled, eps, 0, order + 1).removeO()
    return sp.expand(ser.subs(eps, 1))


def lowest_order(expr) -> int | None:
    """Lowest total degree in (q, q', q'') of the Maclaurin series of ``expr`` (None if 0)."""
    if isinstance(expr, sp.MatrixBase):
        orders = [o for o in (lowest_order(e) for e in expr) if o is not None]
        return min(orders) if orders else None
    scaled = sp.sympify(expr).subs({s: eps * s for s in ALL_COORDS}, simultaneous=True)
    for n in range(0, 12):
        c = sp.simplify(sp.diff(scaled, eps, n).subs(eps, 0))
        if c != 0:
            return n
    return None


def is_zero(expr) -> bool:
    """Exact symbolic zero test (matrices elementwise)."""
    if isinstance(expr, sp.MatrixBase):
        return all(is_zero(e) for e in expr)
    e = sp.expand(sp.sympify(expr))
    if e == 0:
        return True
    return sp.simplify(sp.expand_trig(e)) == 0


def lagrange_equations(T, V, Qnc) -> sp.Matrix:
    """Eqs. (13)/(18): E_i = d/dt dT/dq_i' - dT/dq_i + dV/dq_i - Q_i^nc (= 0), i = 1, 2."""
    return sp.Matrix([time_derivative(sp.diff(T, QD[i])) - sp.diff(T, Q[i])
                      + sp.diff(V, Q[i]) - Qnc[i] for i in range(2)])


def generalized_forces(forces: dict, positions: dict) -> sp.Matrix:
    """Eq. (14): Q_i = sum_j f_j . d r_j / d q_i."""
    return sp.Matrix([sum((forces[n].T * sp.diff(positions[n], Q[i]))[0] for n in forces)
                      for i in range(2)])


def mass_matrix_of(eom) -> sp.Matrix:
    """M(q) = d E / d q'' of the equations of motion E = 0."""
    return sp.Matrix(eom).jacobian(sp.Matrix(QDD))


def residual_of(eom) -> sp.Matrix:
    """R(q, q') with E = M q'' - R."""
    return -sp.Matrix(eom).subs({a: 0 for a in QDD})


def linear_matrices_of(eom):
    """(M0, K) of the linearization about q = q' = 0: M0 q'' + K q = 0 (K includes the
    circulatory follower part, so it need not be symmetric)."""
    zero = {s: 0 for s in ALL_COORDS}
    M0 = mass_matrix_of(eom).subs(zero)
    K = sp.Matrix(eom).jacobian(sp.Matrix(Q)).subs(zero)
    return sp.simplify(M0), sp.simplify(K)


def christoffel_matrix(M) -> sp.Matrix:
    """C(q, q') with C_ij = 1/2 sum_k (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) q_k'; then
    C q' is the velocity-squared force of Lagrange's equations and M' - 2C is skew."""
    return sp.Matrix(2, 2, lambda i, j: sp.Rational(1, 2) * sum(
        (sp.diff(M[i, j], Q[kk]) + sp.diff(M[i, kk], Q[j]) - sp.diff(M[j, kk], Q[i])) * QD[kk]
        for kk in range(2)))


def dimensionless(expr):
    """Substitute F = f k/L, g = gamma k/(m L) and lambda = Lambda k/(m L^2)."""
    return sp.simplify(sp.sympify(expr).subs({F: f_ * k / L, g: gamma_ * k / (m * L),
                                              lam: Lam_ * k / (m * L**2)}))


# -- the derivation ------------------------------------------------------------------
def kinematics(vertical: int = +1):
    """Eqs. (1)-(3) as column vectors (x, y), y up: A = 0, B = L (sin q1, v cos q1),
    C = B + L (sin q2, v cos q2); v = +1: the standing column (ours, Eq. D1),
    v = -1: the printed Eqs. (2)-(3) read with j = +y (the column hangs)."""
    v = sp.Integer(vertical)
    rA = sp.Matrix([0, 0])
    rB = L * sp.Matrix([sp.sin(q1), v * sp.cos(q1)])
    rC = rB + L * sp.Matrix([sp.sin(q2), v * sp.cos(q2)])
    return {"A": rA, "B": rB, "C": rC}


def energies_and_forces(vertical: int = +1) -> dict:
    """T (D3), U (D4), V_g and W (D5), the follower's generalized forces (D6) for the
    kinematics ``kinematics(vertical)``; gravity along -y, follower F along C -> B."""
    r = kinematics(vertical)
    v = {n: r[n].applyfunc(time_derivative) for n in r}
    T = sp.trigsimp(sp.expand(sum(NODE_MASSES[n] * (v[n].T * v[n])[0] for n in r) / 2))
    U = k / 2 * (q1**2 + (q2 - q1) ** 2)
    Vg = sum(NODE_MASSES[n] * g * r[n][1] for n in r)
    zero = {s: 0 for s in Q}
    W = sp.simplify(-(Vg - Vg.subs(zero)))
    f3 = F * (r["B"] - r["C"]) / L
    Qf = generalized_forces({"C": f3}, r).applyfunc(sp.simplify)
    weights = {n: sp.Matrix([0, -NODE_MASSES[n] * g]) for n in r}
    Qg = generalized_forces(weights, r).applyfunc(sp.simplify)
    return {"positions": r, "velocities": v, "T": T, "U": U, "Vg": Vg, "W": W,
            "V": sp.expand(U - W), "f3": f3, "Q_follower": Qf, "Q_gravity": Qg}


@dataclass(frozen=True)
class Derivation:
    """All derived quantities (sympy), in our frame (y up)."""

    positions: dict
    velocities: dict
    T: sp.Expr               # D3
    U: sp.Expr               # D4
    Vg: sp.Expr              # D5, potential of the self-weight
    W: sp.Expr               # D5, work of the self-weight from the straight column
    V: sp.Expr               # U - W (Eq. 9)
    Q_follower: sp.Matrix    # D6
    Q_gravity: sp.Matrix     # Eq. (14) applied to the weights (= -dVg/dq)
    lagrange_terms: dict     # "(19)".."(26)": exact d/dt dT/dq', -dT/dq, dU/dq, -dW/dq
    eom_exact: sp.Matrix     # D7 (rows E_i = 0)
    eom_consistent: sp.Matrix  # D9
    mass_matrix: sp.Matrix   # exact M(q)
    christoffel: sp.Matrix   # exact C(q, q') (Christoffel form)
    M0: sp.Matrix            # D10
    K_U: sp.Matrix
    K_W: sp.Matrix
    K_F: sp.Matrix           # circulatory (follower) stiffness
    K: sp.Matrix             # K_U + K_W (conservative, symmetric)


@functools.lru_cache(maxsize=None)
def derive() -> Derivation:
    """The derivation of DERIVATION.md (D1-D10), cached."""
    ef = energies_and_forces(+1)
    T, U, W, V = ef["T"], ef["U"], ef["W"], ef["V"]
    terms = {
        "(19)": sp.expand(time_derivative(sp.diff(T, q1d))),
        "(20)": -sp.diff(T, q1),
        "(21)": sp.diff(U, q1),
        "(22)": -sp.diff(W, q1),
        "(23)": sp.expand(time_derivative(sp.diff(T, q2d))),
        "(24)": -sp.diff(T, q2),
        "(25)": sp.diff(U, q2),
        "(26)": -sp.diff(W, q2),
    }
    eom = lagrange_equations(T, V, ef["Q_follower"]).applyfunc(lambda e: sp.trigsimp(sp.expand(e)))
    eom_cons = small_parameter_series(eom, 3)
    Mq = mass_matrix_of(eom).applyfunc(sp.simplify)
    zero = {s: 0 for s in Q}
    hess = lambda e: sp.hessian(e, Q).subs(zero)  # noqa: E731
    K_F = -ef["Q_follower"].jacobian(sp.Matrix(Q)).subs(zero)
    M0, _ = linear_matrices_of(eom)
    return Derivation(
        positions=ef["positions"], velocities=ef["velocities"], T=T, U=U, Vg=ef["Vg"], W=W,
        V=V, Q_follower=ef["Q_follower"], Q_gravity=ef["Q_gravity"], lagrange_terms=terms,
        eom_exact=eom, eom_consistent=eom_cons, mass_matrix=Mq,
        christoffel=christoffel_matrix(Mq).applyfunc(sp.simplify), M0=M0, K_U=hess(U),
        K_W=-hess(W), K_F=sp.simplify(K_F), K=hess(V))


def four_terms(eom) -> dict:
    """The code's four terms (reference/models/base.py) read off E = 0:
    coupling = M12/(m L^2), gyroscopic s with E1 ~ s q2'^2, E2 ~ -s q1'^2 (per m L^2),
    gravity (G1, G2) per m g L, follower P = F1^nc / (F L)."""
    eom = sp.Matrix(eom)
    M = mass_matrix_of(eom)
    s1 = sp.diff(eom[0], q2d, 2) / (2 * m * L**2)
    s2 = -sp.diff(eom[1], q1d, 2) / (2 * m * L**2)
    static = eom.subs({a: 0 for a in QD + QDD})
    G = -sp.diff(static, g) / (m * L)
    P = -sp.diff(static[0], F) / L
    out = {"coupling": sp.simplify(M[0, 1] / (m * L**2)), "coupling_21": sp.simplify(M[1, 0] / (m * L**2)),
           "gyroscopic": sp.simplify(s1), "gyroscopic_row2": sp.simplify(s2),
           "gravity": (sp.simplify(G[0]), sp.simplify(G[1])), "follower": sp.simplify(P),
           "follower_row2": sp.simplify(-sp.diff(static[1], F) / L)}
    # what the four terms do not cover must be exactly the springs k (2 q1 - q2), k (q2 - q1)
    rebuilt = model_equations(out["coupling"], out["gyroscopic"], out["gravity"], out["follower"])
    out["remainder"] = (eom - rebuilt).applyfunc(lambda e: sp.simplify(sp.expand(e)))
    return out


def model_equations(coupling, gyroscopic, gravity, follower) -> sp.Matrix:
    """E = 0 of the structure of reference/models/base.py from its four terms:
    E1 = m L^2 [3 q1'' + c q2'' + s q2'^2] + k (2 q1 - q2) - m g L G1 - F L P
    E2 = m L^2 [c q1'' + q2'' - s q1'^2]   + k (q2 - q1)   - m g L G2."""
    c, s, (G1, G2), P = coupling, gyroscopic, gravity, follower
    return sp.Matrix([
        m * L**2 * (3 * q1dd + c * q2dd + s * q2d**2) + k * (2 * q1 - q2) - m * g * L * G1 - F * L * P,
        m * L**2 * (c * q1dd + q2dd - s * q1d**2) + k * (q2 - q1) - m * g * L * G2])


def model_class_equations(model_cls) -> sp.Matrix:
    """E = 0 of a TwoBarColumnModel subclass, built from its four term functions called
    on sympy symbols (works for the polynomial models; ``exact`` uses numpy's cos/sin)."""
    return model_equations(model_cls.coupling(q1, q2), model_cls.gyroscopic(q1, q2),
                           model_cls.gravity(q1, q2), model_cls.follower(q1, q2)
                           ).applyfunc(lambda e: sp.expand(sp.nsimplify(e, rational=True)))


# -- the printed equations (transcribed from the paper) --------------------------------
d_ = q1 - q2


def printed_equations() -> dict:
    """The paper's printed formulas, transcribed as they stand (vectors in the paper's (i, j)
    components; energies and forces as printed). Eq. (10) keeps its printed q1^2 q2."""
    half = sp.Rational(1, 2)
    M32 = m * L**2 * sp.Matrix([[3, 1 - half * d_**2], [1 - half * d_**2, 1]])
    C36 = m * L**2 * sp.Matrix([[0, q2d * d_], [-q1d * d_, 0]])
    K37 = sp.Matrix([[2 * k - 3 * m * g * L, -k], [-k, k - m * g * L]])
    F29 = -F * L * (-q1 + q2 + q1**3 / 6 - q2**3 / 6 + q1 * q2**2 / 2 - q2 * q1**2 / 2)
    Fnc = sp.Matrix([F29, 0])
    qdd, qd, q = sp.Matrix(QDD), sp.Matrix(QD), sp.Matrix(Q)
    M34 = m * L**2 * sp.Matrix([[3, 1], [1, 1]])
    M35 = m * L**2 * sp.Matrix([[0, -half * d_**2], [-half * d_**2, 0]])
    K39 = k * sp.Matrix([[2, -1], [-1, 1]])
    K40 = -m * g * L * sp.Matrix([[3, 0], [0, 1]])
    return {
        "(1)": sp.Matrix([0, 0]),
        "(2)": L * sp.Matrix([sp.sin(q1), -sp.cos(q1)]),
        "(3)": L * sp.Matrix([sp.sin(q1) + sp.sin(q2), -(sp.cos(q1) + sp.cos(q2))]),
        "(4)": sp.Matrix([0, 0]),
        "(5)": L * sp.Matrix([q1d * sp.cos(q1), q1d * sp.sin(q1)]),
        "(6)": L * sp.Matrix([q1d * sp.cos(q1) + q2d * sp.cos(q2), q1d * sp.sin(q1) + q2d * sp.sin(q2)]),
        "(7)": (1 - q1**2 / 2, q1 - q1**3 / 6),
        "(8)": half * m * L**2 * (3 * q1d**2 + q2d**2 + 2 * (q1d * q2d - q1d * q2d * q1**2 / 2
                                                           - q1d * q2d * q2**2 / 2 + q1d * q2d * q1 * q2)),
        "(10)": half * k * (2 * q1**2 + q2**2 - 2 * q1**2 * q2),
        "(11)": half * m * g * L * (3 * q1**2 + q2**2),
        "(12)": half * (k * (2 * q1**2 + q2**2 - 2 * q1 * q2) - m * g * L * (3 * q1**2 + q2**2)),
        "(19)": m * L**2 * (3 * q1dd + q2dd - q2dd / 2 * d_**2 + q2d**2 * d_ - q1d * q2d * d_),
        "(20)": m * L**2 * q1d * q2d * d_,
        "(21)": k * (2 * q1 - q2),
        "(22)": -3 * m * g * L * q1,
        "(23)": m * L**2 * (q1dd + q2dd - q1dd / 2 * d_**2 - q1d**2 * d_ + q1d * q2d * d_),
        "(24)": -m * L**2 * q1d * q2d * d_,
        "(25)": -k * (q1 - q2),
        "(26)": -m * g * L * q2,
        "(27)": (sp.Matrix([0, 0]), sp.Matrix([0, 0])),
        "(28)": F * sp.Matrix([-sp.sin(q2), sp.cos(q2)]),
        "(29)": F29,
        "(30)": sp.Integer(0),
        "(32)": M32, "(34)": M34, "(35)": M35, "(36)": C36,
        "(37)": K37, "(39)": K39, "(40)": K40,
        "(41)": M32 * qdd + C36 * qd + K37 * q - Fnc,
        # (42)/(43): the grouping brackets of [M~] + [M_q] and [K_U] + [K_W] are missing in
        # the text rendering; read with them restored
        "(43)": (M34 + M35) * qdd + C36 * qd + (K39 + K40) * q - Fnc,
    }


# -- lambdified numbers -----------------------------------------------------------------
def _broadcast(vals, shape):
    return np.array([np.broadcast_to(np.asarray(v, dtype=float), shape) for v in vals])


@functools.lru_cache(maxsize=None)
def _lambdified_eom(eom_key: str):
    eom = {"exact": lambda: derive().eom_exact,
           "consistent": lambda: derive().eom_consistent}[eom_key]()
    return lambdify_eom(tuple(eom))


def lambdify_eom(eom):
    """(M(y, p), R(y, p)) as numpy functions of (q1, q2, q1', q2', m, L, k, g, F)."""
    eom = sp.Matrix(eom)
    M = mass_matrix_of(eom)
    R = residual_of(eom)
    fM = sp.lambdify(STATE + PARAMS, list(M), "numpy")
    fR = sp.lambdify(STATE + PARAMS, list(R), "numpy")
    return fM, fR


def numeric_rhs(eom, params):
    """y' = f(t, y) of E = 0 solved by ``numpy.linalg.solve`` on the lambdified M and R
    (independent of the closed-form RHS of reference/models); y of shape (4,) or (4, n)."""
    fM, fR = lambdify_eom(eom) if not isinstance(eom, str) else _lambdified_eom(eom)
    pv = (params.m, params.L, params.k, params.g, params.F)

    def rhs(t, y):
        y = np.asarray(y, dtype=float)
        shape = y.shape[1:]
        Mv = _broadcast(fM(*y, *pv), shape).reshape((2, 2) + shape)
        Rv = _broadcast(fR(*y, *pv), shape)
        Mv = np.moveaxis(Mv, (0, 1), (-2, -1))
        acc = np.linalg.solve(Mv, np.moveaxis(Rv, 0, -1)[..., None])[..., 0]
        return np.concatenate([y[2:], np.moveaxis(acc, -1, 0)])
    return rhs


def exact_rhs(params):
    """RHS of the derived exact EOM (D7) for ``params``."""
    return numeric_rhs("exact", params)


def consistent_rhs(params):
    """RHS of the derived consistent truncation (D9) for ``params``."""
    return numeric_rhs("consistent", params)


@functools.lru_cache(maxsize=None)
def _energy_function():
    dv = derive()
    return sp.lambdify(STATE + PARAMS, dv.T + dv.U + dv.Vg, "numpy")


def energy(params, y):
    """Derived T + U + V_g (D3-D5) in J, of y = [q1, q2, q1', q2'] (..., 4)."""
    y = np.asarray(y, dtype=float)
    return _energy_function()(y[..., 0], y[..., 1], y[..., 2], y[..., 3], params.m, params.L,
                              params.k, params.g, params.F)


def linear_state_matrix(params) -> np.ndarray:
    """A of y' = A y from the derived linearization (D10)."""
    dv = derive()
    sub = dict(zip(PARAMS, (params.m, params.L, params.k, params.g, params.F)))
    M0 = np.array(dv.M0.subs(sub), dtype=float)
    K = np.array((dv.K + dv.K_F).subs(sub), dtype=float)
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -np.linalg.solve(M0, K)
    return A


# -- linear stability from any equations of motion -----------------------------------
def characteristic_polynomial(eom) -> sp.Expr:
    """det(K - lambda M0) of the linearization of ``eom``, dimensionless (D11: in f, gamma,
    Lambda, divided by k^2)."""
    M0, K = linear_matrices_of(eom)
    return sp.expand(dimensionless((K - lam * M0).det() / k**2))


def stability_closed_forms(eom) -> dict:
    """Closed forms (D12) of the linearization of ``eom``: the characteristic polynomial in
    Lambda, the loads f where its discriminant vanishes (flutter boundaries), the load f
    where its constant term vanishes (det K = 0, divergence boundary)."""
    poly = sp.Poly(characteristic_polynomial(eom), Lam_)
    a2, a1, a0 = poly.all_coeffs()
    disc = sp.expand(a1**2 - 4 * a2 * a0)
    flutter = [sp.simplify(r) for r in sp.solve(disc, f_)]
    divergence = [sp.simplify(r) for r in sp.solve(a0, f_)]
    return {"polynomial": poly.as_expr(), "coefficients": (a2, a1, a0),
            "discriminant": disc, "flutter_boundaries": flutter,
            "divergence_boundaries": divergence}


def first_flutter_load(eom, params) -> float | None:
    """Lowest F >= 0 (N) at which the linearization of ``eom`` (with ``params``' m, L, k, g)
    loses stability by frequency coalescence at omega^2 > 0, the column stable just below."""
    cf = stability_closed_forms(eom)
    a2, a1, a0 = cf["coefficients"]
    gam = params.m * params.g * params.L / params.k
    cands = []
    for r in cf["flutter_boundaries"]:
        val = complex(sp.N(r.subs(gamma_, gam)))
        if abs(val.imag) < 1e-12 and val.real >= 0:
            cands.append(val.real)
    for fv in sorted(cands):
        lam_c = float(sp.N((-a1 / (2 * a2)).subs({gamma_: gam, f_: fv})))
        below = [complex(z) for z in sp.Poly(cf["polynomial"].subs({gamma_: gam, f_: fv * (1 - 1e-9)}),
                                             Lam_).nroots()]
        stable_below = all(abs(z.imag) < 1e-9 and z.real > 0 for z in below)
        if lam_c > 0 and stable_below:
            return fv * params.k / params.L
    return None


def first_divergence_load(eom, params) -> float | None:
    """Lowest F >= 0 (N) at which a squared frequency of the linearization of ``eom`` passes
    through zero (det K = 0) with the column stable just below and unstable just above."""
    cf = stability_closed_forms(eom)
    gam = params.m * params.g * params.L / params.k

    def stable(fv):
        roots = sp.Poly(cf["polynomial"].subs({gamma_: gam, f_: fv}), Lam_).nroots()
        return all(abs(complex(z).imag) < 1e-9 and complex(z).real > 0 for z in roots)
    cands = sorted(v.real for v in (complex(sp.N(r.subs(gamma_, gam))) for r in cf["divergence_boundaries"])
                   if abs(v.imag) < 1e-12 and v.real > 0)
    for fv in cands:
        if stable(fv * (1 - 1e-9)) and not stable(fv * (1 + 1e-9)):
            return fv * params.k / params.L
    return None


def linear_frequencies(eom, params) -> tuple[float, ...]:
    """omega (rad/s) of the linearization of ``eom`` at ``params`` (ascending; NaN where
    omega^2 is not real positive)."""
    cf = stability_closed_forms(eom)
    p = sp.Poly(cf["polynomial"].subs({gamma_: params.gamma, f_: params.f}), Lam_)
    out = []
    for z in p.nroots():
        z = complex(z)
        out.append(math.sqrt(z.real) / params.time_scale if abs(z.imag) < 1e-12 and z.real > 0
                   else float("nan"))
    return tuple(sorted(out))


# -- a model from any equations of motion (for the errata's "what if" runs) ----------
def symbolic_model(eom, params, name: str, description: str = ""):
    """An ``AnalyticModel`` whose RHS is ``numeric_rhs(eom, params)``; integrable with
    ``reference.integrate.integrate``."""
    from reference.models.base import AnalyticModel

    class SymbolicModel(AnalyticModel):
        equation = "derived with reference/derivation.py"
        truncation_order = None

        def rhs(self, t, y):
            return self._rhs(t, y)

        def error_order(self):
            return None

    SymbolicModel.name = name
    SymbolicModel.description = description or name
    model = SymbolicModel(params)
    model._rhs = numeric_rhs(eom, params)
    return model


@functools.lru_cache(maxsize=None)
def variant_equations(variant: str) -> sp.Matrix:
    """Equations of motion of the "what if" variants the errata measure:

    printed_energies : Lagrange with the printed T (8), V = U - W with U of (12) and W (11),
                       F^nc (29): reproduces Eq. (41) exactly
    literal_U        : the same with the literal printed U of Eq. (10)
    literal_text_T   : the same with T truncated at second order ("we neglect terms of
                       higher order than third", Sec. 3.3)
    hanging_exact    : the exact EOM from Eqs. (2)-(3) read with j = +y (gravity along -j:
                       the column hangs, self-weight stabilising)
    """
    pr = printed_equations()
    Fnc = sp.Matrix([pr["(29)"], 0])
    U12 = sp.expand(pr["(12)"] + pr["(11)"])
    if variant == "printed_energies":
        return lagrange_equations(pr["(8)"], U12 - pr["(11)"], Fnc).applyfunc(sp.expand)
    if variant == "literal_U":
        return lagrange_equations(pr["(8)"], pr["(10)"] - pr["(11)"], Fnc).applyfunc(sp.expand)
    if variant == "literal_text_T":
        T2 = small_parameter_series(pr["(8)"], 3)
        return lagrange_equations(T2, U12 - pr["(11)"], Fnc).applyfunc(sp.expand)
    if variant == "hanging_exact":
        ef = energies_and_forces(-1)
        return lagrange_equations(ef["T"], ef["V"], ef["Q_follower"]).applyfunc(
            lambda e: sp.trigsimp(sp.expand(e)))
    raise KeyError(f"unknown variant {variant!r}")


# -- the comparison with every printed equation ----------------------------------------
@dataclass(frozen=True)
class Finding:
    """One term-by-term comparison of a printed equation with the derivation."""

    equation: str        # "(10)"
    part: str            # what is compared ("U", "row 1", "text: ...")
    printed: str
    derived: str
    agrees: bool
    note: str = ""
    erratum: str | None = None   # E1.. (ERRATA.md) when it disagrees
    difference: str = ""         # printed - derived

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def key(self) -> tuple[str, str]:
        return (self.equation, self.part)


def fmt(expr) -> str:
    """Compact plain-text form of a sympy expression (q' for q-dot)."""
    if isinstance(expr, sp.MatrixBase):
        rows = ["[" + ", ".join(fmt(e) for e in expr.row(i)) + "]" for i in range(expr.rows)]
        return "[" + ", ".join(rows) + "]" if expr.cols > 1 else "(" + ", ".join(
            fmt(e) for e in expr) + ")"
    s = sp.sstr(sp.sympify(expr))
    for a, b in (("q1ddot", "q1''"), ("q2ddot", "q2''"), ("q1dot", "q1'"), ("q2dot", "q2'")):
        s = s.replace(a, b)
    return s


def _compare(equation, part, printed, derived, note="", erratum=None, simplify=sp.expand):
    diff = (printed - derived) if not isinstance(printed, tuple) else None
    agrees = is_zero(diff)
    dtext = "" if agrees else fmt(diff.applyfunc(simplify) if isinstance(diff, sp.MatrixBase)
                                  else sp.factor(simplify(diff)))
    return Finding(equation, part, fmt(printed), fmt(derived), agrees, note,
                   None if agrees else erratum, dtext)


def _claim(equation, part, printed, derived, holds: bool, note="", erratum=None):
    return Finding(equation, part, printed, derived, bool(holds), note,
                   None if holds else erratum, "")


def total_degree(expr) -> int:
    return max(sp.Poly(t, *ALL_COORDS).total_degree() for t in sp.Add.make_args(sp.expand(expr)))


@functools.lru_cache(maxsize=None)
def compare_with_paper() -> tuple[Finding, ...]:
    """Every printed equation (1)-(43) against the derivation, term by term.

    Energies are compared with the Maclaurin series of the exact ones to fourth order
    (what a cubic EOM needs), forces, Lagrange terms and rows of the EOM to third order,
    M and C to second order, K with the Hessian at the straight column.
    """
    dv = derive()
    pr = printed_equations()
    ser = small_parameter_series
    out: list[Finding] = []
    to_ours = lambda v: sp.Matrix([v[0], -v[1]])  # noqa: E731  paper (i, j) with j along gravity

    # kinematics: read with j = +y (Hyp. 5, j = {0, 1}, drawn up) the printed column hangs
    hang = energies_and_forces(-1)
    W_hang = ser(hang["W"], 4)
    for eq, node in (("(2)", "B"), ("(3)", "C")):
        out.append(_compare(
            eq, f"r_{node}, j = +y", pr[eq], dv.positions[node],
            note=(f"agrees with j = -y (j along gravity): printed -> ours = "
                  f"{fmt(to_ours(pr[eq]).applyfunc(sp.expand))}; "
                  f"with j = +y the column hangs and the self-weight's work is W = {fmt(W_hang)} "
                  f"(to 4th order), the opposite sign of Eq. (11), i.e. stabilising"
                  if is_zero(to_ours(pr[eq]) - dv.positions[node]) else ""),
            erratum="E1", simplify=sp.trigsimp))
    out.append(_compare("(1)", "r_A", pr["(1)"], dv.positions["A"]))
    out.append(_compare("(4)", "r_A'", pr["(4)"], dv.velocities["A"]))
    for eq, src, node in (("(5)", "(2)", "B"), ("(6)", "(3)", "C")):
        out.append(_compare(eq, f"v_{node} = d/dt of printed {src}", pr[eq],
                            pr[src].applyfunc(time_derivative), simplify=sp.trigsimp))
        out.append(_compare(eq, f"v_{node}, j = -y", to_ours(pr[eq]), dv.velocities[node],
                            simplify=sp.trigsimp))
    cos7, sin7 = pr["(7)"]
    out.append(_compare("(7)", "cos q", cos7, ser(sp.cos(q1), 3)))
    out.append(_compare("(7)", "sin q", sin7, ser(sp.sin(q1), 3)))

    # energies
    T4 = ser(dv.T, 4)
    out.append(_compare("(8)", "T", pr["(8)"], T4,
                        note="equal to the 4th-order series of the exact T = m L^2/2 "
                             "[3 q1'^2 + q2'^2 + 2 q1' q2' cos(q1 - q2)]"))
    deg8 = total_degree(pr["(8)"])
    out.append(_claim(
        "(8)", "text of Sec. 3.3: 'we neglect terms of higher order than third'",
        "energies truncated above third order", f"Eq. (8) keeps terms of total degree {deg8} "
        f"(q1' q2' q1^2 ...), which a cubic EOM needs", deg8 <= 3,
        note="the equation is right and the sentence is not: dropping the 4th-order terms of T "
             "would remove every cubic inertia term of Eq. (41)", erratum="E5"))
    out.append(_compare("(9)", "V = U - W", dv.V, dv.U - dv.W))
    out.append(_compare("(10)", "U", pr["(10)"], dv.U,
                        note="the printed -2 q1^2 q2 is a typo for -2 q1 q2: Eqs. (12), (21), (25) "
                             "use the correct U = k/2 [q1^2 + (q2 - q1)^2]", erratum="E2"))
    out.append(_compare("(11)", "W", pr["(11)"], ser(dv.W, 4),
                        note="the printed W is the 2nd-order series of the exact "
                             "W = m g L [3 (1 - cos q1) + (1 - cos q2)]; its 4th-order terms give the "
                             "cubic self-weight forces of a cubic EOM", erratum="E3"))
    out.append(_compare("(12)", "V, strain part", pr["(12)"].subs(g, 0), dv.U,
                        note="agrees with the derived U, not with the printed Eq. (10)"))
    out.append(_compare("(12)", "V, self-weight part", sp.diff(pr["(12)"], g) * g,
                        -ser(dv.W, 4), erratum="E3",
                        note="second order only, as Eq. (11)"))

    # Lagrange's equations (13)-(18): definitions, checked as identities
    Lag = dv.T - dv.V
    out.append(_compare("(13)", "Lagrange, used for D7", lagrange_equations(dv.T, dv.V, dv.Q_follower),
                        dv.eom_exact, simplify=sp.trigsimp))
    out.append(_compare("(14)", "applied to the weights = -dV_g/dq", dv.Q_gravity,
                        -sp.Matrix([sp.diff(dv.Vg, s) for s in Q]), simplify=sp.trigsimp))
    out.append(_compare("(15)", "L = T - V", Lag, dv.T - dv.U + dv.W))
    eq16 = sp.Matrix([time_derivative(sp.diff(Lag, QD[i])) - sp.diff(Lag, Q[i]) for i in range(2)])
    out.append(_compare("(16)", "d/dt dL/dq' - dL/dq", eq16 - dv.Q_follower, dv.eom_exact,
                        simplify=sp.trigsimp))
    out.append(_compare("(17)", "L = T - U + W", dv.T - dv.U + dv.W, Lag))
    eq18 = sp.Matrix([time_derivative(sp.diff(dv.T, QD[i])) - sp.diff(dv.T, Q[i])
                      + sp.diff(dv.U, Q[i]) - sp.diff(dv.W, Q[i]) for i in range(2)])
    out.append(_compare("(18)", "expanded (16)", eq18, eq16))

    # the Lagrange terms (19)-(26)
    notes = {"(21)": "the derivative of the derived U; the printed Eq. (10) would give k (2 q1 - 2 q1 q2)",
             "(25)": "the derivative of the derived U; the printed Eq. (10) would give k (q2 - q1^2)",
             "(22)": "exact: -3 m g L sin q1; the printed term is its linear part only (from Eq. 11)",
             "(26)": "exact: -m g L sin q2; the printed term is its linear part only (from Eq. 11)"}
    for eq in ("(19)", "(20)", "(21)", "(22)", "(23)", "(24)", "(25)", "(26)"):
        out.append(_compare(eq, "Lagrange term", pr[eq], ser(dv.lagrange_terms[eq], 3),
                            note=notes.get(eq, ""), erratum="E3" if eq in ("(22)", "(26)") else None))

    # generalized forces
    f27 = pr["(27)"]
    out.append(_compare("(27)", "f_1, f_2", sp.Matrix.vstack(*f27), sp.zeros(4, 1)))
    printed_r = {"B": pr["(2)"], "C": pr["(3)"]}
    out.append(_compare("(28)", "f_3 = F (r_B - r_C)/L of the printed r", pr["(28)"],
                        sp.simplify(F * (printed_r["B"] - printed_r["C"]) / L), simplify=sp.trigsimp,
                        note="C -> B in either reading of j; in ours F (-sin q2, -cos q2)"))
    out.append(_compare("(29)", "F_1^nc", pr["(29)"], ser(dv.Q_follower[0], 3),
                        note="exact: F L sin(q1 - q2)"))
    out.append(_compare("(30)", "F_2^nc", pr["(30)"], dv.Q_follower[1]))

    # matrices
    M2 = ser(dv.mass_matrix, 2)
    out.append(_compare("(32)", "M", pr["(32)"], M2, note="exact: m L^2 [[3, cos(q1-q2)], [cos(q1-q2), 1]]"))
    out.append(_claim("(32)", "text: 'symmetric inertia matrix'", "symmetric",
                      "symmetric" if is_zero(dv.mass_matrix - dv.mass_matrix.T) else "not symmetric",
                      is_zero(dv.mass_matrix - dv.mass_matrix.T)))
    out.append(_compare("(33)", "M = M~ + M_q", pr["(32)"], pr["(34)"] + pr["(35)"]))
    out.append(_compare("(34)", "M~", pr["(34)"], dv.M0))
    out.append(_compare("(35)", "M_q", pr["(35)"], M2 - dv.M0))
    C2 = ser(dv.christoffel, 2)
    out.append(_compare("(36)", "C (Christoffel form)", pr["(36)"], C2,
                        note="exact: m L^2 sin(q1-q2) [[0, q2'], [-q1', 0]]; C q' = the velocity-squared "
                             "forces of (19)+(20), (23)+(24)"))
    C_sym = is_zero(dv.christoffel - dv.christoffel.T)
    out.append(_claim("(36)", "text: 'symmetric equivalent damping matrix'", "symmetric",
                      f"C - C^T = {fmt((C2 - C2.T).applyfunc(sp.factor))}", C_sym,
                      note="neither symmetric nor damping (see the (31) entry)", erratum="E4"))
    Mdot = dv.mass_matrix.applyfunc(time_derivative)
    qd = sp.Matrix(QD)
    power = sp.simplify((qd.T * (dv.christoffel - Mdot / 2) * qd)[0])
    skew = is_zero((Mdot - 2 * dv.christoffel) + (Mdot - 2 * dv.christoffel).T)
    out.append(_claim("(31)", "text: '[C]{q'} dissipative forces'", "dissipative",
                      f"q'^T (C - M'/2) q' = {fmt(power)} (M' - 2C skew: {skew}): gyroscopic/centripetal, "
                      "no energy is dissipated", not (power == 0 and skew),
                      note="with F = 0 the energy T + V is conserved by Eq. (41)", erratum="E4"))
    out.append(_compare("(31)", "(41) = (32) q'' + (36) q' + (37) q - (29)", pr["(41)"],
                        pr["(32)"] * sp.Matrix(QDD) + pr["(36)"] * qd + pr["(37)"] * sp.Matrix(Q)
                        - sp.Matrix([pr["(29)"], 0])))
    out.append(_compare("(37)", "K", pr["(37)"], dv.K))
    out.append(_claim("(37)", "text: 'symmetric stiffness matrix'", "symmetric",
                      "K symmetric; K + K_F = " + fmt(dv.K + dv.K_F) + " is not",
                      is_zero(dv.K - dv.K.T),
                      note="fine as printed: the circulatory part -F L (q1 - q2) stays in F^nc on the right"))
    out.append(_compare("(38)", "K = K_U + K_W", pr["(37)"], pr["(39)"] + pr["(40)"]))
    out.append(_compare("(39)", "K_U", pr["(39)"], dv.K_U))
    out.append(_compare("(40)", "K_W", pr["(40)"], dv.K_W,
                        note="the linear part; the cubic self-weight forces have no place in a constant "
                             "matrix (see (41))"))
    out.append(_claim("(40)", "text: 'Both [K_U] and [K_W] are also symmetric'", "symmetric",
                      "symmetric", is_zero(dv.K_U - dv.K_U.T) and is_zero(dv.K_W - dv.K_W.T)))

    # the full equations of motion
    for i in range(2):
        out.append(_compare("(41)", f"row {i + 1}", pr["(41)"][i], dv.eom_consistent[i], erratum="E3",
                            note="the cubic self-weight terms of the consistent truncation (D9) are missing"))
    pe = variant_equations("printed_energies")
    out.append(_compare("(41)", "= Lagrange of the printed (8), (11), (12), (29)", pr["(41)"], pe,
                        note="Eq. (41) is exactly the Lagrange equations of the printed energies"))
    out.append(_compare("(42)", "= (41) with (33), (38) (grouping restored)", pr["(43)"], pr["(41)"],
                        note="the text rendering lacks the brackets around [M~] + [M_q] and "
                             "[K_U] + [K_W]"))
    out.append(_compare("(43)", "= (41) (grouping restored)", pr["(43)"], pr["(41)"],
                        note="the text rendering lacks the brackets around [M~] + [M_q] and "
                             "[K_U] + [K_W] in (42)-(43)"))
    return tuple(out)


def disagreements() -> list[Finding]:
    return [f for f in compare_with_paper() if not f.agrees]


# -- what each disagreement does to the dynamics ---------------------------------------
EFFECT_AMPLITUDES = (0.1, 0.3)     # rad, q0 = (a, a)
EFFECT_T_END = 10.0                 # s
EFFECT_LOAD_FRACTION = 0.5          # F / flutter load of the default column
EFFECT_RTOL, EFFECT_ATOL = 1e-12, 1e-14


def _run(model, a):
    from models.column import ColumnState
    from models.settings import RunSettings
    from reference.integrate import integrate
    s = RunSettings(t_end=EFFECT_T_END, dt=0.01, rtol=EFFECT_RTOL, atol=EFFECT_ATOL)
    return integrate(model, ColumnState(q=(a, a)), s)


def _max_dq(tr_a, tr_b) -> str:
    """max |q_a - q_b| over the common samples, or the failure of a run."""
    for tr in (tr_a, tr_b):
        if not tr.ok:
            n = min(len(tr_a.t), len(tr_b.t))
            dq = np.max(np.abs(tr_a.q[:n] - tr_b.q[:n])) if n else float("nan")
            return f"{tr.source} {tr.status} at t = {tr.t_fail:.3g} s (max |dq| before: {dq:.3g} rad)"
    return f"{np.max(np.abs(tr_a.q - tr_b.q)):.3g} rad"


def measure_effects() -> dict:
    """Numbers for ERRATA.md: per erratum, a list of (what, measured value) pairs.

    Default column (reference: models.column.DEFAULT_COLUMN), F = 0.5 x its flutter load,
    q0 = (a, a) for a in EFFECT_AMPLITUDES, 10 s, DOP853 at rtol 1e-12 (integration error
    ~1e-10 rad, far below every difference reported).
    """
    from models.column import DEFAULT_COLUMN
    from reference.models import get_model
    from reference.stability import flutter_load

    base = DEFAULT_COLUMN
    F_fl = flutter_load(base)
    p = base.with_(F=EFFECT_LOAD_FRACTION * F_fl)
    dv = derive()
    eff: dict[str, list[tuple[str, str]]] = {}
    runs = {}

    def run(key, model, a):
        if (key, a) not in runs:
            runs[(key, a)] = _run(model, a)
        return runs[(key, a)]

    exact, paper, cons, linear = (get_model(n)(p) for n in ("exact", "paper", "consistent", "linear"))

    # E1: the frame
    hang = variant_equations("hanging_exact")
    F_hang = first_flutter_load(hang, base)
    w_stand = linear_frequencies(dv.eom_exact, base.with_(F=0.0))
    w_hang = linear_frequencies(hang, base.with_(F=0.0))
    e1 = [("flutter load, standing column (derived) / printed Eqs. (2)-(3) read with j = +y",
           f"{first_flutter_load(dv.eom_exact, base):.6g} N / {F_hang:.6g} N"),
          ("linear frequencies at F = 0, standing / hanging",
           f"{w_stand[0]:.5g}, {w_stand[1]:.5g} rad/s / {w_hang[0]:.5g}, {w_hang[1]:.5g} rad/s")]
    m_hang = symbolic_model(hang, p, "exact-hanging")
    for a in EFFECT_AMPLITUDES:
        e1.append((f"max |q_hanging - q_exact|, q0 = ({a}, {a})",
                   _max_dq(run("hang", m_hang, a), run("exact", exact, a))))
    eff["E1"] = e1

    # E2: Eq. (10)
    lit = variant_equations("literal_U")
    pe = variant_equations("printed_energies")
    F_lit = first_flutter_load(lit, base)
    D_lit, D_pe = first_divergence_load(lit, base), first_divergence_load(pe, base)
    w_pe = linear_frequencies(pe, base.with_(F=0.0))
    w_lit = linear_frequencies(lit, base.with_(F=0.0))
    e2 = [("linear stiffness K_U from the printed / derived U",
           f"{fmt(sp.hessian(printed_equations()['(10)'], Q).subs({q1: 0, q2: 0}))} / {fmt(dv.K_U)}"),
          ("flutter load, printed / derived U",
           f"{'none' if F_lit is None else f'{F_lit:.6g} N'} / {first_flutter_load(pe, base):.6g} N"),
          ("divergence load (static loss of stability), printed / derived U",
           f"{'none' if D_lit is None else f'{D_lit:.6g} N'} / "
           f"{'none' if D_pe is None else f'{D_pe:.6g} N'}"),
          ("linear frequencies at F = 0, printed / derived U",
           f"{w_lit[0]:.5g}, {w_lit[1]:.5g} rad/s / {w_pe[0]:.5g}, {w_pe[1]:.5g} rad/s")]
    m_lit = symbolic_model(lit, p, "paper-literal-U")
    for a in EFFECT_AMPLITUDES:
        e2.append((f"max |q_(printed U) - q_paper|, q0 = ({a}, {a})",
                   _max_dq(run("lit", m_lit, a), run("paper", paper, a))))
    eff["E2"] = e2

    # E3: the cubic self-weight terms
    e3 = []
    for a in EFFECT_AMPLITUDES:
        e3.append((f"max |q_paper - q_consistent|, q0 = ({a}, {a})",
                   _max_dq(run("paper", paper, a), run("cons", cons, a))))
        e3.append((f"for scale, q0 = ({a}, {a}): max |q - q_exact| of paper / consistent / linear",
                   f"{_max_dq(run('paper', paper, a), run('exact', exact, a))} / "
                   f"{_max_dq(run('cons', cons, a), run('exact', exact, a))} / "
                   f"{_max_dq(run('linear', linear, a), run('exact', exact, a))}"))
    p0 = base.with_(g=0.0)
    p0 = p0.with_(F=EFFECT_LOAD_FRACTION * flutter_load(p0))
    a = EFFECT_AMPLITUDES[-1]
    e3.append((f"control, g = 0: max |q_paper - q_consistent|, q0 = ({a}, {a})",
               _max_dq(_run(get_model("paper")(p0), a), _run(get_model("consistent")(p0), a))))
    eff["E3"] = e3

    # E4: [C] is not damping: the paper's model conserves T + V at F = 0
    pr = printed_equations()
    E_fun = sp.lambdify(STATE + PARAMS, pr["(8)"] + pr["(12)"], "numpy")
    e4 = []
    pF0 = base.with_(F=0.0)
    for a in EFFECT_AMPLITUDES:
        tr = _run(get_model("paper")(pF0), a)
        E = E_fun(*tr.y.T, pF0.m, pF0.L, pF0.k, pF0.g, pF0.F)
        e4.append((f"F = 0, paper model: max |E(t) - E(0)| / E(0) of E = T(8) + V(12), q0 = ({a}, {a})",
                   f"{np.max(np.abs(E - E[0])) / abs(E[0]):.2g} (integration error; a damping C "
                   "would make it decay)"))
    eff["E4"] = e4

    # E5: the text of Sec. 3.3 taken literally for T
    t2 = variant_equations("literal_text_T")
    m_t2 = symbolic_model(t2, p, "paper-T2")
    e5 = []
    for a in EFFECT_AMPLITUDES:
        e5.append((f"max |q_(T to 2nd order) - q_paper|, q0 = ({a}, {a})",
                   _max_dq(run("t2", m_t2, a), run("paper", paper, a))))
    eff["E5"] = e5
    eff["_setup"] = [("default column", f"m = {base.m:g} kg, L = {base.L:g} m, k = {base.k:g} N m/rad, "
                      f"g = {base.g:g} m/s^2 (gamma = {base.gamma:.4g})"),
                     ("load", f"F = {EFFECT_LOAD_FRACTION} x flutter load = {p.F:.6g} N"),
                     ("runs", f"{EFFECT_T_END:g} s, DOP853, rtol {EFFECT_RTOL:g}, atol {EFFECT_ATOL:g}, "
                      "output every 0.01 s")]
    return eff


# -- ERRATA.md ----------------------------------------------------------------------------
ERRATA_TITLES = {
    "E1": "Frame: the sign of j in Eqs. (2)-(3) and the destabilising self-weight",
    "E2": "Eq. (10): -2 q1^2 q2 for -2 q1 q2 in the strain energy",
    "E3": "Eqs. (11), (12), (22), (26), (41): the cubic self-weight terms are missing",
    "E4": "Eqs. (31), (36): [C] is called symmetric and dissipative; it is neither",
    "E5": "Sec. 3.3 / Eq. (8): the text truncates at third order, Eq. (8) (rightly) keeps fourth",
}

ERRATA_PROSE = {
    "E1": "With the basis of Hyp. 5 drawn as usual (j up), Eqs. (2)-(3) put B and C below A: a "
          "hanging double pendulum, for which the self-weight is stabilising. The paper's W (11), "
          "the -3mgL, -mgL of (22), (26) and K_W (40) are those of a STANDING column (the rocket on "
          "its pad, Hyp. 7), so the paper's j points along gravity. The code uses y up: "
          "x = x_paper, y = -y_paper, same q1, q2. Eqs. (5), (6), (28) follow consistently from "
          "(2)-(3) in either reading; only the sign of the self-weight depends on it.",
    "E2": "Eq. (10) prints U = k/2 (2q1^2 + q2^2 - 2 q1^2 q2). The springs store "
          "U = k/2 [q1^2 + (q2 - q1)^2] = k/2 (2q1^2 + q2^2 - 2 q1 q2), which is what Eqs. (12), "
          "(21), (25) and (37)-(39) use: a typo with no effect on the paper's Eq. (41). Taken "
          "literally it would drop the coupling -k of K_U and add quadratic stiffness terms.",
    "E3": "The exact self-weight forces are 3 m g L sin q1 and m g L sin q2. Eq. (11) keeps W to "
          "second order only, so (22), (26), (40) and Eq. (41) carry the linear parts 3mgL q1, "
          "mgL q2; the cubic parts -mgL q1^3/2 and -mgL q2^3/6 of a third-order model are missing, "
          "although the abstract and Sec. 4 claim cubic stiffness terms. The consistent truncation "
          "(D9, model `consistent`) keeps them. Consequence: `paper` converges to `exact` only as "
          "a^3 when g > 0 (as a^5 when g = 0, where paper = consistent), and with the default "
          "self-weight its error is of the size of the `linear` model's (the 'for scale' lines).",
    "E4": "[C] of Eq. (36) has C12 = q2'(q1 - q2), C21 = -q1'(q1 - q2): not symmetric. It is the "
          "Christoffel (centripetal/Coriolis) matrix of M(q): q'^T C q' = q'^T M' q'/2, M' - 2C is "
          "skew, so C does no net work and dissipates nothing; Eq. (31)'s 'dissipative forces' is "
          "wrong. The formula itself agrees with the derivation.",
    "E5": "Sec. 3.3 says 'we neglect terms of higher order than third', but Eq. (8) keeps the "
          "fourth-order terms of T, and must: they give the cubic inertia terms (M_q, C) of "
          "Eq. (41). Following the sentence literally would lose them.",
}

_BEGIN, _END = "<!-- disagreements:begin -->", "<!-- disagreements:end -->"


def _cell(text: str) -> str:
    return "`" + text.replace("|", "\\|").replace("`", "'") + "`"


def render_errata(findings=None, effects=None) -> str:
    """The text of ERRATA.md from ``compare_with_paper()`` and ``measure_effects()``."""
    findings = list(compare_with_paper() if findings is None else findings)
    effects = measure_effects() if effects is None else effects
    bad = [f for f in findings if not f.agrees]
    good = [f for f in findings if f.agrees]
    lines = [
        "# Errata of the paper's equations (1)-(43)",
        "",
        "Written by `python -m reference.derivation --write-errata` from the SymPy derivation",
        "(`reference/derivation.py`, `reference/DERIVATION.md`): `compare_with_paper()` compares",
        "every printed equation with the derivation term by term; `measure_effects()` measures",
        "what each disagreement does to the dynamics. Do not edit by hand; "
        "`tests/test_derivation.py` checks that the table below lists exactly the disagreements found.",
        "",
        "Frame of the derivation: x right, y up, gravity -y; the paper's (i, j) map to (x, -y) (E1).",
        "Orders: energies are compared to fourth order in (q, q'), forces and EOM rows to third,",
        "M and C to second (what a cubic EOM needs); `printed - derived` is shown where they differ.",
        "",
        "## Set-up of the measurements",
        "",
    ]
    for what, val in effects.get("_setup", []):
        lines.append(f"- {what}: {val}")
    lines.append("")
    for eid, title in ERRATA_TITLES.items():
        rows = [f for f in bad if f.erratum == eid]
        if not rows:
            continue
        lines += [f"## {eid}. {title}", "", ERRATA_PROSE[eid], ""]
        for f in rows:
            lines.append(f"- Eq. {f.equation}, {f.part}: printed {_cell(f.printed)}; derived "
                         f"{_cell(f.derived)}" + (f"; printed - derived = {_cell(f.difference)}"
                                                  if f.difference else "")
                         + (f". {f.note}" if f.note else ""))
        lines += ["", "Effect on the dynamics (measured):", ""]
        for what, val in effects.get(eid, []):
            lines.append(f"- {what}: {val}")
        lines.append("")
    unassigned = [f for f in bad if f.erratum not in ERRATA_TITLES]
    if unassigned:
        lines += ["## Unclassified disagreements", ""]
        lines += [f"- Eq. {f.equation}, {f.part}: printed {_cell(f.printed)}; derived {_cell(f.derived)}"
                  for f in unassigned]
        lines.append("")
    lines += ["## All disagreements", "", _BEGIN, "",
              "| erratum | equation | part | printed - derived |", "|---|---|---|---|"]
    for f in bad:
        lines.append(f"| {f.erratum} | {f.equation} | {f.part} | "
                     f"{_cell(f.difference) if f.difference else 'claim: ' + f.derived.replace('|', '/')} |")
    lines += ["", _END, "", "## Checked and agreeing", ""]
    for f in good:
        lines.append(f"- Eq. {f.equation}, {f.part}" + (f": {f.note}" if f.note else ""))
    lines.append("")
    return "\n".join(lines)


def parse_errata_table(text: str) -> set[tuple[str, str]]:
    """(equation, part) of every row of ERRATA.md's disagreement table."""
    body = text.split(_BEGIN, 1)[1].split(_END, 1)[0]
    rows = set()
    for line in body.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        if len(cells) >= 3 and cells[1].startswith("("):
            rows.add((cells[1], cells[2]))
    return rows


def write_errata(path: Path = ERRATA_PATH) -> str:
    from models.trajectory import atomic_write
    text = render_errata()
    atomic_write(Path(path), lambda fh: fh.write(text))
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m reference.derivation", description=__doc__.splitlines()[0])
    ap.add_argument("--write-errata", nargs="?", const=str(ERRATA_PATH), metavar="PATH",
                    help=f"write ERRATA.md (default {ERRATA_PATH})")
    ap.add_argument("--print", action="store_true", help="print the derived equations D3-D10")
    ap.add_argument("--compare", action="store_true", help="print the comparison with the paper")
    args = ap.parse_args(argv)
    dv = derive()
    if args.print:
        for name, val in (("T (D3)", dv.T), ("U (D4)", dv.U), ("W (D5)", dv.W), ("Q (D6)", dv.Q_follower),
                          ("E exact (D7) row 1", dv.eom_exact[0]), ("E exact (D7) row 2", dv.eom_exact[1]),
                          ("E consistent (D9) row 1", sp.collect(dv.eom_consistent[0], (m, k, g, F))),
                          ("E consistent (D9) row 2", sp.collect(dv.eom_consistent[1], (m, k, g, F))),
                          ("M0 (D10)", dv.M0), ("K (D10)", dv.K), ("K_F (D10)", dv.K_F),
                          ("characteristic polynomial (D11)", characteristic_polynomial(dv.eom_exact))):
            print(f"{name}: {fmt(val)}")
        cf = stability_closed_forms(dv.eom_exact)
        print(f"flutter boundaries (D12): {[fmt(r) for r in cf['flutter_boundaries']]}")
        print(f"divergence boundary (D12): {[fmt(r) for r in cf['divergence_boundaries']]}")
    if args.compare:
        for f in compare_with_paper():
            print(f"{'ok ' if f.agrees else 'BAD'} {f.equation:5s} {f.part}: printed {f.printed}; "
                  f"derived {f.derived}" + (f"; diff {f.difference}" if f.difference else ""))
    if args.write_errata:
        write_errata(Path(args.write_errata))
        print(f"wrote {args.write_errata}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
