"""The Hopf normal form of the damped column at its flutter point, from the equations.

With joint dampers the flutter boundary F_c (``reference.damped_stability``) is a Hopf
bifurcation: one pair s = +-i omega of the linearization A (Eq. G5 of
``reference/derivation_general.py``) crosses the imaginary axis with speed
Re s'(F_c) = Re <p, A_F q> (A_F = dA/dF) while the other pair stays in Re s < 0. On the centre
manifold the amplitude obeys the normal form (Kuznetsov, Elements of Applied Bifurcation
Theory, 3rd ed., Eqs. 3.20-3.21)

    z' = (sigma + i omega) z + c1 z |z|^2,    sigma = Re s'(F_c) (F - F_c),             (H1)
    Re c1 = omega l1_K,
    l1_K = 1/(2 omega) Re [<p, C(q, q, qb)> - 2 <p, B(q, A^-1 B(q, qb))>
                          + <p, B(qb, (2 i omega - A)^-1 B(q, q))>]                      (H2)

with A q = i omega q, A^T p = -i omega p, <p, q> = conj(p)^T q = 1, B and C the second and
third derivatives of the vector field at the upright column (``VectorField``). The column is
odd under q -> -q, so B = 0 (computed, not assumed: ``quadratic_residual``) and
l1_K = Re <p, C(q, q, qb)> / (2 omega).

Normalisation of the reported ``l1``. The state is y = z q + conj(z q) + O(|z|^2), so the
angle q_i oscillates with amplitude r_i = 2 |q_i| |z|, and (H1) becomes, for r = r_2 (the
amplitude of q2, rad),

    r' = sigma r + l1 r^3,      l1 = Re c1 / (4 |q_2|^2)   (1/(rad^2 s)),                 (H3)

the normalisation of the envelope fit of ``crossval.damping_study.critical_envelope``
(half-period peaks a of q2 at F = F_c: 1/a^2 = 1/a0^2 - 2 l1 t). ``l1_q1`` is the same in
the amplitude of q1. The cycle: r_i = |q_i|/|q_2| sqrt(-sigma / l1), so

    max |q_i| ~ c_i sqrt(|F/F_c - 1|),   c_2 = sqrt(|Re s'(F_c) F_c / l1|),
    c_1 = c_2 |q_1|/|q_2|,                                                               (H4)

above F_c for a supercritical bifurcation (l1 < 0, a stable cycle), below F_c for a
subcritical one (l1 > 0, the unstable cycle that separates decaying from growing motion).

Models: "exact" (G3), "consistent" (G4) and "paper" (Eq. 41 + the dampers, the paper's
column only). The consistent cubic keeps every term of order <= 3, and (H2) depends on the
vector field up to third order only, so l1(consistent) = l1(exact) up to round-off; the
paper's Eq. (41) drops the cubic self-weight terms -m g L ((mu+1) q1^3/6, q2^3/6), so its
l1 differs from exact's by ``paper_self_weight_shift`` (H5), linear in g at fixed eigen-data.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from models.column import ColumnParams, ParameterError
from reference import damped_stability as ds
from reference.derivation_general import VectorField, state_matrix

SUPERCRITICAL, SUBCRITICAL = "supercritical", "subcritical"
HOPF_MODELS = ("exact", "consistent", "paper")


@dataclass(frozen=True)
class HopfPoint:
    """The normal form (H1-H4) of one model at the damped flutter load.

    F_c: N; omega: rad/s; dsigma_dF: Re s'(F_c), 1/(s N); l1, l1_q1: 1/(rad^2 s) in the
    amplitude of q2, q1 (H3); l1_kuznetsov: (H2) with |q| = 1 in y = (q, q') (units mixed,
    for comparison with the literature's formula only); amplitude_q1, amplitude_q2: c_i of
    (H4), rad; mode_ratio: |q_1|/|q_2| and its phase (rad) (l1_kuznetsov, mode data: of
    the dimensionless column m = L = k = 1, time in T); quadratic_residual: max |B| /
    max |C| over the terms of (H2) (round-off: the column is odd).
    """

    model: str
    F_c: float
    omega: float
    dsigma_dF: float
    l1: float
    l1_q1: float
    l1_kuznetsov: float
    criticality: str
    amplitude_q1: float
    amplitude_q2: float
    mode_ratio: float
    mode_phase: float
    quadratic_residual: float

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "HopfPoint":
        return cls(**d)

    def json_fields(self) -> dict:
        """The ``hopf`` block of ``crossval stability --json``."""
        return {"l1": self.l1, "criticality": self.criticality,
                "amplitude_q1": self.amplitude_q1, "amplitude_q2": self.amplitude_q2,
                "frequency": self.omega, "model": self.model, "F_c": self.F_c,
                "dsigma_dF": self.dsigma_dF, "l1_q1": self.l1_q1,
                "units": {"l1": "1/(rad^2 s), r' = sigma r + l1 r^3, r the amplitude of q2",
                          "amplitude_qi": "rad, max|q_i| ~ c sqrt(|F/F_c - 1|)",
                          "frequency": "rad/s"}}


def critical_eigenvectors(A: np.ndarray):
    """(omega, q, p) of the pair closest to the imaginary axis: A q = i omega q, |q| = 1,
    A^T p = -i omega p, <p, q> = conj(p) . q = 1. A: (4, 4)."""
    s, V = np.linalg.eig(A)
    i = int(np.argmin(np.abs(s.real) + np.where(s.imag > 0, 0.0, np.inf)))
    omega = float(s[i].imag)
    q = V[:, i] / np.linalg.norm(V[:, i])
    sl, W = np.linalg.eig(A.T)
    j = int(np.argmin(np.abs(sl - np.conj(s[i]))))
    p = W[:, j]
    p = p / np.conj(np.vdot(p, q))
    return omega, q, p, complex(s[i])


def _first_general_field(params: ColumnParams) -> str:
    return next(f for f, v in params.PAPER_COLUMN.items() if getattr(params, f) != v)


def hopf_point(params: ColumnParams, model: str = "exact", F_c: float | None = None) -> HopfPoint:
    """(H1-H4) of ``model`` for the damped column ``params`` (its F ignored) at its flutter
    load F_c (``damped_stability.flutter_load`` unless given). Raises ParameterError for an
    undamped column (its flutter is a coalescence of two frequencies, not a Hopf point) or the
    paper's model on a general column."""
    if model not in HOPF_MODELS:
        raise ParameterError("model", model, f"must be one of {', '.join(HOPF_MODELS)}")
    if not params.damped:
        raise ParameterError("c1", params.c1, "c1 or c2 must be > 0: without dampers the "
                             "flutter is a 1:1 resonance (Krein collision), not a Hopf point")
    if model == "paper" and params.general:
        f = _first_general_field(params)
        raise ParameterError(f, getattr(params, f), f"must be {params.PAPER_COLUMN[f]:g}: the "
                             "'paper' model is Eq. (41) as printed, for the paper's column")
    # computed on the dimensionless column (m = L = k = 1: f, gamma, zeta, J/(m L^2)) and
    # scaled back (time by T = sqrt(m L^2/k), loads by k/L), so that extreme but valid SI
    # parameters give the same numbers as the unit column
    unit = dimensionless_column(params)
    T, load = params.time_scale, params.k / params.L
    if F_c is None:
        f_c = ds.flutter_load(unit)
        if f_c is None:
            raise ParameterError("params", params.as_dict(), "the damped column has no flutter load")
    else:
        f_c = F_c / load
    h = _hopf_unit(unit, model, f_c)
    return HopfPoint(**{**h.as_dict(), "F_c": f_c * load, "omega": h.omega / T,
                        "dsigma_dF": h.dsigma_dF / (T * load), "l1": h.l1 / T,
                        "l1_q1": h.l1_q1 / T})


def dimensionless_column(params: ColumnParams) -> ColumnParams:
    """The column of the same f, gamma, zeta, mu, kappa, J/(m L^2) with m = L = k = 1."""
    return ColumnParams(m=1.0, L=1.0, k=1.0, g=params.gamma, F=params.f, c1=params.zeta1,
                        c2=params.zeta2, mu=params.mu, kappa=params.kappa, J=params.j)


def _hopf_unit(params: ColumnParams, model: str, F_c: float) -> HopfPoint:
    pc = params.with_(F=F_c)
    A = state_matrix(pc)
    omega, q, p, s_c = critical_eigenvectors(A)
    h = 1e-3 * F_c          # A is affine in F: the central difference is exact to round-off
    A_F = (state_matrix(params.with_(F=F_c + h)) - state_matrix(params.with_(F=F_c - h))) / (2 * h)
    dsigma = float(np.vdot(p, A_F @ q).real)
    vf = VectorField(model, pc)
    qb = np.conj(q)
    C = vf.trilinear(q, q, qb)
    Bqqb, Bqq = vf.bilinear(q, qb), vf.bilinear(q, q)
    term_B = (-2.0 * np.vdot(p, vf.bilinear(q, np.linalg.solve(A, Bqqb)))
              + np.vdot(p, vf.bilinear(qb, np.linalg.solve(2j * omega * np.eye(4) - A, Bqq))))
    g21 = np.vdot(p, C) + term_B
    l1_K = float(g21.real / (2.0 * omega))
    re_c1 = omega * l1_K
    l1 = re_c1 / (4.0 * abs(q[1]) ** 2)
    l1_q1 = re_c1 / (4.0 * abs(q[0]) ** 2)
    c2 = math.sqrt(abs(dsigma * F_c / l1)) if l1 != 0 else math.inf
    ratio = abs(q[0]) / abs(q[1])
    return HopfPoint(model=model, F_c=float(F_c), omega=omega, dsigma_dF=dsigma, l1=float(l1),
                     l1_q1=float(l1_q1), l1_kuznetsov=l1_K,
                     criticality=SUPERCRITICAL if l1 < 0 else SUBCRITICAL,
                     amplitude_q1=float(c2 * ratio), amplitude_q2=float(c2),
                     mode_ratio=float(ratio), mode_phase=float(np.angle(q[0] / q[1])),
                     quadratic_residual=float(max(np.max(np.abs(Bqqb)), np.max(np.abs(Bqq)))
                                              / np.max(np.abs(C))))


def paper_self_weight_shift(params: ColumnParams, F_c: float | None = None) -> float:
    """(H5) l1(paper) - l1(exact) predicted from the terms Eq. (41) drops: the cubic
    self-weight accelerations delta f3 = +M0^-1 m g L ((mu+1) q1^3/6, q2^3/6) / ... enter (H2)
    as delta C(q, q, qb) = [0; M0^-1 (m g L) ((mu+1)/2 |q1|^2 q1, 1/2 |q2|^2 q2)] (the paper
    keeps 3 q1, q2 where exact has 3 sin q1, sin q2 = 3 q1 - q1^3/2, q2 - q2^3/6: Eq. 41
    lacks -3 q1^3/6, -q2^3/6, so paper - exact = + those terms' contribution), hence

        l1(paper) - l1(exact) = Re <p, delta C> / (8 |q_2|^2)        (H5, 1/(rad^2 s))

    linear in g at fixed eigen-data (and 0 at g = 0), from the exact column's q, p at F_c."""
    unit = dimensionless_column(params)
    f_c = ds.flutter_load(unit) if F_c is None else F_c * params.L / params.k
    pc = unit.with_(F=f_c)
    omega, q, p, _ = critical_eigenvectors(state_matrix(pc))
    vf = VectorField("exact", pc)
    mgL = pc.m * pc.g * pc.L
    dC = np.zeros(4, dtype=complex)
    # d^3/dy^3 of a q^3/6 is a; C(q, q, qb) of a q^3/6 is a |q|^2 q
    dC[2:] = vf.M0inv @ (mgL * np.array([(pc.mu + 1.0) * abs(q[0]) ** 2 * q[0],
                                         abs(q[1]) ** 2 * q[1]]))
    return float(np.vdot(p, dC).real / (8.0 * abs(q[1]) ** 2)) / params.time_scale


def report_fields(params: ColumnParams, model: str = "exact") -> dict:
    """The ``hopf`` block of ``crossval stability --json`` (None where the flutter of the
    column is not a Hopf point: no dampers, or no flutter load)."""
    if not params.damped or params.N != 2:
        return {"hopf": None}
    F_c = ds.flutter_load(params.with_(F=0.0))
    if F_c is None:
        return {"hopf": None}
    return {"hopf": hopf_point(params, model, F_c).json_fields()}


__all__ = ["HopfPoint", "hopf_point", "critical_eigenvectors", "paper_self_weight_shift",
           "report_fields", "SUPERCRITICAL", "SUBCRITICAL", "HOPF_MODELS"]
