"""Comparison metrics of two trajectories, and the signal measures they are built from.

Pure numerics: no plotting, no I/O. Every function works on plain arrays or on
``models.trajectory.Trajectory`` objects.

Conventions
-----------
* Zero crossings are crossings of the straight-column equilibrium q = 0, located by
  linear interpolation between the two bracketing samples.
* A *peak* is the largest |x| inside one complete half-period (between two successive
  zero crossings), refined by the vertex of the parabola through the largest sample and
  its two neighbours. Incomplete half-periods at either end are not used (their largest
  sample may sit on the edge of the record, not on a peak).
* A quantity that is undefined for the data (no oscillation, zero reference amplitude,
  too short a record) is returned as NaN; the trajectories themselves never hold NaN.

Metric names returned by ``compare`` (the names of ``metrics.csv``)
--------------------------------------------------------------------
max_err (rad), rms_err (rad), rel_max_err (-), err_growth (1/s), freq_a, freq_b (rad/s),
freq_shift_rel (-), amp_a, amp_b (rad), amp_diff_rel (-), t_compared (s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.stats import linregress

from models.column import ParameterError, check_real
from models.trajectory import Trajectory

#: the metric names of ``compare`` with their units, in the order reports list them
METRIC_UNITS: dict[str, str] = {
    "max_err": "rad",
    "rms_err": "rad",
    "rel_max_err": "-",
    "err_growth": "1/s",
    "freq_a": "rad/s",
    "freq_b": "rad/s",
    "freq_shift_rel": "-",
    "amp_a": "rad",
    "amp_b": "rad",
    "amp_diff_rel": "-",
    "t_compared": "s",
}
METRIC_NAMES: tuple[str, ...] = tuple(METRIC_UNITS)

#: errors below ROUNDOFF_FLOOR * (reference amplitude) are treated as round-off by the
#: error-growth fit (64 eps ~ 1.4e-14 relative: a few ulps per angle, accumulated)
ROUNDOFF_FLOOR = 64.0 * np.finfo(float).eps


# -- resampling -----------------------------------------------------------------
@dataclass(frozen=True)
class Resampled:
    """q, qdot of one trajectory on the part of a grid inside the trajectory's own span."""

    t: np.ndarray        # (n,) s, the grid points within [traj.t[0], traj.t[-1]]
    q: np.ndarray        # (n, 2) rad
    qdot: np.ndarray     # (n, 2) rad/s
    source: str
    status: str

    @property
    def t_compared(self) -> float:
        """Length (s) of the resampled span; shorter than asked for when the run stopped early."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0


def _strictly_increasing(t, *arrays):
    """Drop samples whose time repeats an earlier one (keep the last of equal times)."""
    t = np.asarray(t, dtype=float)
    keep = np.append(np.diff(t) > 0, True)
    return (t[keep],) + tuple(np.asarray(a)[keep] for a in arrays)


def resample(traj: Trajectory, t_grid) -> Resampled:
    """Evaluate ``traj`` on the points of ``t_grid`` inside its own time span.

    Cubic Hermite interpolation through the samples of q with slopes qdot
    (``scipy.interpolate.CubicHermiteSpline``): exact for cubic polynomials, error
    O(h^4) for smooth motion. Grid points outside [t[0], t[-1]] are dropped, never
    extrapolated, so a failed (shorter) run is compared on its own span only.
    """
    t_grid = np.asarray(t_grid, dtype=float)
    if t_grid.ndim != 1 or len(t_grid) == 0 or not np.all(np.isfinite(t_grid)):
        raise ParameterError("t_grid", t_grid, "must be a non-empty 1-D array of finite times (s)")
    if np.any(np.diff(t_grid) <= 0):
        raise ParameterError("t_grid", "(non-increasing)", "must be strictly increasing")
    t, q, qd = _strictly_increasing(traj.t, traj.q, traj.qdot)
    inside = (t_grid >= t[0]) & (t_grid <= t[-1])
    tg = t_grid[inside]
    if len(t) == 1:
        n = len(tg)
        return Resampled(tg, np.repeat(q, n, axis=0), np.repeat(qd, n, axis=0),
                         traj.source, traj.status)
    q_spline = CubicHermiteSpline(t, q, qd, axis=0, extrapolate=False)
    q_out = q_spline(tg)
    # the rates: derivative of the same interpolant (equal to qdot at the nodes)
    qd_out = q_spline.derivative()(tg)
    return Resampled(tg, q_out, qd_out, traj.source, traj.status)


def common_grid(trajs: Sequence[Trajectory], dt: float) -> np.ndarray:
    """Uniform grid of step ``dt`` (s) over the time span all ``trajs`` cover (end included)."""
    dt_checked = check_real("dt", dt, lower=0.0, unit="s")
    if not trajs:
        raise ParameterError("trajs", trajs, "must hold at least one trajectory")
    start = max(float(tr.t[0]) for tr in trajs)
    end = min(float(tr.t[-1]) for tr in trajs)
    if end < start:
        raise ParameterError("trajs", [tr.source for tr in trajs],
                             "must overlap in time (their spans are disjoint)")
    n = int(math.floor((end - start) / dt_checked + 1e-9))
    grid = start + np.arange(n + 1) * dt_checked
    if end - grid[-1] > 1e-12 * max(1.0, abs(end)):
        grid = np.append(grid, end)
    return grid


# -- signal measures ------------------------------------------------------------
def zero_crossings(t, x) -> np.ndarray:
    """Times (s) where x changes sign, by linear interpolation between the bracketing samples.

    A crossing lies between samples i, i+1 when x_i < 0 <= x_{i+1} or x_i >= 0 > x_{i+1};
    t_c = t_i - x_i (t_{i+1} - t_i) / (x_{i+1} - x_i).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    up = (x[:-1] < 0) & (x[1:] >= 0)
    down = (x[:-1] >= 0) & (x[1:] < 0)
    i = np.flatnonzero(up | down)
    return t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])


def spectral_frequency(t, x) -> float:
    """Dominant angular frequency (rad/s) from the peak of the Hann-windowed spectrum.

    x is first interpolated linearly onto a uniform grid of the same number of samples
    (if it is not uniform already), its mean removed; the peak bin k of |FFT| is refined
    by a parabola through the log magnitudes of bins k-1, k, k+1 (Gaussian interpolation):
    omega = 2 pi (k + delta) / (n dt). Resolution is set by the record length: use only
    when the zero-crossing estimate is not available. NaN for a constant signal.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    n = len(t)
    if n < 4 or t[-1] <= t[0]:
        return math.nan
    tu = np.linspace(t[0], t[-1], n)
    xu = np.interp(tu, t, x) if not np.allclose(np.diff(t), tu[1] - tu[0], rtol=1e-9) else x
    xu = xu - xu.mean()
    mag = np.abs(np.fft.rfft(xu * np.hanning(n)))
    if not np.any(mag[1:] > 0):
        return math.nan
    k = 1 + int(np.argmax(mag[1:]))
    delta = 0.0
    if 1 <= k - 1 and k + 1 < len(mag) and mag[k - 1] > 0 and mag[k + 1] > 0:
        lm, l0, lp = np.log(mag[k - 1]), np.log(mag[k]), np.log(mag[k + 1])
        den = lm - 2.0 * l0 + lp
        if den < 0:
            delta = 0.5 * (lm - lp) / den
    dt = tu[1] - tu[0]
    return float(2.0 * np.pi * (k + delta) / (n * dt))


def frequency_estimate(t, x) -> tuple[float, str]:
    """(omega in rad/s, method) of the dominant oscillation of x(t) about zero.

    * "zero_crossings": with >= 3 crossings c_0 < ... < c_n, over the largest whole
      number K of full periods, omega = 2 pi K / (c_2K - c_0) (full periods cancel the
      unequal half-periods of an offset or asymmetric signal);
    * "half_period": with exactly 2 crossings, omega = pi / (c_1 - c_0);
    * "spectral": fewer than 2 crossings, ``spectral_frequency`` (coarse: < 1 period).
    """
    c = zero_crossings(t, x)
    if len(c) >= 3:
        two_k = 2 * ((len(c) - 1) // 2)
        return float(2.0 * np.pi * (two_k // 2) / (c[two_k] - c[0])), "zero_crossings"
    if len(c) == 2:
        return float(np.pi / (c[1] - c[0])), "half_period"
    return spectral_frequency(t, x), "spectral"


def dominant_frequency(t, x) -> float:
    """Dominant angular frequency (rad/s) of x(t); see ``frequency_estimate`` for the method."""
    return frequency_estimate(t, x)[0]


def _parabola_vertex(t3, y3):
    """Vertex (t*, y*) of the parabola through three points; falls back to the middle sample
    when the points are not concave or the vertex leaves [t3[0], t3[2]]."""
    t0, t1, t2 = t3
    y0, y1, y2 = y3
    s0 = (y1 - y0) / (t1 - t0)
    s1 = (y2 - y1) / (t2 - t1)
    c = (s1 - s0) / (t2 - t0)           # second divided difference
    if not c < 0:
        return t1, y1
    ts = 0.5 * (t0 + t1) - s0 / (2.0 * c)
    if not t0 <= ts <= t2:
        return t1, y1
    return ts, y0 + s0 * (ts - t0) + c * (ts - t0) * (ts - t1)


def half_period_peaks(t, x) -> tuple[np.ndarray, np.ndarray]:
    """(times, values) of the peak |x| in every complete half-period (see module docstring).

    Vectorized over the half-periods: the largest sample strictly between two crossings
    (the first one if several are equal), refined by ``_parabola_vertex`` through it and its
    two neighbours when it is not the record's first or last sample -- the same arithmetic
    as a loop over the half-periods, element for element."""
    t = np.asarray(t, dtype=float)
    ax = np.abs(np.asarray(x, dtype=float))
    c = zero_crossings(t, x)
    lo = np.searchsorted(t, c, side="right")    # first sample after each crossing
    hi = np.searchsorted(t, c, side="left")     # first sample at or after each crossing
    i0, i1 = lo[:-1], hi[1:]                     # samples strictly between two crossings
    keep = i1 > i0
    i0, i1 = i0[keep], i1[keep]
    if len(i0) == 0:
        return np.zeros(0), np.zeros(0)
    # the half-periods are disjoint and in order: their maxima by one reduceat over the
    # boundaries [i0_0, i1_0, i0_1, i1_1, ...] (even entries: the half-periods)
    bounds = np.empty(2 * len(i0), dtype=np.intp)
    bounds[0::2], bounds[1::2] = i0, i1
    top = np.maximum.reduceat(np.append(ax, 0.0), bounds)[0::2]
    # the first sample of each half-period that equals its maximum (as np.argmax)
    n_in = i1 - i0
    seg = np.repeat(np.arange(len(i0)), n_in)
    pos = np.arange(n_in.sum()) - np.repeat(np.cumsum(n_in) - n_in, n_in) + np.repeat(i0, n_in)
    at_top = ax[pos] == top[seg]
    _, first = np.unique(seg[at_top], return_index=True)
    i = pos[at_top][first]
    tp, vp = t[i].copy(), ax[i].copy()
    mid = (i > 0) & (i < len(t) - 1)
    j = i[mid]
    t0, t1, t2 = t[j - 1], t[j], t[j + 1]
    y0, y1, y2 = ax[j - 1], ax[j], ax[j + 1]
    s0 = (y1 - y0) / (t1 - t0)
    s1 = (y2 - y1) / (t2 - t1)
    cc = (s1 - s0) / (t2 - t0)                  # second divided difference
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = 0.5 * (t0 + t1) - s0 / (2.0 * cc)
        ok = (cc < 0) & (t0 <= ts) & (ts <= t2)
        ys = y0 + s0 * (ts - t0) + cc * (ts - t0) * (ts - t1)
    tp[mid] = np.where(ok, ts, t1)
    vp[mid] = np.where(ok, ys, y1)
    return tp, vp


def oscillation_amplitude(t, x) -> float:
    """Amplitude (same unit as x): the mean of the peak |x| over the complete half-periods;
    max |x| when there is no complete half-period (fewer than 2 zero crossings)."""
    _, peaks = half_period_peaks(t, x)
    if len(peaks) == 0:
        return float(np.max(np.abs(x))) if len(x) else math.nan
    return float(np.mean(peaks))


def growth_rate(t, x) -> float:
    """Exponential envelope rate sigma (1/s) of an oscillation x ~ exp(sigma t) sin(omega t + phi):
    least-squares slope of log(peak |x|) vs peak time over the successive half-period peaks
    (>= 2 peaks needed, else NaN). Negative for a decaying oscillation."""
    tp, peaks = half_period_peaks(t, x)
    ok = peaks > 0
    tp, peaks = tp[ok], peaks[ok]
    if len(peaks) < 2:
        return math.nan
    if len(peaks) == 2:
        return float((np.log(peaks[1]) - np.log(peaks[0])) / (tp[1] - tp[0]))
    return float(linregress(tp, np.log(peaks)).slope)


def error_growth_rate(t, err, window: float | None, floor: float) -> float:
    """Growth rate (1/s) of an error signal err(t) >= 0: least-squares slope of
    log(max err in each window) vs the window's mid time.

    Windows are consecutive, of length ``window`` (s; one period of the reference, so
    that each window holds one error maximum of an oscillating error), starting at t[0];
    an incomplete last window is dropped. ``window`` None: 8 equal windows over the span.
    Window maxima are clipped from below at ``floor`` (round-off level), so an error that
    sits at round-off gives a slope of 0 instead of fitting noise or log(0).
    NaN when fewer than 2 complete windows fit in the span.
    """
    t = np.asarray(t, dtype=float)
    err = np.asarray(err, dtype=float)
    span = t[-1] - t[0] if len(t) else 0.0
    if span <= 0:
        return math.nan
    if window is None or not np.isfinite(window) or window <= 0:
        window = span / 8.0
    n_win = int(math.floor(span / window * (1 + 1e-12)))
    if n_win < 2:
        return math.nan
    edges = t[0] + window * np.arange(n_win + 1)
    k = np.minimum(((t - t[0]) / window).astype(int), n_win)
    maxima = np.full(n_win, floor, dtype=float)
    np.maximum.at(maxima, k[k < n_win], err[k < n_win])
    mids = 0.5 * (edges[:-1] + edges[1:])
    logs = np.log(np.maximum(maxima, floor))
    if np.ptp(logs) == 0:   # all at the floor (or all equal): no growth, not a round-off slope
        return 0.0
    return float(np.polyfit(mids, logs, 1)[0])


# -- log-log fits ---------------------------------------------------------------
@dataclass(frozen=True)
class LogLogFit:
    """log10 y = slope * log10 x + intercept, by least squares.

    spread: largest |residual| of log10 y about the line (decades): how straight the data is.
    slope_stderr: standard error of the slope (0 for 2 points).
    """

    slope: float
    intercept: float
    spread: float
    slope_stderr: float
    n_points: int

    def as_dict(self) -> dict:
        return {"slope": self.slope, "intercept": self.intercept, "spread": self.spread,
                "slope_stderr": self.slope_stderr, "n_points": self.n_points}


def fit_loglog_slope(x, y) -> LogLogFit:
    """Least-squares straight line through (log10 x, log10 y); x, y must be finite and > 0."""
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if len(x) != len(y):
        raise ParameterError("y", f"{len(y)} values",
                             f"must have as many values as x ({len(x)})")
    if len(x) < 2:
        raise ParameterError("x", x.tolist(), "needs at least 2 points for a log-log fit")
    for name, v in (("x", x), ("y", y)):
        bad = ~(np.isfinite(v) & (v > 0))
        if bad.any():
            raise ParameterError(name, v[bad].tolist(),
                                 "must be finite and > 0 for a log-log fit")
    lx, ly = np.log10(x), np.log10(y)
    if np.ptp(lx) == 0:
        raise ParameterError("x", x.tolist(), "must hold at least 2 distinct values")
    if len(x) == 2:
        slope = (ly[1] - ly[0]) / (lx[1] - lx[0])
        return LogLogFit(float(slope), float(ly[0] - slope * lx[0]), 0.0, 0.0, 2)
    r = linregress(lx, ly)
    resid = ly - (r.slope * lx + r.intercept)
    return LogLogFit(float(r.slope), float(r.intercept), float(np.max(np.abs(resid))),
                     float(r.stderr), len(x))


# -- the comparison -------------------------------------------------------------
def _ratio(num: float, den: float) -> float:
    return float(num / den) if den != 0 and np.isfinite(den) and np.isfinite(num) else math.nan


def _default_grid(a: Trajectory, b: Trajectory) -> np.ndarray:
    """The shared samples when a and b are on the same grid over their common span, else a
    uniform grid with the finer of the two median sample spacings."""
    start, end = max(a.t[0], b.t[0]), min(a.t[-1], b.t[-1])
    ta = a.t[(a.t >= start) & (a.t <= end)]
    tb = b.t[(b.t >= start) & (b.t <= end)]
    if len(ta) == len(tb) and len(ta) >= 2 and np.array_equal(ta, tb):
        return ta
    spacings = [np.median(np.diff(tr.t)) for tr in (a, b) if len(tr.t) >= 2]
    if not spacings:
        return np.array([start])
    return common_grid([a, b], float(min(spacings)))


def compare(a: Trajectory, b: Trajectory, t_grid=None) -> dict[str, float]:
    """Metrics of trajectory ``a`` (judged) against ``b`` (its reference).

    Both are resampled (``resample``) onto ``t_grid`` restricted to the span both cover
    (default: their shared samples, or a uniform grid at the finer median spacing);
    ``t_compared`` says how long that span is (shorter than t_end if a run failed).
    With e = q_a - q_b on that grid, over both angles:

    max_err      = max |e|                                             (rad)
    rms_err      = sqrt(mean e^2) over both angles and all grid points (rad)
    rel_max_err  = max_err / max |q_b|, max over both angles and the span   (-)
    err_growth   = ``error_growth_rate`` of max(|e1|, |e2|) with windows of one period
                   2 pi / freq_b (per-period error maxima), round-off floor
                   ROUNDOFF_FLOOR * max |q_b|                            (1/s)
    freq_a, freq_b = ``dominant_frequency`` of q1 (zero crossings, full periods)  (rad/s)
    freq_shift_rel = (freq_a - freq_b) / freq_b                         (-)
    amp_a, amp_b   = ``oscillation_amplitude`` of q1 (mean half-period peak |q1|)  (rad)
    amp_diff_rel   = (amp_a - amp_b) / amp_b                            (-)
    t_compared     = length of the compared span                        (s)

    Undefined entries (no overlap, no oscillation, zero amplitude) are NaN.
    """
    if t_grid is None:
        t_grid = _default_grid(a, b)
    t_grid = np.asarray(t_grid, dtype=float)
    start, end = max(a.t[0], b.t[0]), min(a.t[-1], b.t[-1])
    t_grid = t_grid[(t_grid >= start) & (t_grid <= end)]
    nan = {name: math.nan for name in METRIC_NAMES}
    if len(t_grid) == 0:
        return {**nan, "t_compared": 0.0}
    ra, rb = resample(a, t_grid), resample(b, t_grid)
    t = ra.t
    e = ra.q - rb.q
    abs_e = np.abs(e)
    amp_ref = float(np.max(np.abs(rb.q)))
    freq_a = dominant_frequency(t, ra.q[:, 0]) if len(t) >= 2 else math.nan
    freq_b = dominant_frequency(t, rb.q[:, 0]) if len(t) >= 2 else math.nan
    amp_a = oscillation_amplitude(t, ra.q[:, 0])
    amp_b = oscillation_amplitude(t, rb.q[:, 0])
    period = 2.0 * np.pi / freq_b if np.isfinite(freq_b) and freq_b > 0 else None
    growth = (error_growth_rate(t, abs_e.max(axis=1), period,
                                floor=ROUNDOFF_FLOOR * max(amp_ref, np.finfo(float).tiny))
              if len(t) >= 2 else math.nan)
    max_err = float(abs_e.max())
    return {
        "max_err": max_err,
        "rms_err": float(np.sqrt(np.mean(e * e))),
        "rel_max_err": _ratio(max_err, amp_ref),
        "err_growth": growth,
        "freq_a": freq_a,
        "freq_b": freq_b,
        "freq_shift_rel": _ratio(freq_a - freq_b, freq_b),
        "amp_a": amp_a,
        "amp_b": amp_b,
        "amp_diff_rel": _ratio(amp_a - amp_b, amp_b),
        "t_compared": float(t[-1] - t[0]),
    }
