"""Linear stability of the column with joint dampers c1 (at A) and c2 (at B).

Linearization (R5 of ``reference/derivation_damping.py``)::

    M q'' + C q' + K(F) q = 0,   C = [[c1 + c2, -c2], [-c2, c2]]   (Rayleigh, Eq. R2)

with M, K of ``reference.stability.linear_matrices``. Dimensionless: f = F L/k,
gamma = m g L/k, zeta_i = c_i / sqrt(k m L^2), s~ = s sqrt(m L^2/k).

This is the damped two-bar branch of the one linear-stability API, ``reference.stability``
(``flutter_load``, ``classify``, ``eigenvalues``, ... of any column): use that. Here: the
derivation-specific functions (Hurwitz determinant, closed forms D1, D2, the vanishing-
damping limit, a damping matrix of one's own choice: ``state_matrix``, ``eigenvalues``,
``classify``, ``modal_summary`` and ``flutter_load_for_damping`` with ``damping``).
``flutter_load(params)``, and ``classify`` / ``modal_summary`` without ``damping``, are
the one API's (thin aliases kept for their callers).

* Eigenvalues: of the 4x4 state matrix [[0, I], [-M^-1 K, -M^-1 C]].
* Damped flutter load (``flutter_load``): the lowest f >= 0 at which the Hurwitz
  determinant H3 = a1 a2 a3 - a0 a3^2 - a4 a1^2 of det(M s^2 + C s + K) (quartic
  a4 s^4 + ... + a0, R7-R8) changes sign from + to -, computed from the matrices (the
  coefficients as polynomials in f, H3 sampled and its roots polished by brentq) and
  confirmed by the eigenvalues on both sides. For joint dampers a3, a1 do not depend on f
  and a2, a0 are linear in f, so H3 is linear in f and the root has the closed form
  (``flutter_load_closed_form``, D1)::

      f_c = [a1 a3 (7 - 6 gamma + zeta1 zeta2) - a3^2 (1 - 5 gamma + 3 gamma^2) - 2 a1^2]
            / (2 a1 a3 + gamma a3^2),
      a3 = zeta1 + 6 zeta2,   a1 = zeta1 + zeta2 - gamma (zeta1 + 4 zeta2).          (D1)

* Vanishing damping along zeta2 = beta zeta1 -> 0 (R9, ``vanishing_damping_limit``)::

      f_0(beta, gamma) = [4 beta^2 (1 - gamma)^2 + beta (33 - 32 gamma + 8 gamma^2) + (2 - gamma)^2]
                         / [(1 + 6 beta) (2 beta (1 - gamma) + 2 - gamma)]                 (D2)

  (derived in SymPy; at gamma = 0: (4 beta^2 + 33 beta + 4)/(12 beta^2 + 14 beta + 2),
  41/28 at beta = 1). D1 tends to D2 as zeta -> 0 on the ray; at gamma = 0, with
  u = (1 + 6 beta)/(1 + beta), f_0 = 7/2 - (u + 2/u)/2 <= 7/2 - sqrt 2 (AM-GM), equality only
  at u = sqrt 2: every ray but one is destabilized by a vanishing damping.
* Mass-proportional damping C = alpha M (``flutter_load_for_damping``, not a joint damper):
  the flutter load tends to the undamped one as alpha -> 0 (R10): no paradox.

At c1 = c2 = 0 the thin aliases return ``reference.stability``'s undamped result (H3 is
identically zero there).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import Polynomial
from scipy.optimize import brentq

from models.column import ColumnParams, ParameterError
from reference import stability as undamped
from reference.stability import DIVERGENCE, FLUTTER, STABLE, ModalSummary

#: real parts below -REL_TOL x |s| count as stable: eigenvalues of a 4x4 matrix carry
#: round-off ~1e-15 |s|; 1e-12 leaves a margin of 1000
REL_TOL = 1e-12


def damping_matrix(params: ColumnParams) -> np.ndarray:
    """C of R5 in N m s/rad: [[c1 + c2, -c2], [-c2, c2]] (Eq. R2)."""
    c1, c2 = params.c1, params.c2
    return np.array([[c1 + c2, -c2], [-c2, c2]])


def state_matrix(params: ColumnParams, damping: np.ndarray | None = None) -> np.ndarray:
    """A of y' = A y, y = [q1, q2, q1', q2']; ``damping`` overrides C (SI)."""
    M, K = undamped.linear_matrices(params)
    C = damping_matrix(params) if damping is None else np.asarray(damping, dtype=float)
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -np.linalg.solve(M, K)
    A[2:, 2:] = -np.linalg.solve(M, C)
    return A


def eigenvalues(params: ColumnParams, damping: np.ndarray | None = None) -> np.ndarray:
    """Eigenvalues s (1/s) of the damped state matrix, sorted by imaginary then real part."""
    s = np.linalg.eigvals(state_matrix(params, damping))
    return s[np.lexsort((s.real, s.imag))]


def classify(params: ColumnParams, damping: np.ndarray | None = None) -> str:
    """"stable", "flutter" (a complex pair with Re s > 0) or "divergence" (a real s > 0) of
    the two-bar column with the damping matrix ``damping`` (SI); without it: the one API's
    ``reference.stability.classify``."""
    if damping is None:
        return undamped.classify(params)
    s = eigenvalues(params, damping)
    scale = max(1.0, float(np.max(np.abs(s))))
    bad = [z for z in s if z.real > REL_TOL * scale]
    if not bad:
        return STABLE
    return FLUTTER if any(abs(z.imag) > REL_TOL * scale for z in bad) else DIVERGENCE


def modal_summary(params: ColumnParams, damping: np.ndarray | None = None) -> ModalSummary:
    """As ``reference.stability.modal_summary``, for the two-bar column with the damping
    matrix ``damping`` (SI); without it: the one API's ``reference.stability.modal_summary``."""
    if damping is None:
        return undamped.modal_summary(params)
    s = eigenvalues(params, damping)
    tol = 1e-12
    osc = sorted((z for z in s if z.imag > tol * max(1.0, abs(z))), key=lambda z: z.imag)
    real = sorted((z.real for z in s if abs(z.imag) <= tol * max(1.0, abs(z))), reverse=True)
    freqs = [float(z.imag) for z in osc]
    rates = [float(z.real) for z in osc]
    if real:
        freqs.append(0.0)
        rates.append(float(real[0]))
    return ModalSummary(classify(params, damping), tuple(freqs), tuple(rates),
                        tuple(complex(z) for z in s))


# -- the Hurwitz boundary from the matrices ----------------------------------------------
def characteristic_coefficients(params: ColumnParams, damping: np.ndarray | None = None):
    """(a4, a3, a2, a1, a0) of det(M s^2 + C s + K) in SI units (N^2 m^2 s^k)."""
    M, K = undamped.linear_matrices(params)
    C = damping_matrix(params) if damping is None else np.asarray(damping, dtype=float)
    P = [[Polynomial([K[i, j], C[i, j], M[i, j]]) for j in range(2)] for i in range(2)]
    det = P[0][0] * P[1][1] - P[0][1] * P[1][0]
    c = np.zeros(5)
    c[: len(det.coef)] = det.coef
    return tuple(c[::-1])


def hurwitz_determinant(params: ColumnParams, damping: np.ndarray | None = None) -> float:
    """H3 = a1 a2 a3 - a0 a3^2 - a4 a1^2 (R8); > 0 with all a_i > 0 iff asymptotically stable."""
    a4, a3, a2, a1, a0 = characteristic_coefficients(params, damping)
    return a1 * a2 * a3 - a0 * a3 * a3 - a4 * a1 * a1


def flutter_load_for_damping(params: ColumnParams, damping: np.ndarray | None = None
                             ) -> float | None:
    """Lowest F >= 0 (N) where the damped column loses stability by flutter (H3 changes sign
    with a complex pair crossing), for the joint dampers of ``params`` or any damping matrix
    ``damping`` (SI); None if it is unstable at F = 0 or never flutters. Numerical."""
    scale = params.k / params.L

    def h3(F):
        return hurwitz_determinant(params.with_(F=F), damping)

    C = damping_matrix(params) if damping is None else damping
    if classify(params.with_(F=0.0), C) != STABLE:
        return None
    # H3 is a polynomial of degree <= 2 in F (a3 constant, a2, a1, a0 at most linear):
    # three samples determine it; its real roots are then polished on h3 itself
    Fs = np.array([0.0, 1.0, 2.0]) * scale
    coeffs = np.polyfit(Fs / scale, [h3(F) for F in Fs], 2)
    coeffs = np.where(np.abs(coeffs) < 1e-12 * np.max(np.abs(coeffs)), 0.0, coeffs)
    roots = sorted(r.real * scale for r in np.roots(np.trim_zeros(coeffs, "f"))
                   if abs(r.imag) <= 1e-9 * max(1.0, abs(r)) and r.real > 0)
    for F0 in roots:
        lo, hi = F0 * (1 - 1e-6), F0 * (1 + 1e-6)
        if h3(lo) * h3(hi) < 0:
            F0 = brentq(h3, lo, hi, xtol=1e-15 * scale, rtol=4 * np.finfo(float).eps)
        # Routh-Hurwitz: stable below (all a_i > 0, H3 > 0), H3 -> 0 with a0 > 0 means a
        # root pair s = +-i omega, omega^2 = a1/a3, crosses: flutter (a real root would need
        # a0 = 0); the eigenvalues on both sides are checked in tests/test_damped_stability.py
        a4, a3, a2, a1, a0 = characteristic_coefficients(params.with_(F=F0), damping)
        if h3(F0 * (1 - 1e-6)) > 0 and min(a4, a3, a2, a1, a0) > 0:
            return float(F0)
    return None


def flutter_load(params: ColumnParams) -> float | None:
    """The one API's ``reference.stability.flutter_load`` (damped Hurwitz boundary if c1 or
    c2 > 0, else the undamped coalescence; the chain's for N != 2)."""
    return undamped.flutter_load(params)


def flutter_load_closed_form(params: ColumnParams) -> float | None:
    """Closed form (D1) of the damped flutter load for joint dampers (N); None when the
    denominator vanishes or the root is negative; the undamped (S2) at c1 = c2 = 0."""
    if not params.damped:
        return undamped.flutter_load_closed_form(params)
    if params.general:  # D1 is the paper's column's
        return None
    gam, z1, z2 = params.gamma, params.zeta1, params.zeta2
    a3 = z1 + 6.0 * z2
    a1 = z1 + z2 - gam * (z1 + 4.0 * z2)
    den = 2.0 * a1 * a3 + gam * a3 * a3
    if den <= 0.0:
        return None
    f = (a1 * a3 * (7.0 - 6.0 * gam + z1 * z2) - a3 * a3 * (1.0 - 5.0 * gam + 3.0 * gam * gam)
         - 2.0 * a1 * a1) / den
    return f * params.k / params.L if f >= 0.0 else None


def vanishing_damping_limit(beta: float, gamma: float = 0.0) -> float:
    """Dimensionless flutter load f_0 of vanishing damping along zeta2 = beta zeta1 (D2);
    beta = inf means a damper at B only."""
    if not (beta >= 0.0):
        raise ValueError(f"beta = {beta!r}: must be >= 0 (or inf)")
    if math.isinf(beta):
        return (4.0 * (1.0 - gamma) ** 2) / (12.0 * (1.0 - gamma))
    num = 4.0 * beta**2 * (1.0 - gamma) ** 2 + beta * (33.0 - 32.0 * gamma + 8.0 * gamma**2) \
        + (2.0 - gamma) ** 2
    den = (1.0 + 6.0 * beta) * (2.0 * beta * (1.0 - gamma) + 2.0 - gamma)
    return num / den


def vanishing_damping_limit_numeric(params: ColumnParams, beta: float,
                                    sizes=(1e-2, 1e-3, 1e-4, 1e-5)) -> dict:
    """The same limit measured: damped flutter loads f(zeta) at zeta1 = zeta, zeta2 = beta zeta
    for decreasing zeta (dimensionless), with a Richardson step (the error of D1 against D2 is
    O(zeta^2): H3/eps^2 = h + O(eps^2))."""
    fs = []
    for z in sizes:
        c = z * params.damping_scale
        p = params.with_(F=0.0, c1=c, c2=beta * c)
        fs.append(flutter_load(p) * params.L / params.k)
    rich = (sizes[-2] ** 2 * fs[-1] - sizes[-1] ** 2 * fs[-2]) / (sizes[-2] ** 2 - sizes[-1] ** 2)
    return {"zeta": list(sizes), "f": fs, "f_extrapolated": rich}


#: the ray on which the vanishing-damping limit reaches Ziegler's load at gamma = 0:
#: (1 + 6 beta) / (1 + beta) = sqrt 2
BETA_NO_PARADOX_G0 = (math.sqrt(2.0) - 1.0) / (6.0 - math.sqrt(2.0))


def flutter_load_map(betas, zetas, gamma: float = 0.0) -> np.ndarray:
    """Dimensionless damped flutter load f_c (D1) on a grid: (len(zetas), len(betas)), zeta1 =
    zeta, zeta2 = beta zeta; NaN where there is none. For the report figure."""
    base = ColumnParams(m=1.0, L=1.0, k=1.0, g=gamma)
    out = np.full((len(zetas), len(betas)), np.nan)
    for i, z in enumerate(zetas):
        for j, b in enumerate(betas):
            F = flutter_load_closed_form(base.with_(c1=z, c2=b * z))
            out[i, j] = np.nan if F is None else F
    return out


def report_fields(params: ColumnParams, beta: float | None = None) -> dict:
    """The damping part of ``crossval stability``: merged over
    ``reference.stability.undamped_report`` (its flutter_load, classification, eigenvalues,
    frequencies and growth rates replaced by the damped ones when the column is damped)."""
    out: dict = {
        "damping": {"c1": params.c1, "c2": params.c2, "zeta1": params.zeta1,
                    "zeta2": params.zeta2, "damping_scale": params.damping_scale,
                    "units": {"c": "N m s/rad", "zeta": "c / sqrt(k m L^2)"}},
    }
    if params.damped:
        ms = modal_summary(params)
        fl = flutter_load(params)
        out.update({
            "classification": ms.classification,
            "flutter_load": fl,
            "flutter_load_closed_form": flutter_load_closed_form(params),
            "flutter_load_undamped": undamped.undamped_flutter_load(params),
            "flutter_upper_load": None,
            "frequencies": list(ms.frequencies),
            "growth_rates": list(ms.growth_rates),
            "eigenvalues": [[z.real, z.imag] for z in ms.eigenvalues],
        })
        out["damping"]["beta"] = params.c2 / params.c1 if params.c1 > 0 else math.inf
    if beta is not None:
        if params.general:
            field = next(f for f, v in params.PAPER_COLUMN.items() if getattr(params, f) != v)
            raise ParameterError(field, getattr(params, field), f"must be "
                                 f"{params.PAPER_COLUMN[field]:g} with --damping-limit (Eq. D2 "
                                 "is derived for the paper's column)")
        f0 = vanishing_damping_limit(beta, params.gamma)
        out["damping_limit"] = {"beta": beta, "gamma": params.gamma, "f": f0,
                                "F": f0 * params.k / params.L,
                                "formula": "Eq. D2 of reference/damped_stability.py"}
    return out


__all__ = ["damping_matrix", "state_matrix", "eigenvalues", "classify", "modal_summary",
           "characteristic_coefficients", "hurwitz_determinant", "flutter_load",
           "flutter_load_for_damping", "flutter_load_closed_form", "vanishing_damping_limit",
           "vanishing_damping_limit_numeric", "BETA_NO_PARADOX_G0", "report_fields",
           "flutter_load_map",
           "STABLE", "FLUTTER", "DIVERGENCE"]
