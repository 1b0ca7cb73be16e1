"""Beck's continuous column, the linear N-link chain and the beam FE model.

Theory stated before measuring (reference/continuum/study.py has the reasoning):
  * Beck (1952): flutter of the follower-loaded cantilever at P L^2/EI = 20.05 (literature,
    4 significant digits); our characteristic-equation value must agree with an independent
    method (the FEM, Richardson-extrapolated) to 1e-4 relative at least.
  * Chain: p_N = p* (1 - 1/N) + O(N^-2): first order, leading constant -p*, from below.
  * Hermite-cubic FEM: O(n_el^-4), from above, next term O(n_el^-6).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq, fsolve

from models.column import ColumnParams, ParameterError
from reference import stability
from reference.continuum import beam_fem, beck, chain
from reference.continuum.beam_fem import HermiteBeamElement
from reference.continuum.coalescence import lowest_modes
from reference.continuum.convergence import fit_error_law, richardson
from reference.continuum.study import continuum_study, leading_error_constant

ZIEGLER_P = 4.0 * (3.5 - math.sqrt(2.0))  # N = 2: f* N^2 with f* = 7/2 - sqrt 2


@pytest.fixture(scope="module")
def study():
    """Chains N = 2 ... 160 and meshes of 2 ... 64 elements (~1.5 s CPU)."""
    return continuum_study()


# -- Beck's continuum ---------------------------------------------------------
def test_unloaded_roots_are_the_cantilever_frequencies():
    """At p = 0, (B3) is 1 + cos b cosh b = 0 with Omega = b^2, solved here on its own."""
    cant = [brentq(lambda b: 1 + math.cos(b) * math.cosh(b), a, c, xtol=1e-15)
            for a, c in ((1.0, 2.5), (4.0, 5.5))]
    got = beck.frequencies(0.0)
    # both brentq to ~1e-15 in b; b^2 doubles the relative error: 1e-12 is round-off margin
    assert got == pytest.approx([b * b for b in cant], rel=1e-12)


@pytest.mark.parametrize("p", [5.0, 12.0, 19.0])
def test_closed_form_has_the_roots_of_the_boundary_determinant(p):
    """(B3) was eliminated by hand from the 4x4 boundary system (B1); the roots of det of
    that system, found numerically, must be the same."""
    closed = beck.frequencies(p)
    det = lambda w: np.linalg.det(beck.boundary_matrix(p, w))  # noqa: E731
    for w in closed:
        root = brentq(det, w * (1 - 1e-3), w * (1 + 1e-3), xtol=1e-14)
        # det grows like cosh(l2) ~ 1e4: brentq to ~1e-13 relative; margin 10x
        assert root == pytest.approx(w, rel=1e-12), f"p={p}: det root {root} vs (B3) {w}"


def test_flutter_is_the_coalescence_of_the_two_lowest_branches():
    b = beck.flutter()
    below = beck.frequencies(b.coefficient * (1 - 1e-4))
    above = beck.frequencies(b.coefficient * (1 + 1e-4), n=1, omega_max=30.0)
    # just below: two real roots close to Omega* (they meet like sqrt(p* - p): gap ~ 1e-2 Omega*)
    assert len(below) == 2 and below[0] < b.omega < below[1]
    assert below[1] - below[0] < 0.05 * b.omega
    # just above: the pair has left the real axis, no real root below Omega_3 ~ 50
    assert above == []


def test_beck_coefficient_against_the_literature_and_a_second_continuum_method():
    """Literature 20.05 (4 digits: |error| <= 0.005). Second method on the 4x4 determinant of
    (B1), not (B3): the double root det = d det/dOmega = 0 by fsolve."""
    b = beck.flutter()
    assert abs(b.coefficient - 20.05) <= 0.005

    def conditions(x):
        p, w = x
        d = lambda ww: np.linalg.det(beck.boundary_matrix(p, ww)) / math.cosh(beck.wavenumbers(p, ww)[1])  # noqa: E731
        h = 1e-5 * w
        return [d(w), (d(w + h) - d(w - h)) / (2 * h)]

    p2, w2 = fsolve(conditions, [20.0, 11.0], xtol=1e-13)
    # central difference O(h^2) ~ 1e-10 in the derivative moves p by ~1e-9; 6 significant
    # digits asked, 1e-8 relative checked
    assert p2 == pytest.approx(b.coefficient, rel=1e-8)
    assert w2 == pytest.approx(b.omega, rel=1e-5)  # Omega at a fold: only ~sqrt of p's accuracy


# -- the linear chain -----------------------------------------------------------
def test_two_link_chain_is_the_two_bar_column():
    p = ColumnParams(m=0.7, L=1.3, k=42.0, g=9.81, F=17.0)
    M_si, K_si = stability.linear_matrices(p)
    mats = chain.chain_matrices(2)
    # same arithmetic up to the order of operations: round-off only
    np.testing.assert_allclose(mats.mass * p.m * p.L**2, M_si, rtol=1e-15, err_msg="mass")
    np.testing.assert_allclose(mats.stiffness(p.f, p.gamma) * p.k, K_si, rtol=1e-14,
                               atol=1e-13 * p.k, err_msg="stiffness")
    got = chain.flutter_coefficient(2).load
    assert got == pytest.approx(ZIEGLER_P, rel=1e-12)  # brentq on the discriminant to ~4 eps


@pytest.mark.parametrize("n_links", [3, 4])
def test_chain_matrices_match_a_sympy_lagrange_linearization(n_links):
    """Independent route: positions of the masses -> T, V_g, U and the follower's virtual work
    in SymPy, linearized about q = 0; compared entry by entry (exact rationals)."""
    q = sp.symbols(f"q1:{n_links + 1}")
    qd = sp.symbols(f"w1:{n_links + 1}")
    gam, f = sp.symbols("gamma f")
    x = y = 0
    T = V = 0
    pos = []
    for a in range(n_links):
        x, y = x + sp.sin(q[a]), y + sp.cos(q[a])
        pos.append((x, y))
        mass = 1 if a == n_links - 1 else 2                      # 2m inside, m at the tip
        vx = sum(sp.diff(x, qq) * w for qq, w in zip(q, qd))
        vy = sum(sp.diff(y, qq) * w for qq, w in zip(q, qd))
        T += sp.Rational(mass, 2) * (vx**2 + vy**2)
        V += gam * mass * y                                        # units m g L / k = gamma
    V += sum(sp.Rational(1, 2) * (q[a] - (q[a - 1] if a else 0)) ** 2 for a in range(n_links))
    tx, ty = pos[-1]
    Q = [f * (-sp.sin(q[-1]) * sp.diff(tx, qq) - sp.cos(q[-1]) * sp.diff(ty, qq)) for qq in q]
    zero = {s: 0 for s in q + qd}
    M = sp.Matrix(n_links, n_links, lambda i, j: sp.diff(T, qd[i], qd[j]).subs(zero))
    K = sp.Matrix(n_links, n_links, lambda i, j: (sp.diff(V, q[i], q[j]) - sp.diff(Q[i], q[j])).subs(zero))
    mats = chain.chain_matrices(n_links)
    assert np.array_equal(np.array(M, dtype=float), mats.mass)
    for g_val, f_val in ((0.0, 0.0), (0.25, 0.0), (0.0, 0.5), (0.1, 0.3)):
        Kn = np.array(K.subs({gam: g_val, f: f_val}), dtype=float)
        np.testing.assert_allclose(mats.stiffness(f_val, g_val), Kn, atol=1e-15,
                                   err_msg=f"N={n_links}, gamma={g_val}, f={f_val}")


def test_chain_flutter_onset_by_the_eigenvalues_themselves():
    """Not through the discriminant: omega^2 of the lowest pair real just below p*, complex
    (|Im| ~ sqrt(dp)) just above."""
    n = 8
    p_star = chain.flutter_coefficient(n).load
    mats = chain.chain_matrices(n)
    for sign in (-1, 1):
        p = p_star * (1 + sign * 1e-5)
        mu = lowest_modes(mats.mass, mats.stiffness(chain.follower_ratio(p, n), 0.0), 2)
        im = np.max(np.abs(mu.imag)) / np.max(np.abs(mu))
        if sign < 0:
            # eig round-off at a near-double root ~ sqrt(eps)
            assert im < 1e-7, f"complex pair below p*: {mu}"
        else:
            assert im > 1e-4, f"no complex pair above p*: {mu}"  # ~ sqrt(1e-5) = 3e-3


def test_chain_rejects_bad_link_counts():
    for bad in (0, -3, 2.5, True, "4"):
        with pytest.raises(ParameterError, match="N = "):
            chain.chain_matrices(bad)
    with pytest.raises(ParameterError, match="n_elements"):
        beam_fem.assemble(0)


# -- convergence to the continuum: one base class, subclasses give the rates -------
class ConvergenceToBeck:
    """Base: a series must converge to Beck's coefficient at its predicted rate, from the
    predicted side, and its Richardson extrapolation must land within 0.1 %."""

    series_name: str
    expected_order: float
    #: the fitted log-log slope is biased by the next term of the expansion; the bound says how much
    order_tol: float
    sign: int                                   # +1 from above, -1 from below

    def series(self, study):
        return getattr(study, self.series_name)

    def test_fitted_order(self, study):
        law = self.series(study).law
        assert abs(law.order - self.expected_order) <= self.order_tol, (
            f"{self.series_name}: fitted order {law.order:.4f} over n = {law.ns}, "
            f"expected {self.expected_order} +- {self.order_tol}")

    def test_side(self, study):
        s = self.series(study)
        errs = np.sign(np.array(s.coefficients) - study.beck)
        assert np.all(errs == self.sign), f"{self.series_name}: errors {errs}"

    def test_richardson_lands_on_the_continuum(self, study):
        s = self.series(study)
        rel = abs(s.extrapolated - study.beck) / study.beck
        assert rel <= 1e-3, f"{self.series_name}: Richardson {s.extrapolated} vs Beck {study.beck}"
        # and within its own a-posteriori estimate (last two columns), factor 2 margin
        assert abs(s.extrapolated - study.beck) <= 2 * s.extrapolation_error_estimate + 1e-12 * study.beck


class TestChainConvergence(ConvergenceToBeck):
    series_name = "chain"
    expected_order = 1.0
    # over N = 40..160 the O(N^-2)/O(N^-1) ratio ~ 1/N biases the slope by a few 1e-2
    order_tol = 0.05
    sign = -1

    def test_leading_constant_is_minus_beck(self, study):
        """Effective length L_total + l/2 predicts a1 = -p*; Richardson of N e(N) leaves
        O(N^-2) ~ 1e-4 at N = 160."""
        a1 = leading_error_constant(study.chain, study.beck)
        assert a1 / study.beck == pytest.approx(-1.0, abs=1e-3)

    def test_table_reaches_160_links(self, study):
        assert study.chain.ns[0] == 2 and study.chain.ns[-1] >= 160
        assert study.chain.coefficient(2) == pytest.approx(ZIEGLER_P, rel=1e-12)


class TestFemConvergence(ConvergenceToBeck):
    series_name = "fem"
    expected_order = HermiteBeamElement.expected_order()   # 4, from the element's data
    # over 8..64 elements the O(h^6) term biases the slope by ~ (a6/a4) h^2 ~ 1e-2
    order_tol = 0.05
    sign = +1

    def test_beck_against_the_extrapolated_fem(self, study):
        """The issue's check: Beck's value to 1e-4 relative of an independent method."""
        assert study.fem.extrapolated == pytest.approx(study.beck, rel=1e-4)


def test_richardson_removes_the_stated_powers_exactly():
    ns = [4, 8, 16, 32]
    v = [3.0 + 2.0 / n + 5.0 / n**2 - 1.0 / n**3 for n in ns]
    assert richardson(ns, v, (1, 2, 3))[-1][-1] == pytest.approx(3.0, abs=1e-13)
    law = fit_error_law(ns, [3.0 + 7.0 * n**-4.0 for n in ns], 3.0)
    assert law.order == pytest.approx(4.0, abs=1e-12) and law.constant == pytest.approx(7.0, rel=1e-11)
    with pytest.raises(ValueError, match="geometric"):
        richardson([4, 8, 12], v[:3], (1,))


def test_cli_stability_continuum_json(capsys):
    from crossval.cli import EXIT_BAD_INPUT, EXIT_OK, main
    import json
    assert main(["stability", "--continuum", "--json"]) == EXIT_OK
    out = json.loads(capsys.readouterr().out)
    assert out["flutter_coefficient"] == beck.flutter_coefficient()  # same function, bit for bit
    assert main(["stability", "--continuum", "--param", "m=2"]) == EXIT_BAD_INPUT
    assert "--continuum" in capsys.readouterr().err
