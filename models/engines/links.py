"""The column as a list of links: the one place the engine builds read their per-link data.

Every build that makes one body, one joint, one spring and one damper per link (MuJoCo,
Pinocchio, Drake) loops over ``link_table(params)``; an N-link chain is a longer table.
"""

from __future__ import annotations

from dataclasses import dataclass

from models.column import ColumnParams


@dataclass(frozen=True)
class Link:
    """One rigid massless bar with a point mass at its tip and a hinge at its root.

    length: m; tip_mass: kg; stiffness: N m/rad of the hinge spring at its root (relative
    angle to the parent); damping: N m s/rad of a damper in parallel (c1 at A, c2 at B);
    tip_inertia: kg m^2, rotary inertia of the tip body about its centre (the tip point),
    about the hinge axis (J at C; 0 elsewhere and for the paper's column).
    """

    length: float
    tip_mass: float
    stiffness: float
    damping: float = 0.0
    tip_inertia: float = 0.0


def link_table(params: ColumnParams) -> list[Link]:
    """The links of the column from A upwards: AB (2m at B, spring k and damper c1 at A), BC
    (m at C, spring k and damper c2 at B, both on the relative angle q2 - q1). For a chain of
    N = params.N links: 2m at every interior joint, m at the tip, springs k on every relative
    angle, c1 at A and c2 at every interior joint (reference/models/chain.py). The one place
    the MuJoCo, Pinocchio and Drake builds read the column's per-link data. The general
    column: mu m at B, kappa k at B, the tip's rotary inertia J at C (``ColumnParams``; at
    the paper's mu = 2, kappa = 1, J = 0 the numbers are the ones above, bit for bit)."""
    n = params.N
    return [Link(params.L, (params.mu if i < n - 1 else 1.0) * params.m,
                 params.k if i == 0 else params.kappa * params.k,
                 params.c1 if i == 0 else params.c2,
                 params.J if i == n - 1 else 0.0) for i in range(n)]
