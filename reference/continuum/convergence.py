"""Error laws and Richardson extrapolation for a sequence of discretizations.

A discrete value v(n) (n links or elements) approaching v_inf is modelled as

    v(n) = v_inf + C n^-r + ...                                                    (R1)

* ``fit_error_law``: with v_inf known, least squares on log|v - v_inf| = log|C| - r log n.
* ``fit_limit``: v_inf, C and r together (``scipy.optimize.curve_fit``), v_inf unknown.
* ``richardson``: repeated elimination of the terms n^-r1, n^-r2, ... between neighbours,

    R_i = (n_{i+1}^r v_{i+1} - n_i^r v_i) / (n_{i+1}^r - n_i^r),                  (R2)

  each column one order more accurate if the expansion has those powers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import curve_fit


@dataclass(frozen=True)
class ErrorLaw:
    """v(n) - v_inf = constant * n^-order, fitted over ``ns`` (shape (k,))."""

    constant: float
    order: float
    ns: tuple[int, ...]

    def __call__(self, n):
        return self.constant * np.asarray(n, dtype=float) ** -self.order


def fit_error_law(ns, values, limit: float) -> ErrorLaw:
    """Fit (R1) with v_inf = ``limit`` known; the sign of C is the sign of the errors."""
    ns = np.asarray(ns, dtype=float)
    err = np.asarray(values, dtype=float) - limit
    if np.any(err == 0) or len(set(np.sign(err))) != 1:
        raise ValueError("fit_error_law: errors must be non-zero and of one sign")
    slope, intercept = np.polyfit(np.log(ns), np.log(np.abs(err)), 1)
    return ErrorLaw(constant=float(np.sign(err[0]) * np.exp(intercept)), order=float(-slope),
                    ns=tuple(int(n) for n in ns))


def fit_limit(ns, values, order_guess: float = 1.0) -> tuple[float, ErrorLaw]:
    """Fit (R1) with v_inf unknown: returns (v_inf, law)."""
    ns = np.asarray(ns, dtype=float)
    v = np.asarray(values, dtype=float)
    err0 = v[0] - v[-1]
    popt, _ = curve_fit(lambda n, vinf, c, r: vinf + c * n**-r, ns, v,
                        p0=(v[-1], err0 * ns[0] ** order_guess, order_guess), maxfev=20000)
    return float(popt[0]), ErrorLaw(constant=float(popt[1]), order=float(popt[2]),
                                    ns=tuple(int(n) for n in ns))


def richardson(ns, values, orders) -> list[np.ndarray]:
    """Richardson table: column 0 the values, column j after eliminating n^-orders[0..j-1]
    by (R2); column j has len(ns) - j entries, its last the best estimate. ``ns`` must be
    geometric (constant ratio, e.g. doubling): only then does the n^-r term left in column
    j - 1 scale as n_i^-r for every i, so that (R2) between neighbours removes it."""
    ns = np.asarray(ns, dtype=float)
    ratio = ns[1:] / ns[:-1]
    if len(ns) > 2 and not np.allclose(ratio, ratio[0], rtol=1e-12):
        raise ValueError(f"richardson: ns {ns.tolist()} is not a geometric sequence")
    table = [np.asarray(values, dtype=float)]
    for j, r in enumerate(orders):
        prev = table[-1]
        n_lo, n_hi = ns[: len(prev) - 1], ns[1: len(prev)]
        w_lo, w_hi = n_lo**r, n_hi**r
        table.append((w_hi * prev[1:] - w_lo * prev[:-1]) / (w_hi - w_lo))
    return table
