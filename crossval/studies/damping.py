"""The ``[damping]`` study: the damped column's measurements, made on the suite's own cases.

It runs after the cases (``StudyType.needs_cases``) and measures each simulator's stored
trajectory with the functions of ``crossval.damping_study``:

* free decay (the cases listed in ``decay``): both modes' eigenvalues by the one-step fit
  (``fit_modes``), logarithmic decrement and frequency, against the linear eigenvalues
  (``reference.damped_stability``);
* the destabilization paradox (``paradox``): the growth rate of the least stable mode by the
  one-step fit, and by the peak fit over the whole run (``crossval.cases.measure_growth``),
  against the linear one; the load relative to the damped flutter load and Ziegler's;
  optionally each simulator's error bar from a refined rerun (``error_bars``);
* the damped post-flutter limit cycle (``cycles``: pairs [inside, outside] of cases at one
  load, started inside and outside the cycle): late-window amplitudes of q1 and q2, band and
  stationarity of q2, period, the attracting test on the two bands
  (``crossval.postflutter.attracting_test``) and the amplitude's error against ``exact``;
* the damped flutter load over (beta, zeta) of the weightless column (closed form D1), with
  the vanishing-damping limit (D2), for the report's figure.

Suite table (the case lists name cases of the suite; every key optional)::

    [damping]
    decay = ["decay_z005"]                          # free-decay cases
    paradox = ["paradox_098_fc", ...]               # paradox cases
    cycles = [["cycle_df005_in", "cycle_df005_out"], ...]   # [inside, outside] pairs
    late_fraction = 0.2        # the late window: this last fraction of each cycle run, (0, 0.5]
    attracting_tol = 1e-3      # relative tolerance of the attracting test, (0, 0.1]
    map_zetas = [0.005, 0.02, 0.05, 0.1, 0.2]   # zeta of the flutter-load figure's lines, (0, 2]
    map_betas = 121            # points of beta = c2/c1 (log-spaced over map_beta_range), 2..1000
    map_beta_range = [1e-2, 1e2]
    error_bars = false         # paradox: each simulator rerun refined (its own error bar)
    jobs = 0                   # processes of those reruns (0: every core)

With ``error_bars`` the study reruns every paradox case's simulators once more, refined
(``refine``: a fixed-step engine at half its step, error ~ h^p, bar = |sigma(h) -
sigma(h/2)| / (2^p - 1); an adaptive one, and the analytic models, at a tenth of the
tolerance, bar = the whole difference: at rtol 1e-12 the tolerance proportionality no longer
holds, so no factor is claimed), and adds the amplitude effect |sigma_exact - sigma_linear| of
the case (the cubic terms at the case's amplitude, which every simulator shares).

The report's damped section renders this result (``DampingStudy``); it computes nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from crossval.records import Record, optional
from models.column import ColumnParams, ParameterError

#: a growth window (rad) that holds every peak of a small-amplitude run: the peak fit over
#: the whole run (as ``crossval.damping_study.paradox_run``)
WHOLE_RUN_WINDOW = (0.0, 10.0)


def _names(field: str, value) -> tuple[str, ...]:
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) and v for v in value):
        raise ParameterError(field, value, "must be a list of case names")
    return tuple(value)


def _real(field: str, value, lo: float, hi: float, lo_open: bool = True) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not ((lo < value if lo_open else lo <= value) and value <= hi):
        raise ParameterError(field, value, f"must be a number in {'(' if lo_open else '['}"
                             f"{lo:g}, {hi:g}]")
    return float(value)


@dataclass(frozen=True)
class DampingConfig:
    """The ``[damping]`` table (see the module docstring)."""

    decay: tuple = ()
    paradox: tuple = ()
    cycles: tuple = ()
    late_fraction: float = 0.2
    attracting_tol: float = 1e-3
    map_zetas: tuple = (0.005, 0.02, 0.05, 0.1, 0.2)
    map_betas: int = 121
    map_beta_range: tuple = (1e-2, 1e2)
    error_bars: bool = False
    jobs: int = 0

    def __post_init__(self):
        decay = _names("decay", self.decay)
        paradox = _names("paradox", self.paradox)
        if not isinstance(self.cycles, (list, tuple)) or not all(
                isinstance(p, (list, tuple)) and len(p) == 2
                and all(isinstance(n, str) and n for n in p) for p in self.cycles):
            raise ParameterError("cycles", self.cycles, "must be a list of [inside, outside] "
                                 "pairs of case names")
        cycles = tuple(tuple(p) for p in self.cycles)
        late = _real("late_fraction", self.late_fraction, 0.0, 0.5)
        tol = _real("attracting_tol", self.attracting_tol, 0.0, 0.1)
        if (not isinstance(self.map_zetas, (list, tuple)) or not self.map_zetas
                or len(self.map_zetas) > 20):
            raise ParameterError("map_zetas", self.map_zetas, "must be a list of 1..20 numbers "
                                 "in (0, 2]")
        zetas = tuple(_real("map_zetas", z, 0.0, 2.0) for z in self.map_zetas)
        n = self.map_betas
        if not isinstance(n, int) or isinstance(n, bool) or not (2 <= n <= 1000):
            raise ParameterError("map_betas", n, "must be an integer in 2..1000")
        r = self.map_beta_range
        if (not isinstance(r, (list, tuple)) or len(r) != 2
                or not all(isinstance(b, (int, float)) and not isinstance(b, bool)
                           and math.isfinite(b) and 1e-4 <= b <= 1e4 for b in r) or r[0] >= r[1]):
            raise ParameterError("map_beta_range", r, "must be [low, high] with "
                                 "1e-4 <= low < high <= 1e4")
        if not isinstance(self.error_bars, bool):
            raise ParameterError("error_bars", self.error_bars, "must be true or false")
        j = self.jobs
        if not isinstance(j, int) or isinstance(j, bool) or not (0 <= j <= 256):
            raise ParameterError("jobs", j, "must be an integer in 0..256 (0: every core)")
        for name, value in (("decay", decay), ("paradox", paradox), ("cycles", cycles),
                            ("late_fraction", late), ("attracting_tol", tol),
                            ("map_zetas", zetas),
                            ("map_beta_range", (float(r[0]), float(r[1])))):
            object.__setattr__(self, name, value)

    def case_names(self) -> list[tuple[str, str]]:
        """(field, case name) of every case the study measures."""
        return ([("decay", n) for n in self.decay] + [("paradox", n) for n in self.paradox]
                + [("cycles", n) for pair in self.cycles for n in pair])

    def check_cases(self, specs: dict) -> None:
        """The measured cases are two-bar columns (the fit is of the 4-state), and the two
        cases of a cycle pair share their column and load."""
        for field, name in self.case_names():
            if specs[name].params.N != 2:
                raise ParameterError(field, name, f"must be a two-bar case (N = 2); it has "
                                     f"N = {specs[name].params.N}")
        for inside, outside in self.cycles:
            if specs[inside].params != specs[outside].params:
                raise ParameterError("cycles", [inside, outside], "must be two cases of the same "
                                     "column and load (params)")


def _tuple(obj, *names) -> None:
    for n in names:
        v = getattr(obj, n)
        if isinstance(v, list):
            object.__setattr__(obj, n, tuple(tuple(x) if isinstance(x, list) else x for x in v))


# -- the typed result ----------------------------------------------------------------------
class ModeFitRecord(Record):
    """One mode of a decay run: fitted s = growth_rate + i frequency (1/s, rad/s) and the
    linear eigenvalue it is matched to; error = |s - s_linear|; decrements per period."""

    growth_rate: float
    frequency: float
    growth_rate_linear: float
    frequency_linear: float
    error: float
    decrement: float
    decrement_linear: float


class DecayRun(Record):
    """One simulator's decay run; ``modes`` in ascending linear frequency (empty unless ok)."""

    simulator: str
    status: str
    message: str
    modes: tuple[ModeFitRecord, ...]
    fit_residual: float | None = optional()


class DecayCase(Record):
    case: str
    zeta1: float
    zeta2: float
    F: float                 # N
    runs: tuple[DecayRun, ...]


class ParadoxRun(Record):
    """sigma, omega: the least stable mode by the one-step fit (1/s, rad/s); sigma_peaks: the
    peak fit over the whole run (1/s); None unless the run is ok (or not measurable)."""

    simulator: str
    status: str
    message: str
    sigma: float | None = None
    omega: float | None = None
    fit_residual: float | None = None
    sigma_peaks: float | None = None
    #: with ``error_bars``: sigma of the refined rerun, its settings, the factor applied to
    #: the difference, and the error bar (difference x factor + the case's amplitude effect)
    sigma_refined: float | None = optional()
    refined: dict | None = optional()
    refined_status: str | None = optional()
    factor: float | None = optional()
    error_bar: float | None = optional()


class ParadoxCase(Record):
    """One paradox load: F (N), the damped flutter load of its column and Ziegler's (its
    column undamped), the ratios, the linear eigenvalue of the least stable mode."""

    case: str
    zeta1: float
    zeta2: float
    F: float
    flutter_load: float
    ziegler_load: float
    ratio_to_damped: float
    ratio_to_ziegler: float
    sigma_linear: float
    omega_linear: float
    runs: tuple[ParadoxRun, ...]
    #: |sigma_exact - sigma_linear| (1/s), the amplitude's share of every error bar (with
    #: ``error_bars`` and an ok exact run)
    amplitude_effect: float | None = optional()


class CycleRun(Record):
    """One start of a limit-cycle pair, late-window measures (rad, s); None unless ok."""

    case: str
    status: str
    message: str
    amplitude_q1: float | None = None
    amplitude_q2: float | None = None
    band_low_q2: float | None = None
    band_high_q2: float | None = None
    n_peaks_q2: int | None = None
    stationarity_q2: float | None = None
    period: float | None = None


class CycleRow(Record):
    """One simulator at one load dF = F / F_c - 1: inside and outside starts; the attracting
    test of the two q2 bands (None unless both ok); A(q2) inside relative to exact's - 1."""

    simulator: str
    dF: float
    F: float
    flutter_load: float
    window: tuple
    inside: CycleRun
    outside: CycleRun
    attracting: bool | None = None
    spread_low: float | None = None
    spread_high: float | None = None
    error_vs_exact: float | None = None

    def __post_init__(self):
        _tuple(self, "window")


class StabilityMap(Record):
    """Damped flutter load f = FL/k of the weightless column: ``flutter_load`` (zetas, betas)
    over beta = c2/c1 (betas,) for each zeta (zetas,) (closed form D1); ``limit`` (betas,)
    the vanishing-damping limit (D2); Ziegler's undamped load; the beta where the limit
    equals it; the limit at beta = 1."""

    betas: tuple
    zetas: tuple
    flutter_load: tuple
    limit: tuple
    ziegler: float
    beta_no_paradox: float
    limit_beta1: float

    def __post_init__(self):
        _tuple(self, "betas", "zetas", "flutter_load", "limit")


class DampingStudy(Record):
    late_fraction: float
    attracting_tol: float
    decay: tuple[DecayCase, ...]
    paradox: tuple[ParadoxCase, ...]
    cycles: tuple[CycleRow, ...]
    stability: StabilityMap


RESULT_CLASS = DampingStudy


# -- the measurements ----------------------------------------------------------------------
def _grid(traj):
    """(t, y) on the stored uniform grid (the last sample dropped if off-grid: the case's end
    need not be a multiple of dt_out), y (n, 4)."""
    t, y = traj.t, traj.y
    if len(t) > 2 and not math.isclose(t[-1] - t[-2], t[1] - t[0], rel_tol=1e-6):
        t, y = t[:-1], y[:-1]
    return t, y


def _runs(cases, name):
    """(simulator, Trajectory or None) of every simulator of the case, in the suite's order
    (None: it stored no samples, e.g. it raised)."""
    trajs = cases.trajectories(name)
    sims = list(cases.spec(name).simulators)
    return [(s, trajs.get(s)) for s in sims + [s for s in trajs if s not in sims]]


def _status(traj):
    if traj is None:
        return "error", "no stored samples"
    return traj.status, traj.message


def measure_decay(cases, name: str) -> DecayCase:
    from crossval import damping_study as S
    params = cases.spec(name).params
    lin = S.linear_upper_eigenvalues(params)
    runs = []
    for sim, tr in _runs(cases, name):
        status, message = _status(tr)
        if status != "ok":
            runs.append(DecayRun(simulator=sim, status=status, message=message, modes=()))
            continue
        fit = S.fit_modes(*_grid(tr))
        modes = tuple(ModeFitRecord(
            growth_rate=s.real, frequency=s.imag, growth_rate_linear=s_lin.real,
            frequency_linear=s_lin.imag, error=abs(s - s_lin),
            decrement=S.logarithmic_decrement(s), decrement_linear=S.logarithmic_decrement(s_lin))
            for s, s_lin in S.match_modes(fit.s, lin))
        runs.append(DecayRun(simulator=sim, status=status, message=message, modes=modes,
                             fit_residual=fit.residual))
    return DecayCase(case=name, zeta1=params.zeta1, zeta2=params.zeta2, F=params.F,
                     runs=tuple(runs))


def measure_paradox(cases, name: str) -> ParadoxCase:
    from crossval import damping_study as S
    from crossval.cases import measure_growth
    from reference import damped_stability as ds
    params = cases.spec(name).params
    Fc = ds.flutter_load(params)
    Fz = ds.flutter_load(params.with_(c1=0.0, c2=0.0))
    s_lin = max(S.linear_upper_eigenvalues(params), key=lambda z: z.real)
    runs = []
    for sim, tr in _runs(cases, name):
        status, message = _status(tr)
        run = ParadoxRun(simulator=sim, status=status, message=message)
        if status == "ok":
            t, y = _grid(tr)
            fit = S.fit_modes(t, y)
            s = min(fit.s, key=lambda z: abs(z - s_lin))
            peaks = measure_growth(t, y[:, :2], 0.0, WHOLE_RUN_WINDOW)["measured"]
            run = ParadoxRun(simulator=sim, status=status, message=message, sigma=s.real,
                             omega=s.imag, fit_residual=fit.residual, sigma_peaks=peaks)
        runs.append(run)
    return ParadoxCase(case=name, zeta1=params.zeta1, zeta2=params.zeta2, F=params.F,
                       flutter_load=Fc, ziegler_load=Fz, ratio_to_damped=params.F / Fc,
                       ratio_to_ziegler=params.F / Fz, sigma_linear=s_lin.real,
                       omega_linear=s_lin.imag, runs=tuple(runs))


def refine(simulator: str, settings) -> tuple[object, float]:
    """(refined ``RunSettings``, factor) of the error-bar rerun (module docstring): from the
    simulator's own settings in the case and the engine's class data (step kind, order,
    default step or tolerance)."""
    from dataclasses import replace

    from models.engines import ENGINES, get_engine
    if simulator in ENGINES:
        eng = get_engine(simulator)()          # an instance: the order of its integrator
        if eng.step_kind == "fixed":
            return (replace(settings, dt=(settings.dt or eng.default_dt) / 2.0),
                    1.0 / (2.0 ** eng.order - 1.0))
        return replace(settings, rtol=(settings.rtol or eng.default_rtol) / 10.0), 1.0
    return replace(settings, rtol=settings.rtol / 10.0,
                   atol=None if settings.atol is None else settings.atol / 10.0), 1.0


def refined_sigma(item) -> tuple[str, float | None, dict, float]:
    """One refined rerun, ``item`` = (CaseSpec, simulator, linear eigenvalue s): (status,
    sigma of the mode nearest s or None, the refined settings, factor). Module level: it runs
    in worker processes."""
    from crossval import damping_study as S
    from crossval.cases import simulator_settings, stored_samples
    from crossval.simulators import simulate
    from models.trajectory import Trajectory
    spec, sim, s_lin = item
    settings, factor = refine(sim, simulator_settings(spec, sim))
    traj = simulate(sim, spec.params, spec.state0, settings)
    shown = {k: v for k, v in settings.as_dict().items() if v is not None}
    if traj.status != "ok":
        return traj.status, None, shown, factor
    t, y = stored_samples(traj, spec.dt_out)
    t, y = _grid(Trajectory(t=t, q=y[:, :2], qdot=y[:, 2:], source=sim))
    s = min(S.fit_modes(t, y).s, key=lambda z: abs(z - s_lin))
    return "ok", float(s.real), shown, factor


def add_error_bars(cases, paradox: tuple[ParadoxCase, ...], jobs: int
                   ) -> tuple[ParadoxCase, ...]:
    """Each ok run of each paradox case with its refined rerun and error bar."""
    import dataclasses
    import os

    from joblib import Parallel, delayed

    from crossval import progress
    items = [(cases.spec(c.case), r.simulator, complex(c.sigma_linear, c.omega_linear))
             for c in paradox for r in c.runs if r.status == "ok"]
    results = []
    with progress.steps(len(items), "refined run") as step:
        for res in Parallel(n_jobs=jobs or os.cpu_count() or 1, return_as="generator")(
                delayed(refined_sigma)(item) for item in items):
            results.append(res)
            step()
    done = iter(results)
    out = []
    for c in paradox:
        exact = next((r for r in c.runs if r.simulator == "exact" and r.sigma is not None), None)
        amp = abs(exact.sigma - c.sigma_linear) if exact is not None else None
        runs = []
        for r in c.runs:
            if r.status != "ok":
                runs.append(r)
                continue
            status, sigma, shown, factor = next(done)
            bar = (abs(r.sigma - sigma) * factor + amp
                   if sigma is not None and amp is not None else None)
            runs.append(dataclasses.replace(r, sigma_refined=sigma, refined=shown,
                                            refined_status=status, factor=factor,
                                            error_bar=bar))
        out.append(dataclasses.replace(c, runs=tuple(runs), amplitude_effect=amp))
    return tuple(out)


def _cycle_run(case: str, tr, t_end: float, late_fraction: float) -> tuple[CycleRun, object]:
    """(the run's record, its q2 Band or None)."""
    from crossval.damping_study import cycle_measure
    from crossval.postflutter import Band
    status, message = _status(tr)
    if status != "ok":
        return CycleRun(case=case, status=status, message=message), None
    m = cycle_measure(tr.t, tr.q, t_end, late_fraction)
    b = m["band_q2"]
    return CycleRun(case=case, status=status, message=message, amplitude_q1=m["amplitude"][0],
                    amplitude_q2=m["amplitude"][1], band_low_q2=b["low"], band_high_q2=b["high"],
                    n_peaks_q2=b["n_peaks"], stationarity_q2=m["stationarity_q2"],
                    period=m["period"]), Band(b["low"], b["high"], b["n_peaks"])


def measure_cycles(cases, config: DampingConfig) -> tuple[CycleRow, ...]:
    from crossval.postflutter import attracting_test, late_window
    from reference import damped_stability as ds
    rows = []
    for inside, outside in config.cycles:
        spec_in, spec_out = cases.spec(inside), cases.spec(outside)
        params = spec_in.params
        Fc = ds.flutter_load(params)
        dF = round(params.F / Fc - 1.0, 10)
        runs_in, runs_out = dict(_runs(cases, inside)), dict(_runs(cases, outside))
        for sim in dict.fromkeys([*runs_in, *runs_out]):
            r_in, b_in = _cycle_run(inside, runs_in.get(sim), spec_in.t_end, config.late_fraction)
            r_out, b_out = _cycle_run(outside, runs_out.get(sim), spec_out.t_end,
                                      config.late_fraction)
            test = None
            if b_in is not None and b_out is not None and all(
                    math.isfinite(x) for x in (b_in.low, b_in.high, b_out.low, b_out.high)):
                test = attracting_test([b_in, b_out], tol=config.attracting_tol)
            rows.append(dict(simulator=sim, dF=dF, F=params.F, flutter_load=Fc,
                             window=tuple(late_window(spec_in.t_end,
                                                      config.late_fraction).as_list()),
                             inside=r_in, outside=r_out,
                             attracting=None if test is None else test.attracting,
                             spread_low=None if test is None else test.spread_low,
                             spread_high=None if test is None else test.spread_high))
    rows.sort(key=lambda r: (r["simulator"], r["dF"]))
    exact = {r["dF"]: r["inside"].amplitude_q2 for r in rows if r["simulator"] == "exact"}
    for r in rows:
        ref, a = exact.get(r["dF"]), r["inside"].amplitude_q2
        r["error_vs_exact"] = a / ref - 1.0 if ref and a is not None else None
    return tuple(CycleRow(**r) for r in rows)


def stability_map(config: DampingConfig) -> StabilityMap:
    import numpy as np

    from reference import damped_stability as ds
    betas = np.geomspace(*config.map_beta_range, config.map_betas)
    fmap = ds.flutter_load_map(betas, config.map_zetas)
    return StabilityMap(betas=tuple(float(b) for b in betas), zetas=config.map_zetas,
                        flutter_load=tuple(tuple(float(f) for f in row) for row in fmap),
                        limit=tuple(float(ds.vanishing_damping_limit(b)) for b in betas),
                        ziegler=3.5 - math.sqrt(2.0), beta_no_paradox=float(ds.BETA_NO_PARADOX_G0),
                        limit_beta1=float(ds.vanishing_damping_limit(1.0)))


def run(params: ColumnParams, config: DampingConfig, cases) -> DampingStudy:
    """The study on the suite's stored cases (``cases``: ``crossval.results.CaseResults``;
    ``params`` unused: each case has its own column)."""
    from crossval import progress
    with progress.steps(len(config.decay) + len(config.paradox), "case") as step:
        decay = []
        for n in config.decay:
            decay.append(measure_decay(cases, n))
            step()
        paradox = []
        for n in config.paradox:
            paradox.append(measure_paradox(cases, n))
            step()
    paradox = tuple(paradox)
    if config.error_bars:
        paradox = add_error_bars(cases, paradox, config.jobs)
    return DampingStudy(late_fraction=config.late_fraction, attracting_tol=config.attracting_tol,
                        decay=tuple(decay),
                        paradox=paradox,
                        cycles=measure_cycles(cases, config), stability=stability_map(config))
