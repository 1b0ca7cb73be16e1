"""Beyond flutter: long post-flutter runs, their measures, dynamic stability maps.

``measures``: pure signal measures of one run (amplitude, band, spectrum, Poincare section,
attracting test, amplitude exponent). Public names are re-exported here.
"""

from crossval.postflutter.measures import (BROADBAND, NO_OSCILLATION, PERIODIC, QUASI_PERIODIC,
                                           SPECTRUM_CLASSES, AttractingTest, Band, Lines, Section,
                                           Window, amplitude_band, attracting_test,
                                           classify_spectrum, fit_amplitude_exponent,
                                           late_window, modulation_frequency, poincare_section,
                                           spectral_lines, stationarity, window_amplitude)

__all__ = ["BROADBAND", "NO_OSCILLATION", "PERIODIC", "QUASI_PERIODIC", "SPECTRUM_CLASSES",
           "AttractingTest", "Band", "Lines", "Section", "Window", "amplitude_band",
           "attracting_test", "classify_spectrum", "fit_amplitude_exponent", "late_window",
           "modulation_frequency", "poincare_section", "spectral_lines", "stationarity",
           "window_amplitude"]
