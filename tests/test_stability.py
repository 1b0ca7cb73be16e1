"""Linear stability of the straight column (reference/stability.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from models.column import DEFAULT_COLUMN, ColumnParams, ParameterError
from reference import stability as S
from reference.models import get_model

#: (m, L, k) of the weightless columns checked against Ziegler
ZIEGLER_CASES = [(1.0, 1.0, 100.0), (0.2, 3.0, 7.0), (5.0, 0.25, 1e4), (1e-3, 1e-2, 1e-3)]
#: gamma values below 2/3 where a flutter load from a stable state exists
GAMMAS = [0.01, 0.0981, 0.2, 0.3, 0.45, 0.6]
#: where the divergence boundary 5 - 3 gamma - 1/gamma is positive
DIVERGENCE_GAMMAS = [0.25, 0.3, 0.5, 0.7, 1.2]


def column(m=1.0, L=1.0, k=100.0, gamma=0.0, f=0.0):
    return ColumnParams(m=m, L=L, k=k, g=gamma * k / (m * L), F=f * k / L)


@pytest.mark.parametrize("m,L,k", ZIEGLER_CASES)
def test_ziegler_flutter_load_at_g0(m, L, k):
    """Root of the discriminant polished with brentq to ~4 eps: 1e-9 relative is the brief's
    requirement, met with margin (the root of a quadratic is well conditioned here)."""
    p = ColumnParams(m=m, L=L, k=k, g=0.0)
    expected = (3.5 - math.sqrt(2.0)) * k / L
    got = S.flutter_load(p)
    assert got == pytest.approx(expected, rel=1e-9), f"(m, L, k) = {(m, L, k)}: {got} vs {expected}"
    assert S.ziegler_flutter_load(p) == pytest.approx(expected, rel=1e-15)


@pytest.mark.parametrize("gamma", GAMMAS)
def test_flutter_closed_form_equals_numerical_with_gravity(gamma):
    p = column(gamma=gamma)
    closed, num = S.flutter_load_closed_form(p), S.flutter_load(p)
    assert closed is not None and num is not None
    # closed form: one sqrt, ~1e-16; numerical: brentq to 4 eps on the matrices; 1e-10 margin
    assert num == pytest.approx(closed, rel=1e-10), f"gamma={gamma}: numerical {num}, closed {closed}"


@pytest.mark.parametrize("gamma", [0.0, 0.0981, 0.3])
def test_flutter_load_is_where_an_eigenvalue_crosses(gamma):
    """Independent of the discriminant: max Re(s) of the 4x4 state matrix is ~0 just below the
    flutter load and clearly positive just above (growth ~ sqrt(dF) near coalescence)."""
    p = column(gamma=gamma)
    Ff = S.flutter_load(p)
    below = np.max(S.eigenvalues(p.with_(F=Ff * (1 - 1e-6))).real)
    above = np.max(S.eigenvalues(p.with_(F=Ff * (1 + 1e-6))).real)
    omega = max(abs(S.eigenvalues(p.with_(F=Ff)).imag))
    # below: the eigenvalues are imaginary up to round-off of eig (~1e-15 |s| / gap ~ 1e-8 |s|
    # near the double root); above: Re(s) ~ omega sqrt(1e-6) ~ 1e-3 omega
    assert below <= 1e-6 * omega, f"gamma={gamma}: Re(s) = {below:.3g} just below the flutter load"
    assert above >= 1e-4 * omega, f"gamma={gamma}: Re(s) = {above:.3g} just above the flutter load"


@pytest.mark.parametrize("gamma", [0.7, 1.2])
def test_no_flutter_load_beyond_two_thirds(gamma):
    p = column(gamma=gamma)
    assert S.flutter_load_closed_form(p) is None
    assert S.flutter_load(p) is None


def test_no_static_buckling_at_g0_ziegler_paradox():
    """At g = 0, det K = k^2 for every F: Euler's static criterion finds no critical load."""
    assert S.static_buckling_load(column(gamma=0.0)) is None
    assert S.divergence_boundaries(column(gamma=0.0)) == []


@pytest.mark.parametrize("gamma", [0.0, 0.0981, 0.2, 0.3, 0.5, 0.7, 1.2])
def test_follower_load_never_causes_static_buckling(gamma):
    """det K(F) = k^2 (1 - 5 gamma + 3 gamma^2 + f gamma) grows with F, so no load F takes a
    stable column through a zero frequency: static_buckling_load is None for every g >= 0."""
    assert S.static_buckling_load(column(gamma=gamma)) is None


@pytest.mark.parametrize("gamma", [0.0, 0.05, 0.0981, 0.2])
@pytest.mark.parametrize("m,L,k", [(1.0, 1.0, 100.0), (2.5, 0.4, 30.0)])
def test_divergence_load_is_the_upper_flutter_boundary(gamma, m, L, k):
    """Below gamma = (5 - sqrt 13)/6 the column is stable at F = 0 and enters divergence at the
    second coalescence, f = 7/2 - 2 gamma + sqrt((1-gamma)(2-gamma)) ((7/2 + sqrt 2) at g = 0).
    The numerical load is a brentq root of the discriminant polished to ~4 eps: 1e-9 relative."""
    p = column(m=m, L=L, k=k, gamma=gamma)
    want = S.divergence_load_closed_form(p)
    got = S.divergence_load(p)
    assert got == pytest.approx(want, rel=1e-9), f"gamma={gamma}: {got} vs closed form {want}"
    if gamma == 0.0:
        assert got == pytest.approx((3.5 + 2**0.5) * k / L, rel=1e-9)
    assert S.classify(p.with_(F=got * (1 - 1e-6))) == S.FLUTTER
    assert S.classify(p.with_(F=got * (1 + 1e-6))) == S.DIVERGENCE


@pytest.mark.parametrize("gamma", [0.3, 0.5])
def test_divergence_load_zero_when_buckled_by_self_weight(gamma):
    """gamma > (5 - sqrt 13)/6 ~ 0.232: det K < 0 at F = 0, the column buckles under its weight."""
    p = column(gamma=gamma)
    assert S.classify(p.with_(F=0.0)) == S.DIVERGENCE
    assert S.divergence_load(p) == 0.0


@pytest.mark.parametrize("gamma", DIVERGENCE_GAMMAS)
def test_divergence_boundary_equals_closed_form(gamma):
    """Where 5 - 3 gamma - 1/gamma > 0 the column buckles under its own weight for F below it
    and the follower load re-stabilises it statically above it."""
    p = column(gamma=gamma)
    expected = (5.0 - 3.0 * gamma - 1.0 / gamma) * p.k / p.L
    got = S.divergence_boundaries(p)
    assert len(got) == 1, f"gamma={gamma}: boundaries {got}"
    # det K is linear in F: the fitted root is exact to round-off, then polished by brentq
    assert got[0] == pytest.approx(expected, rel=1e-10), f"gamma={gamma}: {got[0]} vs {expected}"
    assert S.classify(p.with_(F=got[0] * (1 - 1e-6))) == S.DIVERGENCE
    a0_above = S.characteristic_coefficients(p.with_(F=got[0] * (1 + 1e-6)))[2]
    assert a0_above > 0, "det K must be positive above the divergence boundary"


@pytest.mark.parametrize("gamma", [0.05, 0.2])
def test_no_divergence_boundary_where_closed_form_is_negative(gamma):
    assert 5.0 - 3.0 * gamma - 1.0 / gamma < 0
    assert S.divergence_boundaries(column(gamma=gamma)) == []


@pytest.mark.parametrize("F", [0.0, 100.0, 300.0])
@pytest.mark.parametrize("g", [9.81, 0.0])
def test_state_matrix_equals_jacobian_of_exact_rhs(F, g):
    """Central differences of the exact RHS at the straight column, h = 1e-6: the RHS is odd in
    y, so the truncation error is (h^2/6) |f'''| ~ 1e-12 x w_k; round-off ~ eps |f| / h ~ 1e-14.
    1e-8 absolute (entries ~ 1e2) bounds both with margin."""
    p = DEFAULT_COLUMN.with_(g=g, F=F)
    f = get_model("exact")(p).rhs
    h = 1e-6
    J = np.column_stack([(f(0.0, h * e) - f(0.0, -h * e)) / (2 * h) for e in np.eye(4)])
    np.testing.assert_allclose(S.state_matrix(p), J, rtol=0, atol=1e-8)


def test_natural_frequencies_of_default_column_at_F0():
    """omega^2 = Lambda k/(m L^2) with Lambda the roots of S1 at f = 0 (solved here directly)."""
    p = DEFAULT_COLUMN
    gam = p.gamma
    Lam = np.roots([2.0, 6 * gam - 7, 3 * gam**2 - 5 * gam + 1])
    expected = sorted(np.sqrt(Lam.real) / p.time_scale)
    # eig of a 4x4 matrix: ~1e-15 relative
    np.testing.assert_allclose(S.natural_frequencies(p), expected, rtol=1e-12)


def test_stability_report_is_json_and_consistent():
    rep = S.undamped_report(DEFAULT_COLUMN)
    json.dumps(rep)
    assert rep["flutter_load"] == S.flutter_load(DEFAULT_COLUMN)
    assert rep["divergence_load"] == S.divergence_load(DEFAULT_COLUMN)
    assert rep["divergence_load"] == pytest.approx(rep["divergence_load_closed_form"], rel=1e-9)
    assert rep["static_buckling_load"] is None
    assert rep["classification"] == S.STABLE
    assert len(rep["frequencies"]) == 2


# -- the one API: any column (N, dampers) ----------------------------------------------------
# The one linear-stability API (``reference.stability``): any column, its N and its dampers
# as input, answers with the derivation that holds for it, bit for bit.
#
# Prediction: the API adds no arithmetic of its own, so for an undamped two-bar column every
# function returns exactly the coalescence analysis (S1, S2: ``undamped_*``), for a damped one
# exactly the Hurwitz analysis of ``reference.damped_stability`` with the column's joint
# dampers, and for N != 2 exactly the chain's (Eq. C5) -- compared with ``==`` / array
# equality, no tolerance. The names kept for older callers (``damped_stability.flutter_load``,
# ``classify`` and ``modal_summary`` without a damping matrix) are the API's.
from reference import damped_stability as ds  # noqa: E402
from reference import stability as st  # noqa: E402
from reference.continuum import chain  # noqa: E402

UNDAMPED = DEFAULT_COLUMN
DAMPED = DEFAULT_COLUMN.with_(c1=0.3, c2=0.2)
GENERAL = DEFAULT_COLUMN.with_(mu=3.0, kappa=0.5)
CHAIN = DEFAULT_COLUMN.with_(N=4, g=0.0)
DAMPED_CHAIN = CHAIN.with_(c1=0.3, c2=0.2)


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and np.array_equal(a, b)
    return a == b


@pytest.mark.parametrize("params", [UNDAMPED, GENERAL, UNDAMPED.with_(F=300.0)],
                         ids=["paper", "general", "flutter"])
def test_undamped_two_bar_column_is_the_coalescence_analysis(params):
    for name in ("state_matrix", "eigenvalues", "classify", "flutter_load", "modal_summary"):
        assert _same(getattr(st, name)(params), getattr(st, f"undamped_{name}")(params)), name


@pytest.mark.parametrize("params", [DAMPED, DAMPED.with_(F=250.0), GENERAL.with_(c1=0.1)],
                         ids=["damped", "damped-flutter", "general-damped"])
def test_damped_two_bar_column_is_the_hurwitz_analysis(params):
    C = ds.damping_matrix(params)
    assert _same(st.state_matrix(params), ds.state_matrix(params, C))
    assert _same(st.eigenvalues(params), ds.eigenvalues(params, C))
    assert st.classify(params) == ds.classify(params, C)
    assert st.modal_summary(params) == ds.modal_summary(params, C)
    assert st.flutter_load(params) == ds.flutter_load_for_damping(params)
    # the damped load differs from the undamped coalescence (the destabilization paradox)
    assert st.flutter_load(params) != st.undamped_flutter_load(params)


@pytest.mark.parametrize("params", [CHAIN, DAMPED_CHAIN, CHAIN.with_(F=90.0)],
                         ids=["chain", "damped-chain", "chain-flutter"])
def test_chain_is_the_chain_analysis(params):
    assert _same(st.state_matrix(params), chain.state_matrix_si(params))
    assert _same(st.eigenvalues(params), chain.eigenvalues_si(params))
    assert st.classify(params) == chain.classify(params)
    assert st.flutter_load(params) == chain.flutter_load_si(params)
    assert st.state_matrix(params).shape == (8, 8)
    ms = st.modal_summary(params)
    assert ms.classification == st.classify(params) and len(ms.eigenvalues) == 8


@pytest.mark.parametrize("params", [UNDAMPED, DAMPED, CHAIN, DAMPED_CHAIN])
def test_the_names_kept_for_older_callers_are_the_api(params):
    assert ds.flutter_load(params) == st.flutter_load(params)
    assert ds.classify(params) == st.classify(params)
    assert ds.modal_summary(params) == st.modal_summary(params)


def test_report_covers_every_column():
    """One report for every column; the flutter load it states is the API's (the damped
    column's fields without its Hopf block, which tests/test_hopf.py covers: ~14 s)."""
    for params in (UNDAMPED, CHAIN):
        rep = st.report(params)
        assert rep["flutter_load"] == st.flutter_load(params)
        assert rep["n_links"] == params.N and rep["classification"] == st.classify(params)
    fields = ds.report_fields(DAMPED)
    assert fields["flutter_load"] == st.flutter_load(DAMPED)
    assert fields["classification"] == st.classify(DAMPED)
    assert fields["flutter_load_undamped"] == st.undamped_flutter_load(DAMPED)


@pytest.mark.parametrize("col", [S.PAPER_COLUMN, (3.0, 0.5, 0.1)], ids=["paper", "general"])
def test_classification_from_the_root_formula_is_np_roots_one(col):
    """Real roots of det(K - Lambda M): their signs from the stable quadratic formula are the
    signs ``np.roots`` gives (the classification as it was), on the report's 121 x 81 grid and
    at, and 1e-15 .. 1e-5 around, every flutter and divergence boundary (where a root is near
    zero or the two meet, np.roots itself decides)."""
    def by_roots(f, gamma):
        a2, a1, a0 = S.dimensionless_coefficients(f, gamma, col)
        return S.FLUTTER if a1 * a1 - 4 * a2 * a0 < 0 else S._classify_by_roots(a2, a1, a0)
    points = [(f, g) for g in np.linspace(0.0, 1.0, 81) for f in np.linspace(0.0, 6.0, 121)]
    for g in np.linspace(0.0, 1.5, 16):
        for fb in S._flutter_boundaries_f(g, col) + S._divergence_boundaries_f(g, col):
            points += [(max(fb * (1 + d) + d, 0.0), g)
                       for d in (0.0, 1e-15, -1e-15, 1e-12, -1e-12, 1e-9, -1e-9, 1e-5, -1e-5)]
    got = [S._classify(f, g, col) for f, g in points]
    assert {S.STABLE, S.FLUTTER, S.DIVERGENCE} <= set(got)
    assert got == [by_roots(f, g) for f, g in points]


@pytest.mark.parametrize("params", [
    ColumnParams(m=1.0, L=1.0, k=100.0, g=9.81, F=100.0),
    ColumnParams(m=0.3, L=2.5, k=7.0, g=1.0, F=1.0, mu=3.0, kappa=0.5, J=0.1)],
    ids=["paper", "general"])
def test_stability_map_is_the_classification_of_each_cell(params):
    """The map classifies each (gamma, f) cell exactly as ``classify`` does the column built
    for that cell (the map skips building the copies, not the arithmetic): equal codes on a
    grid that crosses the flutter and divergence boundaries of both columns, and a cell out
    of ColumnParams' ranges is refused as the column would be."""
    f, g = np.linspace(0.0, 6.0, 25), np.linspace(0.0, 1.0, 17)
    codes = {"stable": 0, "flutter": 1, "divergence": 2}
    want = np.array([[codes[st.classify(params.with_(g=gam * params.k / (params.m * params.L),
                                                     F=x * params.k / params.L))]
                      for x in f] for gam in g])
    got = st.stability_map(params, f, g)
    assert set(np.unique(want)) == {0, 1, 2}, "the grid must cross both boundaries"
    np.testing.assert_array_equal(got, want)
    with pytest.raises(ParameterError, match="F"):
        st.stability_map(params, [0.0, -1.0], [0.1])
