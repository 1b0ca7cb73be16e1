"""Where is the damped column's Hopf bifurcation subcritical? Maps of the first Lyapunov
coefficient l1 (``reference.hopf``, H3) over the general column's parameters.

Two planes, each at a few gamma = m g L/k, from the formula (no simulation):

* (mu, j): mass ratio B/C against the tip's rotary inertia j = J/(m L^2), equal joint dampers
  zeta1 = zeta2 = ``ZETA`` (the default damped column's 0.1), kappa = 1;
* (kappa, beta): spring ratio B/A against the damper ratio beta = c2/c1 (zeta1 = ``ZETA``,
  zeta2 = beta ZETA), mu = 2, j = 0.

Each cell holds l1 (1/(rad^2 s) of the unit column m = L = k = 1, i.e. l1 T in units of the
time scale) and the dimensionless flutter load f_c, or None where the damped column has no
flutter load (it buckles under its own weight, or never flutters). sign(l1) > 0 is a
subcritical Hopf point: an unstable cycle below f_c.

Results are typed (``HopfMap``, ``HopfMaps``: frozen, as_dict/from_dict); the maps run as
the ``[hopf_maps]`` table of a suite (``crossval.studies.hopf``; ``crossval run hopf``) and the
report draws them from the stored result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from models.column import ColumnParams, ParameterError

#: joint damping of the maps (zeta = c / sqrt(k m L^2)): the default damped column's
ZETA = 0.1
#: self-weight levels: weightless, the paper's default column, and close to its buckling
#: under self-weight at F = 0 (gamma = (5 - sqrt 13)/6 = 0.232 for the paper's column)
GAMMAS = (0.0, 0.0981, 0.2)
#: the boxes: mu two decades around the paper's 2; j up to 10 (a tip body ten times the bar
#: inertia m L^2); kappa from 0.1 to 100 (a spring at B up to 100 x the one at A: the bars
#: lock into one as kappa grows); beta over five decades (damper at A dominant .. at B)
MU_RANGE, J_RANGE = (0.1, 10.0), (0.0, 10.0)
KAPPA_RANGE, BETA_RANGE = (0.1, 100.0), (0.01, 1000.0)
PLANES = {"mu_j": ("mu", "j"), "kappa_beta": ("kappa", "beta")}


@dataclass(frozen=True)
class HopfMap:
    """One plane at one gamma: x (nx,), y (ny,) axis values; l1, f_c: (ny, nx) lists (None:
    no flutter load). l1 in units of 1/T (unit column), f_c = F_c L/k."""

    plane: str
    x_name: str
    y_name: str
    gamma: float
    zeta: float
    x: tuple
    y: tuple
    l1: tuple
    f_c: tuple

    def as_dict(self) -> dict:
        return {"plane": self.plane, "x_name": self.x_name, "y_name": self.y_name,
                "gamma": self.gamma, "zeta": self.zeta, "x": list(self.x), "y": list(self.y),
                "l1": [list(r) for r in self.l1], "f_c": [list(r) for r in self.f_c]}

    @classmethod
    def from_dict(cls, d: dict, where: str = "") -> "HopfMap":
        return cls(plane=d["plane"], x_name=d["x_name"], y_name=d["y_name"],
                   gamma=float(d["gamma"]), zeta=float(d["zeta"]), x=tuple(d["x"]),
                   y=tuple(d["y"]), l1=tuple(tuple(r) for r in d["l1"]),
                   f_c=tuple(tuple(r) for r in d["f_c"]))

    def array(self, name: str = "l1") -> np.ndarray:
        """(ny, nx) float array, NaN where there is no flutter load."""
        return np.array([[np.nan if v is None else v for v in r] for r in getattr(self, name)])

    def counts(self) -> dict:
        a = self.array()
        return {"subcritical": int(np.sum(a > 0)), "supercritical": int(np.sum(a < 0)),
                "no_flutter": int(np.sum(np.isnan(a))), "cells": int(a.size)}

    def extremes(self) -> dict:
        """Largest (closest to 0 or positive) and smallest l1 with their (x, y)."""
        a = self.array()
        if np.all(np.isnan(a)):
            return {}
        i = np.unravel_index(np.nanargmax(a), a.shape)
        j = np.unravel_index(np.nanargmin(a), a.shape)
        return {"max": {"l1": float(a[i]), self.x_name: self.x[i[1]], self.y_name: self.y[i[0]]},
                "min": {"l1": float(a[j]), self.x_name: self.x[j[1]], self.y_name: self.y[j[0]]}}


@dataclass(frozen=True)
class HopfMaps:
    """Every map of one run: ``maps`` in (plane, gamma) order; n: cells per axis."""

    n: int
    maps: tuple = field(default_factory=tuple)

    def as_dict(self) -> dict:
        return {"n": self.n, "maps": [m.as_dict() for m in self.maps],
                "units": {"l1": "1/(rad^2 T), T = sqrt(m L^2/k); r' = sigma r + l1 r^3, r the "
                                "amplitude of q2", "f_c": "F_c L / k", "j": "J / (m L^2)",
                          "beta": "c2 / c1"}}

    @classmethod
    def from_dict(cls, d: dict, where: str = "") -> "HopfMaps":
        return cls(n=int(d["n"]), maps=tuple(HopfMap.from_dict(m) for m in d["maps"]))

    def summary(self) -> list[dict]:
        return [{"plane": m.plane, "gamma": m.gamma, **m.counts(), **m.extremes()} for m in self.maps]


def axis(name: str, n: int) -> np.ndarray:
    """The n values of an axis: log-spaced ratios, linear j from 0."""
    lo, hi = {"mu": MU_RANGE, "j": J_RANGE, "kappa": KAPPA_RANGE, "beta": BETA_RANGE}[name]
    if name == "j":
        return np.linspace(lo, hi, n)
    return np.geomspace(lo, hi, n)


def cell_column(plane: str, x: float, y: float, gamma: float, zeta: float = ZETA) -> ColumnParams:
    """The unit column (m = L = k = 1) of one cell."""
    base = dict(m=1.0, L=1.0, k=1.0, g=gamma, c1=zeta, c2=zeta)
    if plane == "mu_j":
        base.update(mu=x, J=y)
    elif plane == "kappa_beta":
        base.update(kappa=x, c2=y * zeta)
    else:
        raise ParameterError("plane", plane, f"must be one of {', '.join(PLANES)}")
    return ColumnParams(**base)


def hopf_cell(plane: str, x: float, y: float, gamma: float, zeta: float = ZETA):
    """(l1, f_c) of one cell, or (None, None) without a flutter load."""
    from reference import damped_stability as ds
    from reference.hopf import hopf_point
    col = cell_column(plane, x, y, gamma, zeta)
    f_c = ds.flutter_load(col)
    if f_c is None:
        return None, None
    h = hopf_point(col, "exact", f_c)
    if not (math.isfinite(h.l1) and h.quadratic_residual < 1e-10):
        raise RuntimeError(f"hopf cell {plane} ({x}, {y}) gamma {gamma}: l1 = {h.l1}, "
                           f"quadratic residual {h.quadratic_residual}")
    return float(h.l1), float(f_c)


def hopf_map(plane: str, gamma: float, n: int = 50, zeta: float = ZETA, progress=None) -> HopfMap:
    xn, yn = PLANES[plane]
    xs, ys = axis(xn, n), axis(yn, n)
    l1 = [[None] * n for _ in range(n)]
    fc = [[None] * n for _ in range(n)]
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            l1[i][j], fc[i][j] = hopf_cell(plane, float(x), float(y), gamma, zeta)
        if progress:
            progress(i + 1, n)
    return HopfMap(plane=plane, x_name=xn, y_name=yn, gamma=gamma, zeta=zeta,
                   x=tuple(float(v) for v in xs), y=tuple(float(v) for v in ys),
                   l1=tuple(tuple(r) for r in l1), f_c=tuple(tuple(r) for r in fc))


def run_maps(n: int = 50, gammas=GAMMAS, planes=tuple(PLANES), zeta: float = ZETA,
             progress=None) -> HopfMaps:
    if n < 2:
        raise ParameterError("n", n, "must be an integer >= 2 (cells per axis)")
    return HopfMaps(n=n, maps=tuple(hopf_map(pl, g, n, zeta, progress)
                                    for pl in planes for g in gammas))
