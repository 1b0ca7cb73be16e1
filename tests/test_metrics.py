"""Known-answer tests of ``crossval.metrics`` on synthetic signals.

Every tolerance is derived from the sampling step h (interpolation error of the measure
under test) or from double-precision round-off; the derivation is next to it.
"""

import math

import numpy as np
import pytest

from crossval import metrics
from crossval.metrics import (METRIC_NAMES, common_grid, compare, dominant_frequency,
                              fit_loglog_slope, frequency_estimate, growth_rate,
                              oscillation_amplitude, resample, spectral_frequency)
from models.column import ParameterError
from models.trajectory import Trajectory

EPS = np.finfo(float).eps


def sine_traj(t, A, w, phi=0.0, source="s", shape=(1.0, 0.5), **kw):
    """q_j = shape_j A sin(w t + phi), with its exact rate."""
    s = np.asarray(shape)
    x = A * np.sin(w * t + phi)
    xd = A * w * np.cos(w * t + phi)
    return Trajectory(t=t, q=np.outer(x, s), qdot=np.outer(xd, s), source=source, **kw)


def crossing_time_bound(w, h):
    """Largest error of a zero crossing located by linear interpolation on a sine of angular
    frequency w sampled at step h: |dt| <= (h^2/8) max|x''| / min|x'| on the bracketing
    interval, with |x''| <= A w^2 sin(w h) <= A w^3 h and |x'| >= A w cos(w h)."""
    return w**2 * h**3 / (8.0 * math.cos(w * h))


def test_metric_names_match_the_agreed_layout():
    # the metric names of metrics.csv (plus t_compared), as its readers expect them
    assert METRIC_NAMES == ("max_err", "rms_err", "rel_max_err", "err_growth", "freq_a",
                            "freq_b", "freq_shift_rel", "amp_a", "amp_b", "amp_diff_rel",
                            "t_compared")


def test_frequency_of_a_sine_within_the_crossing_interpolation_bound():
    w, h = 3.9, 0.01
    t = np.arange(0, 10.0 + h / 2, h)
    x = 0.1 * np.sin(w * t + 0.3)
    omega, method = frequency_estimate(t, x)
    assert method == "zero_crossings"
    c = metrics.zero_crossings(t, x)
    span = (2 * ((len(c) - 1) // 2)) * np.pi / w          # true length of the full periods used
    # two crossings (first and last) each off by at most crossing_time_bound
    bound = 2 * crossing_time_bound(w, h) / span
    assert abs(omega / w - 1) <= bound, f"rel error {omega / w - 1:.3e} > bound {bound:.3e}"
    # a nearest-sample crossing (error ~h/2) would be ~1e-3 off: the bound is ~1e-7
    assert bound < 1e-6


def test_frequency_of_an_offset_sine_averages_over_full_periods():
    # x = 0.3 + sin: unequal half-periods; full periods of the crossings still give w
    w, h = 2.0, 0.005
    t = np.arange(0, 20.0, h)
    x = 0.3 + np.sin(w * t)
    omega = dominant_frequency(t, x)
    # crossing error: as for a sine, with |x'| >= w cos(asin 0.3) at the crossing, |x''|<= w^2
    # h (h^2/8) w^2 sin-term bounded by w^2 * (0.3 + w h): |dt| <= (h^2/8) w^2 (0.3 + w h) /(w cos(asin 0.3))
    dt_max = h**2 / 8 * w**2 * (0.3 + w * h) / (w * math.cos(math.asin(0.3)))
    c = metrics.zero_crossings(t, x)
    span = c[2 * ((len(c) - 1) // 2)] - c[0]
    assert abs(omega / w - 1) <= 2 * dt_max / span


def test_spectral_fallback_when_there_is_less_than_one_crossing():
    w = 3.0
    t = np.linspace(0.1, 0.1 + 0.9 * np.pi / w, 400)   # 0.45 period: no sign change
    x = np.sin(w * t)
    assert len(metrics.zero_crossings(t, x)) < 2
    assert frequency_estimate(t, x)[1] == "spectral"


def test_spectral_frequency_within_a_tenth_of_a_bin():
    # Gaussian (log-parabolic) interpolation of a Hann-windowed peak has a bias of a few
    # hundredths of a bin (Gasior & Gonzalez 2004); a tenth of a bin 2 pi / T bounds it
    w, T, n = 7.3, 20.0, 4000
    t = np.linspace(0, T, n)
    omega = spectral_frequency(t, np.sin(w * t + 1.0))
    bin_width = 2 * np.pi / (n * (t[1] - t[0]))
    assert abs(omega - w) <= 0.1 * bin_width


def test_phase_offset_gives_the_analytic_max_error():
    A, w, phi, h = 0.2, 4.0, 0.3, 0.002
    t = np.arange(0, 10.0 + h / 2, h)
    a = sine_traj(t, A, w, phi, "a")
    b = sine_traj(t, A, w, 0.0, "b")
    m = compare(a, b)
    # a - b = 2 A sin(phi/2) cos(w t + phi/2) on q1 (shape 1): max 2 A |sin(phi/2)|. On the
    # grid the sampled max is lower by at most a factor cos(w h / 2) (peak between samples)
    exact_max = 2 * A * abs(math.sin(phi / 2))
    assert exact_max * math.cos(w * h / 2) - 1e-15 <= m["max_err"] <= exact_max * (1 + 4 * EPS)
    # rms over both angles (shapes 1 and 0.5) of a sinusoid sampled over ~6.4 periods:
    # mean of cos^2 over a non-integer number of periods differs from 1/2 by <= 1/(2 w T)
    rms_exact = exact_max * math.sqrt((1 + 0.25) / 2 / 2)
    assert abs(m["rms_err"] / rms_exact - 1) <= 1 / (2 * w * t[-1])
    # reference amplitude max|q_b| = A, sampled: within the same cos(w h / 2) factor
    assert exact_max / A * (1 - (w * h) ** 2 / 8) <= m["rel_max_err"] <= exact_max / (A * math.cos(w * h / 2))
    # equal frequencies and amplitudes: shifts only from crossing/peak interpolation
    c = metrics.zero_crossings(t, b.q[:, 0])
    span = c[2 * ((len(c) - 1) // 2)] - c[0]
    assert abs(m["freq_shift_rel"]) <= 4 * crossing_time_bound(w, h) / span
    # both amplitudes within the parabolic-peak bound of test_amplitude_from_parabolic_peaks
    assert abs(m["amp_diff_rel"]) <= 2 * (w * h) ** 4 * 1.5 / (9 * math.sqrt(3))
    assert m["t_compared"] == pytest.approx(t[-1], abs=1e-12)


def test_known_frequency_offset():
    A, w, eps, h = 0.1, 4.0, 2e-3, 0.002
    t = np.arange(0, 10.0 + h / 2, h)
    a, b = sine_traj(t, A, w * (1 + eps), 0, "a"), sine_traj(t, A, w, 0, "b")
    m = compare(a, b)

    def rel_bound(traj, omega):  # 2 crossing errors over the span of the full periods used
        c = metrics.zero_crossings(t, traj.q[:, 0])
        return 2 * crossing_time_bound(omega, h) / (c[2 * ((len(c) - 1) // 2)] - c[0])
    ra, rb = rel_bound(a, w * (1 + eps)), rel_bound(b, w)
    assert abs(m["freq_b"] / w - 1) <= rb
    assert abs(m["freq_a"] / (w * (1 + eps)) - 1) <= ra
    # freq_shift_rel = fa/fb - 1 = (1 + eps)(1 + da)/(1 + db) - 1
    assert abs(m["freq_shift_rel"] - eps) <= (1 + eps) * (ra + rb) * (1 + 2 * rb)


def test_amplitude_from_parabolic_peaks():
    A, w, h = 0.25, 5.0, 0.01
    t = np.arange(0, 8.0, h)
    amp = oscillation_amplitude(t, A * np.sin(w * t + 0.2))
    # parabola through the 3 samples around a cosine peak: |p - f| <= max|f'''| /6 *
    # max|(s-s0)(s-s1)(s-s2)| with |f'''| <= A w^3 (1.5 w h) near the peak and the node
    # polynomial <= 2 h^3 / (3 sqrt 3): |error| <= A (w h)^4 * 1.5 / (9 sqrt 3) < 0.1 A (w h)^4
    bound = A * (w * h) ** 4 * 1.5 / (9 * math.sqrt(3))
    assert abs(amp - A) <= bound
    # without refinement the sampled peaks would be low by up to A (w h)^2 / 8 = 3e-4 A
    assert bound < 1e-2 * A * (w * h) ** 2 / 8


def test_growth_rate_of_an_exponential_oscillation():
    sigma, w, h = 0.15, 4.0, 0.002
    t = np.arange(0, 12.0, h)
    x = 1e-3 * np.exp(sigma * t) * np.sin(w * t)
    measured = growth_rate(t, x)
    tp, peaks = metrics.half_period_peaks(t, x)
    # peaks of exp(s t) sin(w t) are spaced pi/w and grow by exp(s pi / w) exactly; each
    # refined peak has a relative error <= max|f'''|/|f| * h^3 * 2/(3 sqrt 3) / 6 with
    # |f'''| <= (w^2 + s^2)^{3/2} |f| e^{s h}; a least-squares slope through values with
    # errors <= d is off by <= d sum|t_k - tbar| / sum (t_k - tbar)^2
    d = (w**2 + sigma**2) ** 1.5 * math.exp(sigma * h) * h**3 * 2 / (3 * math.sqrt(3)) / 6
    dev = tp - tp.mean()
    bound = d * np.sum(np.abs(dev)) / np.sum(dev**2)
    assert abs(measured - sigma) <= bound, f"{measured} vs {sigma} (bound {bound:.2e})"
    # a decaying one: the same relative peak-error bound (|f'''|/|f| as above)
    xd = 1e-3 * np.exp(-sigma * t) * np.sin(w * t)
    tp, _ = metrics.half_period_peaks(t, xd)
    dev = tp - tp.mean()
    assert abs(growth_rate(t, xd) + sigma) <= d * np.sum(np.abs(dev)) / np.sum(dev**2)


def test_err_growth_of_a_growing_error():
    sigma, w, h, A, eps = 0.2, 4.0, 0.002, 0.1, 1e-6
    t = np.arange(0, 10.0 + h / 2, h)
    b = sine_traj(t, A, w, 0, "b", shape=(1.0, 1.0))
    e = eps * np.exp(sigma * t) * np.sin(w * t)
    ed = eps * np.exp(sigma * t) * (sigma * np.sin(w * t) + w * np.cos(w * t))
    a = Trajectory(t=t, q=b.q + e[:, None], qdot=b.qdot + ed[:, None], source="a")
    m = compare(a, b)
    # windows of one period 2 pi / freq_b hold one maximum each; e(t + T) = e^{s T} e(t), so
    # the exact window maxima lie on a line of slope s. Sampled maxima are low by a relative
    # <= (w h)^2 / 8 + s h (peak between samples), window length off by the freq_b error:
    # slope error <= that / (spacing of windows) * 2 / (number of windows - 1) (LS bound)
    n_win = int(t[-1] / (2 * np.pi / w))
    d = (w * h) ** 2 / 8 + sigma * h
    tk = (np.arange(n_win) + 0.5) * 2 * np.pi / w
    dev = tk - tk.mean()
    assert abs(m["err_growth"] - sigma) <= d * np.sum(np.abs(dev)) / np.sum(dev**2) + 1e-6 * sigma


def test_err_growth_is_zero_for_identical_trajectories():
    t = np.linspace(0, 10, 2001)
    b = sine_traj(t, 0.1, 4.0)
    m = compare(b, b)
    # errors are exactly 0, clipped at the round-off floor: every window max is the floor
    assert m["max_err"] == 0.0 and m["err_growth"] == 0.0


def test_err_growth_is_flat_for_round_off_noise():
    rng = np.random.default_rng(1)
    t = np.linspace(0, 10, 2001)
    b = sine_traj(t, 0.1, 4.0)
    noise = 0.1 * 4 * EPS * rng.standard_normal((len(t), 2))   # ~4 ulps of |q| = 0.1
    a = Trajectory(t=t, q=b.q + noise, qdot=b.qdot, source="a")
    # all noise is below the floor ROUNDOFF_FLOOR * max|q_b| = 64 eps * 0.1 except in
    # ~1e-50 of the samples (16 sigma): the window maxima are the floor, slope exactly 0
    assert compare(a, b)["err_growth"] == 0.0


def test_loglog_slope_of_an_exact_power_law():
    x = np.geomspace(1e-3, 0.5, 9)
    y = 7.0 * x**4.5
    fit = fit_loglog_slope(x, y)
    # only round-off of log10 (~1e-16 * |log10 y| ~ 1e-15) over a range of 2.7 decades
    assert fit.slope == pytest.approx(4.5, abs=1e-12)
    assert fit.intercept == pytest.approx(math.log10(7.0), abs=1e-12)
    assert fit.spread < 1e-13


@pytest.mark.parametrize("x, y, field", [
    ([1.0, 2.0, 3.0], [1.0, 0.0, 2.0], "y"),
    ([1.0, -2.0, 3.0], [1.0, 2.0, 2.0], "x"),
    ([1.0, 2.0, 3.0], [1.0, np.nan, 2.0], "y"),
    ([1.0], [1.0], "x"),
])
def test_loglog_rejects_non_positive_values(x, y, field):
    with pytest.raises(ParameterError) as err:
        fit_loglog_slope(x, y)
    assert err.value.field == field


def test_resample_reproduces_a_cubic_exactly():
    # cubic Hermite interpolation through q and qdot is exact for cubic polynomials
    i = np.arange(41)
    t = 0.25 * i + 0.05 * np.sin(i) * (i % 40 != 0)   # non-uniform, spacing >= 0.15 s
    c1, c2 = np.array([0.1, -0.02, 0.003, -0.0004]), np.array([-0.05, 0.01, 0.002, 0.0001])
    q = np.column_stack([np.polyval(c1[::-1], t), np.polyval(c2[::-1], t)])
    qd = np.column_stack([np.polyval(np.polyder(c1[::-1]), t), np.polyval(np.polyder(c2[::-1]), t)])
    traj = Trajectory(t=t, q=q, qdot=qd, source="cubic")
    grid = np.linspace(-1, 11, 1201)
    r = resample(traj, grid)
    assert r.t[0] >= 0.0 and r.t[-1] <= 10.0          # no extrapolation
    q_true = np.column_stack([np.polyval(c1[::-1], r.t), np.polyval(c2[::-1], r.t)])
    qd_true = np.column_stack([np.polyval(np.polyder(c1[::-1]), r.t),
                               np.polyval(np.polyder(c2[::-1]), r.t)])
    # round-off: terms up to |0.0004 * 10^3| = 0.4 summed, a few ulps each, amplified by
    # the Hermite basis (bounded by ~1.2): 1e-14 absolute
    assert np.max(np.abs(r.q - q_true)) < 1e-14
    assert np.max(np.abs(r.qdot - qd_true)) < 1e-13   # derivative: round-off / h_min (0.15 s)


def test_a_shorter_failed_run_is_compared_on_its_own_span():
    t = np.linspace(0, 10, 2001)
    b = sine_traj(t, 0.1, 4.0, source="exact")
    short = t[t <= 6.0]
    a = sine_traj(short, 0.1, 4.0, source="engine", status="diverged", t_fail=6.0)
    m = compare(a, b)
    assert m["t_compared"] == pytest.approx(6.0, abs=1e-12)
    # same signal: only the round-off of evaluating the Hermite cubic at its nodes (a few
    # ulps of |q| <= 0.1)
    assert m["max_err"] <= 8 * EPS * 0.1
    r = resample(a, t)
    assert r.t_compared == pytest.approx(6.0, abs=1e-12) and r.status == "diverged"


def test_common_grid_covers_the_shared_span():
    t1, t2 = np.linspace(0, 10, 11), np.linspace(0.5, 7.25, 5)
    tr = [sine_traj(t1, 0.1, 1.0), sine_traj(t2, 0.1, 1.0)]
    g = common_grid(tr, 0.5)
    assert g[0] == 0.5 and g[-1] == 7.25 and np.allclose(np.diff(g[:-1]), 0.5)
    with pytest.raises(ParameterError):
        common_grid(tr, 0.0)


def test_compare_on_unequal_grids_uses_hermite_resampling():
    A, w = 0.1, 4.0
    ta, tb = np.linspace(0, 10, 4001), np.linspace(0, 10, 3001)
    m = compare(sine_traj(ta, A, w), sine_traj(tb, A, w))
    # cubic Hermite error <= h^4/384 max|x''''| = A (w h)^4 / 384 for each of the two runs
    # (grid step 10/4000 = a's own spacing; b interpolated at h = 10/3000)
    assert m["max_err"] <= A * ((w * 10 / 3000) ** 4 + (w * 10 / 4000) ** 4) / 384


def _half_period_peaks_loop(t, x):
    """The definition of ``half_period_peaks`` as a loop over the half-periods (its form
    before it was vectorized): np.argmax between two crossings, then the parabola vertex."""
    ax = np.abs(x)
    c = metrics.zero_crossings(t, x)
    lo = np.searchsorted(t, c, side="right")
    hi = np.searchsorted(t, c, side="left")
    times, peaks = [], []
    for i0, i1 in zip(lo[:-1], hi[1:]):
        if i1 <= i0:
            continue
        i = int(i0 + np.argmax(ax[i0:i1]))
        tp, vp = (metrics._parabola_vertex(t[i - 1:i + 2], ax[i - 1:i + 2])
                  if 0 < i < len(t) - 1 else (t[i], ax[i]))
        times.append(tp)
        peaks.append(vp)
    return np.array(times), np.array(peaks)


def test_vectorized_half_period_peaks_equal_the_loop_bit_for_bit():
    """What theory predicts: the vectorized form does the same IEEE operations per peak, so
    every time and value is equal, not close -- on sines, decaying noisy sines, noise, and
    signals with ties and exact zeros (where 'the first maximum' and 'a crossing at a
    sample' decide), on uniform and non-uniform grids, down to 2 samples."""
    rng = np.random.default_rng(10)
    for k in range(400):
        n = int(rng.integers(2, 300))
        t = np.sort(rng.uniform(0, 10, n)) if k % 3 == 0 else np.linspace(0, 10, n)
        x = [np.sin(rng.uniform(0.5, 20) * t + rng.uniform(0, 6)),
             rng.normal(size=n),
             np.round(rng.normal(size=n) * 2) / 2,
             np.sin(3 * t) * np.exp(-0.1 * t) + 0.01 * rng.normal(size=n),
             np.where(rng.random(n) < 0.3, 0.0, np.sign(rng.normal(size=n)))][k % 5]
        want, got = _half_period_peaks_loop(t, x), metrics.half_period_peaks(t, x)
        for name, a, b in (("times", want[0], got[0]), ("values", want[1], got[1])):
            assert np.array_equal(a, b), f"signal {k} (kind {k % 5}, n {n}): {name}"
