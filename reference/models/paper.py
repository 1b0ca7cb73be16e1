"""``paper``: Eq. (41) exactly as printed, with M, C, K and F^nc of Eqs. (32)-(40) and (29).

    m L^2 [[3, 1 - (q1-q2)^2/2], [1 - (q1-q2)^2/2, 1]] q''
      + m L^2 [[0, q2' (q1-q2)], [-q1' (q1-q2), 0]] q'
      + [[2k - 3mgL, -k], [-k, k - mgL]] q
      = -F L {-q1 + q2 + q1^3/6 - q2^3/6 + q1 q2^2/2 - q2 q1^2/2, 0}

Kept as printed even where the derivation disagrees (see reference/ERRATA.md):
the self-weight enters only linearly (Eq. 40), although a consistent third-order
truncation keeps -m g L (3 q1^3/6, q2^3/6) terms.

Joint damping is an ADDED term: the printed Eq. (41) has no dissipation (its
[C] of Eq. 36 is the gyroscopic matrix, ERRATA E4). With c1, c2 > 0 this model is
Eq. (41) + [[c1 + c2, -c2], [-c2, c2]] q', the Rayleigh damping of every other model.
"""

from models.column import ParameterError
from reference.models.base import TwoBarColumnModel

#: the printed coefficients of Eq. (41), module-level so that tests can mutate them
INERTIA_HALF = 0.5        # 1 - (1/2)(q1 - q2)^2 in M12, Eq. (32)
FOLLOWER_CUBE = 1.0 / 6.0  # q1^3/6 - q2^3/6 in F1^nc, Eq. (29)
FOLLOWER_MIXED = 0.5       # q1 q2^2/2 - q2 q1^2/2 in F1^nc, Eq. (29)
GYRO = 1.0                 # entries +-q'(q1 - q2) of [C], Eq. (36)


class PaperModel(TwoBarColumnModel):
    name = "paper"
    description = "the paper's cubic model, Eq. (41) as printed"
    equation = "Eq. (41) (M: Eq. 32, C: Eq. 36, K: Eq. 37, F^nc: Eq. 29)"
    truncation_order = 3
    damping_source = ("ADDED to the printed Eq. (41), which has none: Rayleigh dissipation "
                      "D = c1/2 q1'^2 + c2/2 (q2' - q1')^2 (derivation_damping.py, Eq. R2)")

    def __init__(self, params):
        for field, paper in params.PAPER_COLUMN.items():
            if getattr(params, field) != paper:
                raise ParameterError(field, getattr(params, field), f"must be {paper:g}: the "
                                     "'paper' model is Eq. (41) as printed, for the paper's column")
        super().__init__(params)

    def error_order(self):
        """3 with self-weight (the cubic gravity terms are missing), else 5 (as consistent)."""
        return 3 if self.params.g > 0 else 5

    @staticmethod
    def coupling(q1, q2):
        """M12/(m L^2) = 1 - (q1 - q2)^2 / 2 (Eq. 32)."""
        return 1.0 - INERTIA_HALF * (q1 - q2) ** 2

    @staticmethod
    def gyroscopic(q1, q2):
        """C12 = q2'(q1 - q2), C21 = -q1'(q1 - q2) (Eq. 36): factor (q1 - q2)."""
        return GYRO * (q1 - q2)

    @staticmethod
    def gravity(q1, q2):
        """-K_W q / (m g L) = (3 q1, q2) (Eq. 40)."""
        return 3.0 * q1, 1.0 * q2

    @staticmethod
    def follower(q1, q2):
        """F1/(F L) = -(-q1 + q2 + q1^3/6 - q2^3/6 + q1 q2^2/2 - q2 q1^2/2) (Eq. 29)."""
        return -(-q1 + q2 + FOLLOWER_CUBE * q1**3 - FOLLOWER_CUBE * q2**3
                 + FOLLOWER_MIXED * q1 * q2**2 - FOLLOWER_MIXED * q2 * q1**2)
