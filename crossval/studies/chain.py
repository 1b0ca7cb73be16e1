"""The ``[chain]`` study: the N-link chain and the Hermite beam FEM converging to Beck's
continuous column (``reference.continuum.study``), and optionally the engines' cost vs the
number of links (``crossval.chain_study.engine_cost``), as one typed, stored result.

The report's chain section renders this result; it computes nothing itself.

Suite table (every key optional)::

    [chain]
    chain_ns = [2, 3, 4, ...]          # chains of N links for the table (N >= 2)
    fem_ns = [2, 3, 4, ...]            # beam elements for the table (n >= 1)
    cost_engines = ["mujoco", ...]     # engines timed vs N (default: none)
    cost_ns = [2, 4, 8, 16, 32]        # the N of the cost benchmark
    cost_t_end = 1.0                   # simulated seconds per timed run (s, > 0)
    cost_repeats = 2                   # best of this many timed runs (>= 1)

The Richardson and fit sequences are the study's own (``reference.continuum.study``): the
table's ns must contain them.
"""

from __future__ import annotations

from dataclasses import dataclass

from crossval.records import Record, optional
from models.column import ColumnParams, ParameterError
from reference.continuum import study as continuum


def _ints(field: str, values, least: int) -> tuple[int, ...]:
    if (not isinstance(values, (list, tuple)) or not values
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= least
                       for v in values)):
        raise ParameterError(field, values, f"must be a non-empty list of integers >= {least}")
    return tuple(sorted(set(values)))


@dataclass(frozen=True)
class ChainConfig:
    """The ``[chain]`` table (see the module docstring)."""

    chain_ns: tuple = continuum.CHAIN_NS
    fem_ns: tuple = continuum.FEM_NS
    cost_engines: tuple = ()
    cost_ns: tuple = (2, 4, 8, 16, 32)
    cost_t_end: float = 1.0
    cost_repeats: int = 2

    def __post_init__(self):
        chain_ns = _ints("chain_ns", self.chain_ns, 2)
        fem_ns = _ints("fem_ns", self.fem_ns, 1)
        for field, ns, need in (("chain_ns", chain_ns, continuum.CHAIN_RICHARDSON_NS
                                 + continuum.CHAIN_FIT_NS),
                                ("fem_ns", fem_ns, continuum.FEM_RICHARDSON_NS
                                 + continuum.FEM_FIT_NS)):
            missing = sorted(set(need) - set(ns))
            if missing:
                raise ParameterError(field, list(ns), f"must contain the fit and Richardson "
                                     f"sequence (missing {missing})")
        if not isinstance(self.cost_engines, (list, tuple)):
            raise ParameterError("cost_engines", self.cost_engines, "must be a list of engines")
        from models.engines import ENGINES
        for e in self.cost_engines:
            if e not in ENGINES:
                raise ParameterError("cost_engines", e, f"must be one of {', '.join(ENGINES)}")
        cost_ns = _ints("cost_ns", self.cost_ns, 2)
        if self.cost_engines and sum(n >= 4 for n in cost_ns) < 2:
            # the cost exponent is fitted over N >= 4 (crossval.chain_study.engine_cost)
            raise ParameterError("cost_ns", list(cost_ns), "must hold at least two N >= 4 when "
                                 "cost_engines is set (the cost exponent is fitted over them)")
        t = self.cost_t_end
        if not isinstance(t, (int, float)) or isinstance(t, bool) or not (0 < t <= 100):
            raise ParameterError("cost_t_end", t, "must be a number in (0, 100] s")
        r = self.cost_repeats
        if not isinstance(r, int) or isinstance(r, bool) or not (1 <= r <= 20):
            raise ParameterError("cost_repeats", r, "must be an integer in 1..20")
        for name, value in (("chain_ns", chain_ns), ("fem_ns", fem_ns), ("cost_ns", cost_ns),
                            ("cost_engines", tuple(self.cost_engines)),
                            ("cost_t_end", float(t))):
            object.__setattr__(self, name, value)


def _tuples(obj, names) -> None:
    for n in names:
        v = getattr(obj, n)
        if isinstance(v, list):
            object.__setattr__(obj, n, tuple(tuple(x) if isinstance(x, list) else x for x in v))


class ErrorLawRecord(Record):
    """v(n) - v_inf = constant * n^-order, fitted over ``ns`` (k,)."""

    constant: float
    order: float
    ns: tuple

    def __post_init__(self):
        _tuples(self, ("ns",))

    def __call__(self, n):
        import numpy as np
        return self.constant * np.asarray(n, dtype=float) ** -self.order


class SeriesRecord(Record):
    """One discretization family (``reference.continuum.study.Series``): ns, coefficients,
    omega2 (k,); the fitted laws; the Richardson sequence, table and limit."""

    name: str
    ns: tuple
    coefficients: tuple
    omega2: tuple
    law: ErrorLawRecord
    free_limit: float
    free_law: ErrorLawRecord
    richardson_ns: tuple
    richardson_orders: tuple
    richardson_table: tuple
    extrapolated: float
    extrapolation_error_estimate: float

    def __post_init__(self):
        _tuples(self, ("ns", "coefficients", "omega2", "richardson_ns", "richardson_orders",
                       "richardson_table"))

    def coefficient(self, n: int) -> float:
        return self.coefficients[self.ns.index(n)]


class ChainStudy(Record):
    """Beck's continuum (coefficient and omega^2) beside the chain and FEM series; ``cost``:
    the engines' CPU seconds per simulated second vs N (``crossval.chain_study.engine_cost``
    layout), absent when no engine was timed."""

    beck: float
    beck_omega2: float
    chain: SeriesRecord
    fem: SeriesRecord
    cost: dict | None = optional()


RESULT_CLASS = ChainStudy


def run(params: ColumnParams, config: ChainConfig) -> ChainStudy:
    """The study (``params`` unused: the chain's own column is the continuum's)."""
    from crossval.serialize import jsonable
    st = continuum.continuum_study(config.chain_ns, config.fem_ns)
    cost = None
    if config.cost_engines:
        from crossval.chain_study import engine_cost
        cost = engine_cost(list(config.cost_engines), list(config.cost_ns),
                           t_end=config.cost_t_end, repeats=config.cost_repeats)
    data = jsonable({**st.as_dict(), "cost": cost})
    if cost is None:
        del data["cost"]
    return ChainStudy.from_dict(data, "chain")

