"""The unstable limit cycle below the flutter load, where the Hopf bifurcation is subcritical.

One column inside the subcritical region of the (kappa, beta) maps (``crossval.hopf_study``):
``SUBCRITICAL_COLUMN`` (gamma = 0.15, mu = 4, kappa = 20, J = 5 m L^2, zeta1 = 0.3,
zeta2 = 3). Below its damped flutter load F_c the upright column is linearly stable, yet the
normal form (``reference.hopf``, H4) predicts an unstable cycle of q2-amplitude
A* = c2 sqrt(1 - F/F_c): starts along the flutter mode below A* decay, starts above grow.

* ``mode_start(params, a)``: the state a Re(q / q_2) of the critical eigenvector q at F_c
  (q2 = a at a peak of q2, the other components in the mode's proportions);
* ``envelope_rate(t, q2)``: the growth rate (1/s) of the half-period peaks of q2, a straight-
  line fit of ln(peak) over the run's second half (decay < 0 < growth);
* ``bracket(simulator, params, ...)``: bisection on a between a decaying and a growing start
  (``Bracket``: lo, hi and every run's rate);
* ``two_starts(simulator, params, a_small, a_large, ...)``: a small start and a large one at
  the same load, each rate with an error bar from a refined run (fixed-step engines at half
  the step, order p: the Richardson estimate |r(h) - r(h/2)| 2^p / (2^p - 1), and the
  extrapolated rate; adaptive at a tenth of the tolerance: |r - r_fine|).

The study runs as the ``[bistability]`` table of a suite (``crossval run hopf``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from models.column import ColumnParams, ColumnState, ParameterError

#: inside the subcritical region (l1 T = +0.0113, c2 = 6.3 rad; hopf_maps at gamma = 0.15)
SUBCRITICAL_COLUMN = ColumnParams(m=1.0, L=1.0, k=100.0, g=15.0, mu=4.0, kappa=20.0, J=5.0,
                                  c1=3.0, c2=30.0)
#: loads below F_c: the engines' load and two closer ones for the normal-form comparison
ENGINE_RATIO = 0.99
ANALYTIC_RATIOS = (0.99, 0.995)
ANALYTIC = ("exact", "consistent")
#: fixed-step engines' steps for these runs (their default 1e-4 would take 1e6+ steps)
ENGINE_SETTINGS = {"pybullet": {"dt": 1e-3}, "exudyn": {"dt": 1e-3}, "mujoco": {"dt": 1e-3}}


def flutter_data(params: ColumnParams = SUBCRITICAL_COLUMN):
    from reference import damped_stability as ds
    from reference.hopf import hopf_point
    Fc = ds.flutter_load(params.with_(F=0.0))
    return Fc, hopf_point(params, "exact", Fc)


def mode_start(params: ColumnParams, a: float) -> ColumnState:
    """a Re(q / q_2): q2 = a, q2' = 0 (a peak of q2), q1 and the rates in the mode's ratios."""
    from reference.derivation_general import state_matrix
    from reference.hopf import critical_eigenvectors
    from reference import damped_stability as ds
    Fc = ds.flutter_load(params.with_(F=0.0))
    _, q, _, _ = critical_eigenvectors(state_matrix(params.with_(F=Fc)))
    y = a * (q / q[1]).real
    return ColumnState(q=(float(y[0]), float(y[1])), qdot=(float(y[2]), float(y[3])))


def envelope_rate(t, q2) -> float | None:
    """d ln(peak |q2|)/dt over the second half of the run (1/s); None with < 4 peaks."""
    from crossval.metrics import half_period_peaks
    tp, pk = half_period_peaks(np.asarray(t), np.asarray(q2))
    m = tp >= tp[-1] / 2 if len(tp) else np.zeros(0, bool)
    if m.sum() < 4:
        return None
    return float(np.polyfit(tp[m], np.log(pk[m]), 1)[0])


def run(simulator: str, params: ColumnParams, a: float, t_end: float,
        settings: dict | None = None) -> dict:
    from crossval.simulators import simulate
    from models.engines import ENGINES
    from models.settings import RunSettings
    kw = dict(settings or {})
    if simulator not in ENGINES:
        kw = {"rtol": 1e-10, "atol": 1e-12, "dt": 0.02, **kw}
    kw.setdefault("dt", 0.02)
    traj = simulate(simulator, params, mode_start(params, a), RunSettings(t_end=t_end, **kw))
    t, q2 = np.asarray(traj.t), np.asarray(traj.q)[:, 1]
    if simulator in ENGINES and len(t) > 1 and t[1] - t[0] < 0.02 * 0.999:
        stride = max(1, int(round(0.02 / (t[1] - t[0]))))
        t, q2 = t[::stride], q2[::stride]
    rate = envelope_rate(t, q2) if traj.status == "ok" else None
    return {"simulator": simulator, "a0": a, "status": traj.status, "rate": rate,
            "t_end": t_end, "settings": kw,
            "max_q2_late": float(np.max(np.abs(q2[t >= t[-1] / 2]))) if len(t) else None,
            "t_fail": None if traj.status == "ok" else float(t[-1]) if len(t) else 0.0}


@dataclass(frozen=True)
class Bracket:
    """lo (decays) < A* < hi (grows), rad in the q2 amplitude; runs: every bisection run."""

    simulator: str
    load_ratio: float
    lo: float
    hi: float
    predicted: float
    runs: tuple = field(default_factory=tuple)

    def as_dict(self) -> dict:
        return {**asdict(self), "runs": list(self.runs)}

    @classmethod
    def from_dict(cls, d: dict) -> "Bracket":
        return cls(**{**d, "runs": tuple(d["runs"])})


def grows(r: dict) -> bool:
    """A run grows if its envelope rate is > 0, or it left the angle bound (swung over)."""
    return r["status"] == "diverged" or (r["rate"] is not None and r["rate"] > 0)


def bracket(simulator: str, ratio: float, params: ColumnParams = SUBCRITICAL_COLUMN,
            t_end: float | None = None, rel_width: float = 0.01, settings=None) -> Bracket:
    """Bisection on the start amplitude between 0.5 and 2 x the normal-form A*, to a relative
    width ``rel_width``; t_end defaults to 6 / (2 |sigma|) (the unstable cycle repels at
    2 |sigma| in the normal form: 6 e-folds separate the two sides)."""
    Fc, h = flutter_data(params)
    p = params.with_(F=ratio * Fc)
    pred = h.amplitude_q2 * math.sqrt(1.0 - ratio)
    sigma = h.dsigma_dF * (p.F - Fc)
    t_end = t_end or math.ceil(6.0 / (2.0 * abs(sigma)))
    lo, hi, runs = 0.5 * pred, 2.0 * pred, []
    for a in (lo, hi):
        r = run(simulator, p, a, t_end, settings)
        runs.append(r)
    if grows(runs[0]) or not grows(runs[1]):
        raise RuntimeError(f"{simulator}: no bracket in [{lo:.3g}, {hi:.3g}] rad: "
                           f"{runs[0]['rate']}, {runs[1]['rate']}")
    while (hi - lo) > rel_width * lo:
        a = 0.5 * (lo + hi)
        r = run(simulator, p, a, t_end, settings)
        runs.append(r)
        if grows(r):
            hi = a
        else:
            lo = a
    return Bracket(simulator, ratio, lo, hi, pred, tuple(runs))


def two_starts(simulator: str, ratio: float, a_small: float, a_large: float,
               params: ColumnParams = SUBCRITICAL_COLUMN, t_end: float = 150.0) -> dict:
    """A small and a large start at one load, each envelope rate with its error bar."""
    from crossval.damping_study import refined_settings
    from models.engines import ENGINES
    Fc, _ = flutter_data(params)
    p = params.with_(F=ratio * Fc)
    base = ENGINE_SETTINGS.get(simulator, {})
    out = {"simulator": simulator, "load_ratio": ratio, "F": p.F}
    for name, a in (("small", a_small), ("large", a_large)):
        r = run(simulator, p, a, t_end, base)
        if simulator in ENGINES and "dt" in base:
            from models.engines import get_engine
            order = get_engine(simulator)().order
            fine = {"dt": base["dt"] / 2.0}
            factor = 1.0 / (2.0 ** order - 1.0)
        else:
            fine, factor = refined_settings(simulator)
            fine = {**base, **fine}
        r2 = run(simulator, p, a, t_end, fine)
        both = r["rate"] is not None and r2["rate"] is not None
        # error bar of r: the Richardson estimate |r(h) - r(h/2)| 2^p / (2^p - 1) of a fixed
        # step, |r - r_fine| of an adaptive run; the extrapolated rate (fixed step) carries
        # only the next order
        bar = abs(r["rate"] - r2["rate"]) * (1.0 + factor) if both else None
        extrap = (r2["rate"] + (r2["rate"] - r["rate"]) * factor
                  if both and simulator in ENGINES and "dt" in base else None)
        out[name] = {**r, "error_bar": bar, "refined": fine, "rate_refined": r2["rate"],
                     "rate_extrapolated": extrap,
                     "status_refined": r2["status"], "t_fail_refined": r2["t_fail"]}
    return out


@dataclass(frozen=True)
class BistabilityConfig:
    """The ``[bistability]`` suite table: simulators (default: exact, consistent and every
    installed engine), the bracket loads of the analytic models, the engines' load."""

    simulators: tuple = ()
    analytic_ratios: tuple = ANALYTIC_RATIOS
    engine_ratio: float = ENGINE_RATIO

    def __post_init__(self):
        from crossval.simulators import check_simulator
        object.__setattr__(self, "simulators", tuple(check_simulator(s, "simulators")
                                                     for s in self.simulators))
        for r in tuple(self.analytic_ratios) + (self.engine_ratio,):
            if not (isinstance(r, (int, float)) and 0.9 <= r < 1.0):
                raise ParameterError("analytic_ratios" if r != self.engine_ratio else
                                     "engine_ratio", r, "must be in [0.9, 1) (F / F_c below "
                                     "the flutter load, near it)")
        object.__setattr__(self, "analytic_ratios", tuple(self.analytic_ratios))
        if self.engine_ratio not in self.analytic_ratios:
            raise ParameterError("engine_ratio", self.engine_ratio, "must be one of "
                                 "analytic_ratios (the engines start from exact's bracket there)")


@dataclass(frozen=True)
class BistabilityStudy:
    """column: the subcritical column's params; F_c (N); hopf: ``HopfPoint.as_dict``;
    brackets: ``Bracket``s; two_starts: one dict per simulator (``two_starts``)."""

    column: dict
    F_c: float
    hopf: dict
    brackets: tuple = ()
    two_starts: tuple = ()

    def as_dict(self) -> dict:
        return {"column": self.column, "F_c": self.F_c, "hopf": self.hopf,
                "brackets": [b.as_dict() for b in self.brackets],
                "two_starts": list(self.two_starts)}

    @classmethod
    def from_dict(cls, d: dict, where: str = "") -> "BistabilityStudy":
        return cls(column=d["column"], F_c=float(d["F_c"]), hopf=d["hopf"],
                   brackets=tuple(Bracket.from_dict(b) for b in d["brackets"]),
                   two_starts=tuple(d["two_starts"]))


def _stepped(step, fn, *args):
    out = fn(*args)
    step()
    return out


def run_bistability(params: ColumnParams | None = None,
                    config: BistabilityConfig = BistabilityConfig()) -> BistabilityStudy:
    """The study on ``SUBCRITICAL_COLUMN`` (a suite's params are not used: the column must lie
    in the subcritical region)."""
    from crossval import progress
    from models.engines import ENGINES, unavailable_engines
    sims = config.simulators or (tuple(ANALYTIC) + tuple(e for e in ENGINES
                                                         if e not in unavailable_engines()))
    Fc, h = flutter_data()
    jobs = [(sim, r) for sim in ("exact", "consistent") if sim in sims or sim == "exact"
            for r in config.analytic_ratios]
    with progress.steps(len(jobs) + len(sims), "bracket or start pair") as step:
        brackets = tuple(_stepped(step, bracket, sim, r) for sim, r in jobs)
        ex = next(b for b in brackets if b.simulator == "exact"
                  and b.load_ratio == config.engine_ratio)
        starts = tuple(_stepped(step, two_starts, sim, config.engine_ratio, 0.7 * ex.lo,
                                1.3 * ex.hi) for sim in sims)
    return BistabilityStudy(SUBCRITICAL_COLUMN.as_dict(), Fc, h.as_dict(), brackets, starts)
