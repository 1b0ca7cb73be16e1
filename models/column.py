"""The two-bar Beck's column of the paper (Figs. 1-2): parameters, state, kinematics.

Two rigid massless bars AB and BC of length L, lumped masses 2m at B and m at C
(the mass m at the base pin A never moves), torsional springs k at A and B,
self-weight, and a compressive follower force F at C along bar BC (pointing
from C towards B).

Generalized coordinates are the paper's absolute angles q1, q2 of bars AB and BC
measured from the vertical. Everything inside is SI.

Frame convention: x to the right, y *up* (against gravity), A at the origin, so
B = L (sin q1, cos q1). The paper's Eqs. (2)-(3) print ``- cos q j``; with the
self-weight destabilising (Eqs. 11, 22, 40) the paper's j must point along
gravity. See ``reference/ERRATA.md`` (E1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Sequence

import numpy as np


class ParameterError(ValueError):
    """Invalid input: names the field, the value and the allowed range."""

    def __init__(self, field: str, value, allowed: str):
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {value!r} is out of range: {allowed}")


def check_real(field: str, value, *, lower: float | None = None, strict: bool = True,
                upper: float | None = None, unit: str = "") -> float:
    """Return ``value`` as float or raise ParameterError naming ``field`` and the range."""
    lo = "" if lower is None else (f"> {lower:g}" if strict else f">= {lower:g}")
    hi = "" if upper is None else f"<= {upper:g}"
    rng = " and ".join(p for p in (lo, hi) if p) or "any value"
    allowed = f"must be a finite number {rng}{(' ' + unit) if unit else ''}".rstrip()
    if isinstance(value, bool):
        raise ParameterError(field, value, allowed)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(field, value, allowed) from None
    if not math.isfinite(x):
        raise ParameterError(field, value, allowed)
    if lower is not None and (x <= lower if strict else x < lower):
        raise ParameterError(field, value, allowed)
    if upper is not None and x > upper:
        raise ParameterError(field, value, allowed)
    return x


@dataclass(frozen=True, kw_only=True)
class ColumnParams:
    """Physical parameters of the column (SI).

    m : kg, mass unit: 2m lumped at B, m at C (and m at A, which never moves)
    L : m, length of each bar
    k : N m/rad, stiffness of each torsional spring (at A and at B)
    g : m/s^2, gravitational acceleration (self-weight); 0 switches it off
    F : N, follower force at C along C->B (compressive, F >= 0)
    c1: N m s/rad, viscous rotational damper at A, torque -c1 q1' on bar AB (default 0)
    c2: N m s/rad, viscous rotational damper at B, torque -c2 (q2' - q1') between the
        bars, on the relative rate like the spring at B (default 0)

    The dampers enter through the Rayleigh dissipation function
    D = c1/2 q1'^2 + c2/2 (q2' - q1')^2 (``reference/derivation_damping.py``); with
    c1 = c2 = 0 (the default) the column is the paper's conservative-plus-follower one.

    Keyword-only so that new fields (number of links) can be added later with
    defaults without breaking any caller.
    """

    m: float = 1.0
    L: float = 1.0
    k: float = 100.0
    g: float = 9.81
    F: float = 0.0
    c1: float = 0.0
    c2: float = 0.0

    _RANGES = {
        "m": dict(lower=0.0, unit="kg"),
        "L": dict(lower=0.0, unit="m"),
        "k": dict(lower=0.0, unit="N m/rad"),
        "g": dict(lower=0.0, strict=False, unit="m/s^2"),
        "F": dict(lower=0.0, strict=False, unit="N"),
        "c1": dict(lower=0.0, strict=False, unit="N m s/rad"),
        "c2": dict(lower=0.0, strict=False, unit="N m s/rad"),
    }

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, check_real(f.name, getattr(self, f.name),
                                                         **self._RANGES[f.name]))

    # -- dimensionless groups -------------------------------------------------
    @property
    def f(self) -> float:
        """Dimensionless load f = F L / k."""
        return self.F * self.L / self.k

    @property
    def gamma(self) -> float:
        """Dimensionless self-weight gamma = m g L / k."""
        return self.m * self.g * self.L / self.k

    @property
    def time_scale(self) -> float:
        """sqrt(m L^2 / k) in s; tau = t / time_scale."""
        return math.sqrt(self.m * self.L**2 / self.k)

    @property
    def damping_scale(self) -> float:
        """sqrt(k m L^2) in N m s/rad: the unit of the dimensionless dampers."""
        return math.sqrt(self.k * self.m * self.L**2)

    @property
    def zeta1(self) -> float:
        """Dimensionless damper at A, c1 / sqrt(k m L^2)."""
        return self.c1 / self.damping_scale

    @property
    def zeta2(self) -> float:
        """Dimensionless damper at B, c2 / sqrt(k m L^2)."""
        return self.c2 / self.damping_scale

    @property
    def damped(self) -> bool:
        """True if any joint damper is non-zero."""
        return self.c1 > 0.0 or self.c2 > 0.0

    def tau(self, t):
        """Dimensionless time tau = t sqrt(k / (m L^2))."""
        return np.asarray(t) / self.time_scale

    def with_(self, **changes) -> "ColumnParams":
        """A copy with some fields changed (validated again)."""
        d = self.as_dict()
        d.update(changes)
        return ColumnParams(**d)

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def dimensionless(self) -> dict[str, float]:
        return {"f": self.f, "gamma": self.gamma, "time_scale": self.time_scale}


#: The documented default column: m = 1 kg, L = 1 m, k = 100 N m/rad, g = 9.81 m/s^2,
#: so gamma = 0.0981 and the time scale is 0.1 s. F = 0; cases set F as a fraction of
#: the flutter load.
DEFAULT_COLUMN = ColumnParams()


@dataclass(frozen=True, kw_only=True)
class ColumnState:
    """State in the paper's absolute angles: q = (q1, q2) rad, qdot = (q1dot, q2dot) rad/s.

    Stored as tuples of length n_links (2 here) so a column of N links keeps the shape.
    """

    q: tuple[float, ...]
    qdot: tuple[float, ...] = (0.0, 0.0)

    MAX_ANGLE = math.pi

    def __post_init__(self):
        for name, unit, bound in (("q", "rad", self.MAX_ANGLE), ("qdot", "rad/s", None)):
            vec = getattr(self, name)
            try:
                vals = tuple(vec)
            except TypeError:
                raise ParameterError(name, vec, "must be a vector of 2 numbers") from None
            if len(vals) != 2:
                raise ParameterError(name, vec, "must be a vector of 2 numbers")
            checked = tuple(
                check_real(f"{name}{i + 1}", v, lower=None if bound is None else -bound,
                            strict=False, upper=bound, unit=unit)
                for i, v in enumerate(vals))
            object.__setattr__(self, name, checked)

    @property
    def y(self) -> np.ndarray:
        """First-order state vector y = [q1, q2, q1dot, q2dot]."""
        return np.array(self.q + self.qdot, dtype=float)

    @classmethod
    def from_y(cls, y: Sequence[float]) -> "ColumnState":
        return cls(q=(y[0], y[1]), qdot=(y[2], y[3]))


def node_positions(q1, q2, L: float):
    """Positions of A, B, C (Eqs. 1-3, y up): A = 0, B = L(sin q1, cos q1), C = B + L(sin q2, cos q2).

    Works elementwise on arrays; returns three arrays of shape (..., 2).
    """
    q1 = np.asarray(q1, dtype=float)
    q2 = np.asarray(q2, dtype=float)
    A = np.zeros(q1.shape + (2,))
    B = L * np.stack([np.sin(q1), np.cos(q1)], axis=-1)
    C = B + L * np.stack([np.sin(q2), np.cos(q2)], axis=-1)
    return A, B, C


def node_velocities(q1, q2, q1dot, q2dot, L: float):
    """Velocities of B and C (Eqs. 5-6, y up)."""
    q1, q2, w1, w2 = (np.asarray(v, dtype=float) for v in (q1, q2, q1dot, q2dot))
    vB = L * w1[..., None] * np.stack([np.cos(q1), -np.sin(q1)], axis=-1)
    vC = vB + L * w2[..., None] * np.stack([np.cos(q2), -np.sin(q2)], axis=-1)
    return vB, vC


def follower_direction(q2):
    """Unit vector of the follower force at C: along C->B = -(sin q2, cos q2) (Eq. 28, y up)."""
    q2 = np.asarray(q2, dtype=float)
    return -np.stack([np.sin(q2), np.cos(q2)], axis=-1)


def mechanical_energy(params: ColumnParams, y) -> np.ndarray:
    """Exact total mechanical energy T + U + V_g (J) of state(s) y = [q1, q2, q1dot, q2dot].

    T = m L^2/2 [3 q1d^2 + q2d^2 + 2 q1d q2d cos(q1 - q2)]   (exact form of Eq. 8)
    U = k/2 [q1^2 + (q2 - q1)^2]                              (Eq. 12, spring part)
    V_g = m g L (3 cos q1 + cos q2)                            (exact self-weight)
    Conserved when F = 0.
    """
    y = np.asarray(y, dtype=float)
    q1, q2, w1, w2 = y[..., 0], y[..., 1], y[..., 2], y[..., 3]
    p = params
    T = 0.5 * p.m * p.L**2 * (3 * w1**2 + w2**2 + 2 * w1 * w2 * np.cos(q1 - q2))
    U = 0.5 * p.k * (q1**2 + (q2 - q1) ** 2)
    Vg = p.m * p.g * p.L * (3 * np.cos(q1) + np.cos(q2))
    return T + U + Vg
