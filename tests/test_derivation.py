"""The SymPy derivation (reference/derivation.py) and its comparison with every printed equation.

All checks here are exact symbolic identities (no tolerance) unless said otherwise.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import sympy as sp

from models.column import ColumnParams
from reference import derivation as D
from reference import errata as ER
from reference import paper_equations as PE
from reference import stability
from reference.derivation import F, L, g, k, m, q1, q1d, q1dd, q2, q2d, q2dd


@pytest.fixture(scope="module")
def dv():
    return D.derive()


@pytest.fixture(scope="module")
def findings():
    return PE.compare_with_paper()


# -- the derivation against the equations written in DERIVATION.md --------------------------
def test_exact_eom_is_D7_as_written(dv):
    """D7 of DERIVATION.md, typed from the document, equals the derived Lagrange equations."""
    dd = q1 - q2
    D7 = sp.Matrix([
        m * L**2 * (3 * q1dd + sp.cos(dd) * q2dd + sp.sin(dd) * q2d**2) + k * (2 * q1 - q2)
        - 3 * m * g * L * sp.sin(q1) - F * L * sp.sin(dd),
        m * L**2 * (sp.cos(dd) * q1dd + q2dd - sp.sin(dd) * q1d**2) + k * (q2 - q1) - m * g * L * sp.sin(q2)])
    assert D.is_zero(dv.eom_exact - D7), f"derived D7 differs: {dv.eom_exact - D7}"


def test_exact_eom_derived_here_is_the_cached_one(dv):
    """``derive()`` reads the machine's disk cache (reference/symbolic_cache.py, keyed by
    this module's source): the exact equations D7 and the energies and forces they come
    from, derived again in this process, are the very trees it holds (every other field in
    the slow test below)."""
    ef, eom = D.derive_exact_equations()
    assert eom == dv.eom_exact
    cached_ef, cached_eom = D.exact_equations()
    assert cached_eom == eom and list(cached_ef) == list(ef)
    for name in ef:
        assert cached_ef[name] == ef[name], name


@pytest.mark.slow    # every field of the derivation derived again (~4 s of SymPy)
def test_derivation_derived_here_is_the_cached_one(dv):
    import dataclasses
    fresh = D.derive_fresh(D.derive_exact_equations())
    for field in dataclasses.fields(dv):
        assert getattr(fresh, field.name) == getattr(dv, field.name), field.name


def test_consistent_truncation_is_D9_as_written(dv):
    dd = q1 - q2
    c = 1 - dd**2 / 2
    D9 = sp.Matrix([
        m * L**2 * (3 * q1dd + c * q2dd + dd * q2d**2) + k * (2 * q1 - q2)
        - 3 * m * g * L * (q1 - q1**3 / 6) - F * L * (dd - dd**3 / 6),
        m * L**2 * (c * q1dd + q2dd - dd * q1d**2) + k * (q2 - q1) - m * g * L * (q2 - q2**3 / 6)])
    assert D.is_zero(dv.eom_consistent - D9), f"derived D9 differs: {dv.eom_consistent - D9}"


def test_consistent_truncation_keeps_exactly_the_terms_up_to_third_order(dv):
    """D9 = D7 + O(5): the neglected remainder starts at fifth order (odd EOM, no 4th order)."""
    assert D.lowest_order(dv.eom_exact - dv.eom_consistent) == 5
    degrees = {D.total_degree(t) for row in dv.eom_consistent for t in sp.Add.make_args(row)}
    assert degrees == {1, 3}, f"D9 term degrees {degrees}"


def test_energy_terms_D3_to_D6(dv):
    assert D.is_zero(dv.T - m * L**2 / 2 * (3 * q1d**2 + q2d**2 + 2 * q1d * q2d * sp.cos(q1 - q2)))
    assert D.is_zero(dv.Vg - m * g * L * (3 * sp.cos(q1) + sp.cos(q2)))
    assert D.is_zero(dv.Q_follower - sp.Matrix([F * L * sp.sin(q1 - q2), 0]))
    # Eq. (14) on the weights gives the same generalized forces as -dV_g/dq
    assert D.is_zero(dv.Q_gravity + sp.Matrix([sp.diff(dv.Vg, q1), sp.diff(dv.Vg, q2)]))


def test_christoffel_matrix_is_skew_with_mdot(dv):
    """D7: M' - 2C skew (the velocity-squared forces do no net work)."""
    Mdot = dv.mass_matrix.applyfunc(D.time_derivative)
    S = Mdot - 2 * dv.christoffel
    assert D.is_zero(S + S.T)
    assert not D.is_zero(dv.christoffel - dv.christoffel.T), "C should not be symmetric"


def test_four_terms_cover_everything_but_the_springs(dv):
    for name, eom in (("D7", dv.eom_exact), ("D9", dv.eom_consistent),
                      ("printed energies", PE.variant_equations("printed_energies"))):
        ft = D.four_terms(eom)
        assert D.is_zero(ft["remainder"]), f"{name}: remainder {ft['remainder']}"
        assert D.is_zero(ft["coupling"] - ft["coupling_21"]), f"{name}: M not symmetric"
        assert D.is_zero(ft["gyroscopic"] - ft["gyroscopic_row2"]), f"{name}: two gyroscopic factors"
        assert ft["follower_row2"] == 0, f"{name}: F2^nc must vanish (Eq. 30)"


def test_characteristic_polynomial_is_S1(dv):
    """D11 from the derived linearization equals S1 of reference/stability.py."""
    f, gam, Lam = D.f_, D.gamma_, D.Lam_
    S1 = 2 * Lam**2 + (2 * f + 6 * gam - 7) * Lam + (3 * gam**2 - 5 * gam + f * gam + 1)
    assert sp.expand(D.characteristic_polynomial(dv.eom_exact) - S1) == 0
    # the consistent truncation and the paper's model have the same linearization
    assert sp.expand(D.characteristic_polynomial(dv.eom_consistent) - S1) == 0
    assert sp.expand(D.characteristic_polynomial(PE.printed_equations()["(41)"]) - S1) == 0


def test_closed_forms_D12(dv):
    gam = D.gamma_
    cf = D.stability_closed_forms(dv.eom_exact)
    expected_flutter = {7 / sp.Integer(2) - 2 * gam - sp.sqrt((1 - gam) * (2 - gam)),
                        7 / sp.Integer(2) - 2 * gam + sp.sqrt((1 - gam) * (2 - gam))}
    got = cf["flutter_boundaries"]
    assert len(got) == 2
    for r in got:
        assert any(sp.simplify(r - e) == 0 for e in expected_flutter), f"flutter boundary {r}"
    assert len(cf["divergence_boundaries"]) == 1
    assert sp.simplify(cf["divergence_boundaries"][0] - (5 - 3 * gam - 1 / gam)) == 0
    # Ziegler at gamma = 0
    lower = min(got, key=lambda r: float(r.subs(gam, 0)))
    assert sp.simplify(lower.subs(gam, 0) - (sp.Rational(7, 2) - sp.sqrt(2))) == 0


@pytest.mark.parametrize("gam", [0.0, 0.0981, 0.3, 0.6])
def test_symbolic_flutter_load_equals_numerical(gam):
    """derivation.first_flutter_load (roots of the symbolic discriminant, evaluated in floats)
    vs reference.stability.flutter_load (root polishing on the numerical matrices): both are
    ~1e-15 relative, 1e-11 allows a few hundred ulps."""
    p = ColumnParams(m=1.0, L=1.0, k=100.0, g=gam * 100.0)
    got, ref = D.first_flutter_load(D.derive().eom_exact, p), stability.flutter_load(p)
    assert got == pytest.approx(ref, rel=1e-11), f"gamma={gam}: {got} vs {ref}"


def test_linear_state_matrix_of_derivation_equals_stability():
    p = ColumnParams(F=120.0)
    # same matrices, two code paths (sympy substitution vs numpy): round-off only
    np.testing.assert_allclose(D.linear_state_matrix(p), stability.state_matrix(p), rtol=1e-13, atol=1e-12)


# -- the comparison with the paper --------------------------------------------------------------
def _errata_text():
    return ER.ERRATA_PATH.read_text()


def test_comparison_covers_every_printed_equation(findings):
    have = {f.equation for f in findings}
    missing = [f"({n})" for n in range(8, 42) if f"({n})" not in have]
    assert not missing, f"printed equations without a comparison: {missing}"


def test_errata_lists_exactly_the_disagreements(findings):
    found = {f.key for f in findings if not f.agrees}
    listed = ER.parse_errata_table(_errata_text())
    assert listed == found, (f"ERRATA.md is stale: listed but not found {sorted(listed - found)}; "
                             f"found but not listed {sorted(found - listed)}; "
                             "rerun crossval errata --write")


def test_errata_names_every_agreement(findings):
    text = _errata_text().split("## Checked and agreeing", 1)[1]
    for f in findings:
        if f.agrees:
            assert f"- Eq. {f.equation}, {f.part}" in text, f"agreement {f.key} missing in ERRATA.md"


def test_every_disagreement_is_classified(findings):
    for f in findings:
        if not f.agrees:
            assert f.erratum in ER.ERRATA_TITLES, f"{f.key}: unclassified disagreement"
            assert f"## {f.erratum}." in _errata_text(), f"{f.erratum} section missing"


def _finding(findings, equation, part):
    hits = [f for f in findings if f.key == (equation, part)]
    assert len(hits) == 1, f"no unique finding {equation} {part}"
    return hits[0]


@pytest.mark.parametrize("equation,part,difference", [
    # printed - derived, worked out by hand from the printed formula and the exact one
    ("(10)", "U", k * q1 * q2 - k * q1**2 * q2),
    ("(11)", "W", m * g * L * (3 * q1**4 + q2**4) / 24),     # W = mgL[3(1-cos q1) + (1-cos q2)]
    ("(22)", "Lagrange term", -m * g * L * q1**3 / 2),       # -3mgL sin q1 = -3mgL q1 + mgL q1^3/2
    ("(26)", "Lagrange term", -m * g * L * q2**3 / 6),       # -mgL sin q2 = -mgL q2 + mgL q2^3/6
    ("(41)", "row 1", -m * g * L * q1**3 / 2),
    ("(41)", "row 2", -m * g * L * q2**3 / 6),
])
def test_known_disagreements_have_the_hand_derived_difference(findings, equation, part, difference):
    pr = PE.printed_equations()
    f = _finding(findings, equation, part)
    assert not f.agrees
    derived = {"(10)": D.derive().U, "(11)": D.small_parameter_series(D.derive().W, 4),
               "(22)": D.small_parameter_series(D.derive().lagrange_terms["(22)"], 3),
               "(26)": D.small_parameter_series(D.derive().lagrange_terms["(26)"], 3)}
    if equation == "(41)":
        i = int(part[-1]) - 1
        got = pr["(41)"][i] - D.derive().eom_consistent[i]
    else:
        got = pr[equation] - derived[equation]
    assert sp.expand(got - difference) == 0, f"{equation}: printed - derived = {sp.factor(got)}"


@pytest.mark.parametrize("equation", ["(19)", "(20)", "(21)", "(23)", "(24)", "(25)"])
def test_printed_lagrange_terms_agree(findings, equation):
    """The inertia and spring terms (19)-(21), (23)-(25) agree with the derivation to third
    order; only the self-weight terms (22), (26) do not."""
    pr = PE.printed_equations()
    derived = D.small_parameter_series(D.derive().lagrange_terms[equation], 3)
    assert sp.expand(pr[equation] - derived) == 0
    assert _finding(findings, equation, "Lagrange term").agrees


def test_printed_matrices_agree(findings):
    for eq, part in (("(29)", "F_1^nc"), ("(32)", "M"), ("(36)", "C (Christoffel form)"),
                     ("(37)", "K"), ("(39)", "K_U"), ("(40)", "K_W"), ("(8)", "T")):
        assert _finding(findings, eq, part).agrees, f"{eq} {part}"


def test_eq41_is_lagrange_of_the_printed_energies():
    """Eq. (41) = Lagrange equations of the printed T (8), V (12), F^nc (29)."""
    assert D.is_zero(PE.variant_equations("printed_energies") - PE.printed_equations()["(41)"])
    # the literal Eq. (10) would not give Eq. (41)
    assert not D.is_zero(PE.variant_equations("literal_U") - PE.printed_equations()["(41)"])


def test_comparison_detects_a_planted_error(monkeypatch):
    """The comparison is not vacuous: a wrong printed coefficient is reported. And the
    comparison ``compare_with_paper()`` reads from the machine's disk cache is the one made
    here afresh (the planted function bypasses the cache) in every finding but the planted
    equation's."""
    cached = {f.key: f for f in PE.compare_with_paper()}
    orig = PE.printed_equations

    def planted():
        pr = orig()
        pr["(20)"] = 2 * pr["(20)"]
        return pr
    monkeypatch.setattr(PE, "printed_equations", planted)
    try:
        # the comparison itself, past its cache: the process keeps the cached comparison of
        # the printed equations for every later caller (the errata command, the fixture)
        fresh = {f.key: f for f in PE.compare_with_paper.__wrapped__()}
    finally:
        monkeypatch.undo()
        PE.variant_equations.cache_clear()   # variants built from the planted equations
    bad = {key for key, f in fresh.items() if not f.agrees}
    assert ("(20)", "Lagrange term") in bad
    assert list(fresh) == list(cached)
    assert [key for key in fresh if fresh[key] != cached[key]] == [("(20)", "Lagrange term")]


def test_report_equations_are_the_derivation_typeset_now(tmp_path, monkeypatch):
    """The model section's equations, as the disk cache gives them (the machine's cache,
    made by whichever process came first), are the derivation typeset in this process; and
    a planted error in the printed equations reaches the section: the cache never hides it
    (the section's equations are read past its per-process cache)."""
    from crossval.report import html_cache
    from crossval.report.sections import model
    fresh = model.typeset_equations()
    assert model.equations_html.__wrapped__() == fresh
    assert "(D7), row 2" in fresh and "(37)" in fresh
    orig = PE.printed_equations

    def planted():
        pr = orig()
        pr["(37)"] = 2 * pr["(37)"]
        return pr
    monkeypatch.setattr(PE, "printed_equations", planted)
    monkeypatch.setenv(html_cache.ENV, str(tmp_path / "cache"))
    assert not html_cache.usable(model.EQUATION_MODULES)
    shown = model.equations_html.__wrapped__()
    assert shown == model.typeset_equations() and shown != fresh
    assert not (tmp_path / "cache").exists()     # nothing left for a later caller


def test_errata_effect_numbers_are_present():
    """Every erratum section carries measured effects (numbers with units)."""
    text = _errata_text()
    for eid in ER.ERRATA_TITLES:
        section = text.split(f"## {eid}.", 1)[1].split("\n## ", 1)[0]
        effect = section.split("Effect on the dynamics (measured):", 1)[1]
        lines = [ln for ln in effect.splitlines() if ln.startswith("- ")]
        assert lines, f"{eid}: no effect measured"
        for ln in lines:
            assert re.search(r": .*\d", ln), f"{eid}: effect line without a number: {ln}"


@pytest.mark.slow
def test_errata_file_is_current():
    """ERRATA.md equals what the derivation and the measurements give now (~10 s)."""
    assert ER.render_errata() == _errata_text(), "rerun crossval errata --write"
