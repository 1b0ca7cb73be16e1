"""SymPy derivation of the two-bar column's equations of motion (reference/DERIVATION.md).

From the kinematics (paper Eqs. 1-6), the energies (Eqs. 8-12) and the generalized
forces (Eqs. 14, 27-29) this module derives, with Lagrange's equations (Eq. 13),

* the EXACT equations of motion (Eq. D7), and
* their consistent third-order truncation (Eq. D9): every term of D7 expanded in the
  amplitude, q -> eps q, q' -> eps q', q'' -> eps q'', to O(eps^3) (Eq. D8),

and the intermediate quantities the paper prints (T, U, W, V, the Lagrange terms
(19)-(26), F^nc (29)-(30), M (32), C (36), K (37), K_U (39), K_W (40), Eq. (41)).

The derivation is one of four modules, one job each:

    reference/derivation.py       the symbolic derivation (this module), its numbers
                                  (lambdified right-hand sides, energy, linear stability)
    reference/paper_equations.py  the printed equations, transcribed, and their
                                  term-by-term comparison with the derivation
                                  (``compare_with_paper()``)
    reference/effects.py          what each disagreement does to the dynamics, measured
                                  (``measure_effects()``)
    reference/errata.py           ERRATA.md from those two, and the command line
                                  ``crossval errata --write``
                                  (nothing in that file is typed by hand but the prose)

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

import functools
import math
from dataclasses import dataclass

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


def _flatten(fields: dict) -> dict:
    """{name: SymPy object}, a dict field's entries as "name/key" (for the disk cache)."""
    out = {}
    for name, value in fields.items():
        if isinstance(value, dict):
            out.update({f"{name}/{key}": v for key, v in value.items()})
        else:
            out[name] = value
    return out


def _unflatten(flat: dict) -> dict:
    """The inverse of ``_flatten`` (entries in their stored order)."""
    out: dict = {}
    for name, value in flat.items():
        if "/" in name:
            field, key = name.split("/", 1)
            out.setdefault(field, {})[key] = value
        else:
            out[name] = value
    return out


def _cached(name: str, compute) -> dict:
    """``compute()`` (a dict of SymPy objects and dicts of them), derived once per machine:
    kept on disk by ``reference.symbolic_cache``, keyed by this module's source."""
    import sys

    from reference.symbolic_cache import cached_expressions
    return _unflatten(cached_expressions(name, (sys.modules[__name__],),
                                         lambda: _flatten(compute())))


@functools.lru_cache(maxsize=None)
def exact_equations() -> tuple[dict, sp.Matrix]:
    """(``energies_and_forces(+1)``, the exact equations of motion D7, rows E_i = 0), cached
    (per process, and on disk: ``derive_exact_equations``): the part of ``derive()`` that
    the typeset equations of the report need (about half of its time); ``derive()`` is
    built on it."""
    def compute():
        ef, eom = derive_exact_equations()
        return {**ef, "eom_exact": eom}
    ef = _cached("exact_equations", compute)
    eom = ef.pop("eom_exact")
    return ef, eom


def derive_exact_equations() -> tuple[dict, sp.Matrix]:
    """What ``exact_equations`` returns, derived here (no cache)."""
    ef = energies_and_forces(+1)
    eom = lagrange_equations(ef["T"], ef["V"], ef["Q_follower"]).applyfunc(
        lambda e: sp.trigsimp(sp.expand(e)))
    return ef, eom


@functools.lru_cache(maxsize=None)
def derive() -> Derivation:
    """The derivation of DERIVATION.md (D1-D10), cached (per process, and on disk:
    ``derive_fresh``, a few seconds of SymPy)."""
    import dataclasses
    return Derivation(**_cached("derive", lambda: {
        f.name: getattr(d, f.name) for d in (derive_fresh(),) for f in dataclasses.fields(d)}))


def derive_fresh(exact=None) -> Derivation:
    """What ``derive()`` returns, derived here from ``exact`` = (energies and forces, D7)
    (default: ``exact_equations()``)."""
    ef, eom = exact_equations() if exact is None else exact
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


# -- formatting and degrees of expressions ------------------------------------------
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


def total_degree(expr) -> int:
    return max(sp.Poly(t, *ALL_COORDS).total_degree() for t in sp.Add.make_args(sp.expand(expr)))
