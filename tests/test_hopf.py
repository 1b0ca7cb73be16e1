"""The Hopf normal form of the damped column (reference/hopf.py) against its predictions and
against the motion.

Predictions stated before measuring:
* B = 0: the equations are odd under q -> -q, so the second derivatives of the vector field
  vanish at the upright column (computed, to round-off);
* l1(consistent) = l1(exact) to round-off: (H2) uses the vector field up to third order, and
  the consistent truncation keeps every term of order <= 3 of the exact equations;
* l1(paper) - l1(exact) is the contribution (H5) of the cubic self-weight terms Eq. (41)
  drops: equal to ``paper_self_weight_shift`` to round-off, zero at g = 0 (ERRATA.md: the
  printed model's only cubic discrepancy is the self-weight), and growing with gamma;
* at F_c the envelope of q2 decays as 1/a^2 = 1/a0^2 - 2 l1 t, with a bias from the next
  normal-form term l2 r^5 that scales as a0^2 at a fixed run length: the fitted l1(a0) at
  a0 and a0/2 extrapolate (Richardson in a0^2) to the formula's l1 within the difference of
  two such extrapolations (the a0^4 remainder).
"""

import math

import numpy as np
import pytest

from models.column import ColumnParams, ParameterError
from reference import damped_stability as ds
from reference.hopf import HopfPoint, hopf_point, paper_self_weight_shift, report_fields


@pytest.fixture(scope="module")
def cycle_column():
    from crossval.damping_study import cycle_column
    return cycle_column()


@pytest.fixture(scope="module")
def points(cycle_column):
    return {m: hopf_point(cycle_column, m) for m in ("exact", "consistent", "paper")}


def test_quadratic_terms_vanish(points):
    for h in points.values():
        assert h.quadratic_residual <= 1e-14, h.model   # exact zeros, up to round-off


def test_consistent_l1_equals_exact(points):
    e, c = points["exact"], points["consistent"]
    # same cubic polynomial, two lambdified evaluations: a few ulps of O(1) terms
    assert abs(c.l1 - e.l1) <= 1e-12 * abs(e.l1)
    assert c.criticality == e.criticality == "supercritical"


def test_paper_l1_is_off_by_the_missing_self_weight(points, cycle_column):
    e, p = points["exact"], points["paper"]
    shift = paper_self_weight_shift(cycle_column)
    assert shift > 0.0                          # the missing terms are stabilising-cubic: l1 less negative
    # (H5) is a linear functional of the dropped cubic: round-off of the eigen-solve only
    assert abs((p.l1 - e.l1) - shift) <= 1e-10 * abs(e.l1)
    # ~13 % at gamma = 0.0981 (README: Eq. 41 + damping's l1 is 13 % too small)
    assert 0.10 < shift / abs(e.l1) < 0.16


def test_paper_agrees_at_zero_gravity_and_shift_grows_with_gamma(cycle_column):
    shifts = []
    for g in (0.0, 4.905, 9.81, 19.62):
        col = cycle_column.with_(g=g)
        e, p = hopf_point(col, "exact"), hopf_point(col, "paper")
        shifts.append(p.l1 - e.l1)
        if g == 0.0:
            assert abs(p.l1 - e.l1) <= 1e-13 * abs(e.l1)   # identical cubic terms at g = 0
    assert all(b > a for a, b in zip(shifts, shifts[1:]))   # grows with gamma, from 0


def test_hopf_point_fields_and_amplitude_law(points):
    e = points["exact"]
    d = e.as_dict()
    assert HopfPoint.from_dict(d) == e
    # H4: c1/c2 is the mode ratio; c2 = sqrt(Re s' F_c / |l1|)
    assert math.isclose(e.amplitude_q1 / e.amplitude_q2, e.mode_ratio, rel_tol=1e-14)
    assert math.isclose(e.amplitude_q2, math.sqrt(e.dsigma_dF * e.F_c / abs(e.l1)), rel_tol=1e-14)
    assert e.dsigma_dF > 0.0 and e.omega > 0.0     # transversal crossing, oscillatory


def test_growth_rate_derivative_matches_eigenvalues(cycle_column, points):
    e = points["exact"]
    h = 1e-4 * e.F_c
    s_plus = max(ds.eigenvalues(cycle_column.with_(F=e.F_c + h)).real)
    s_minus = max(ds.eigenvalues(cycle_column.with_(F=e.F_c - h)).real)
    # the eigenvalue is smooth in F: central difference error O(h^2 s''') ~ 1e-12, round-off
    # of the eigenvalues ~1e-15 / h ~ 1e-13 relative
    assert math.isclose((s_plus - s_minus) / (2 * h), e.dsigma_dF, rel_tol=1e-6)


def test_l1_against_the_envelope_decay_at_F_c(points):
    """The measured l1 (envelope of q2 at F_c, the normalisation of H3) at a0 = 0.1, 0.05,
    0.025 rad: the bias ~ a0^2 (next normal-form order) is removed by Richardson, and the
    formula must lie within the a0^4 remainder (difference of the two extrapolations)."""
    from crossval.damping_study import critical_envelope
    l1 = {a: critical_envelope("exact", amplitude=a)["l1"] for a in (0.1, 0.05, 0.025)}
    r_coarse = (4 * l1[0.05] - l1[0.1]) / 3
    r_fine = (4 * l1[0.025] - l1[0.05]) / 3
    bound = abs(r_fine - r_coarse)
    formula = points["exact"].l1
    assert abs(r_fine - formula) <= bound, (l1, r_fine, formula, bound)
    # the bias shrinks as a0^2: successive differences in the ratio ~4 (2.5 .. 6)
    ratio = (l1[0.1] - l1[0.05]) / (l1[0.05] - l1[0.025])
    assert 2.5 < ratio < 6.0


def test_hopf_refuses_what_is_not_a_hopf_point():
    with pytest.raises(ParameterError, match="c1"):
        hopf_point(ColumnParams(), "exact")
    with pytest.raises(ParameterError, match="mu = 1.5"):
        hopf_point(ColumnParams(mu=1.5, c1=1.0, c2=1.0), "paper")
    assert report_fields(ColumnParams()) == {"hopf": None}
    block = report_fields(ColumnParams(c1=1.0, c2=1.0))["hopf"]
    assert set(block) >= {"l1", "criticality", "amplitude_q1", "amplitude_q2", "frequency"}


@pytest.mark.slow
def test_cycle_amplitudes_near_onset_follow_the_normal_form(points):
    """max|q2| of the exact cycle at dF = 0.01, 0.02, 0.05: A/sqrt(dF) = c2 (1 + O(dF)); a
    quadratic in dF through the three extrapolates to c2 within the difference between it and
    the linear extrapolation from the two smallest dF (the O(dF^2) remainder)."""
    from crossval.damping_study import cycle_run
    e = points["exact"]
    ys = {}
    for dF in (0.01, 0.02, 0.05):
        q0 = (e.amplitude_q1 * math.sqrt(dF), e.amplitude_q2 * math.sqrt(dF))
        r = cycle_run("exact", dF, q0)
        assert r["status"] == "ok"
        ys[dF] = r["amplitude"][1] / math.sqrt(dF)
    x = np.array(sorted(ys))
    y = np.array([ys[v] for v in x])
    quad = np.polyval(np.polyfit(x, y, 2), 0.0)
    lin = y[0] - x[0] * (y[1] - y[0]) / (x[1] - x[0])
    assert abs(quad - e.amplitude_q2) <= abs(quad - lin), (ys, quad, lin, e.amplitude_q2)
