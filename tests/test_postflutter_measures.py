"""Known-answer tests of ``crossval.postflutter.measures`` on synthetic signals.

Each tolerance is derived next to it from the sampling step h, the spectral resolution of
the record or round-off.
"""

import math

import numpy as np
import pytest

from crossval.postflutter import (BROADBAND, NO_OSCILLATION, PERIODIC, QUASI_PERIODIC, Band,
                                  Window, amplitude_band, attracting_test, classify_spectrum,
                                  fit_amplitude_exponent, late_window, modulation_frequency,
                                  poincare_section, spectral_lines, stationarity,
                                  window_amplitude)
from models.column import ParameterError

H = 0.01                                     # s, the output step of the post-flutter runs
T = np.arange(0.0, 100.0 + H / 2, H)         # 100 s record
W = 7.3                                      # rad/s, near the flutter frequency (~7.8)


def assert_close(name, value, expected, tol):
    assert abs(value - expected) <= tol, (f"{name}: {value!r} vs {expected!r}, "
                                          f"|diff| {abs(value - expected):.3e} > {tol:.3e}")


def parabola_bound(A, w, h):
    """|max of the parabola through 3 samples - max of A sin(w t)| <= the quadratic
    interpolation error h^3 max|f'''| / (9 sqrt 3) = A w^3 h^3 / (9 sqrt 3)."""
    return A * w**3 * h**3 / (9.0 * math.sqrt(3.0))


# -- window and amplitude ----------------------------------------------------------
def test_late_window_is_the_second_half_and_bad_windows_name_the_field():
    w = late_window(200.0)
    assert (w.t0, w.t1) == (100.0, 200.0)
    with pytest.raises(ParameterError, match="window"):
        Window(5.0, 5.0)
    with pytest.raises(ParameterError, match="window.t0"):
        Window(-1.0, 5.0)
    with pytest.raises(ParameterError, match="fraction"):
        late_window(10.0, fraction=1.5)
    with pytest.raises(ParameterError, match="window"):
        window_amplitude(T, np.sin(T), Window(200.0, 300.0))    # outside the record


def test_window_amplitude_of_sines_within_the_parabola_bound():
    A1, A2 = 0.2, 0.45
    q = np.column_stack([A1 * np.sin(W * T + 0.1), A2 * np.sin(1.7 * W * T)])
    got = window_amplitude(T, q, Window(50.0, 100.0))
    assert_close("amplitude q1", got[0], A1, parabola_bound(A1, W, H))
    assert_close("amplitude q2", got[1], A2, parabola_bound(A2, 1.7 * W, H))
    # the raw sample maximum would be off by up to A (w h)^2 / 8 = 5e-4 A: the bound is 25x less
    assert parabola_bound(A1, W, H) < A1 * (W * H) ** 2 / 8 / 25
    # only the window counts: a sine that is 10x larger before t = 50 s
    x = np.where(T < 50.0, 10 * A1, A1) * np.sin(W * T)
    assert_close("windowed amplitude", window_amplitude(T, x, Window(50.0, 100.0)), A1,
                 parabola_bound(A1, W, H))


def test_band_of_a_modulated_sine_and_of_a_constant_one():
    # x = A (1 + m cos(Omega t)) sin(w t): envelope between A (1 - m) and A (1 + m)
    A, m, Om = 0.1, 0.5, W / (10 * math.sqrt(2))
    x = A * (1 + m * np.cos(Om * T)) * np.sin(W * T)
    band = amplitude_band(T, x, Window(20.0, 100.0))
    # the half-period peaks sample the envelope once per pi / w = 0.43 s: the extreme peak
    # is off the envelope extreme by at most A m (Omega pi / (2 w))^2 / 2 (the envelope's
    # curvature over half a peak spacing), plus the parabola bound of the peak itself
    tol = A * m * (Om * math.pi / (2 * W)) ** 2 / 2 + parabola_bound(A * (1 + m), W, H)
    assert_close("band.low", band.low, A * (1 - m), tol)
    assert_close("band.high", band.high, A * (1 + m), tol)
    assert_close("band.depth", band.depth, 1 - (1 - m) / (1 + m), 4 * tol / A)
    const = amplitude_band(T, A * np.sin(W * T), Window(20.0, 100.0))
    assert const.depth <= 2 * parabola_bound(A, W, H) / A     # a line, not a band
    assert math.isnan(amplitude_band(T, np.ones_like(T)).high)


def test_modulation_frequency_is_the_envelope_frequency():
    A, m, Om = 0.1, 0.5, W / (10 * math.sqrt(2))
    x = A * (1 + m * np.cos(Om * T)) * np.sin(W * T)
    got = modulation_frequency(T, x)
    # zero crossings of the sampled envelope (step pi / w) by linear interpolation:
    # error per crossing <= Om^2 h_p^3 / (8 cos(Om h_p)) (as test_metrics), two crossings
    # over the ~7 full envelope periods used
    h_p = math.pi / W
    n_periods = math.floor(T[-1] * Om / (2 * math.pi))
    bound = 2 * Om**2 * h_p**3 / (8 * math.cos(Om * h_p)) / (n_periods * 2 * math.pi / Om)
    assert_close("modulation frequency / Omega", got / Om, 1.0, bound)
    assert math.isnan(modulation_frequency(T, A * np.sin(W * T)))     # constant envelope


def test_stationarity_zero_for_a_settled_sine_and_not_for_a_growing_one():
    x = 0.2 * np.sin(W * T)
    assert stationarity(T, x, Window(20.0, 100.0)) <= 2 * parabola_bound(0.2, W, H) / 0.2
    grow = 0.2 * np.exp(0.01 * T) * np.sin(W * T)
    # halves [20, 60], [60, 100]: envelope maxima in ratio exp(0.01 * 40) = 1.49
    assert_close("stationarity of a growing sine", stationarity(T, grow, Window(20.0, 100.0)),
                 1 - math.exp(-0.4), 1e-3)   # 1e-3: peaks sit within pi / w of the window ends


# -- spectrum ----------------------------------------------------------------------
def test_spectral_lines_of_a_periodic_signal_are_its_harmonics():
    x = 0.2 * np.sin(W * T) + 0.03 * np.sin(3 * W * T + 0.4)
    lines = spectral_lines(T, x)
    assert len(lines.omega) == 2, lines.omega
    # log-parabola refinement on the Blackman-Harris main lobe (not exactly Gaussian): the
    # bias is a few 1e-3 bin; 0.05 bin is the bound claimed for the refined line position
    assert_close("dominant line", lines.dominant, W, 0.05 * lines.resolution)
    assert_close("third harmonic", lines.omega[1], 3 * W, 0.05 * lines.resolution)
    # residual scalloping of the refined amplitude: < 1 % (Blackman-Harris, 3-bin fit)
    assert_close("dominant amplitude", lines.amplitude[0], 0.2, 0.01 * 0.2)
    assert_close("harmonic amplitude", lines.amplitude[1], 0.03, 0.01 * 0.03)
    assert classify_spectrum(lines) == PERIODIC
    # a subharmonic (a period-two orbit) is still periodic
    sub = 0.2 * np.sin(W * T) + 0.05 * np.sin(0.5 * W * T)
    assert classify_spectrum(spectral_lines(T, sub)) == PERIODIC


def test_an_amplitude_modulated_sine_is_quasi_periodic_with_sidebands():
    A, m, Om = 0.1, 0.5, W / (10 * math.sqrt(2))       # omega / Omega irrational
    x = A * (1 + m * np.cos(Om * T)) * np.sin(W * T)
    lines = spectral_lines(T, x)
    assert_close("carrier", lines.dominant, W, 0.05 * lines.resolution)
    side = np.sort(lines.omega[1:3])
    assert_close("lower sideband", side[0], W - Om, 0.05 * lines.resolution)
    assert_close("upper sideband", side[1], W + Om, 0.05 * lines.resolution)
    assert classify_spectrum(lines) == QUASI_PERIODIC


def test_noise_is_broadband_and_a_constant_has_no_oscillation():
    rng = np.random.default_rng(0)
    lines = spectral_lines(T, rng.standard_normal(len(T)))
    # white noise: the <= 40 listed lines' main lobes cover <= 40 * 9 of 5000 bins, so they
    # hold ~7 % of the power, far below LINE_POWER_FRACTION = 0.9
    assert lines.power_fraction < 0.5
    assert classify_spectrum(lines) == BROADBAND
    assert classify_spectrum(spectral_lines(T, np.ones_like(T))) == NO_OSCILLATION


# -- Poincare section ---------------------------------------------------------------
def sec_state(t, q2, q2dot):
    return np.column_stack([np.sin(t), q2, np.cos(t), q2dot])


def test_poincare_section_of_a_periodic_orbit_is_one_point():
    B, phi = 0.3, 0.5
    y = sec_state(T, B * np.sin(T + phi), B * np.cos(T + phi))
    sec = poincare_section(T, y, Window(10.0, 100.0))
    # crossings of q1 = sin t upwards at 2 pi k: 2 pi k in [10, 100] -> k = 2..15
    assert len(sec) == 14
    # cubic Hermite interpolation of sin: error <= h^4 max|f''''| / 384 = 2.6e-11; the root
    # moves by that over |q1'| = 1; the rates (derivative of the interpolant): h^3 / 24
    assert np.allclose(sec.t, 2 * np.pi * np.arange(2, 16), atol=1e-10, rtol=0)
    assert np.allclose(sec.y[:, 1], B * math.sin(phi), atol=1e-10, rtol=0)
    assert np.allclose(sec.y[:, 3], B * math.cos(phi), atol=H**3 / 24, rtol=0)
    assert sec.spread() <= H**3 / 24


def test_poincare_section_of_a_quasi_periodic_motion_lies_on_an_ellipse():
    B, r = 0.3, math.sqrt(2.0)
    y = sec_state(T, B * np.sin(r * T), B * r * np.cos(r * T))
    sec = poincare_section(T, y)
    on_ellipse = (sec.y[:, 1] / B) ** 2 + (sec.y[:, 3] / (B * r)) ** 2
    # q2 error ~1e-10 (as above), q2' error <= h^3 r^4 / 24 relative to B r: 2 * that on the sum
    assert np.allclose(on_ellipse, 1.0, atol=2 * H**3 * r**4 / 24, rtol=0)
    assert sec.spread() > 0.5 * B                 # a curve, not a point


def test_poincare_section_rejects_a_bad_state_shape():
    with pytest.raises(ParameterError, match="y"):
        poincare_section(T, np.zeros((len(T), 2)))


# -- attracting test ----------------------------------------------------------------
def test_relaxation_onto_one_cycle_is_attracting_and_recurrence_is_not():
    A_inf, tau = 0.3, 5.0
    bands_cycle, bands_recur = [], []
    for a0 in (0.01, 0.1, 0.5):
        # attracting cycle: the envelope relaxes from a0 to A_inf with time constant tau
        env = A_inf + (a0 - A_inf) * np.exp(-T / tau)
        bands_cycle.append(amplitude_band(T, env * np.sin(W * T), Window(50.0, 100.0)))
        # recurrent (volume-preserving) motion: the envelope swings between a0 and A_inf
        env = a0 + (A_inf - a0) * np.sin(0.3 * T) ** 2
        bands_recur.append(amplitude_band(T, env * np.sin(W * T), Window(50.0, 100.0)))
    # after 10 tau the transient is exp(-10) ~ 5e-5 of A_inf; 1e-3 covers it plus the
    # parabola bound of the peaks (1e-4 relative)
    tol = 1e-3
    att = attracting_test(bands_cycle, tol)
    assert att.attracting, att.message
    rec = attracting_test(bands_recur, tol)
    assert not rec.attracting, rec.message
    # the lower edges remember a0: spread (0.5 - 0.01) / 0.5 = 0.98 of the envelopes; the
    # peaks sample each envelope minimum only once per pi / w, which lifts the smallest by
    # up to (A_inf - a0)(0.3 pi / w)^2 ~ 5e-3: the spread stays far above any tolerance
    assert rec.spread_low > 0.9, rec.message
    with pytest.raises(ParameterError, match="bands"):
        attracting_test(bands_cycle[:1], tol)
    with pytest.raises(ParameterError, match="tol"):
        attracting_test(bands_cycle, 0.0)
    with pytest.raises(ParameterError, match="bands"):
        attracting_test([Band(math.nan, math.nan, 0)] * 2, tol)


# -- amplitude exponent -------------------------------------------------------------
def test_amplitude_exponent_of_a_power_law():
    dF = np.array([0.01, 0.02, 0.05, 0.1, 0.2])
    fit = fit_amplitude_exponent(dF, 0.9 * dF**0.5)
    assert_close("exponent", fit.slope, 0.5, 1e-12)      # exact data: round-off only
    assert_close("prefactor", 10**fit.intercept, 0.9, 1e-12)
    # a correction term (1 + dF) bends the line: the fit then lies between 0.5 and 0.5 +
    # the largest local slope of log(1 + dF), dF / (1 + dF) = 0.167 at dF = 0.2
    bent = fit_amplitude_exponent(dF, 0.9 * dF**0.5 * (1 + dF))
    assert 0.5 < bent.slope < 0.5 + 0.2 / 1.2
    with pytest.raises(ParameterError, match="x"):
        fit_amplitude_exponent([-0.01, 0.02], [0.1, 0.2])
