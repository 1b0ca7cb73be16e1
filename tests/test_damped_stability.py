"""Linear stability with joint damping: the damped flutter load, the destabilization paradox
(vanishing-damping limit along beta = c2/c1, 41/28 k/L at beta = 1) and the mass-proportional
exception."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import sympy as sp

from crossval.cli import main
from models.column import DEFAULT_COLUMN, ColumnParams
from reference import damped_stability as ds
from reference import derivation_damping as DD
from reference import stability as undamped
from reference.derivation import f_, gamma_

WEIGHTLESS = DEFAULT_COLUMN.with_(g=0.0)


def rayed(params, zeta, beta):
    c = zeta * params.damping_scale
    return params.with_(c1=c, c2=beta * c)


def test_coefficients_are_the_derived_ones():
    """The numerical quartic from the matrices equals the SymPy R7 (both exact polynomial
    arithmetic on the same numbers: round-off ~1e-16 x k^2 = 1e-12)."""
    sym = DD.characteristic_coefficients()
    for p in (rayed(DEFAULT_COLUMN.with_(F=150.0), 0.03, 0.7), rayed(WEIGHTLESS, 0.2, 3.0)):
        num = np.array(ds.characteristic_coefficients(p))
        # SI -> dimensionless: s = s~/T (T = time_scale), M s^2, C s, K are all k x (~),
        # so a_j = k^2 T^j a~_j (order a4 .. a0)
        scale = np.array([p.k**2 * p.time_scale**j for j in (4, 3, 2, 1, 0)])
        sub = {f_: p.f, gamma_: p.gamma, DD.zeta1: p.zeta1, DD.zeta2: p.zeta2}
        want = np.array([float(c.subs(sub)) for c in sym])
        np.testing.assert_allclose(num / scale, want, rtol=1e-12,
                                   atol=1e-12, err_msg="quartic coefficients")


@pytest.mark.parametrize("zeta,beta,gravity", [(0.01, 1.0, False), (0.05, 0.3, True),
                                               (0.2, 4.0, True), (1e-4, 1.0, True)])
def test_damped_flutter_load_eigenvalues_cross_there(zeta, beta, gravity):
    """Predicted: at the Hurwitz root a complex pair crosses Re s = 0, so 0.1 % below all
    Re s < 0 and 0.1 % above one pair has Re s > 0; the closed form D1 gives the same load
    (linear root, two evaluations of the same rational function: 1e-12)."""
    base = DEFAULT_COLUMN if gravity else WEIGHTLESS
    p = rayed(base, zeta, beta)
    Fc = ds.flutter_load(p)
    assert Fc == pytest.approx(ds.flutter_load_closed_form(p), rel=1e-12)
    assert ds.classify(p.with_(F=0.999 * Fc)) == ds.STABLE
    assert ds.classify(p.with_(F=1.001 * Fc)) == ds.FLUTTER
    s = ds.eigenvalues(p.with_(F=Fc))
    crossing = s[np.argmax(s.real)]
    # at the root, Re s of the crossing pair is ~0 up to the eigenvalue round-off (~1e-13 |s|)
    assert abs(crossing.real) < 1e-9 * abs(crossing) and abs(crossing.imag) > 1.0
    a4, a3, a2, a1, a0 = ds.characteristic_coefficients(p.with_(F=Fc))
    assert abs(crossing.imag) == pytest.approx(math.sqrt(a1 / a3), rel=1e-9)


def test_paradox_limit_is_41_over_28_at_beta_1():
    """Kirillov & Verhulst (ZAMM 2010): equal dampers, g = 0, vanishing damping -> 41/28 k/L.
    The closed form D2 is one rational expression (round-off ~1e-16); the SymPy limit R9 is
    exact; the measured damped loads approach it as zeta^2 (Richardson: ~1e-15)."""
    assert ds.vanishing_damping_limit(1.0, 0.0) == pytest.approx(41 / 28, rel=1e-15)
    assert DD.vanishing_damping_limit().subs({DD.beta: 1, gamma_: 0}) == sp.Rational(41, 28)
    num = ds.vanishing_damping_limit_numeric(WEIGHTLESS, 1.0)
    assert abs(num["f_extrapolated"] / (41 / 28) - 1) < 1e-9
    # the damped load itself is above the limit by O(zeta^2): a 4th decade of zeta moves it
    # by 1e-2 of the previous step
    steps = np.abs(np.diff(num["f"]))
    assert np.all(steps[1:] / steps[:-1] < 0.011)
    # and far below Ziegler's 7/2 - sqrt 2: the paradox (a 30 % drop)
    assert 41 / 28 < 0.71 * (3.5 - math.sqrt(2))


@pytest.mark.parametrize("beta,gamma", [(0.3, 0.0), (5.0, 0.0981), (0.05, 0.2)])
def test_second_beta_against_the_derived_formula(beta, gamma):
    """D2 (typed) = R9 (SymPy) exactly, and the damped loads measured on the ray converge to it
    (Richardson extrapolated: to ~1e-12 relative, the round-off of the Hurwitz root)."""
    exact = float(DD.vanishing_damping_limit().subs({DD.beta: beta, gamma_: gamma}))
    assert ds.vanishing_damping_limit(beta, gamma) == pytest.approx(exact, rel=1e-14)
    m, L, k = 1.0, 1.0, 100.0
    p = ColumnParams(m=m, L=L, k=k, g=gamma * k / (m * L))
    num = ds.vanishing_damping_limit_numeric(p, beta)
    assert abs(num["f_extrapolated"] / exact - 1) < 1e-9


def test_limit_touches_ziegler_only_on_one_ray():
    """At g = 0, f_0 = 7/2 - (u + 2/u)/2 with u = (1 + 6 beta)/(1 + beta) <= 7/2 - sqrt 2,
    equal only at u = sqrt 2: below Ziegler's load on every other ray."""
    fz = 3.5 - math.sqrt(2.0)
    assert ds.vanishing_damping_limit(ds.BETA_NO_PARADOX_G0) == pytest.approx(fz, rel=1e-14)
    betas = np.geomspace(1e-3, 1e3, 61)
    assert np.all(np.array([ds.vanishing_damping_limit(b) for b in betas]) < fz)


def test_mass_proportional_damping_shows_no_paradox():
    """C = alpha M (R10): the flutter load tends to the undamped one from above as alpha -> 0
    (the damped pair's Re s shifts by -alpha/2: stabilizing), unlike every joint-damper ray.
    The SymPy limit of H3/alpha^2 is (a multiple of) the undamped discriminant S1."""
    M, _ = undamped.linear_matrices(WEIGHTLESS)
    Fz = undamped.flutter_load(WEIGHTLESS)
    loads = [ds.flutter_load_for_damping(WEIGHTLESS, a * M) for a in (1e-1, 1e-2, 1e-3)]
    assert all(F > Fz for F in loads)
    assert abs(loads[-1] / Fz - 1) < 1e-6
    lim = DD.mass_proportional_limit().subs(gamma_, 0)
    roots = sp.solve(lim, f_)
    assert min(float(r) for r in roots) == pytest.approx(3.5 - math.sqrt(2), rel=1e-14)


def test_zero_damping_returns_the_undamped_results():
    for p in (DEFAULT_COLUMN, WEIGHTLESS.with_(F=100.0)):
        assert ds.flutter_load(p) == undamped.flutter_load(p)
        assert ds.classify(p) == undamped.classify(p)
        assert ds.modal_summary(p) == undamped.modal_summary(p)


def test_cli_stability_damped_json(capsys):
    c = 0.01 * WEIGHTLESS.damping_scale
    assert main(["stability", "--param", "g=0", "--param", f"c1={c}", "--param", f"c2={c}",
                 "--json", "--damping-limit", "1"]) == 0
    rep = json.loads(capsys.readouterr().out)
    p = WEIGHTLESS.with_(c1=c, c2=c)
    assert rep["flutter_load"] == ds.flutter_load(p)
    assert rep["flutter_load_undamped"] == undamped.flutter_load(WEIGHTLESS)
    assert rep["damping"]["zeta1"] == pytest.approx(0.01, rel=1e-15)
    assert rep["damping_limit"]["F"] == pytest.approx(41 / 28 * 100.0, rel=1e-15)
    assert main(["stability", "--damping-limit", "-1"]) == 2
    assert main(["stability", "--param", "c2=-3"]) == 2
    assert "c2 = -3.0" in capsys.readouterr().err
