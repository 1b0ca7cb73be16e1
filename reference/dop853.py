"""DOP853 data shared by the two batch backends (``reference.batch``, ``reference._batch_numba``).

The 12-stage 8(5,3) Runge-Kutta pair of Hairer, Norsett & Wanner (Sec. II.10) with scipy's
tableau (``scipy.integrate._ivp.dop853_coefficients``), scipy's step-size controller
constants (``scipy.integrate._ivp.rk``) and the root tolerance of ``solve_ivp``'s event
location, plus the status codes both backends write. Written once here so that the numpy
and the numba backend cannot drift apart.

Arrays (C-contiguous float64, so numba can freeze them as constants):

    A  : (16, 16) stage coefficients (rows 12..15: the three dense-output stages)
    B  : (12,)    weights of the 8th-order solution
    E3 : (13,)    3rd-order error estimator weights (over K[0..12])
    E5 : (13,)    5th-order error estimator weights (over K[0..12])
    D  : (4, 16)  coefficients of the 7th-order dense output (rows 3..6 of F)
"""

from __future__ import annotations

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _scipy_dop

N_STAGES = _scipy_dop.N_STAGES                    # 12 stages of the 8th-order step
N_STAGES_EXTENDED = _scipy_dop.N_STAGES_EXTENDED  # 16 with the 3 extra dense-output stages
INTERPOLATOR_POWER = _scipy_dop.INTERPOLATOR_POWER  # 7 coefficient rows of the dense output

A = np.ascontiguousarray(_scipy_dop.A, dtype=float)
B = np.ascontiguousarray(_scipy_dop.B, dtype=float)
E3 = np.ascontiguousarray(_scipy_dop.E3, dtype=float)
E5 = np.ascontiguousarray(_scipy_dop.E5, dtype=float)
D = np.ascontiguousarray(_scipy_dop.D, dtype=float)

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0   # scipy.integrate._ivp.rk
ERROR_ESTIMATOR_ORDER = 7
ERROR_EXPONENT = -1.0 / (ERROR_ESTIMATOR_ORDER + 1)  # -1/8
ROOT_XTOL = 4.0 * np.finfo(float).eps             # brentq xtol = rtol = 4 eps in solve_ivp

#: status codes written by both backends (mapped to models.trajectory statuses by the caller)
CODE_OK, CODE_DIVERGED, CODE_FAILED, CODE_BUDGET = 0, 1, 2, 3
