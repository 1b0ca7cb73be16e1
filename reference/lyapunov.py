"""The largest Lyapunov exponent of the undamped column beyond flutter, and its Poincare
section.

Two-trajectory method with renormalization (Benettin et al., Meccanica 15, 1980): a reference
orbit y(t) and a neighbour y(t) + d(t), |d(0)| = D0 in the scaled state Y = (q1, q2, T q1',
T q2') (T = sqrt(m L^2/k): angles and rates in the same unit); every ``renorm`` seconds the
separation is measured, its logarithmic growth ln(|d|/D0) summed, and the neighbour put back
at distance D0 along d. Then

    lambda(t_n) = (1 / t_n) sum_{i <= n} ln(|d(t_i)| / D0)        (L1, 1/s)

converges to the largest exponent lambda_max as t_n -> inf: to a positive number on a chaotic
orbit, to 0 on a torus (there |d| grows linearly with t, so lambda(t) ~ ln(t)/t). Both orbits
of every member run in one batch (``reference.batch``: the numba DOP853 of the analytic
models) segment by segment. The error of the estimate is its convergence: the spread
max |lambda(t) - lambda(t_end)| over the last half of the run (``LyapunovEstimate.error``).
The separation's own integration error (rtol |y| per step, ~1e-12 rad) sits 1e4 below D0 =
1e-8, a floor of ~1e-4 / renorm on lambda.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from models.column import ColumnParams, ColumnState, ParameterError

#: initial separation in the scaled state (rad): far above the integrator's error per
#: segment (rtol 1e-12 x O(1) rad), far below the orbit's size (~0.1-1 rad)
D0 = 1e-8
RTOL, ATOL = 1e-12, 1e-14


@dataclass(frozen=True)
class LyapunovEstimate:
    """One member: lambda_max (1/s), its error (1/s: the convergence spread over the second
    half), status ("ok", or the batch's "diverged"/"failed" with t_fail), the convergence
    curve (t_n, lambda(t_n)) every ``renorm`` s thinned to <= 200 points."""

    model: str
    load_ratio: float
    lambda_max: float | None
    error: float | None
    status: str
    t_end: float
    renorm: float
    t_fail: float | None
    curve_t: tuple
    curve_lambda: tuple

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "LyapunovEstimate":
        return cls(**{**d, "curve_t": tuple(d["curve_t"]), "curve_lambda": tuple(d["curve_lambda"])})


def _scaled_norm(d: np.ndarray, T: float) -> float:
    """|d| of one separation (4,) with the rates times T."""
    return math.sqrt(d[0] ** 2 + d[1] ** 2 + (T * d[2]) ** 2 + (T * d[3]) ** 2)


def largest_exponents(models, params_list, y0s, t_end: float, renorm: float = 1.0,
                      rtol: float = RTOL, atol: float = ATOL) -> list[dict]:
    """lambda(t_n) of L1 for every member (model name, ColumnParams, y0 (4,)), all in one batch
    per segment. Returns per member {"t": (n,), "lambda": (n,), "status", "t_fail"}."""
    from reference.batch import integrate_batch
    n = len(models)
    if not (len(params_list) == len(y0s) == n):
        raise ParameterError("members", n, "models, params and states must have equal lengths")
    n_seg = int(round(t_end / renorm))
    if n_seg < 4 or abs(n_seg * renorm - t_end) > 1e-9 * t_end:
        raise ParameterError("renorm", renorm, f"must divide t_end = {t_end:g} s into >= 4 segments")
    T = np.array([p.time_scale for p in params_list])
    Y = np.asarray(y0s, dtype=float)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(n, 4))
    d *= D0 / np.linalg.norm(d, axis=1)[:, None]     # scaled size D0 ...
    d[:, 2:] /= T[:, None]                           # ... in (q, T q')
    logsum = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    status, t_fail = ["ok"] * n, [None] * n
    ts, lams = [], []
    grid = np.array([0.0, renorm])
    for k in range(n_seg):
        idx = np.flatnonzero(alive)
        if not len(idx):
            break
        mods = [models[i] for i in idx] * 2
        pars = [params_list[i] for i in idx] * 2
        states = [ColumnState.from_y(y) for y in np.concatenate([Y[idx], Y[idx] + d[idx]])]
        res = integrate_batch(mods, pars, states, grid, rtol=rtol, atol=atol, max_angle=math.pi)
        m = len(idx)
        for j, i in enumerate(idx):
            if res.status[j] != "ok" or res.status[m + j] != "ok":
                alive[i] = False
                status[i] = res.status[j] if res.status[j] != "ok" else res.status[m + j]
                t_fail[i] = k * renorm + float(np.nanmin([res.t_fail[j], res.t_fail[m + j]]))
                continue
            y_ref, y_nb = np.asarray(res.y[j, -1]), np.asarray(res.y[m + j, -1])
            dd = y_nb - y_ref
            dist = float(_scaled_norm(dd, T[i]))
            logsum[i] += math.log(dist / D0)
            d[i] = dd * (D0 / dist)
            Y[i] = y_ref
        ts.append((k + 1) * renorm)
        lams.append(np.where(alive, logsum / ((k + 1) * renorm), np.nan))
    lams = np.array(lams)
    out = []
    for i in range(n):
        good = ~np.isnan(lams[:, i]) if len(lams) else np.zeros(0, bool)
        out.append({"t": np.array(ts)[good], "lambda": lams[good, i] if len(lams) else np.zeros(0),
                    "status": status[i], "t_fail": t_fail[i]})
    return out


def estimate(model: str, load_ratio: float, run: dict, t_end: float, renorm: float
             ) -> LyapunovEstimate:
    """A ``LyapunovEstimate`` from one member of ``largest_exponents``."""
    t, lam = run["t"], run["lambda"]
    ok = run["status"] == "ok" and len(t) >= 4
    lam_max = float(lam[-1]) if ok else None
    err = float(np.max(np.abs(lam[t >= t[-1] / 2] - lam[-1]))) if ok else None
    step = max(1, len(t) // 200)
    return LyapunovEstimate(model=model, load_ratio=float(load_ratio), lambda_max=lam_max,
                            error=err, status=run["status"], t_end=float(t_end),
                            renorm=float(renorm), t_fail=run["t_fail"],
                            curve_t=tuple(float(v) for v in t[::step]),
                            curve_lambda=tuple(float(v) for v in lam[::step]))


def poincare_section(model: str, params: ColumnParams, y0, t_end: float,
                     rtol: float = 1e-11, atol: float = 1e-13) -> np.ndarray:
    """(q2, q2') at the upward crossings q1 = 0, q1' > 0 of one orbit (k, 2), by an event of
    scipy's DOP853 on the model's RHS (``reference.models``), located to ~1e-12 s."""
    from scipy.integrate import solve_ivp
    from reference.models import get_model
    mdl = get_model(model)(params)

    def crossing(t, y):
        return y[0]
    crossing.direction = 1.0
    sol = solve_ivp(mdl.rhs, (0.0, t_end), np.asarray(y0, float), method="DOP853", rtol=rtol,
                    atol=atol, events=crossing)
    if sol.status != 0:
        raise RuntimeError(f"poincare_section {model} at F = {params.F}: {sol.message}")
    ye = sol.y_events[0]
    return ye[:, [1, 3]] if len(ye) else np.zeros((0, 2))


__all__ = ["D0", "LyapunovEstimate", "largest_exponents", "estimate", "poincare_section"]
