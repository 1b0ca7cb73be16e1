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


def _split(values) -> tuple[float, int]:
    """(mantissa product, exponent sum) of positive finite floats: prod = mant * 2**exp."""
    mant, exp = 1.0, 0
    for v in values:
        mv, ev = math.frexp(v)
        mant, exp = mant * mv, exp + ev
        mant, e2 = math.frexp(mant)   # renormalize: the mantissa product never underflows
        exp += e2
    return mant, exp


def scaled_log2_ratio(num, den) -> float:
    """log2(prod num / prod den) of positive finite floats, without overflow or underflow;
    -inf if a numerator is 0."""
    if any(v == 0.0 for v in num):
        return -math.inf
    mn, en = _split(num)
    md, ed = _split(den)
    return math.log2(mn / md) + (en - ed)


def scaled_ratio(num, den) -> float:
    """prod num / prod den computed on mantissas and exponents apart: the same rounding as
    the plain product in the normal range (scaling by powers of 2 is exact), and no
    spurious overflow of an intermediate product. Raises OverflowError if the result does."""
    if any(v == 0.0 for v in num):
        return 0.0
    mn, en = _split(num)
    md, ed = _split(den)
    return math.ldexp(mn / md, en - ed)


class _Magnitude(float):
    """A number known by its log10 (it may not be a double): prints as 3.2e+18 or 1e+600."""

    def __new__(cls, log10: float):
        obj = super().__new__(cls, 10.0 ** log10 if log10 < 308 else math.inf)
        obj.log10 = log10
        return obj

    def __repr__(self):
        if math.isfinite(float(self)) and float(self) > 0:
            return f"{float(self):.3g}"
        e = math.floor(self.log10)
        return f"{10 ** (self.log10 - e):.3g}e{e:+d}"


def _check_group(params, name, num, den, power, lo, hi, unit, reason) -> None:
    """Raise ParameterError (field: the group's name) if the group is outside [lo, hi]."""
    lg = power * scaled_log2_ratio([getattr(params, f) for f in num],
                                   [getattr(params, f) for f in den])
    rng = f">= {lo:g} and <= {hi:g}" if lo > 0 else f"<= {hi:g}"
    allowed = f"must be {rng}{(' ' + unit) if unit else ''} ({reason})"
    if lg == -math.inf:
        if lo > 0:
            raise ParameterError(name, 0.0, allowed)
        return
    if lg > math.log2(hi) or (lo > 0 and lg < math.log2(lo)):
        shown = _Magnitude(lg * math.log10(2.0))
        values = ", ".join(f"{f} = {getattr(params, f):g}" for f in dict.fromkeys(num + den))
        raise ParameterError(name, shown, f"{allowed}; from {values}")


def check_links(value, field: str = "N", upper: int | None = None) -> int:
    """Return ``value`` as an int >= 1 (an integral float such as 4.0 from a command line
    is accepted) or raise ParameterError naming ``field`` and the range."""
    allowed = "must be an integer >= 1" + (f" and <= {upper}" if upper else "") + " (number of links)"
    if isinstance(value, bool):
        raise ParameterError(field, value, allowed)
    if isinstance(value, (int, np.integer)):
        n = int(value)
    elif isinstance(value, (float, np.floating)) and math.isfinite(value) and float(value).is_integer():
        n = int(value)
    else:
        raise ParameterError(field, value, allowed)
    if n < 1 or (upper is not None and n > upper):
        raise ParameterError(field, value, allowed)
    return n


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
    N : number of links (default 2: the paper's column). A chain of N bars of length L
        has springs k at A and at every interior joint (on the relative angles), 2m at
        every interior joint, m at the tip, and the follower at the tip along the last
        bar (``reference.models.chain``); N = 2 is the two-bar column, bit for bit.
    mu: mass at B over mass at C (default 2: the paper's 2m at B, m at C)
    kappa: stiffness of the spring at B over that of the spring at A (default 1: k at both)
    J : kg m^2, rotary inertia of the tip body about C, turning with bar BC (default 0:
        a point mass at C)

    The general column (mu, kappa, J) enters the Lagrangian of
    ``reference/derivation_general.py``: T = L^2/2 (mu m q1'^2 + m |v_C|^2/L^2) + J/2 q2'^2,
    U = k/2 (q1^2 + kappa (q2 - q1)^2), V_g = m g L ((mu + 1) cos q1 + cos q2). At the
    defaults every model, engine and result is the paper's column bit for bit, and
    ``as_dict`` leaves the three out (so stored records and cache keys are unchanged). The
    chain (N != 2) keeps the paper's ratios.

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
    N: int = 2
    mu: float = 2.0
    kappa: float = 1.0
    J: float = 0.0

    #: the paper's column: the general fields at these values are left out of ``as_dict``
    PAPER_COLUMN = {"mu": 2.0, "kappa": 1.0, "J": 0.0}

    #: largest chain accepted: the general-N models solve an N x N system per step
    MAX_LINKS = 1024

    _RANGES = {
        "m": dict(lower=0.0, unit="kg"),
        "L": dict(lower=0.0, unit="m"),
        "k": dict(lower=0.0, unit="N m/rad"),
        "g": dict(lower=0.0, strict=False, unit="m/s^2"),
        "F": dict(lower=0.0, strict=False, unit="N"),
        "c1": dict(lower=0.0, strict=False, unit="N m s/rad"),
        "c2": dict(lower=0.0, strict=False, unit="N m s/rad"),
        # the general column: ratios of O(1) near the paper's; 1e3 either way keeps the two
        # frequencies within ~30x of each other (an adaptive run stays affordable)
        "mu": dict(lower=1e-3, strict=False, upper=1e3, unit="(mass at B / mass at C)"),
        "kappa": dict(lower=1e-3, strict=False, upper=1e3, unit="(spring at B / spring at A)"),
        "J": dict(lower=0.0, strict=False, unit="kg m^2"),
    }

    #: Derived groups and products, checked after the fields (same style as ``_RANGES``):
    #: name -> (numerator fields, denominator fields, power, lower, upper, unit, reason).
    #: Each is evaluated without overflow (``scaled_ratio``), so the check itself never
    #: overflows; the value is ``(prod num / prod den) ** power``.
    _GROUP_RANGES = {
        # the dimensionless groups: the column loses stability at f, gamma ~ 1; beyond 1e6
        # the O(1) spring terms of the characteristic equation (S1) sink towards its
        # round-off (f^2 eps ~ 1e-4 at 1e6) and the fastest motion is sqrt(f) ~ 1e3 times
        # faster than the time scale (an adaptive run needs ~1e3 x more steps)
        "f": (("F", "L"), ("k",), 1.0, 0.0, 1e6, "", "f = F L / k, the dimensionless load"),
        "gamma": (("m", "g", "L"), ("k",), 1.0, 0.0, 1e6, "",
                  "gamma = m g L / k, the dimensionless self-weight"),
        # T^2 and 1/T^2 (the spring coefficient of the equations of motion) stay finite
        "time_scale": (("m", "L", "L"), ("k",), 0.5, 1e-152, 1e152, "s",
                       "T = sqrt(m L^2 / k); T^2 and 1/T^2 must be finite doubles"),
        # the SI products and coefficients the models, the engines and the energy compute:
        # below the largest double (1.8e308) by 1e3, so a few of them times |q| <= pi summed
        # stay finite; the two divisors above the smallest normal double by 1e3
        "m*L^2": (("m", "L", "L"), (), 1.0, 1e-305, 1e305, "kg m^2", "the bar inertia unit"),
        "m*L": (("m", "L"), (), 1.0, 1e-305, 1e305, "kg m", "divisor of the follower term"),
        "m*g*L": (("m", "g", "L"), (), 1.0, 0.0, 1e305, "J", "the self-weight moment"),
        "F*L": (("F", "L"), (), 1.0, 0.0, 1e305, "J", "the follower moment"),
        "k/L": (("k",), ("L",), 1.0, 0.0, 1e299, "N", "the load scale; loads f k/L with "
                  "f <= 1e6 stay finite"),
        "k/(m*L^2)": (("k",), ("m", "L", "L"), 1.0, 0.0, 1e305, "1/s^2",
                        "spring coefficient of the equations of motion"),
        "g/L": (("g",), ("L",), 1.0, 0.0, 1e305, "1/s^2",
                  "self-weight coefficient of the equations of motion"),
        "F/(m*L)": (("F",), ("m", "L"), 1.0, 0.0, 1e305, "1/s^2",
                      "follower coefficient of the equations of motion"),
        # the joint dampers: dimensionless (same bound as f, gamma) and as coefficients
        "zeta1": (("c1", "c1"), ("k", "m", "L", "L"), 0.5, 0.0, 1e6, "",
                  "zeta1 = c1 / sqrt(k m L^2), the dimensionless damper at A"),
        "zeta2": (("c2", "c2"), ("k", "m", "L", "L"), 0.5, 0.0, 1e6, "",
                  "zeta2 = c2 / sqrt(k m L^2), the dimensionless damper at B"),
        "c1/(m*L^2)": (("c1",), ("m", "L", "L"), 1.0, 0.0, 1e305, "1/s",
                       "damper coefficient of the equations of motion"),
        "c2/(m*L^2)": (("c2",), ("m", "L", "L"), 1.0, 0.0, 1e305, "1/s",
                       "damper coefficient of the equations of motion"),
        # the tip's rotary inertia in units of the bar inertia m L^2 (same bound as mu)
        "J/(m*L^2)": (("J",), ("m", "L", "L"), 1.0, 0.0, 1e3, "",
                      "the tip's rotary inertia over m L^2"),
    }

    def __post_init__(self):
        for f in fields(self):
            if f.name == "N":
                object.__setattr__(self, "N", check_links(self.N, upper=self.MAX_LINKS))
                continue
            object.__setattr__(self, f.name, check_real(f.name, getattr(self, f.name),
                                                         **self._RANGES[f.name]))
        for name, (num, den, power, lo, hi, unit, reason) in self._GROUP_RANGES.items():
            _check_group(self, name, num, den, power, lo, hi, unit, reason)
        if self.N != 2:
            for name, paper in self.PAPER_COLUMN.items():
                if getattr(self, name) != paper:
                    raise ParameterError(name, getattr(self, name), f"must be {paper:g} for a "
                                         f"chain (N = {self.N}): the general column is two-bar")

    # -- dimensionless groups -------------------------------------------------
    @property
    def f(self) -> float:
        """Dimensionless load f = F L / k."""
        return scaled_ratio((self.F, self.L), (self.k,))

    @property
    def gamma(self) -> float:
        """Dimensionless self-weight gamma = m g L / k."""
        return scaled_ratio((self.m, self.g, self.L), (self.k,))

    @property
    def time_scale(self) -> float:
        """sqrt(m L^2 / k) in s; tau = t / time_scale."""
        return math.sqrt(scaled_ratio((self.m, self.L, self.L), (self.k,)))

    @property
    def damping_scale(self) -> float:
        """sqrt(k m L^2) in N m s/rad: the unit of the dimensionless dampers."""
        # as a product of two square roots: k m L^2 itself may leave the double range
        # (m = 1e-300, k = 1e-300) while its root does not
        return math.sqrt(self.k) * math.sqrt(scaled_ratio((self.m, self.L, self.L), ()))

    @property
    def zeta1(self) -> float:
        """Dimensionless damper at A, c1 / sqrt(k m L^2)."""
        return self.c1 / self.damping_scale

    @property
    def zeta2(self) -> float:
        """Dimensionless damper at B, c2 / sqrt(k m L^2)."""
        return self.c2 / self.damping_scale

    @property
    def j(self) -> float:
        """Dimensionless tip rotary inertia J / (m L^2)."""
        return scaled_ratio((self.J,), (self.m, self.L, self.L))

    @property
    def general(self) -> bool:
        """True if mu, kappa or J differ from the paper's column (2, 1, 0)."""
        return any(getattr(self, n) != v for n, v in self.PAPER_COLUMN.items())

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
        """The fields; mu, kappa, J only where they differ from the paper's column, so that
        the records and cache keys of the paper's column are what they always were."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if not (f.name in self.PAPER_COLUMN
                        and getattr(self, f.name) == self.PAPER_COLUMN[f.name])}

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def dimensionless(self) -> dict[str, float]:
        return {"f": self.f, "gamma": self.gamma, "time_scale": self.time_scale}

    # -- the chain as a continuum (Eq. C6 of reference/continuum/chain.py) ------
    @property
    def L_total(self) -> float:
        """m, length of the whole column, N L."""
        return self.N * self.L

    @property
    def EI(self) -> float:
        """N m^2, bending stiffness of the continuum the chain discretizes, k L."""
        return self.k * self.L

    @property
    def load_coefficient(self) -> float:
        """Dimensionless P L_total^2 / EI = f N^2 (Beck's continuum: 20.05 at flutter)."""
        return self.F * self.L_total**2 / self.EI


#: The documented default column: m = 1 kg, L = 1 m, k = 100 N m/rad, g = 9.81 m/s^2,
#: so gamma = 0.0981 and the time scale is 0.1 s. F = 0; cases set F as a fraction of
#: the flutter load.
DEFAULT_COLUMN = ColumnParams()


@dataclass(frozen=True, kw_only=True)
class ColumnState:
    """State in the paper's absolute angles: q = (q1, ..., qN) rad, qdot = (q1dot, ..., qNdot)
    rad/s, N = n_links (2 for the paper's column). ``qdot`` defaults to zeros of q's length.
    Whether N matches the column's ``ColumnParams.N`` is checked where both meet
    (``check_state_matches``), before anything runs.
    """

    q: tuple[float, ...]
    qdot: tuple[float, ...] | None = None

    MAX_ANGLE = math.pi

    def __post_init__(self):
        n = None
        for name, unit, bound in (("q", "rad", self.MAX_ANGLE), ("qdot", "rad/s", None)):
            vec = getattr(self, name)
            if vec is None:  # qdot omitted: at rest
                vec = (0.0,) * n
            want = "must be a vector of numbers, one per link" if n is None else \
                f"must be a vector of {n} numbers (as many as q)"
            try:
                vals = tuple(vec)
            except TypeError:
                raise ParameterError(name, vec, want) from None
            if (n is None and len(vals) < 1) or (n is not None and len(vals) != n):
                raise ParameterError(name, vec, want)
            n = len(vals)
            checked = tuple(
                check_real(f"{name}{i + 1}", v, lower=None if bound is None else -bound,
                           strict=False, upper=bound, unit=unit)
                for i, v in enumerate(vals))
            object.__setattr__(self, name, checked)

    @property
    def n_links(self) -> int:
        return len(self.q)

    @property
    def y(self) -> np.ndarray:
        """First-order state vector y = [q1, ..., qN, q1dot, ..., qNdot], shape (2N,)."""
        return np.array(self.q + self.qdot, dtype=float)

    @classmethod
    def from_y(cls, y: Sequence[float]) -> "ColumnState":
        n = len(y) // 2
        return cls(q=tuple(y[:n]), qdot=tuple(y[n:2 * n]))


def check_state_matches(params: ColumnParams, state: ColumnState, field: str = "q0") -> None:
    """ParameterError naming ``field`` unless the state has one angle per link of ``params``."""
    if state.n_links != params.N:
        raise ParameterError(field, list(state.q), f"must be a vector of {params.N} numbers "
                             f"(one angle per link, N = {params.N})")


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

    T = m L^2/2 [(mu+1) q1d^2 + (1+j) q2d^2 + 2 q1d q2d cos(q1 - q2)]  (exact Eq. 8; mu = 2,
                                                                     j = J/(m L^2) = 0)
    U = k/2 [q1^2 + kappa (q2 - q1)^2]                        (Eq. 12, spring part; kappa = 1)
    V_g = m g L ((mu+1) cos q1 + cos q2)                       (exact self-weight)
    Conserved when F = 0. For a chain (params.N != 2) the same energy of N links
    (``reference.models.chain.ChainDynamics.energy``), y of shape (..., 2N).
    """
    if params.N != 2:
        from reference.models.chain import ChainDynamics, EXACT_TERMS
        return ChainDynamics(params, EXACT_TERMS).energy(y)
    y = np.asarray(y, dtype=float)
    q1, q2, w1, w2 = y[..., 0], y[..., 1], y[..., 2], y[..., 3]
    p = params
    # the general column (mu, kappa, J): the factors are exactly 3, 1, 1 at the defaults
    T = 0.5 * p.m * p.L**2 * ((p.mu + 1.0) * w1**2 + (1.0 + p.j) * w2**2
                              + 2 * w1 * w2 * np.cos(q1 - q2))
    U = 0.5 * p.k * (q1**2 + p.kappa * (q2 - q1) ** 2)
    Vg = p.m * p.g * p.L * ((p.mu + 1.0) * np.cos(q1) + np.cos(q2))
    return T + U + Vg


def chain_positions(q, L: float) -> np.ndarray:
    """Joints 1..N of a chain of absolute angles q (N,): r_j = L sum_{i<=j} (sin q_i, cos q_i)
    (y up; joint 0 = A at the origin), shape (N, 2). For N = 2: (B, C) of ``node_positions``."""
    q = np.asarray(q, dtype=float)
    return L * np.cumsum(np.stack([np.sin(q), np.cos(q)], axis=-1), axis=0)


def chain_velocities(q, qdot, L: float) -> np.ndarray:
    """Velocities of joints 1..N, v_j = L sum_{i<=j} q_i' (cos q_i, -sin q_i), shape (N, 2)."""
    q, w = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
    return L * np.cumsum(w[:, None] * np.stack([np.cos(q), -np.sin(q)], axis=-1), axis=0)
