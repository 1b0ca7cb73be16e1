"""The paper's printed equations (1)-(43), transcribed as they stand, and their term-by-term
comparison with the SymPy derivation (``reference.derivation``).

``printed_equations()`` holds the formulas as printed (vectors in the paper's (i, j)
components); ``variant_equations(name)`` builds the "what if" equations of motion from
them (the printed energies, the literal Eq. (10), the text of Sec. 3.3, the hanging
column); ``compare_with_paper()`` gives one ``Finding`` per compared equation or part,
``disagreements()`` those that differ. ERRATA.md is written from them by
``reference.errata``.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass

import sympy as sp

from reference.derivation import (QD, QDD, F, L, Q, derive, energies_and_forces, fmt, g,
                                  is_zero, k, lagrange_equations, m, q1, q1d, q1dd, q2, q2d,
                                  q2dd, small_parameter_series, time_derivative, total_degree)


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

    Derived once per machine (``derive_variant``; kept on disk by ``reference.symbolic_cache``,
    keyed by the source of this module and of the derivation).
    """
    import sys

    import reference.derivation
    from reference.symbolic_cache import cached_expressions
    if variant not in VARIANTS:
        raise KeyError(f"unknown variant {variant!r}")
    return cached_expressions(f"variant_{variant}", (sys.modules[__name__], reference.derivation),
                              lambda: {"eom": derive_variant(variant)})["eom"]


#: the variants of ``variant_equations``
VARIANTS = ("printed_energies", "literal_U", "literal_text_T", "hanging_exact")


def derive_variant(variant: str) -> sp.Matrix:
    """What ``variant_equations(variant)`` returns, derived here (no cache)."""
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


def _kinematics(dv, pr) -> list[Finding]:
    """Kinematics, Eqs. (1)-(7)."""
    ser = small_parameter_series
    to_ours = lambda v: sp.Matrix([v[0], -v[1]])  # noqa: E731  paper (i, j) with j along gravity
    out: list[Finding] = []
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
    return out


def _energies(dv, pr) -> list[Finding]:
    """Energies, Eqs. (8)-(12)."""
    ser = small_parameter_series
    out: list[Finding] = []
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
    return out


def _lagrange(dv, pr) -> list[Finding]:
    """Lagrange's equations (13)-(18): definitions, checked as identities."""
    out: list[Finding] = []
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
    return out


def _lagrange_terms(dv, pr) -> list[Finding]:
    """The Lagrange terms (19)-(26)."""
    ser = small_parameter_series
    out: list[Finding] = []
    notes = {"(21)": "the derivative of the derived U; the printed Eq. (10) would give k (2 q1 - 2 q1 q2)",
             "(25)": "the derivative of the derived U; the printed Eq. (10) would give k (q2 - q1^2)",
             "(22)": "exact: -3 m g L sin q1; the printed term is its linear part only (from Eq. 11)",
             "(26)": "exact: -m g L sin q2; the printed term is its linear part only (from Eq. 11)"}
    for eq in ("(19)", "(20)", "(21)", "(22)", "(23)", "(24)", "(25)", "(26)"):
        out.append(_compare(eq, "Lagrange term", pr[eq], ser(dv.lagrange_terms[eq], 3),
                            note=notes.get(eq, ""), erratum="E3" if eq in ("(22)", "(26)") else None))
    return out


def _forces(dv, pr) -> list[Finding]:
    """Generalized forces, Eqs. (27)-(30)."""
    ser = small_parameter_series
    out: list[Finding] = []
    f27 = pr["(27)"]
    out.append(_compare("(27)", "f_1, f_2", sp.Matrix.vstack(*f27), sp.zeros(4, 1)))
    printed_r = {"B": pr["(2)"], "C": pr["(3)"]}
    out.append(_compare("(28)", "f_3 = F (r_B - r_C)/L of the printed r", pr["(28)"],
                        sp.simplify(F * (printed_r["B"] - printed_r["C"]) / L), simplify=sp.trigsimp,
                        note="C -> B in either reading of j; in ours F (-sin q2, -cos q2)"))
    out.append(_compare("(29)", "F_1^nc", pr["(29)"], ser(dv.Q_follower[0], 3),
                        note="exact: F L sin(q1 - q2)"))
    out.append(_compare("(30)", "F_2^nc", pr["(30)"], dv.Q_follower[1]))
    return out


def _matrices(dv, pr) -> list[Finding]:
    """Matrices and their claims, Eqs. (31)-(40)."""
    ser = small_parameter_series
    out: list[Finding] = []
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
    return out


def _eom(dv, pr) -> list[Finding]:
    """The full equations of motion, Eqs. (41)-(43)."""
    out: list[Finding] = []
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
    return out


@functools.lru_cache(maxsize=None)
def compare_with_paper() -> tuple[Finding, ...]:
    """Every printed equation (1)-(43) against the derivation, term by term.

    Energies are compared with the Maclaurin series of the exact ones to fourth order
    (what a cubic EOM needs), forces, Lagrange terms and rows of the EOM to third order,
    M and C to second order, K with the Hessian at the straight column.

    Compared once per machine (``compare_fresh``, seconds of SymPy): the findings are kept on
    disk by ``reference.symbolic_cache``, keyed by the source of this module (the printed
    equations) and of the derivation; a planted function in either is compared afresh.
    """
    import sys

    import reference.derivation
    from reference.symbolic_cache import cached_expressions
    got = cached_expressions("compare_with_paper", (sys.modules[__name__], reference.derivation),
                             lambda: {f"{i:03d}": f.as_dict() for i, f in enumerate(compare_fresh())})
    return tuple(Finding(**d) for d in got.values())


def compare_fresh() -> tuple[Finding, ...]:
    """What ``compare_with_paper`` returns, compared here (no cache)."""
    dv, pr = derive(), printed_equations()
    return tuple(f for part in (_kinematics, _energies, _lagrange, _lagrange_terms, _forces,
                                _matrices, _eom) for f in part(dv, pr))


def disagreements() -> list[Finding]:
    return [f for f in compare_with_paper() if not f.agrees]


