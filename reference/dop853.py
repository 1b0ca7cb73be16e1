"""DOP853 data shared by the two batch backends (``reference.batch``, ``reference._batch_numba``).

The 12-stage 8(5,3) Runge-Kutta pair of Hairer, Norsett & Wanner (Sec. II.10), its error
estimators and its 7th-order dense output, read from scipy's public solver class
``scipy.integrate.DOP853`` (the arrays ``solve_ivp(method="DOP853")`` integrates with:
``A``, ``B``, ``C`` of the 12 stages, ``A_EXTRA``, ``C_EXTRA`` of the three dense-output
stages, ``E3``, ``E5``, ``D``), assembled here into the extended tableau the kernels use;
plus scipy's step-size controller constants, the root tolerance of ``solve_ivp``'s event
location, and the status codes both backends write. Written once here so that the numpy
and the numba backend cannot drift apart; ``tests/test_dop853.py`` checks the order
conditions of the tableau.

Arrays (C-contiguous float64, so numba can freeze them as constants):

    C  : (16,)    nodes (row 12: the FSAL stage, c = 1; rows 13..15: the dense-output stages)
    A  : (16, 16) stage coefficients (row 12: the weights B; rows 13..15: the three
                  dense-output stages)
    B  : (12,)    weights of the 8th-order solution
    E3 : (13,)    3rd-order error estimator weights (over K[0..12])
    E5 : (13,)    5th-order error estimator weights (over K[0..12])
    D  : (4, 16)  coefficients of the 7th-order dense output (rows 3..6 of F)
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import DOP853 as _Solver

N_STAGES = int(_Solver.n_stages)                      # 12 stages of the 8th-order step
N_STAGES_EXTENDED = N_STAGES + 1 + len(_Solver.C_EXTRA)  # 16: the FSAL stage + 3 dense-output
INTERPOLATOR_POWER = 3 + len(_Solver.D)               # 7 coefficient rows of the dense output


def _extended_tableau() -> tuple[np.ndarray, np.ndarray]:
    """(A (16, 16), C (16,)): the 12 stages, the FSAL stage (row 12 = B, c = 1) and the
    three extra stages of the dense output, as in solve_ivp's step and its dense output."""
    n, ne = N_STAGES, N_STAGES_EXTENDED
    A = np.zeros((ne, ne))
    A[:n, :n] = _Solver.A
    A[n, :n] = _Solver.B
    A[n + 1:, :] = _Solver.A_EXTRA
    C = np.concatenate([np.asarray(_Solver.C, dtype=float), [1.0],
                        np.asarray(_Solver.C_EXTRA, dtype=float)])
    return A, C


_A, _C = _extended_tableau()
A = np.ascontiguousarray(_A, dtype=float)
C = np.ascontiguousarray(_C, dtype=float)
B = np.ascontiguousarray(_Solver.B, dtype=float)
E3 = np.ascontiguousarray(_Solver.E3, dtype=float)
E5 = np.ascontiguousarray(_Solver.E5, dtype=float)
D = np.ascontiguousarray(_Solver.D, dtype=float)

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0   # solve_ivp's RungeKutta controller
ERROR_ESTIMATOR_ORDER = int(_Solver.error_estimator_order)   # 7
ERROR_EXPONENT = -1.0 / (ERROR_ESTIMATOR_ORDER + 1)  # -1/8
ROOT_XTOL = 4.0 * np.finfo(float).eps             # brentq xtol = rtol = 4 eps in solve_ivp

#: status codes written by both backends (mapped to models.trajectory statuses by the caller)
CODE_OK, CODE_DIVERGED, CODE_FAILED, CODE_BUDGET = 0, 1, 2, 3


def tableau_bytes() -> bytes:
    """The tableau's values as bytes (for cache keys: a scipy that changed a coefficient
    gives another key)."""
    return b"".join(a.tobytes() for a in (A, B, C, E3, E5, D))
