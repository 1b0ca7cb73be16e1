"""Long post-flutter runs of any model or engine, and their measures as one typed result.

``measure(traj, window)`` turns any ``Trajectory`` (an analytic model, an engine, a damped
run) into ``PostFlutterMeasures``. ``run_long`` simulates one long run and
measures it; ``run_long_batch`` does many analytic runs at once through the batch path
(``reference.batch.integrate_batch``: one DOP853 step sequence per member, compiled).

Bounds: every run is bounded at ``SWING_OVER`` = pi rad, a full swing of a bar (it points
straight down). The exact model needs no smaller bound: a bounded post-flutter motion is
never cut short. A truncated model that leaves the bound or blows up (non-finite state) is
reported with status "diverged" and the time, never measured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crossval.postflutter.measures import (Band, Section, Window, amplitude_band,
                                           classify_spectrum, late_window, modulation_frequency,
                                           poincare_section, spectral_lines, stationarity,
                                           window_amplitude)
from models.column import ColumnParams, ColumnState, ParameterError
from models.settings import RunSettings
from models.trajectory import OK, Trajectory

#: rad, the bound of every post-flutter run: a bar swung to the hanging position
SWING_OVER = math.pi
#: s, the output grid of the analytic runs: ~85 samples per period of the flutter mode
#: (omega ~ 7.4 rad/s), so the parabola-refined peaks are good to (omega h)^3 / 9 sqrt 3
#: ~ 2.5e-5 relative
DT_OUT = 0.01
#: DOP853 tolerances of the analytic long runs (the settled amplitude moves by < 1e-4
#: relative between rtol 1e-8 and 1e-12: tests/test_postflutter_runs.py)
RTOL, ATOL = 1e-10, 1e-12


@dataclass(frozen=True)
class PostFlutterMeasures:
    """What one long run settles to, measured over its late window.

    status, message, t_fail : of the run ("ok" | "diverged" | "failed"); a run that did not
                              reach t_end is not measured (the fields below are None)
    window      : the late window (s)
    amplitude   : (2,) rad, max |q1|, max |q2| over the window
    band_q1, band_q2 : amplitude bands (lowest / highest half-period peak) over the window
    frequencies : (k,) rad/s, the spectral lines of q1 over the window, strongest first
    spectrum    : "periodic" | "quasi-periodic" | "broadband" | "no oscillation" (of q1)
    modulation  : rad/s, envelope frequency of q1 (NaN: constant envelope)
    stationarity: relative difference of max |q1| over the two halves of the window
    section     : Poincare section q1 = 0, q1' > 0 over the window
    max_q       : (2,) rad, max |q| over the whole run (any status)
    """

    source: str
    status: str
    message: str
    t_fail: float | None
    window: Window
    max_q: np.ndarray
    amplitude: np.ndarray | None = None
    band_q1: Band | None = None
    band_q2: Band | None = None
    frequencies: np.ndarray | None = None
    spectrum: str | None = None
    modulation: float | None = None
    stationarity: float | None = None
    section: Section | None = None

    @property
    def ok(self) -> bool:
        return self.status == OK

    def as_dict(self, n_frequencies: int = 5) -> dict:
        """Plain JSON-able dict (NaN and unmeasured values as None)."""
        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)
        d = {"source": self.source, "status": self.status, "message": self.message,
             "t_fail": self.t_fail, "window": self.window.as_list(),
             "max_q": {"q1": float(self.max_q[0]), "q2": float(self.max_q[1])}}
        if not self.ok:
            return {**d, "amplitude": None, "frequencies": None}
        return {**d,
                "amplitude": {"q1": float(self.amplitude[0]), "q2": float(self.amplitude[1])},
                "band": {"q1": self.band_q1.as_dict(), "q2": self.band_q2.as_dict()},
                "frequencies": [float(w) for w in self.frequencies[:n_frequencies]],
                "spectrum": self.spectrum, "modulation": num(self.modulation),
                "stationarity": num(self.stationarity), "section_points": len(self.section)}


def check_window(window: Window | None, t_end: float) -> Window:
    """The late window of a run of length t_end: ``late_window`` when None, else ``window``
    checked to lie inside [0, t_end]."""
    if window is None:
        return late_window(t_end)
    if window.t1 > t_end * (1 + 1e-12):
        raise ParameterError("window", window.as_list(), f"must end by t_end = {t_end:g} s")
    return window


def measure(traj: Trajectory, window: Window | None = None,
            t_end: float | None = None) -> PostFlutterMeasures:
    """``PostFlutterMeasures`` of ``traj`` over ``window`` (default: the second half of
    [0, t_end]; t_end defaults to the run's settings["t_end"], else its last sample)."""
    if t_end is None:
        t_end = float((traj.settings or {}).get("t_end") or traj.t[-1])
    window = check_window(window, t_end)
    max_q = np.max(np.abs(traj.q), axis=0) if len(traj.t) else np.zeros(2)
    base = dict(source=traj.source, status=traj.status, message=traj.message,
                t_fail=traj.t_fail, window=window, max_q=max_q)
    if not traj.ok:
        return PostFlutterMeasures(**base)
    q1 = traj.q[:, 0]
    lines = spectral_lines(traj.t, q1, window)
    return PostFlutterMeasures(
        **base,
        amplitude=window_amplitude(traj.t, traj.q, window),
        band_q1=amplitude_band(traj.t, q1, window),
        band_q2=amplitude_band(traj.t, traj.q[:, 1], window),
        frequencies=lines.omega, spectrum=classify_spectrum(lines),
        modulation=modulation_frequency(traj.t, q1, window),
        stationarity=stationarity(traj.t, q1, window),
        section=poincare_section(traj.t, traj.y, window))


# -- running ----------------------------------------------------------------------
def run_long(name: str, params: ColumnParams, state0: ColumnState, t_end: float, *,
             window: Window | None = None, dt: float | None = None,
             rtol: float | None = None, atol: float | None = None,
             max_angle: float = SWING_OVER, max_steps: int | None = None,
             max_wall_time: float | None = None) -> tuple[Trajectory, PostFlutterMeasures]:
    """One long run of the model or engine ``name`` and its measures (``max_steps``,
    ``max_wall_time``: the run's budgets, as ``RunSettings``).

    Analytic models: DOP853 (``rtol``, ``atol``; defaults RTOL, ATOL) sampled every ``dt``
    (default DT_OUT). Engines: their own step ``dt`` / tolerance ``rtol`` (defaults: the
    engine's), output on the ``dt`` grid (adaptive engines: DT_OUT unless given).
    """
    from crossval.simulators import check_simulator, simulate
    from reference.models import MODELS

    check_simulator(name)
    window = check_window(window, t_end)
    if name in MODELS:
        settings = RunSettings(t_end=t_end, dt=DT_OUT if dt is None else dt,
                               rtol=RTOL if rtol is None else rtol,
                               atol=ATOL if atol is None else atol, max_angle=max_angle,
                               max_steps=max_steps, max_wall_time=max_wall_time)
    else:
        from models.engines import get_engine
        kind = get_engine(name).step_kind
        settings = RunSettings(t_end=t_end, dt=DT_OUT if dt is None and kind == "adaptive" else dt,
                               rtol=rtol, atol=atol, max_angle=max_angle,
                               max_steps=max_steps, max_wall_time=max_wall_time)
    traj = simulate(name, params, state0, settings)
    return traj, measure(traj, window)


def run_long_batch(models, params, states, t_end: float, *, dt: float = DT_OUT,
                   rtol=RTOL, atol=ATOL, max_angle: float = SWING_OVER) -> list[Trajectory]:
    """Many analytic long runs at once (``reference.batch.integrate_batch``, arguments as
    there, broadcast); the Trajectory of each member, in order."""
    from reference.batch import integrate_batch

    grid = RunSettings(t_end=t_end, dt=dt).output_grid()
    res = integrate_batch(models, params, states, grid, rtol=rtol, atol=atol, max_angle=max_angle)
    return [res.trajectory(i) for i in range(len(res))]


# -- an engine's error bar from a step refinement ----------------------------------------
#: the coarse run of a refinement: 2 x the step of a fixed-step engine, 100 x the tolerance
#: of an adaptive one (their declared orders are in dt and in rtol)
REFINE_DT, REFINE_RTOL = 2.0, 100.0


@dataclass(frozen=True)
class RefinedAmplitude:
    """Settled amplitude of an engine at its default step and at a coarser one.

    fine, coarse : the two runs' ``PostFlutterMeasures``
    amplitude    : (2,) rad, the fine run's (q1, q2)
    error_bar    : (2,) rad, |A_coarse - A_fine|: for an engine of order p in its step the
                   fine run's own error is ~|A_coarse - A_fine| / (2^p - 1) (fixed step) or
                   / (100^p - 1) (tolerance), so the bar is conservative by that factor
    settings     : the fine and coarse steps / tolerances
    """

    fine: PostFlutterMeasures
    coarse: PostFlutterMeasures
    settings: dict

    @property
    def ok(self) -> bool:
        return self.fine.ok and self.coarse.ok

    @property
    def amplitude(self) -> np.ndarray:
        return self.fine.amplitude

    @property
    def error_bar(self) -> np.ndarray:
        return np.abs(self.coarse.amplitude - self.fine.amplitude)

    def as_dict(self) -> dict:
        d = {"settings": self.settings, "fine": self.fine.as_dict(),
             "coarse": self.coarse.as_dict(), "ok": self.ok}
        if self.ok:
            d["amplitude"] = {"q1": float(self.amplitude[0]), "q2": float(self.amplitude[1])}
            d["error_bar"] = {"q1": float(self.error_bar[0]), "q2": float(self.error_bar[1])}
        return d


def refinement_settings(name: str) -> tuple[dict, dict]:
    """(fine, coarse) keyword settings of ``run_long`` for the engine ``name``: its default
    step (fixed) or tolerance (adaptive), and REFINE_DT x / REFINE_RTOL x that."""
    from models.engines import get_engine

    cls = get_engine(name)
    if cls.step_kind == "fixed":
        return {"dt": cls.default_dt}, {"dt": REFINE_DT * cls.default_dt}
    return {"rtol": cls.default_rtol}, {"rtol": REFINE_RTOL * cls.default_rtol}


def refined_amplitude(name: str, params: ColumnParams, state0: ColumnState, t_end: float,
                      window: Window | None = None,
                      settings: tuple[dict, dict] | None = None) -> RefinedAmplitude:
    """The engine's settled amplitude with its error bar from a step refinement between the
    (fine, coarse) ``run_long`` settings ``settings`` (default ``refinement_settings``)."""
    fine_kw, coarse_kw = settings or refinement_settings(name)
    _, fine = run_long(name, params, state0, t_end, window=window, **fine_kw)
    _, coarse = run_long(name, params, state0, t_end, window=window, **coarse_kw)
    return RefinedAmplitude(fine, coarse, {"fine": fine_kw, "coarse": coarse_kw})
