"""The DOP853 tableau of the batch kernels (``reference.dop853``, read from scipy's public
``scipy.integrate.DOP853``): an 8th-order pair, assembled into the extended tableau as
``solve_ivp`` steps with it.

Theory: a Runge-Kutta method of order 8 satisfies the quadrature conditions
sum_i b_i c_i^k = 1/(k+1) for k = 0..7 (and, being a DOP853 of order exactly 8, not for
k = 8); its stages are consistent, sum_j a_ij = c_i; an error estimator is a difference of
two weight vectors that both integrate constants exactly, so its weights sum to 0. In double
precision each such sum carries round-off of a few ulp of the largest term (|a_ij| <= 44,
|d_ij| <= 530): 1e-14 bounds it for the weights, 1e-13 for the row sums.
"""

from __future__ import annotations

import numpy as np

from reference import dop853 as d


def test_quadrature_conditions_of_order_eight_and_not_nine():
    c = d.C[:d.N_STAGES]
    for k in range(8):
        assert abs(d.B @ c ** k - 1.0 / (k + 1)) < 1e-14, k
    # order exactly 8: the k = 8 condition fails by far more than round-off (2.7e-5)
    assert abs(d.B @ c ** 8 - 1.0 / 9) > 1e-6


def test_stages_consistent_and_estimators_sum_to_zero():
    assert np.max(np.abs(d.A.sum(axis=1) - d.C)) < 1e-13
    assert abs(d.E3.sum()) < 1e-14 and abs(d.E5.sum()) < 1e-14
    assert d.A.shape == (d.N_STAGES_EXTENDED, d.N_STAGES_EXTENDED)
    assert d.D.shape == (d.INTERPOLATOR_POWER - 3, d.N_STAGES_EXTENDED)
    assert all(a.flags.c_contiguous and a.dtype == np.float64
               for a in (d.A, d.B, d.C, d.E3, d.E5, d.D))


def test_the_extended_tableau_is_solve_ivps():
    """The kernels step and interpolate as solve_ivp does: the 12 stages are the solver's,
    row 12 is the FSAL stage (the weights B at c = 1), rows 13..15 its dense-output stages;
    their values are the solver class's, bit for bit."""
    from scipy.integrate import DOP853
    n = DOP853.n_stages
    assert n == d.N_STAGES and DOP853.error_estimator_order + 1 == -1.0 / d.ERROR_EXPONENT
    parts = {"A": (d.A[:n, :n], DOP853.A), "B": (d.A[n, :n], DOP853.B),
             "A_EXTRA": (d.A[n + 1:], DOP853.A_EXTRA), "C": (d.C[:n], DOP853.C),
             "C_EXTRA": (d.C[n + 1:], DOP853.C_EXTRA), "E3": (d.E3, DOP853.E3),
             "E5": (d.E5, DOP853.E5), "D": (d.D, DOP853.D)}
    for name, (mine, theirs) in parts.items():
        theirs = np.asarray(theirs, dtype=float)
        assert theirs.shape == mine.shape and theirs.tobytes() == mine.tobytes(), name
    assert d.C[n] == 1.0 and not d.A[:n, n:].any()      # explicit, FSAL
    assert len(d.tableau_bytes()) == 8 * sum(a.size for a in (d.A, d.B, d.C, d.E3, d.E5, d.D))


def test_no_private_scipy_module_is_imported_by_the_library():
    import re
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    pattern = re.compile(r"^\s*(from|import)\s+scipy(\.\w+)*\._", re.M)
    hits = [str(p.relative_to(root)) for top in ("reference", "crossval", "models")
            for p in (root / top).rglob("*.py") if pattern.search(p.read_text())]
    assert not hits, hits
