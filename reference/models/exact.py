"""``exact``: the untruncated equations of motion from the paper's Lagrangian (Eqs. 8-14, 27-28).

    m L^2 [3 q1'' + cos(q1-q2) q2'' + sin(q1-q2) q2'^2] + k (2 q1 - q2) - 3 m g L sin q1 = F L sin(q1-q2)
    m L^2 [cos(q1-q2) q1'' + q2'' - sin(q1-q2) q1'^2] + k (q2 - q1)   -   m g L sin q2 = 0

Derived symbolically in ``reference/derivation.py`` (DERIVATION.md, Eq. D7).
"""

import numpy as np

from reference.models.base import TwoBarColumnModel
from reference.models.chain import EXACT_TERMS


class ExactModel(TwoBarColumnModel):
    name = "exact"
    description = "untruncated (trigonometric) equations of motion, derived from the Lagrangian"
    equation = "Eq. (D7) of reference/DERIVATION.md (Eqs. 13-14 with exact T, V, F^nc)"
    truncation_order = None
    #: the same terms for a chain of any N (Eq. C7 of reference/models/chain.py)
    chain_terms = EXACT_TERMS

    @staticmethod
    def coupling(q1, q2):
        """M12/(m L^2) = cos(q1 - q2) (exact form of Eq. 32)."""
        return np.cos(q1 - q2)

    @staticmethod
    def gyroscopic(q1, q2):
        """sin(q1 - q2) (exact form of Eq. 36)."""
        return np.sin(q1 - q2)

    @staticmethod
    def gravity(q1, q2):
        """(3 sin q1, sin q2) = -dV_g/dq / (m g L), V_g = m g L (3 cos q1 + cos q2)."""
        return 3.0 * np.sin(q1), np.sin(q2)

    @staticmethod
    def follower(q1, q2):
        """F1/(F L) = sin(q1 - q2) (exact form of Eq. 29: F (-sin q2, -cos q2) . dr3/dq1)."""
        return np.sin(q1 - q2)
