"""The convergence study: the N-link chain and the beam FE model against
Beck's continuous column, as one typed result.

Predictions (stated before measuring; the tests check them):

* Chain, error O(1/N): the springs sit at the joints and the bar angles represent the slope
  at the bar midpoints, so the spring k = EI/l at A couples q1 (slope at s = l/2) to the clamp
  *as if* the clamp were at s = -l/2: the chain is a second-order discretization of a column
  of length L_total + l/2, whence p_N = p* (L_total / (L_total + l/2))^2 + O(N^-2)
  = p* (1 - 1/N) + O(N^-2). Leading error constant: -p* (times 1/N). Richardson columns
  eliminating N^-1, N^-2, N^-3 in turn (the expansion has integer powers).
* Beam FEM (Hermite cubics): error O(n_el^-4) (``HermiteBeamElement.expected_order``), from
  above (the FE model is stiffer); the next term O(n_el^-6) (the eigenvalue expansion of the
  symmetric part goes in even powers of h): Richardson with orders 4, 6.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from reference.continuum import beam_fem, beck, chain
from reference.continuum.convergence import ErrorLaw, fit_error_law, fit_limit, richardson

#: chains of N = 2 ... 160 links (the table), doubling from 10 for Richardson
CHAIN_NS = (2, 3, 4, 5, 8, 10, 16, 20, 32, 40, 64, 80, 128, 160)
CHAIN_RICHARDSON_NS = (10, 20, 40, 80, 160)
CHAIN_RICHARDSON_ORDERS = (1, 2, 3)
#: error law fitted over the tail, where the O(N^-2) term has become small
CHAIN_FIT_NS = (40, 64, 80, 128, 160)

FEM_NS = (2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64)
FEM_RICHARDSON_NS = (8, 16, 32, 64)
FEM_RICHARDSON_ORDERS = (4, 6)
FEM_FIT_NS = (8, 12, 16, 24, 32, 48, 64)


@dataclass(frozen=True)
class Series:
    """One family of discretizations converging to Beck's column.

    ns                 : (k,) numbers of links / elements
    coefficients       : (k,) flutter loads P* L_total^2 / EI
    omega2             : (k,) rho A omega^2 L_total^4 / EI at the coalescence
    law                : error law fitted against Beck's value over ``law.ns``
    free_limit, free_law : limit and law fitted with the limit unknown (same ns)
    richardson_ns, richardson_orders : the nested sequence and the eliminated powers
    extrapolated       : last entry of the last Richardson column
    extrapolation_error_estimate : |extrapolated - last entry of the previous column|
    """

    name: str
    ns: tuple[int, ...]
    coefficients: tuple[float, ...]
    omega2: tuple[float, ...]
    law: ErrorLaw
    free_limit: float
    free_law: ErrorLaw
    richardson_ns: tuple[int, ...]
    richardson_orders: tuple[int, ...]
    richardson_table: tuple[tuple[float, ...], ...]
    extrapolated: float
    extrapolation_error_estimate: float

    def coefficient(self, n: int) -> float:
        return self.coefficients[self.ns.index(n)]


@dataclass(frozen=True)
class ContinuumStudy:
    """Beck's continuum next to the chain and the FE model."""

    beck: float
    beck_omega2: float
    chain: Series
    fem: Series

    def as_dict(self) -> dict:
        return asdict(self)


def _series(name, ns, solve, fit_ns, rich_ns, rich_orders, limit, order_guess) -> Series:
    res = {n: solve(n) for n in sorted(set(ns) | set(fit_ns) | set(rich_ns))}
    ns = tuple(n for n in ns if res[n] is not None)
    coef = {n: r.load for n, r in res.items() if r is not None}
    law = fit_error_law(fit_ns, [coef[n] for n in fit_ns], limit)
    free_limit, free_law = fit_limit(fit_ns, [coef[n] for n in fit_ns], order_guess)
    table = richardson(rich_ns, [coef[n] for n in rich_ns], rich_orders)
    return Series(
        name=name, ns=ns, coefficients=tuple(coef[n] for n in ns),
        omega2=tuple(res[n].omega2 for n in ns), law=law, free_limit=free_limit,
        free_law=free_law, richardson_ns=tuple(rich_ns), richardson_orders=tuple(rich_orders),
        richardson_table=tuple(tuple(float(x) for x in col) for col in table),
        extrapolated=float(table[-1][-1]),
        extrapolation_error_estimate=float(abs(table[-1][-1] - table[-2][-1])))


def continuum_study(chain_ns=CHAIN_NS, fem_ns=FEM_NS) -> ContinuumStudy:
    """Flutter coefficients of the chain (vs N) and the FEM (vs n_el) against Beck's."""
    b = beck.flutter()
    ch = _series("chain", chain_ns, chain.flutter_coefficient, CHAIN_FIT_NS,
                 CHAIN_RICHARDSON_NS, CHAIN_RICHARDSON_ORDERS, b.coefficient, 1.0)
    fe = _series("fem", fem_ns, beam_fem.flutter_coefficient, FEM_FIT_NS,
                 FEM_RICHARDSON_NS, FEM_RICHARDSON_ORDERS, b.coefficient, 4.0)
    return ContinuumStudy(beck=b.coefficient, beck_omega2=b.omega2, chain=ch, fem=fe)


def leading_error_constant(series: Series, limit: float) -> float:
    """a1 of v(n) = limit + a1/n + a2/n^2 + ...: n (v - limit) Richardson-extrapolated with
    orders 1, 2 over the Richardson sequence (chain: predicted -p*)."""
    ns = np.array(series.richardson_ns, dtype=float)
    scaled = ns * (np.array([series.coefficient(int(n)) for n in ns]) - limit)
    return float(richardson(ns, scaled, (1, 2))[-1][-1])
