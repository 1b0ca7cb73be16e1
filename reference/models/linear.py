"""``linear``: the linearization about the straight column (Eq. 41 without its cubic terms):

    m L^2 [[3, 1], [1, 1]] q'' + [[2k - 3mgL - F L, -k + F L], [-k, k - mgL]] q = 0

(Eqs. 34, 37 and the linear part of Eq. 29; circulatory, non-symmetric stiffness.)
"""

from reference.models.base import TwoBarColumnModel
from reference.models.chain import LINEAR_TERMS


class LinearModel(TwoBarColumnModel):
    name = "linear"
    description = "linearization about the straight column"
    equation = "Eqs. (34), (37) and the linear part of (29)"
    truncation_order = 1
    #: the same terms for a chain of any N (Eq. C7 of reference/models/chain.py)
    chain_terms = LINEAR_TERMS

    def error_order(self):
        """3: the lowest neglected terms are cubic."""
        return 3

    @staticmethod
    def coupling(q1, q2):
        """M12/(m L^2) = 1 (Eq. 34)."""
        return 1.0 + 0.0 * (q1 - q2)

    @staticmethod
    def gyroscopic(q1, q2):
        """No velocity-squared terms."""
        return 0.0 * (q1 - q2)

    @staticmethod
    def gravity(q1, q2):
        """(3 q1, q2) (Eq. 40)."""
        return 3.0 * q1, 1.0 * q2

    @staticmethod
    def follower(q1, q2):
        """q1 - q2 (linear part of Eq. 29)."""
        return q1 - q2
