"""What each integrator does to the flutter boundary, predicted from its linear step map.

Every scheme here is the linear step map S(h) of the integrator an engine claims, built from
the column's linear matrices (M, C, K) (``reference.continuum.chain.linear_matrices_si``):
the prediction, stated before any engine is measured. ``map_at`` turns it into the same
``StepMap`` the engines' measured maps are, so that the same root finder (``loads``) gives the
predicted numerical load.

Notation: A = [[0, I], [B, D]], B = -M^-1 K, D = -M^-1 C; S(h) = I + h A + h^2 S2 + O(h^3).

1. Methods whose step map is a function of A (explicit Runge-Kutta, implicit Euler, the
   trapezoidal rule): S = R(hA), the numerical eigenvalues are R(h lambda) of the exact ones,
   so sigma_num = Re phi(lambda), phi(z) = ln R(hz) / h.
   * Trapezoidal rule: R(z) = (1 + z/2)/(1 - z/2) maps the imaginary axis onto the unit
     circle and Re z > 0 outside it: |R(h lambda)| = 1 exactly where Re lambda = 0, so the
     undamped AND the damped boundary are the exact ones at every h (shift 0).       (P1)
   * RK4: ln R(z) = z - z^5/120 + z^6/144 + O(z^7) (so |R(iy)|^2 = 1 - y^6/72 + ...):
     sigma_num = sigma (1 - 5 (h w)^4/120 + ...) - h^5 w^6/144 + ...  A dissipation of
     rate d = h^5 w^6 / 144 at the frequency w of the critical pair.
     - Damped (a Hopf crossing, sigma'(F_c) > 0): sigma_num = 0 at
       dF = d / sigma'(F_c) = h^5 w^6 / (144 sigma'(F_c)): ORDER 5 (p + 1), stabilising. (P2)
     - Undamped: at the collision sigma = sqrt(kappa (F - F_fl)) (kappa = d sigma^2 / dF),
       so sigma_num = 0 where sqrt(kappa dF) = d: dF = h^10 w^12 / (144^2 kappa):
       ORDER 10 (2(p + 1)), stabilising: a dissipation O(h^(p+1)) moves a collision load
       by its SQUARE.                                                                (P3)
2. Semi-implicit (symplectic) Euler, v+ = v + h a(q, v), q+ = q + h v+ (PyBullet; MuJoCo's
   Euler): undamped, q_{n+1} - 2 q_n + q_{n-1} = h^2 B q_n, so on an eigenvector of M^-1 K
   with eigenvalue Lambda (= w^2), mu + 1/mu = 2 - h^2 Lambda. For real 0 < Lambda < 4/h^2
   both roots lie ON the unit circle; for complex Lambda one lies outside. Lambda turns
   complex exactly at the exact flutter load (and real negative exactly at the exact
   divergence load): the undamped boundaries are EXACT at every h < 2/w_max (shift 0). (P4)
   With damping the step map is not a function of A: S2 = [[B, D], [0, 0]] (damping
   explicit, at the start of the step: PyBullet) or [[B, D], [D B, D^2]] (damping implicit:
   MuJoCo's Euler with eulerdamp, implicit, implicitfast -- their velocity derivative is the
   damping alone at the upright state: the Coriolis term is quadratic). The modified
   equation is y' = (A + h A1) y with A1 = S2 - A^2 / 2, and the crossing pair moves by
   h Re(w* A1 v)/(w* v) (v, w* right and left eigenvectors at F_c), so
   dF = -h Re(w* A1 v / w* v) / sigma'(F_c): ORDER 1, coefficient ``first_order_coefficient``. (P5)
3. Adaptive engines (DOPRI5, DOP853 at rtol): the flow map to ~rtol; the shift is bounded by
   the tolerance, not a power of a step.
"""

from __future__ import annotations

import abc
import math
from typing import ClassVar

import numpy as np
from scipy.linalg import expm

from crossval.boundaries.step_map import StepMap, window
from models.column import ColumnParams


def linear_blocks(params: ColumnParams):
    """(A, B, D): the state matrix (2N, 2N) and its lower blocks B = -M^-1 K, D = -M^-1 C
    (N, N), SI."""
    from reference.continuum.chain import linear_matrices_si
    M, C, K = linear_matrices_si(params)
    n = params.N
    B, D = -np.linalg.solve(M, K), -np.linalg.solve(M, C)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n], A[n:, n:] = B, D
    return A, B, D


class Scheme(abc.ABC):
    """The linear step map of one integrator. name: its name; order: its order in dt;
    function_of_A: whether S(h) = R(hA); undamped_order / damped_order: the predicted order
    of the boundary shift in h (None: no shift at any h); sign: +1 stabilising (the load
    rises), -1 destabilising, 0 none, None: set by the damping terms (``first_order_coefficient``)."""

    name: ClassVar[str]
    order: ClassVar[float]
    function_of_A: ClassVar[bool]
    undamped_order: ClassVar[float | None]
    damped_order: ClassVar[float | None]
    equation: ClassVar[str]

    @abc.abstractmethod
    def step(self, params: ColumnParams, h: float) -> np.ndarray:
        """S(h), (2N, 2N)."""

    def S2(self, params: ColumnParams) -> np.ndarray:
        """The h^2 coefficient of S(h) = I + hA + h^2 S2 + ... (2N, 2N)."""
        A, _, _ = linear_blocks(params)
        return A @ A / 2.0

    def predicted_order(self, damped: bool) -> float | None:
        return self.damped_order if damped else self.undamped_order


class RK4(Scheme):
    name, order, function_of_A = "RK4", 4.0, True
    undamped_order, damped_order = 10.0, 5.0
    equation = "P2 (damped), P3 (undamped)"

    @staticmethod
    def R(z):
        """RK4's stability function."""
        return 1 + z + z * z / 2 + z**3 / 6 + z**4 / 24

    def step(self, params, h):
        A, _, _ = linear_blocks(params)
        Z = h * A
        Z2 = Z @ Z
        return np.eye(len(A)) + Z + Z2 / 2 + Z2 @ Z / 6 + Z2 @ Z2 / 24


class Trapezoidal(Scheme):
    name, order, function_of_A = "trapezoidal", 2.0, True
    undamped_order = damped_order = None
    equation = "P1"

    @staticmethod
    def R(z):
        return (1 + z / 2) / (1 - z / 2)

    def step(self, params, h):
        A, _, _ = linear_blocks(params)
        eye = np.eye(len(A))
        return np.linalg.solve(eye - h * A / 2, eye + h * A / 2)


class SymplecticEulerExplicitDamping(Scheme):
    """v+ = v + h (B q + D v), q+ = q + h v+: damping at the start of the step (PyBullet)."""
    name, order, function_of_A = "semi-implicit Euler (damping explicit)", 1.0, False
    undamped_order, damped_order = None, 1.0
    equation = "P4 (undamped), P5 (damped)"

    def step(self, params, h):
        _, B, D = linear_blocks(params)
        n = params.N
        eye = np.eye(n)
        S = np.zeros((2 * n, 2 * n))
        S[n:, :n], S[n:, n:] = h * B, eye + h * D
        S[:n, :n], S[:n, n:] = eye + h * S[n:, :n], h * S[n:, n:]
        return S

    def S2(self, params):
        _, B, D = linear_blocks(params)
        n = params.N
        out = np.zeros((2 * n, 2 * n))
        out[:n, :n], out[:n, n:] = B, D
        return out


class SymplecticEulerImplicitDamping(Scheme):
    """(I - h D) v+ = v + h B q, q+ = q + h v+: damping at the end of the step (MuJoCo's Euler
    with eulerdamp, implicit, implicitfast)."""
    name, order, function_of_A = "semi-implicit Euler (damping implicit)", 1.0, False
    undamped_order, damped_order = None, 1.0
    equation = "P4 (undamped), P5 (damped)"

    def step(self, params, h):
        _, B, D = linear_blocks(params)
        n = params.N
        eye = np.eye(n)
        Minv = np.linalg.inv(eye - h * D)
        S = np.zeros((2 * n, 2 * n))
        S[n:, :n], S[n:, n:] = h * Minv @ B, Minv
        S[:n, :n], S[:n, n:] = eye + h * S[n:, :n], h * S[n:, n:]
        return S

    def S2(self, params):
        _, B, D = linear_blocks(params)
        n = params.N
        out = np.zeros((2 * n, 2 * n))
        out[:n, :n], out[:n, n:] = B, D
        out[n:, :n], out[n:, n:] = D @ B, D @ D
        return out


class Exact(Scheme):
    """The exact flow exp(hA) (adaptive engines and models, to their tolerance)."""
    name, order, function_of_A = "exact flow", math.inf, True
    undamped_order = damped_order = None
    equation = "3"

    def step(self, params, h):
        A, _, _ = linear_blocks(params)
        return expm(h * A)


#: (engine, integrator) -> the scheme it claims (engine modules' docstrings)
CLAIMED = {
    ("mujoco", "RK4"): RK4(),
    ("mujoco", "Euler"): SymplecticEulerImplicitDamping(),
    ("mujoco", "implicit"): SymplecticEulerImplicitDamping(),
    ("mujoco", "implicitfast"): SymplecticEulerImplicitDamping(),
    ("pybullet", None): SymplecticEulerExplicitDamping(),
    ("exudyn", None): Trapezoidal(),
    ("pinocchio", "RK4"): RK4(),
    ("drake", "RK2"): None, ("drake", "RK3"): None, ("drake", "RK5"): None,
}


def claimed_scheme(engine: str, integrator: str | None) -> Scheme:
    """The scheme an engine claims for ``integrator``; the exact flow for adaptive ones."""
    return CLAIMED.get((engine, integrator)) or Exact()


def map_at(scheme: Scheme, params: ColumnParams, h: float, kind: str = "roundoff"):
    """F -> StepMap of the predicted map over the same window (K steps) the measurement uses
    (kind: the measured engine's ``Stepper.window_kind``)."""
    w, K = window(params, h, kind)

    def at(F):
        p = params.with_(F=F)
        S = np.linalg.matrix_power(scheme.step(p, h), K)
        return StepMap(S, w, K, 0.0, f"predicted {scheme.name}", F)
    return at


def _crossing_pair(params: ColumnParams):
    """(lambda, v, w*) of the critical eigenvalue (largest Re, Im > 0) of A at ``params``."""
    A, _, _ = linear_blocks(params)
    lam, V = np.linalg.eig(A)
    i = int(np.argmax(np.where(lam.imag > 0, lam.real, -np.inf)))
    lamL, W = np.linalg.eig(A.T)
    j = int(np.argmin(np.abs(lamL - lam[i])))
    return lam[i], V[:, i], W[:, j]


def hopf_slope(params: ColumnParams, F_c: float, rel: float = 1e-6) -> float:
    """sigma'(F_c) (1/(s N)) of the crossing pair, central difference of the exact
    eigenvalues (error O(rel^2))."""
    dF = rel * F_c
    up = _crossing_pair(params.with_(F=F_c + dF))[0].real
    dn = _crossing_pair(params.with_(F=F_c - dF))[0].real
    return (up - dn) / (2 * dF)


def first_order_coefficient(scheme: Scheme, params: ColumnParams, F_c: float) -> float:
    """(P5) c1 of dF / F_c = c1 h + O(h^2) (1/s) for a damped column crossing at F_c:
    -Re(w* A1 v / w* v) / (sigma'(F_c) F_c), A1 = S2 - A^2 / 2."""
    p = params.with_(F=F_c)
    A, _, _ = linear_blocks(p)
    A1 = scheme.S2(p) - A @ A / 2.0
    lam, v, w = _crossing_pair(p)
    shift = (w @ A1 @ v) / (w @ v)
    return float(-shift.real / (hopf_slope(params, F_c) * F_c))


def collision_frequency(params: ColumnParams, F_fl: float) -> float:
    """w (rad/s) of the colliding pair at the undamped flutter load."""
    return float(abs(_crossing_pair(params.with_(F=F_fl))[0].imag))


def collision_kappa(params: ColumnParams, F_fl: float, rel: float = 1e-4) -> float:
    """kappa = d sigma^2 / dF (1/(s^2 N)) just above the collision (sigma^2 is linear there;
    forward differences at rel and 2 rel, Richardson: error O(rel^2))."""
    s1 = _crossing_pair(params.with_(F=F_fl * (1 + rel)))[0].real ** 2 / (rel * F_fl)
    s2 = _crossing_pair(params.with_(F=F_fl * (1 + 2 * rel)))[0].real ** 2 / (2 * rel * F_fl)
    return 2 * s1 - s2


def rk4_leading_shift(params: ColumnParams, F_c: float, h: float) -> float:
    """The leading term of RK4's relative shift dF / F_c (P2 damped, P3 undamped)."""
    w = collision_frequency(params, F_c)
    d = h**5 * w**6 / 144.0
    if params.damped:
        return d / hopf_slope(params, F_c) / F_c
    return d * d / collision_kappa(params, F_c) / F_c


class Spectrum:
    """Numerical eigenvalues (``rates``, (2N,), 1/s) without a map: what ``loads`` reads."""

    def __init__(self, rates):
        self.rates = np.asarray(rates, dtype=complex)


def stability_function_at(R, params: ColumnParams, h: float):
    """F -> Spectrum of ln R(h lambda) / h over the EXACT eigenvalues lambda of A at F: the
    prediction of a method whose step map is R(hA), from its stability function alone."""
    from reference.continuum.chain import eigenvalues_si

    def at(F):
        lam = eigenvalues_si(params.with_(F=F))
        return Spectrum(np.log(R(h * lam).astype(complex)) / h)
    return at
