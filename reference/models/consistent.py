"""``consistent``: the Maclaurin truncation of Eq. (7) applied to every term of the exact
equations of motion, keeping all terms up to third order in the angles and rates:

    m L^2 [3 q1'' + (1 - d^2/2) q2'' + d q2'^2] + k (2 q1 - q2) - 3 m g L (q1 - q1^3/6) = F L (d - d^3/6)
    m L^2 [(1 - d^2/2) q1'' + q2'' - d q1'^2] + k (q2 - q1)   -   m g L (q2 - q2^3/6) = 0,   d = q1 - q2

(Eq. D9 of reference/DERIVATION.md). It differs from the printed Eq. (41) only in the
cubic self-weight terms.
"""

from reference.models.base import TwoBarColumnModel
from reference.models.chain import CONSISTENT_TERMS


class ConsistentModel(TwoBarColumnModel):
    name = "consistent"
    description = "third-order truncation applied consistently to every term"
    equation = "Eq. (D9) of reference/DERIVATION.md"
    truncation_order = 3
    #: the same terms for a chain of any N (Eq. C7 of reference/models/chain.py)
    chain_terms = CONSISTENT_TERMS

    def error_order(self):
        """5: the lowest neglected terms of the equations of motion are of fifth order."""
        return 5

    @staticmethod
    def coupling(q1, q2):
        """cos d ~ 1 - d^2/2."""
        d = q1 - q2
        return 1.0 - 0.5 * d * d

    @staticmethod
    def gyroscopic(q1, q2):
        """sin d ~ d (times q'^2 this is already third order)."""
        return q1 - q2

    @staticmethod
    def gravity(q1, q2):
        """(3 sin q1, sin q2) ~ (3 (q1 - q1^3/6), q2 - q2^3/6)."""
        return 3.0 * (q1 - q1**3 / 6.0), q2 - q2**3 / 6.0

    @staticmethod
    def follower(q1, q2):
        """sin d ~ d - d^3/6 (equal to the printed Eq. 29 expanded)."""
        d = q1 - q2
        return d - d**3 / 6.0
