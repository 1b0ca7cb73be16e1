"""Post-flutter measures of one long run: pure numerics on arrays, no I/O, no plotting.

Every function takes plain arrays (t of shape (n,), x of shape (n,) or y of shape (n, 4))
and a ``Window`` [t0, t1] (s), the *late window* over which a settled motion is measured.
They build on the signal measures of ``crossval.metrics`` (zero crossings, half-period
peaks, log-log fits) and add what a motion beyond flutter needs:

* ``window_amplitude``   max |q_j| over the window (rad), the headline amplitude;
* ``amplitude_band``     [lowest, highest] half-period peak of |x| in the window: an
                         amplitude-modulated motion fills a band, a limit cycle a line;
* ``modulation_frequency`` angular frequency of the envelope (the slow beat), rad/s;
* ``spectral_lines``     the significant lines of the amplitude spectrum (rad/s);
* ``classify_spectrum``  "periodic" (all lines harmonics of one fundamental), "quasi-periodic"
                         (a line spectrum with incommensurate lines) or "broadband";
* ``poincare_section``   the states where q1 crosses 0 upwards (the section q1 = 0, q1' > 0);
* ``attracting_test``    do runs from different initial states at one load end in the same
                         amplitude band (within a stated tolerance)?
* ``fit_amplitude_exponent`` amplitude ~ C dF^p, dF = F / F_fl - 1, least squares in log-log.

Units: time s, angles rad, frequencies rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.signal import find_peaks
from scipy.signal.windows import blackmanharris

from crossval.metrics import LogLogFit, fit_loglog_slope, frequency_estimate, half_period_peaks
from models.column import ParameterError

PERIODIC, QUASI_PERIODIC, BROADBAND, NO_OSCILLATION = (
    "periodic", "quasi-periodic", "broadband", "no oscillation")
SPECTRUM_CLASSES = (PERIODIC, QUASI_PERIODIC, BROADBAND, NO_OSCILLATION)

#: 4-term Blackman-Harris window: highest side lobe -92 dB (2.5e-5 of the main lobe), so a
#: line 1e-3 below the strongest one is never a side lobe of it; main lobe +-4 bins wide.
SIDE_LOBE = 10.0 ** (-92.0 / 20.0)
MAIN_LOBE_BINS = 4.0
#: lines weaker than this fraction of the strongest are ignored (40x above the side lobes)
LINE_THRESHOLD = 1e-3


# -- the window -------------------------------------------------------------------
@dataclass(frozen=True)
class Window:
    """The late window [t0, t1] (s) over which a settled motion is measured."""

    t0: float
    t1: float

    def __post_init__(self):
        for name in ("t0", "t1"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"window.{name}", v, "must be a finite time >= 0 s")
        if not self.t1 > self.t0:
            raise ParameterError("window", (self.t0, self.t1), "needs t0 < t1 (s)")

    @property
    def length(self) -> float:
        return self.t1 - self.t0

    def mask(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return (t >= self.t0) & (t <= self.t1)

    def halves(self) -> tuple["Window", "Window"]:
        mid = 0.5 * (self.t0 + self.t1)
        return Window(self.t0, mid), Window(mid, self.t1)

    def as_list(self) -> list[float]:
        return [float(self.t0), float(self.t1)]


#: the late window is the second half of the run (see ``late_window``)
LATE_FRACTION = 0.5


def late_window(t_end: float, fraction: float = LATE_FRACTION) -> Window:
    """[t_end (1 - fraction), t_end]: by default the second half of the run.

    Why the second half: the motion from an initial amplitude a0 reaches its first
    post-flutter excursion after t_grow ~ ln(A / a0) / sigma (sigma the linear growth rate;
    at 1.01 F_fl with a0 = 1e-3, about 6 s), and an amplitude-modulated motion needs several
    envelope periods (measured: ~10-30 s near flutter) in the window to show its whole band.
    For runs of >= 200 s the second half starts far beyond t_grow and holds >= 3 envelope
    periods; ``stationarity`` checks it on every run (the two halves of the window agree).
    """
    if not 0 < fraction < 1:
        raise ParameterError("fraction", fraction, "must be in (0, 1)")
    return Window(t_end * (1.0 - fraction), float(t_end))


def _in(t, x, window: Window | None):
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if len(t) != len(x):
        raise ParameterError("x", f"{len(x)} samples", f"must have as many samples as t ({len(t)})")
    if window is None:
        return t, x
    m = window.mask(t)
    if m.sum() < 2:
        raise ParameterError("window", window.as_list(),
                             f"holds {int(m.sum())} samples of the record [{t[0]:g}, {t[-1]:g}] s; "
                             "needs >= 2")
    return t[m], x[m]


# -- amplitudes -------------------------------------------------------------------
def window_amplitude(t, q, window: Window | None = None) -> np.ndarray:
    """max |q_j| over the samples in ``window`` (rad), per column of q ((n,) or (n, k)).

    The largest sample, refined by the vertex of the parabola through it and its two
    neighbours when it is an interior maximum (error O(h^3) in the step h instead of the
    sample maximum's (omega h)^2 / 8 relative).
    """
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q2 = q[:, None] if single else q
    t_w, q_w = _in(t, q2, window)
    out = []
    for j in range(q_w.shape[1]):
        a = np.abs(q_w[:, j])
        i = int(np.argmax(a))
        best = a[i]
        if 0 < i < len(a) - 1 and a[i - 1] < a[i] and a[i + 1] < a[i]:
            tt = t_w[i - 1:i + 2] - t_w[i]
            c2, c1, c0 = np.polyfit(tt, a[i - 1:i + 2], 2)   # exact through 3 points
            if c2 < 0 and tt[0] <= -c1 / (2 * c2) <= tt[2]:
                best = max(best, c0 - c1 * c1 / (4 * c2))
        out.append(best)
    return np.array(out[0] if single else out)


@dataclass(frozen=True)
class Band:
    """The amplitude band of x over a window: the lowest and highest half-period peak of |x|.

    low, high : rad; n_peaks : half-period peaks in the window.
    depth     : 1 - low / high, 0 for a constant amplitude (a limit cycle), -> 1 for an
                envelope that returns near zero (a motion that revisits the equilibrium).
    """

    low: float
    high: float
    n_peaks: int

    @property
    def depth(self) -> float:
        return 1.0 - self.low / self.high if self.high > 0 else math.nan

    def as_dict(self) -> dict:
        return {"low": self.low, "high": self.high, "n_peaks": self.n_peaks, "depth": self.depth}


def amplitude_band(t, x, window: Window | None = None) -> Band:
    """``Band`` of the half-period peaks of |x| (``crossval.metrics.half_period_peaks``) in the
    window; NaN edges when the window holds no complete half-period."""
    t_w, x_w = _in(t, x, window)
    _, peaks = half_period_peaks(t_w, x_w)
    if len(peaks) == 0:
        return Band(math.nan, math.nan, 0)
    return Band(float(peaks.min()), float(peaks.max()), len(peaks))


#: an envelope whose band depth is below this is constant (a limit cycle): the parabola-
#: refined peaks of a sampled sine scatter by <= (omega h)^3 / (9 sqrt 3) ~ 6e-5 relative at
#: omega h <= 0.1, so 1e-3 is > 15x above that noise
CONSTANT_DEPTH = 1e-3


def modulation_frequency(t, x, window: Window | None = None,
                         min_depth: float = CONSTANT_DEPTH) -> float:
    """Angular frequency (rad/s) of the envelope of x: the dominant frequency of the
    half-period peak sequence about its mean (``crossval.metrics.frequency_estimate`` on
    the peaks vs their times). NaN for a constant envelope (band depth < ``min_depth``: a
    limit cycle) or fewer than 3 crossings of the mean (under one envelope period)."""
    t_w, x_w = _in(t, x, window)
    tp, peaks = half_period_peaks(t_w, x_w)
    if len(peaks) < 4 or np.ptp(peaks) <= min_depth * peaks.max():
        return math.nan
    omega, method = frequency_estimate(tp, peaks - peaks.mean())
    return omega if method == "zero_crossings" else math.nan


def stationarity(t, x, window: Window) -> float:
    """|high_1 - high_2| / max(high_1, high_2) of the amplitude bands of the two halves of
    the window: 0 for a settled (stationary) motion whose halves both hold its whole band."""
    w1, w2 = window.halves()
    h1 = window_amplitude(t, x, w1)
    h2 = window_amplitude(t, x, w2)
    top = max(h1, h2)
    return float(abs(h1 - h2) / top) if top > 0 else 0.0


# -- spectrum ---------------------------------------------------------------------
@dataclass(frozen=True)
class Lines:
    """Significant lines of the amplitude spectrum, strongest first.

    omega     : (k,) rad/s, each refined by a Gaussian (log-parabola) fit over 3 bins
    amplitude : (k,) the same unit as x (window-gain corrected: a pure tone of amplitude A
                gives A to the window's scalloping loss, < 1 % with the refinement)
    resolution: rad/s, one bin, 2 pi / (record length)
    power_fraction: share of the spectral power (mean removed) inside the main lobes of the
                listed lines: ~1 for a line spectrum, well below 1 for broadband motion
    """

    omega: np.ndarray
    amplitude: np.ndarray
    resolution: float
    power_fraction: float

    @property
    def dominant(self) -> float:
        return float(self.omega[0]) if len(self.omega) else math.nan


def _uniform(t, x):
    n = len(t)
    tu = np.linspace(t[0], t[-1], n)
    if np.allclose(np.diff(t), tu[1] - tu[0], rtol=1e-9, atol=0):
        return tu, x
    return tu, np.interp(tu, t, x)


def spectral_lines(t, x, window: Window | None = None, threshold: float = LINE_THRESHOLD,
                   max_lines: int = 40) -> Lines:
    """The lines of the Blackman-Harris-windowed amplitude spectrum of x over the window.

    A line is a local maximum of |X| above ``threshold`` x the strongest, more than one
    main-lobe half-width (4 bins) from a stronger line; the strongest ``max_lines`` are kept.
    x is put on a uniform grid of the same number of samples (linear interpolation) when
    its grid is not uniform, and its mean is removed.
    """
    t_w, x_w = _in(t, x, window)
    n = len(t_w)
    if n < 16 or t_w[-1] <= t_w[0]:
        raise ParameterError("window", [float(t_w[0]), float(t_w[-1])],
                             f"holds {n} samples; a spectrum needs >= 16")
    tu, xu = _uniform(t_w, x_w)
    dt = tu[1] - tu[0]
    xu = xu - xu.mean()
    w = blackmanharris(n, sym=False)
    mag = np.abs(np.fft.rfft(xu * w)) * 2.0 / w.sum()
    bin_w = 2.0 * np.pi / (n * dt)
    top = mag[1:].max() if len(mag) > 1 else 0.0
    if not top > 0:
        return Lines(np.array([]), np.array([]), bin_w, math.nan)
    idx, _ = find_peaks(mag, height=threshold * top, distance=int(MAIN_LOBE_BINS))
    idx = idx[idx > 0]
    idx = idx[np.argsort(mag[idx])[::-1]][:max_lines]
    omegas, amps = [], []
    for k in idx:
        delta = 0.0
        if 1 <= k - 1 and k + 1 < len(mag) and min(mag[k - 1], mag[k + 1]) > 0:
            lm, l0, lp = np.log(mag[k - 1]), np.log(mag[k]), np.log(mag[k + 1])
            den = lm - 2.0 * l0 + lp
            if den < 0:
                delta = 0.5 * (lm - lp) / den
                amps.append(float(np.exp(l0 - 0.25 * (lm - lp) * delta)))
            else:
                amps.append(float(mag[k]))
        else:
            amps.append(float(mag[k]))
        omegas.append(float((k + delta) * bin_w))
    power = mag[1:] ** 2
    near = np.zeros(len(mag), dtype=bool)
    for k in idx:
        near[max(k - int(MAIN_LOBE_BINS), 0):k + int(MAIN_LOBE_BINS) + 1] = True
    frac = float(power[near[1:]].sum() / power.sum())
    return Lines(np.array(omegas), np.array(amps), bin_w, frac)


#: broadband when the listed lines hold less than this share of the power (a line spectrum,
#: even with 40 lines, keeps > 0.99 of it inside their main lobes: side lobes are -92 dB)
LINE_POWER_FRACTION = 0.9


def classify_spectrum(lines: Lines, tol_bins: float = 0.5) -> str:
    """"periodic" | "quasi-periodic" | "broadband" | "no oscillation" from the lines.

    periodic      : every line is an integer multiple k of the lowest line (a harmonic of
                    one fundamental, subharmonics of the dominant line included), within
                    tol_bins * (k + 1) bins (each refined line is good to a fraction of a
                    bin; the error of the fundamental grows k-fold in its k-th multiple);
    quasi-periodic: a line spectrum (``power_fraction`` >= LINE_POWER_FRACTION) with a line
                    that is not such a multiple (two or more incommensurate frequencies, as
                    an amplitude-modulated oscillation's sidebands omega +- n Omega);
    broadband     : the lines hold < LINE_POWER_FRACTION of the power (chaotic, or a record
                    too short to resolve its lines).
    Commensurability is decided within the resolution of the record: an incommensurate pair
    closer than ``tol_bins`` bins to a rational ratio reads as periodic.
    """
    if len(lines.omega) == 0:
        return NO_OSCILLATION
    if not lines.power_fraction >= LINE_POWER_FRACTION:
        return BROADBAND
    base = float(np.min(lines.omega))
    for om in lines.omega:
        k = max(1, int(round(om / base)))
        if abs(om - k * base) > tol_bins * (k + 1) * lines.resolution:
            return QUASI_PERIODIC
    return PERIODIC


# -- Poincare section -------------------------------------------------------------
@dataclass(frozen=True)
class Section:
    """States on the Poincare section q1 = 0, q1' > 0.

    t : (k,) s, crossing times (roots of the cubic Hermite interpolant of q1)
    y : (k, 4) [q1 (= 0), q2, q1', q2'] at those times (rad, rad/s)
    """

    t: np.ndarray
    y: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    def spread(self) -> float:
        """Largest distance of a section point (q2, q2') from their mean point (Euclidean
        in rad and rad/s): ~0 for a periodic orbit of period one, the size of the closed
        curve of a quasi-periodic motion."""
        if len(self.t) == 0:
            return math.nan
        pts = self.y[:, [1, 3]]
        return float(np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))


def poincare_section(t, y, window: Window | None = None) -> Section:
    """The upward crossings of q1 = 0 in the window, with the state there.

    The crossing times are the roots of the C1 cubic Hermite interpolant of q1 through the
    samples with slopes q1' (``scipy.interpolate.CubicHermiteSpline``; error O(h^4), where
    a linear interpolation of the crossing would be O(h^2)); q2 is interpolated the same
    way, and the rates as the derivatives of the q interpolants.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim != 2 or y.shape[1] != 4 or len(y) != len(t):
        raise ParameterError("y", y.shape, f"must be of shape ({len(t)}, 4): [q1, q2, q1', q2']")
    if window is not None:
        m = window.mask(t)
        t, y = t[m], y[m]
    if len(t) < 2:
        return Section(np.array([]), np.zeros((0, 4)))
    spl = CubicHermiteSpline(t, y[:, :2], y[:, 2:], axis=0, extrapolate=False)
    s1 = CubicHermiteSpline(t, y[:, 0], y[:, 2], extrapolate=False)
    roots = np.asarray(s1.roots(discontinuity=False, extrapolate=False))
    roots = roots[np.isfinite(roots)]
    d1 = s1.derivative()
    roots = np.unique(roots[d1(roots) > 0])
    if len(roots) == 0:
        return Section(np.array([]), np.zeros((0, 4)))
    q = spl(roots)
    qd = spl.derivative()(roots)
    return Section(roots, np.column_stack([np.zeros(len(roots)), q[:, 1], qd[:, 0], qd[:, 1]]))


# -- attracting or not -----------------------------------------------------------
@dataclass(frozen=True)
class AttractingTest:
    """Do runs from different initial states at one load end in the same amplitude band?

    lows, highs : (n,) rad, the band edges of each run over its late window
    spread_low, spread_high: (max - min) / max of the lower and of the upper edges
    tol         : the stated tolerance on both spreads
    attracting  : both spreads <= tol (every run ended in one band)
    """

    lows: np.ndarray
    highs: np.ndarray
    spread_low: float
    spread_high: float
    tol: float
    attracting: bool

    @property
    def message(self) -> str:
        verdict = "one band: attracting" if self.attracting else "different bands: not attracting"
        return (f"{len(self.lows)} runs, band edges spread {self.spread_low:.3g} (low) and "
                f"{self.spread_high:.3g} (high) against tol {self.tol:g}: {verdict}")

    def as_dict(self) -> dict:
        return {"lows": self.lows.tolist(), "highs": self.highs.tolist(),
                "spread_low": self.spread_low, "spread_high": self.spread_high,
                "tol": self.tol, "attracting": self.attracting, "message": self.message}


def _spread(v: np.ndarray) -> float:
    top = float(np.max(v))
    return float(np.ptp(v) / top) if top > 0 else 0.0


def attracting_test(bands, tol: float) -> AttractingTest:
    """``AttractingTest`` of the late-window bands (``Band``) of runs at one load.

    An attracting limit cycle draws every nearby run onto one closed orbit: after the
    transient, every band is the cycle's own (low ~ high ~ cycle amplitude), for every
    initial state in its basin. Both edges must agree within ``tol`` (relative to the
    largest); a set of runs whose bands differ, in either edge, is not attracted to one orbit.
    """
    bands = list(bands)
    if len(bands) < 2:
        raise ParameterError("bands", len(bands), "needs the bands of >= 2 runs")
    if not (isinstance(tol, (int, float)) and 0 < tol < 1):
        raise ParameterError("tol", tol, "must be a relative tolerance in (0, 1)")
    lows = np.array([b.low for b in bands], dtype=float)
    highs = np.array([b.high for b in bands], dtype=float)
    if not (np.all(np.isfinite(lows)) and np.all(np.isfinite(highs))):
        raise ParameterError("bands", [b.as_dict() for b in bands],
                             "every band needs finite edges (a run with no oscillation in "
                             "its window has none)")
    s_lo, s_hi = _spread(lows), _spread(highs)
    return AttractingTest(lows, highs, s_lo, s_hi, float(tol), bool(s_lo <= tol and s_hi <= tol))


# -- amplitude vs load -----------------------------------------------------------
def fit_amplitude_exponent(delta_F, amplitude) -> LogLogFit:
    """Least-squares fit of log10 A = p log10 dF + log10 C (``crossval.metrics.fit_loglog_slope``);
    dF = F / F_fl - 1 > 0, A > 0 (rad). The slope p is the amplitude exponent."""
    return fit_loglog_slope(delta_F, amplitude)
