"""One small abstract base for the analytic models of the two-bar column.

Every model has the same structure, Eq. (31) divided by m L^2:

    [[3, c(q)], [c(q), 1]] q'' = R(q, q')

    R1 = -s(q) q2'^2 - w_k (2 q1 - q2) + w_g G1(q) + w_F P(q) - w_c1 q1' + w_c2 (q2' - q1')
    R2 = +s(q) q1'^2 - w_k (q2 - q1)   + w_g G2(q)            - w_c2 (q2' - q1')

The general column (mu = mass at B / mass at C, kappa = spring at B / spring at A, J the
tip's rotary inertia; Eq. G3 of ``reference/derivation_general.py``) changes only the
constants: [[mu + 1, c], [c, 1 + J/(m L^2)]] q'' = R with w_k ((1 + kappa) q1 - kappa q2),
w_k kappa (q2 - q1) and (mu + 1)/3 w_g G1; the four terms stay the paper column's.

with w_k = k/(m L^2), w_g = g/L, w_F = F/(m L), w_c1 = c1/(m L^2), w_c2 = c2/(m L^2).
The damper terms are -dD/dq' of the Rayleigh dissipation function
D = c1/2 q1'^2 + c2/2 (q2' - q1')^2 (Eq. R2 of ``reference/derivation_damping.py``):
linear in the rates and exact, so no truncation touches them and every model carries
the same ones (for ``paper`` an added term: the printed Eq. (41) has no dissipation,
its [C] is the gyroscopic matrix). At c1 = c2 = 0 they add exact zeros, so an undamped
run is bit for bit what it was before the dampers existed. The models differ only in four
terms: the inertia coupling c (exact: cos(q1 - q2)), the gyroscopic factor s
(exact: sin(q1 - q2)), the self-weight torques G (exact: 3 sin q1, sin q2) and
the follower-force torque P (exact: sin(q1 - q2)). A subclass declares those
four terms (each with its equation in the docstring) and its metadata; the
base class supplies the closed-form right-hand side (2x2 mass matrix inverted
analytically, no linear solve per call), which works on a single state of
shape (4,) or on a batch of shape (4, n).
"""

from __future__ import annotations

import abc
from typing import ClassVar

import numpy as np

from models.column import ColumnParams, ParameterError

#: the model's coefficients, in the order the batch kernels take them (reference/batch.py)
COEFFICIENTS = ("w_k", "w_g", "w_F", "w_c1", "w_c2")


class AnalyticModel(abc.ABC):
    """An analytic model of the column: metadata plus the first-order RHS y' = f(t, y)."""

    #: short name used by the CLI, the registry and the suite ("paper", "exact", ...)
    name: ClassVar[str]
    #: one line for humans
    description: ClassVar[str]
    #: which equation of the paper (or of reference/DERIVATION.md) it implements
    equation: ClassVar[str]
    #: highest order in the angles kept in the equations of motion (None: untruncated)
    truncation_order: ClassVar[int | None]
    #: where the joint-damper forces of the model come from (one line for humans)
    damping_source: ClassVar[str] = ("Rayleigh dissipation D = c1/2 q1'^2 + c2/2 (q2' - q1')^2 "
                                     "(reference/derivation_damping.py, Eq. R2), exact")

    def __init__(self, params: ColumnParams):
        self.params = params
        # the general column (mu, kappa, J; reference/derivation_general.py, Eq. G3): inertia
        # diagonal (mu + 1, 1 + j) per m L^2, spring factors (1 + kappa, kappa), bar-1 weight
        # factor (mu + 1)/3 on the four terms' G1; at the paper's column these are exactly
        # 3, 1, 2, 1, 1 and every product below is the one computed before they existed
        self.m11 = params.mu + 1.0
        self.m22 = 1.0 + params.j
        self.k11 = 1.0 + params.kappa
        self.kappa = params.kappa
        self.g1_factor = (params.mu + 1.0) / 3.0
        self.w_k = params.k / (params.m * params.L**2)
        self.w_g = params.g / params.L
        self.w_F = params.F / (params.m * params.L)
        self.w_c1 = params.c1 / (params.m * params.L**2)
        self.w_c2 = params.c2 / (params.m * params.L**2)

    @abc.abstractmethod
    def rhs(self, t, y):
        """State derivative of y = [q1, q2, q1', q2'] (shape (4,) or (4, n))."""

    @abc.abstractmethod
    def error_order(self) -> int | None:
        """Predicted order p of the trajectory error against ``exact`` over a fixed time,
        err ~ a^p for initial amplitude a -> 0 (None for ``exact`` itself)."""

    def __call__(self, t, y):
        return self.rhs(t, y)

    def __repr__(self):
        return f"{type(self).__name__}({self.params!r})"


class TwoBarColumnModel(AnalyticModel):
    """Base of the four models: the common structure of Eq. (31)/(41) with four terms.

    For a chain of ``params.N != 2`` links a model that declares ``chain_terms`` (its four
    terms as functions of one angle or difference, ``reference.models.chain``) runs the
    general-N equations (C7) through ``self.chain``; N = 2 keeps the closed form below,
    untouched. A model without ``chain_terms`` (the paper's) refuses N != 2.
    """

    #: the model's terms for a chain of any N (None: the two-bar column only)
    chain_terms: ClassVar = None

    def __init__(self, params: ColumnParams):
        super().__init__(params)
        self.chain = None
        if params.N != 2:
            if self.chain_terms is None:
                raise ParameterError("N", params.N, f"the {self.name!r} model is the two-bar "
                                     "column as printed: N must be 2")
            from reference.models.chain import ChainDynamics
            self.chain = ChainDynamics(params, self.chain_terms)

    # -- the four terms (per unit of m L^2, F L and m g L) --------------------
    @staticmethod
    @abc.abstractmethod
    def coupling(q1, q2):
        """Off-diagonal inertia M12 / (m L^2)."""

    @staticmethod
    @abc.abstractmethod
    def gyroscopic(q1, q2):
        """Factor s of the velocity-squared terms: +s q2'^2 in row 1, -s q1'^2 in row 2."""

    @staticmethod
    @abc.abstractmethod
    def gravity(q1, q2):
        """Self-weight generalized forces / (m g L) as a pair (G1, G2)."""

    @staticmethod
    @abc.abstractmethod
    def follower(q1, q2):
        """Follower-force generalized force F1 / (F L); F2 = 0 (Eq. 30)."""

    # -- derived ------------------------------------------------------------
    def error_order(self) -> int | None:
        return None

    def residual(self, y):
        """R(q, q') of the module docstring (shape (2,) or (2, n)); mass matrix excluded.
        The damper terms are added last, so at c1 = c2 = 0 they add exact zeros."""
        if self.chain is not None:
            return self.chain.residual(np.asarray(y, dtype=float))
        q1, q2, w1, w2 = y[0], y[1], y[2], y[3]
        s = self.gyroscopic(q1, q2)
        g1, g2 = self.gravity(q1, q2)
        d2 = self.w_c2 * (w2 - w1)
        r1 = (-s * w2 * w2 - self.w_k * (self.k11 * q1 - self.kappa * q2)
              + self.w_g * (self.g1_factor * g1) + self.w_F * self.follower(q1, q2)
              - self.w_c1 * w1 + d2)
        r2 = s * w1 * w1 - self.w_k * (self.kappa * (q2 - q1)) + self.w_g * g2 - d2
        return r1, r2

    def mass_matrix(self, y) -> np.ndarray:
        """M(q) / (m L^2) = [[mu + 1, c], [c, 1 + j]] for a single state (Eq. 32 form)."""
        if self.chain is not None:
            return self.chain.mass_matrix(np.asarray(y, dtype=float)[: self.params.N])
        c = float(self.coupling(y[0], y[1]))
        return np.array([[self.m11, c], [c, self.m22]])

    def rhs(self, t, y):
        """Closed form: q1'' = (M22 R1 - c R2)/(M11 M22 - c^2), q2'' = (M11 R2 - c R1)/(...)
        with M11 = mu + 1, M22 = 1 + J/(m L^2) (3 and 1 for the paper's column)."""
        if self.chain is not None:
            return self.chain.rhs(t, y)
        y = np.asarray(y, dtype=float)
        c = self.coupling(y[0], y[1])
        r1, r2 = self.residual(y)
        inv_det = 1.0 / (self.m11 * self.m22 - c * c)
        a1 = (self.m22 * r1 - c * r2) * inv_det
        a2 = (self.m11 * r2 - c * r1) * inv_det
        if y.ndim == 1:  # single state: np.array of four scalars is ~5x cheaper than np.stack
            return np.array((y[2], y[3], a1, a2))
        return np.stack([y[2], y[3], a1, a2])

    def rhs_solve(self, t, y):
        """The same RHS through ``numpy.linalg.solve`` (the naive baseline; single state)."""
        if self.chain is not None:
            return self.chain.rhs(t, y)
        y = np.asarray(y, dtype=float)
        r = np.array(self.residual(y), dtype=float)
        acc = np.linalg.solve(self.mass_matrix(y), r)
        return np.array([y[2], y[3], acc[0], acc[1]])


#: the closed form of ``TwoBarColumnModel`` as defined here (read at import): the compiled
#: DOP853 (``reference.integrate_compiled``) computes this right-hand side from the model's
#: four terms, so it runs a model only while its ``rhs`` and ``residual`` are these functions
CLOSED_FORM = {"rhs": TwoBarColumnModel.rhs, "residual": TwoBarColumnModel.residual}
