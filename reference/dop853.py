"""DOP853 data shared by the two batch backends (``reference.batch``, ``reference._batch_numba``).

The 12-stage 8(5,3) Runge-Kutta pair of Hairer, Norsett & Wanner (Sec. II.10), its error
estimators and its 7th-order dense output: the coefficients of Hairer's ``dop853.f`` as
scipy's ``solve_ivp(method="DOP853")`` states them (``reference.dop853_tableau``, a copy of
scipy's private tableau module under scipy's BSD license: the same doubles). Also
scipy's step-size controller constants and the root tolerance of ``solve_ivp``'s event
location, and the status codes both backends write. Written once here so that the numpy
and the numba backend cannot drift apart; ``tests/test_dop853.py`` checks the order
conditions of the tableau and that it is the one ``solve_ivp`` integrates with.

Arrays (C-contiguous float64, so numba can freeze them as constants):

    C  : (16,)    nodes (rows 12..15: the dense-output stages)
    A  : (16, 16) stage coefficients (rows 12..15: the three dense-output stages)
    B  : (12,)    weights of the 8th-order solution
    E3 : (13,)    3rd-order error estimator weights (over K[0..12])
    E5 : (13,)    5th-order error estimator weights (over K[0..12])
    D  : (4, 16)  coefficients of the 7th-order dense output (rows 3..6 of F)
"""

from __future__ import annotations

import numpy as np

from reference import dop853_tableau as _tableau

N_STAGES = _tableau.N_STAGES                      # 12 stages of the 8th-order step
N_STAGES_EXTENDED = _tableau.N_STAGES_EXTENDED    # 16 with the 3 extra dense-output stages
INTERPOLATOR_POWER = _tableau.INTERPOLATOR_POWER  # 7 coefficient rows of the dense output

# -- as the kernels use them ---------------------------------------------------------------------
C = np.ascontiguousarray(_tableau.C, dtype=float)
A = np.ascontiguousarray(_tableau.A, dtype=float)
B = np.ascontiguousarray(_tableau.B, dtype=float)
E3 = np.ascontiguousarray(_tableau.E3, dtype=float)
E5 = np.ascontiguousarray(_tableau.E5, dtype=float)
D = np.ascontiguousarray(_tableau.D, dtype=float)

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0   # solve_ivp's RungeKutta controller
ERROR_ESTIMATOR_ORDER = 7
ERROR_EXPONENT = -1.0 / (ERROR_ESTIMATOR_ORDER + 1)  # -1/8
ROOT_XTOL = 4.0 * np.finfo(float).eps             # brentq xtol = rtol = 4 eps in solve_ivp

#: status codes written by both backends (mapped to models.trajectory statuses by the caller)
CODE_OK, CODE_DIVERGED, CODE_FAILED, CODE_BUDGET = 0, 1, 2, 3
