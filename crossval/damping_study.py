"""Damped column: free decay, the destabilization paradox and the post-flutter
limit cycle, measured from any simulator (analytic model or engine).

Measurements (all from a trajectory on a uniform grid):

* ``fit_modes``: the linear modes of a small-amplitude run, by dynamic mode decomposition:
  the one-step map y_{n+1} = Phi y_n of the 4-state y = [q1, q2, q1', q2'] is fitted by least
  squares over the run, and s = log(eig Phi)/h are the eigenvalues it contains. For a linear
  system Phi = exp(A h) exactly, so s is the linear eigenvalue up to round-off; for the
  nonlinear column at amplitude a the bias is O(a^2) (cubic terms); for an engine it is the
  engine's own discrete eigenvalue (its integration error). Sorted by frequency; only the
  upper half plane is returned.
* ``logarithmic_decrement``: delta = -2 pi Re s / Im s (per period of the mode).
* limit cycles: the post-flutter measures of ``crossval.postflutter``: window
  amplitude, amplitude band, stationarity, attracting test, amplitude exponent; the period
  from ``crossval.metrics.frequency_estimate``.

The ``[damping]`` suite study (``crossval.studies.damping``) applies these measurements to the
stored cases of a suite (``crossval/suites/damped.toml``: ``crossval run damped``); the report
renders its result. The case builders (``free_decay_case``, ``paradox_cases``,
``flutter_mode_state``, ``cycle_starts``) give the parameters and initial states of those
cases; the run helpers (``run_on_grid``, ``free_decay``, ``paradox_table`` with its refined-run
error bars, ``limit_cycle_study``, ``critical_envelope``) make runs of their own for the slow
tests and the slow golden figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.column import DEFAULT_COLUMN, ColumnParams, ColumnState
from reference import damped_stability as ds

#: the small damping of the paradox runs: zeta = c / sqrt(k m L^2), equal dampers (beta = 1)
PARADOX_ZETA, PARADOX_BETA = 0.01, 1.0
#: loads of the paradox runs: fractions of the damped flutter load, and of Ziegler's load
PARADOX_RATIOS = (0.98, 1.02)
PARADOX_ZIEGLER_RATIO = 0.99
#: damping of the free-decay and limit-cycle runs
DECAY_ZETA, CYCLE_ZETA = 0.05, 0.1


def damped_column(zeta: float, beta: float = 1.0, base: ColumnParams = DEFAULT_COLUMN
                  ) -> ColumnParams:
    """``base`` with c1 = zeta sqrt(k m L^2), c2 = beta c1."""
    c = zeta * base.damping_scale
    return base.with_(c1=c, c2=beta * c)


# -- measurements -------------------------------------------------------------------------
@dataclass(frozen=True)
class ModeFit:
    """Eigenvalues fitted from a run: s (1/s, upper half plane, ascending frequency),
    residual (rms of y_{n+1} - Phi y_n relative to rms y: ~0 for linear motion)."""

    s: tuple[complex, ...]
    residual: float

    @property
    def growth_rates(self) -> tuple[float, ...]:
        return tuple(z.real for z in self.s)

    @property
    def frequencies(self) -> tuple[float, ...]:
        return tuple(z.imag for z in self.s)


def fit_modes(t, y) -> ModeFit:
    """Eigenvalues of the least-squares one-step map of y (n, 4) on the uniform grid t."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    h = float(t[1] - t[0])
    if not np.allclose(np.diff(t), h, rtol=1e-9, atol=0.0):
        raise ValueError("fit_modes needs a uniform grid")
    # scale the rates to the angles' size so the least squares is balanced
    scale = np.array([1.0, 1.0, 1.0, 1.0])
    rms = np.sqrt(np.mean(y * y, axis=0))
    scale[2:] = rms[:2].mean() / max(rms[2:].mean(), 1e-300)
    Y = y * scale
    X0, X1 = Y[:-1], Y[1:]
    sol, *_ = np.linalg.lstsq(X0, X1, rcond=None)          # X1 ~ X0 @ sol
    residual = float(np.sqrt(np.mean((X1 - X0 @ sol) ** 2)) / np.sqrt(np.mean(X1 ** 2)))
    z = np.linalg.eigvals(sol.T)
    s = np.log(z.astype(complex)) / h
    up = sorted((complex(v) for v in s if v.imag > 0), key=lambda v: v.imag)
    return ModeFit(tuple(up), residual)


def logarithmic_decrement(s: complex) -> float:
    """delta = ln(x_n / x_{n+1}) over one period = -2 pi Re s / Im s."""
    return -2.0 * math.pi * s.real / s.imag


def match_modes(fitted, linear) -> list[tuple[complex, complex]]:
    """Pair each linear eigenvalue (upper half plane) with the nearest fitted one."""
    out = []
    for s_lin in linear:
        s_fit = min(fitted, key=lambda z: abs(z - s_lin))
        out.append((s_fit, s_lin))
    return out


def linear_upper_eigenvalues(params: ColumnParams) -> list[complex]:
    s = ds.eigenvalues(params)
    return sorted((complex(z) for z in s if z.imag > 0), key=lambda z: z.imag)


# -- the cases ------------------------------------------------------------------------------
def free_decay_case(amplitude: float = 1e-3) -> tuple[ColumnParams, ColumnState]:
    """F = 0, the default column with equal dampers zeta = DECAY_ZETA, q0 = (a, 0): both modes
    excited (the second angle at rest makes the initial state a mix of the two)."""
    return damped_column(DECAY_ZETA), ColumnState(q=(amplitude, 0.0))


def flutter_mode_state(params: ColumnParams, amplitude: float) -> ColumnState:
    """Initial state on the least stable linear mode, max |q_j| = amplitude: q = Re v,
    q' = Re(s v) of its eigenvector v, so the other pair is (nearly) not excited."""
    A = ds.state_matrix(params)
    s, V = np.linalg.eig(A)
    i = int(np.argmax(s.real + 1e-12 * np.abs(s.imag)))
    v = V[:, i]
    v = v / v[np.argmax(np.abs(v[:2]))]               # real largest angle component
    y = (v * amplitude).real
    return ColumnState(q=(y[0], y[1]), qdot=(y[2], y[3]))


def paradox_cases(base: ColumnParams | None = None) -> list[dict]:
    """The headline loads: 0.98x and 1.02x the damped flutter load of the weightless column
    with zeta = 0.01, beta = 1, and 0.99x Ziegler's (undamped) load."""
    col = damped_column(PARADOX_ZETA, PARADOX_BETA,
                        DEFAULT_COLUMN.with_(g=0.0) if base is None else base)
    Fc = ds.flutter_load(col)
    Fz = ds.flutter_load(col.with_(c1=0.0, c2=0.0))
    out = [{"name": f"paradox_{round(100 * r):03d}_fc", "params": col.with_(F=r * Fc),
            "ratio_to_damped": r, "ratio_to_ziegler": r * Fc / Fz} for r in PARADOX_RATIOS]
    F = PARADOX_ZIEGLER_RATIO * Fz
    out.append({"name": f"paradox_{round(100 * PARADOX_ZIEGLER_RATIO):03d}_fz",
                "params": col.with_(F=F), "ratio_to_damped": F / Fc,
                "ratio_to_ziegler": PARADOX_ZIEGLER_RATIO})
    return out


# -- runs ---------------------------------------------------------------------------------
#: output grid of every damped run (s): 0.04 rad of the lower and 0.18 rad of the upper mode
#: per sample, fine for the one-step fit and the late-window measures
DT_OUT = 0.01
#: tight settings of the analytic models here (their own error ~1e-11, far below any engine)
ANALYTIC_SETTINGS = {"rtol": 1e-12, "atol": 1e-14}


def run_on_grid(simulator: str, params: ColumnParams, state0: ColumnState, t_end: float,
                max_angle: float = 3.0, settings: dict | None = None):
    """Run ``simulator`` (model or engine, its default step/tolerance unless ``settings``) and
    return (trajectory, t, y) with t, y on the DT_OUT grid (fixed-step engines: every
    DT_OUT / dt-th step, their own samples; others: their output grid = DT_OUT)."""
    from crossval.simulators import simulate
    from models.engines import ENGINES, get_engine
    from models.settings import RunSettings

    kw = dict(settings or {})
    if simulator not in ENGINES:
        kw = {**ANALYTIC_SETTINGS, **kw}
        kw.setdefault("dt", DT_OUT)
    elif get_engine(simulator)().step_kind == "fixed":
        kw.setdefault("dt", get_engine(simulator).default_dt)
    else:
        kw.setdefault("dt", DT_OUT)
    if simulator not in ENGINES and set(kw) <= {"rtol", "atol", "dt"}:
        # the analytic models through the batch path (numba DOP853, the same algorithm as
        # solve_ivp's, compiled: the long limit-cycle runs cost ~20x less)
        from reference.batch import integrate_batch
        grid = np.arange(int(round(t_end / kw["dt"])) + 1) * kw["dt"]
        res = integrate_batch(simulator, params, state0, grid, rtol=kw["rtol"], atol=kw["atol"],
                              max_angle=max_angle)
        traj = res.trajectory(0)
        return traj, traj.t, traj.y
    traj = simulate(simulator, params, state0, RunSettings(t_end=t_end, max_angle=max_angle, **kw))
    stride = max(1, int(round(DT_OUT / kw["dt"])))
    return traj, traj.t[::stride], traj.y[::stride]


def free_decay(simulator: str, amplitude: float = 1e-3, t_end: float = 10.0,
               settings: dict | None = None) -> dict:
    """Damped free decay at F = 0 (``free_decay_case``): the fitted eigenvalues of both modes
    against the linear ones, with logarithmic decrements and frequencies."""
    params, state0 = free_decay_case(amplitude)
    traj, t, y = run_on_grid(simulator, params, state0, t_end, settings=settings)
    out = {"simulator": simulator, "status": traj.status, "message": traj.message,
           "zeta": DECAY_ZETA, "amplitude": amplitude, "t_end": t_end,
           "settings": {k: v for k, v in traj.settings.items() if isinstance(v, (int, float, str))},
           "modes": []}
    if not traj.ok:
        return out
    fit = fit_modes(t, y)
    out["fit_residual"] = fit.residual
    for s_fit, s_lin in match_modes(fit.s, linear_upper_eigenvalues(params)):
        out["modes"].append({
            "s": [s_fit.real, s_fit.imag], "s_linear": [s_lin.real, s_lin.imag],
            "error": abs(s_fit - s_lin),
            "decrement": logarithmic_decrement(s_fit),
            "decrement_linear": logarithmic_decrement(s_lin),
            "frequency": s_fit.imag, "frequency_linear": s_lin.imag})
    return out


def paradox_run(simulator: str, case: dict, amplitude: float = 1e-3, t_end: float = 30.0,
                settings: dict | None = None) -> dict:
    """Growth rate of the least stable mode at one paradox load: started on that linear mode
    (``flutter_mode_state``), measured by the one-step fit (``fit_modes``) and, independently,
    by the runner's peak fit (``crossval.cases.measure_growth`` over the whole run)."""
    from crossval.cases import measure_growth

    params = case["params"]
    state0 = flutter_mode_state(params, amplitude)
    traj, t, y = run_on_grid(simulator, params, state0, t_end, settings=settings)
    lin = linear_upper_eigenvalues(params)
    s_lin = max(lin, key=lambda z: z.real)
    out = {"simulator": simulator, "case": case["name"], "F": params.F,
           "ratio_to_damped": case["ratio_to_damped"], "ratio_to_ziegler": case["ratio_to_ziegler"],
           "status": traj.status, "message": traj.message, "t_end": t_end,
           "sigma_linear": s_lin.real, "omega_linear": s_lin.imag,
           "sigma": None, "sigma_peaks": None,
           "label": f"F/F_c = {case['ratio_to_damped']:.3f}\nF/F_Z = {case['ratio_to_ziegler']:.3f}"}
    if not traj.ok:
        return out
    fit = fit_modes(t, y)
    s_fit = min(fit.s, key=lambda z: abs(z - s_lin))
    growth = measure_growth(t, y[:, :2], amplitude, (0.0, 10.0))
    out.update(sigma=s_fit.real, omega=s_fit.imag, fit_residual=fit.residual,
               sigma_peaks=growth["measured"])
    return out


# -- the post-flutter limit cycle -------------------------------------------------------------
#: loads of the limit-cycle runs, dF = F / F_c - 1 above the damped flutter load F_c of the
#: default column (g on) with equal dampers zeta = CYCLE_ZETA: the engines run the three
#: largest (their runs must settle: the approach to the cycle goes as exp(-2 sigma t));
#: the analytic models also the smaller ones, which show the Hopf law A ~ dF^(1/2)
CYCLE_DF_ENGINES = (0.05, 0.1, 0.2)
CYCLE_DF_MODELS = (0.01, 0.02, 0.05, 0.1, 0.2)
#: initial amplitudes relative to the exact cycle's (q1, q2) amplitudes: inside and outside
CYCLE_STARTS = {"inside": 0.5, "outside": 1.5}
#: settling: the last CYCLE_LATE_FRACTION of the run is the late window
CYCLE_LATE_FRACTION = 0.2
CYCLE_MIN_T_END = 100.0


def cycle_column() -> ColumnParams:
    return damped_column(CYCLE_ZETA)


def cycle_t_end(params: ColumnParams) -> float:
    """Run length (s) for a run started at half or 1.5 x the cycle amplitude to settle within
    ~1e-4: the distance to a stable cycle born in a supercritical Hopf bifurcation shrinks as
    exp(-2 sigma t) near onset (sigma the linear growth rate at that load), so
    ln(0.5 / 1e-4) / (2 sigma) ~ 4.3 / sigma, plus the late window (20 % of the run)."""
    sigma = max(ds.modal_summary(params).growth_rates)
    t = math.ceil(4.3 / sigma / (1.0 - CYCLE_LATE_FRACTION) / 10.0) * 10.0
    # far from onset the approach is slower than 2 sigma (measured at dF = 0.2: not settled to
    # 1e-3 after 40 s): at least CYCLE_MIN_T_END
    return float(min(1500.0, max(CYCLE_MIN_T_END, t)))


def cycle_measure(t, q, t_end: float, late_fraction: float = CYCLE_LATE_FRACTION) -> dict:
    """Late-window measures of one run, t (n,), q (n, 2) (``crossval.postflutter``): amplitude
    of q1 and q2, amplitude band of q2, stationarity of q2, period (2 pi / the frequency of
    q1), over the last ``late_fraction`` of [0, t_end]."""
    from crossval.metrics import frequency_estimate
    from crossval.postflutter import amplitude_band, late_window, stationarity, window_amplitude

    w = late_window(t_end, late_fraction)
    amp = window_amplitude(t, q, w)
    band = amplitude_band(t, q[:, 1], w)
    m = w.mask(t)
    omega, _ = frequency_estimate(t[m], q[m, 0])
    return {"amplitude": [float(amp[0]), float(amp[1])], "band_q2": band.as_dict(),
            "stationarity_q2": stationarity(t, q[:, 1], w), "window": w.as_list(),
            "period": float(2.0 * math.pi / omega) if omega > 0 else None}


def cycle_run(simulator: str, dF: float, q0: tuple[float, float], t_end: float | None = None,
              settings: dict | None = None) -> dict:
    """One limit-cycle run at F = (1 + dF) F_c from rest at angles q0."""
    col = cycle_column()
    Fc = ds.flutter_load(col)
    params = col.with_(F=(1.0 + dF) * Fc)
    t_end = cycle_t_end(params) if t_end is None else t_end
    traj, t, y = run_on_grid(simulator, params, ColumnState(q=tuple(q0)), t_end,
                             settings=settings)
    out = {"simulator": simulator, "dF": dF, "F": params.F, "F_c": Fc, "q0": list(q0),
           "t_end": t_end, "status": traj.status, "message": traj.message}
    if traj.ok:
        out.update(cycle_measure(t, y[:, :2], t_end))
    return out


def critical_envelope(simulator: str = "exact", amplitude: float = 0.1, t_end: float = 400.0,
                      settings: dict | None = None) -> dict:
    """Hopf classification at the critical load F = F_c itself, where the linear growth rate is
    zero and the cubic terms alone decide: on the centre manifold the amplitude obeys
    a' = l1 a^3, so a supercritical bifurcation (l1 < 0, a stable cycle for F > F_c) makes the
    envelope DECAY algebraically, 1/a^2 = 1/a0^2 - 2 l1 t (linear in t), and a subcritical one
    (l1 > 0) makes it grow. Returns the half-period peaks of q2 and the fitted l1 (1/(rad^2 s))."""
    from crossval.metrics import half_period_peaks

    col = cycle_column()
    params = col.with_(F=ds.flutter_load(col))
    state0 = flutter_mode_state(params, amplitude)
    traj, t, y = run_on_grid(simulator, params, state0, t_end, settings=settings)
    out = {"simulator": simulator, "F": params.F, "amplitude0": amplitude, "t_end": t_end,
           "status": traj.status, "l1": None}
    if not traj.ok:
        return out
    tp, peaks = half_period_peaks(t, y[:, 1])
    slope, intercept = np.polyfit(tp, 1.0 / peaks**2, 1)
    resid = np.max(np.abs(1.0 / peaks**2 - (slope * tp + intercept))) / np.max(1.0 / peaks**2)
    out.update(l1=float(-slope / 2.0), fit_residual=float(resid),
               peak_first=float(peaks[0]), peak_last=float(peaks[-1]),
               hopf="supercritical" if slope > 0 else "subcritical")
    return out


def cycle_starts(dF: float) -> dict[str, tuple[float, float]]:
    """Initial angles inside and outside the cycle at dF: CYCLE_STARTS x the exact model's
    cycle amplitudes (q1, q2), that cycle found from a small start (0.02, 0.02) rad run until
    it settles (growth ln(A / 0.02) / sigma plus ``cycle_t_end``)."""
    col = cycle_column()
    params = col.with_(F=(1.0 + dF) * ds.flutter_load(col))
    sigma = max(ds.modal_summary(params).growth_rates)
    t_end = cycle_t_end(params) + math.ceil(math.log(1.5 / 0.02) / sigma / 10.0) * 10.0
    ref = cycle_run("exact", dF, (0.02, 0.02), t_end=t_end)
    if ref["status"] != "ok":
        raise RuntimeError(f"exact cycle at dF = {dF}: {ref['status']} {ref['message']}")
    a1, a2 = ref["amplitude"]
    return {name: (f * a1, f * a2) for name, f in CYCLE_STARTS.items()}


def limit_cycle_study(simulators, dFs, settings: dict | None = None) -> list[dict]:
    """Every simulator at every dF from inside and from outside; one row per run, plus the
    attracting test (``crossval.postflutter.attracting_test`` on the two late-window bands of
    q2, tolerance 1e-3: a settled cycle's band has depth < 1e-3) per simulator and dF."""
    from crossval.postflutter import Band, attracting_test

    rows = []
    for dF in dFs:
        starts = cycle_starts(dF)
        for sim in simulators:
            runs = {name: cycle_run(sim, dF, q0, settings=(settings or {}).get(sim))
                    for name, q0 in starts.items()}
            ok = all(r["status"] == "ok" for r in runs.values())
            test = None
            if ok:
                test = attracting_test([Band(r["band_q2"]["low"], r["band_q2"]["high"],
                                             r["band_q2"]["n_peaks"]) for r in runs.values()],
                                       tol=1e-3).as_dict()
            rows.append({"simulator": sim, "dF": dF, "runs": runs, "attracting": test})
    return rows


# -- tables of runs of their own (the slow tests; the suite's are the [damping] study's) --
def refined_settings(simulator: str) -> tuple[dict, float]:
    """(settings, factor) of the refined run of the error bar: a fixed-step engine at half its
    step (error ~ h^p: bar = |x(h) - x(h/2)| / (2^p - 1)), an adaptive simulator at a tenth of
    its tolerance, bar = |x - x(rtol/10)| itself: at rtol 1e-12 the tolerance proportionality
    (which would give / 9) no longer holds -- measured for Exudyn's DOPRI5 in the paradox runs,
    whose error at 1e-12 is ~ the whole difference to 1e-13 -- so no factor is claimed."""
    from models.engines import ENGINES, get_engine
    if simulator in ENGINES:
        eng = get_engine(simulator)()          # an instance: order and step kind per integrator
        if eng.step_kind == "fixed":
            return {"dt": eng.small_amplitude_settings.get("dt", eng.default_dt) / 2.0}, \
                1.0 / (2.0 ** eng.order - 1.0)
        return {"rtol": eng.small_amplitude_settings.get("rtol", eng.default_rtol) / 10.0}, 1.0
    return {"rtol": ANALYTIC_SETTINGS["rtol"] / 10.0, "atol": ANALYTIC_SETTINGS["atol"] / 10.0}, 1.0


class _SmallAmplitudeSettings:
    """``.get(simulator, default)``: an engine's ``small_amplitude_settings`` (engine class
    data; only that engine's module is imported), or ``default`` for an engine that declares
    none and for the analytic models. The paradox and decay runs start at 1e-3 rad."""

    def get(self, simulator: str, default=None):
        from models.engines import ENGINES, get_engine
        if simulator in ENGINES:
            settings = get_engine(simulator).small_amplitude_settings
            if settings:
                return dict(settings)
        return default


#: settings of the paradox runs (absent: the simulator's defaults), from the engines' class data
PARADOX_SETTINGS = _SmallAmplitudeSettings()


def paradox_table(simulators, error_bars: bool = True) -> list[dict]:
    """Every simulator at every paradox load: measured sigma, linear sigma, and the error bar
    (refined run, ``refined_settings``; plus the amplitude effect |sigma_exact - sigma_lin|)."""
    rows = []
    for case in paradox_cases():
        t_end = 30.0 if case["ratio_to_ziegler"] < 0.95 else 8.0
        ref = paradox_run("exact", case, t_end=t_end)
        amp_effect = abs(ref["sigma"] - ref["sigma_linear"])
        for sim in simulators:
            r = paradox_run(sim, case, t_end=t_end, settings=PARADOX_SETTINGS.get(sim))
            if error_bars and r["status"] == "ok":
                fine, factor = refined_settings(sim)
                r2 = paradox_run(sim, case, t_end=t_end, settings={**PARADOX_SETTINGS.get(sim, {}), **fine})
                r["error_bar"] = (abs(r["sigma"] - r2["sigma"]) * factor + amp_effect
                                  if r2["status"] == "ok" else None)
                r["refined"] = fine
            rows.append(r)
    return rows


def format_paradox(rows) -> str:
    lines = ["load (F/F_c, F/F_Z)   simulator     sigma (1/s)      linear (1/s)     error bar   "
             "sigma_peaks"]
    for r in rows:
        bar = r.get("error_bar")
        lines.append(f"{r['ratio_to_damped']:.3f}, {r['ratio_to_ziegler']:.3f}   {r['simulator']:<12}  "
                     f"{r['sigma'] if r['sigma'] is not None else float('nan'):+.6e}  "
                     f"{r['sigma_linear']:+.6e}  {bar if bar is not None else float('nan'):9.2e}   "
                     f"{r['sigma_peaks'] if r['sigma_peaks'] is not None else float('nan'):+.6e}")
    return "\n".join(lines)


def format_decay(rows) -> str:
    lines = ["simulator     mode  omega (rad/s)   linear        decrement     linear        |ds| (1/s)"]
    for r in rows:
        for i, m in enumerate(r["modes"]):
            lines.append(f"{r['simulator']:<12}  {i + 1}     {m['frequency']:.9f}   "
                         f"{m['frequency_linear']:.9f}   {m['decrement']:.9f}   "
                         f"{m['decrement_linear']:.9f}   {m['error']:.2e}")
    return "\n".join(lines)


def format_cycles(rows) -> str:
    lines = ["dF      simulator     A(q1) in / out (rad)     A(q2) in / out (rad)     period (s)  attracting"]
    for r in rows:
        i, o = r["runs"]["inside"], r["runs"]["outside"]
        if i["status"] != "ok" or o["status"] != "ok":
            lines.append(f"{r['dF']:<6}  {r['simulator']:<12}  {i['status']} / {o['status']}")
            continue
        lines.append(f"{r['dF']:<6}  {r['simulator']:<12}  {i['amplitude'][0]:.6f} / {o['amplitude'][0]:.6f}"
                     f"      {i['amplitude'][1]:.6f} / {o['amplitude'][1]:.6f}      "
                     f"{i['period']:.6f}    {r['attracting']['attracting']}")
    return "\n".join(lines)


# -- golden figures of the damped column --------------------------------------------------------
#: the ``damped`` group of ``crossval golden`` (``crossval.golden_groups`` writes its file)
#: takes these figures.

#: the damped suite's cases of the fast golden figures, and the simulators they run
GOLDEN_CASES = ("decay_z005", "paradox_098_fc", "paradox_102_fc", "paradox_099_fz")
GOLDEN_SIMULATORS = ("exact", "paper")


def golden_suite():
    """The damped suite (``crossval/suites/damped.toml``) cut to its free-decay and paradox
    cases (``GOLDEN_CASES``) run by ``GOLDEN_SIMULATORS`` only, with its ``[damping]`` study
    measuring them: the same case definitions as the committed damped results."""
    import dataclasses

    from crossval.suite import load_suite
    suite = load_suite("damped")
    cases = tuple(dataclasses.replace(
        c, simulators=GOLDEN_SIMULATORS,
        settings={k: v for k, v in c.settings.items() if k in GOLDEN_SIMULATORS})
        for c in suite.cases if c.name in GOLDEN_CASES)
    spec = suite.studies["damping"]
    config = {k: v for k, v in spec.config.items() if k in ("decay", "paradox")}
    config["map_betas"] = 2                      # the figure's map is no golden figure
    return dataclasses.replace(suite, name="damped_golden", cases=cases, checks=(),
                               studies={"damping": dataclasses.replace(spec, config=config)})


def golden_study():
    """The ``[damping]`` study's stored result (``crossval.studies.damping.DampingStudy``,
    read back from its results folder) of ``golden_suite()``, run in a temporary folder."""
    import tempfile
    from pathlib import Path

    from crossval.results import load_results
    from crossval.runner import run_suite
    with tempfile.TemporaryDirectory(prefix="crossval-damped-golden-") as tmp:
        outcome = run_suite(golden_suite(), Path(tmp) / "results", jobs=1, progress=False,
                            executor="serial")
        if outcome.failed_studies or outcome.failed_cases:
            raise RuntimeError(f"golden damped suite: failed {outcome.failed_cases} "
                               f"{outcome.failed_studies}")
        return load_results(Path(tmp) / "results").studies["damping"]


def golden_figures(slow: bool = False) -> dict[str, dict]:
    """id -> {"value", "rel", "abs", "reason", "slow"}: the damped column's regression figures:
    closed-form stability figures, the free-decay and paradox figures as the ``[damping]``
    study stores them for the damped suite's own cases (``golden_study``); ``slow`` adds the
    limit-cycle and Hopf figures (long runs of their own)."""
    g0 = DEFAULT_COLUMN.with_(g=0.0)
    out: dict[str, dict] = {}

    def put(key, value, rel, reason, slow_=False, abs_=0.0):
        out[key] = {"value": value, "rel": rel, "abs": abs_, "reason": reason, "slow": slow_}

    closed = ("closed-form rational expression in double precision: round-off ~1e-16; "
              "rel 1e-12 leaves 1e4 of margin, while a changed coefficient moves it by percents")
    put("stability/limit/beta1_g0", ds.vanishing_damping_limit(1.0, 0.0), 1e-12, closed)
    put("stability/limit/beta0.3_g0", ds.vanishing_damping_limit(0.3, 0.0), 1e-12, closed)
    put("stability/limit/beta1_default_gamma", ds.vanishing_damping_limit(1.0, DEFAULT_COLUMN.gamma),
        1e-12, closed)
    hurwitz = ("Hurwitz root from the matrices (polyfit of a linear H3, brentq polish to 4 eps): "
               "round-off ~1e-15; rel 1e-12")
    put("stability/flutter_load/z0.01_b1_g0", ds.flutter_load(damped_column(0.01, 1.0, g0)),
        1e-12, hurwitz)
    put("stability/flutter_load/z0.1_b1_default", ds.flutter_load(cycle_column()), 1e-12, hurwitz)
    fit = ("one-step fit of an exact DOP853 run at rtol 1e-12 on a 0.01 s grid: the run is "
           "reproducible to ~1e-12 rel, scipy step-selection changes move it by ~1e-10; rel 1e-8 "
           "(a changed damper, e.g. c2 on the absolute rate, moves it by > 1 %)")
    study = golden_study()
    for case in study.decay:
        run = next(r for r in case.runs if r.simulator == "exact")
        for i, m in enumerate(run.modes, start=1):
            put(f"decay/exact/mode{i}/decrement", m.decrement, 1e-8, fit)
            put(f"decay/exact/mode{i}/frequency", m.frequency, 1e-8, fit)
    for case in study.paradox:
        for run in case.runs:
            put(f"paradox/{case.case}/{run.simulator}/sigma", run.sigma, 1e-6,
                "growth rate fitted from a DOP853 run at rtol 1e-12 (reproducible to ~1e-10 rel "
                "of sigma ~ 7e-4 1/s); rel 1e-6")
    if slow:
        cyc = ("late-window amplitude of a run settled to < 1e-4 (DOP853 rtol 1e-12, numba batch "
               "path): reproducible to ~1e-9; rel 1e-6 covers the parabola refinement of the peak "
               "and scipy/numba versions, while Eq. (41)'s own error is ~5 %")
        for sim in ("exact", "paper"):
            starts = cycle_starts(0.05)
            r = cycle_run(sim, 0.05, starts["inside"])
            put(f"cycle/dF0.05/{sim}/amplitude_q2", r["amplitude"][1], 1e-6, cyc, True)
            put(f"cycle/dF0.05/{sim}/period", r["period"], 1e-6, cyc, True)
            h = critical_envelope(sim)
            put(f"hopf/{sim}/l1", h["l1"], 1e-5,
                "slope of 1/peak^2 over 400 s at F = F_c (least squares over ~600 peaks, "
                "reproducible to ~1e-9); rel 1e-5", True)
    return out
