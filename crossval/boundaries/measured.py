"""The numerical flutter and divergence loads of one engine (or model) and step, measured.

``boundary(stepper, params, kind)``: the load where the engine's own linear map (``step_map``)
crosses the boundary (``loads``), bracketed around the linear analysis' load (a bracket only:
the root is the engine's) and widened until the boundary function changes sign.
"""

from __future__ import annotations

from crossval.boundaries import loads
from crossval.boundaries.step_map import Stepper, measure
from models.column import ColumnParams

FLUTTER, DIVERGENCE = "flutter", "divergence"
#: first bracket: +- this fraction of the exact load, then x4 per widening (up to 3 times)
BRACKET = 0.02


def exact_load(params: ColumnParams, kind: str) -> float | None:
    """The linear analysis' load (N): flutter (damped or not, any N) or divergence."""
    from reference import stability
    if kind == FLUTTER:
        return stability.flutter_load(params)
    return stability.divergence_load(params) if params.N == 2 else None


def boundary_of(map_at, params: ColumnParams, kind: str, F0: float,
                resolution: float = loads.SIGMA_RESOLUTION) -> loads.Boundary:
    """The boundary of ``map_at`` near F0 (N), bracket widened until a sign change."""
    width = BRACKET
    for attempt in range(4):
        lo, hi = F0 * (1 - width), F0 * (1 + width)
        try:
            if kind == DIVERGENCE:
                return loads.divergence(map_at, lo, hi)
            if params.damped:
                return loads.damped_flutter(map_at, lo, hi)
            return loads.undamped_flutter(map_at, lo, hi, resolution)
        except loads.BoundaryNotFound:
            if attempt == 3:
                raise
            width *= 4
    raise AssertionError("unreachable")


def boundary(stepper: Stepper, params: ColumnParams, kind: str = FLUTTER,
             eps: float | None = None) -> loads.Boundary:
    """The engine's numerical ``kind`` load (N) at ``params`` (its dampers, g, N)."""
    F0 = exact_load(params, kind)
    if F0 is None:
        raise loads.BoundaryNotFound(f"the linear column has no {kind} load to bracket")

    def map_at(F):
        return measure(stepper, params.with_(F=F), eps=eps)
    return boundary_of(map_at, params, kind, F0, stepper.sigma_resolution(params))
