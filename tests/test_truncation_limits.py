"""The paper model's error budget and validity amplitudes (``crossval.truncation_limits``):
the budget's shares add up with the remainder, self-weight's share where it should be, and
the validity amplitudes bracket their thresholds."""

from __future__ import annotations

import pytest

from crossval import truncation as tr
from crossval import truncation_limits as lim
from models.column import DEFAULT_COLUMN
from reference.stability import flutter_load

T_END = tr.DEFAULT_T_END


def column(gravity: bool, load_fraction: float = 0.5):
    p = DEFAULT_COLUMN if gravity else DEFAULT_COLUMN.with_(g=0.0)
    return p.with_(F=load_fraction * flutter_load(p))


@pytest.fixture(scope="module")
def budgets():
    return {g: lim.error_budget(column(g), 0.1, t_end=T_END) for g in (True, False)}


@pytest.mark.parametrize("gravity", [True, False])
def test_budget_adds_up_with_the_remainder(budgets, gravity):
    b = budgets[gravity]
    shares = {t: d["share"] for t, d in b["terms"].items()}
    total = sum(shares.values()) + b["remainder_share"] + b["all_restored_share"]
    # an identity of the decomposition: only round-off of the L2 sums (~1e-15 * sum|share|)
    assert total == pytest.approx(1.0, abs=1e-12 * (1 + sum(abs(v) for v in shares.values())))
    # restoring all four terms gives the exact equations through the same code: no error
    assert b["all_restored_max_err"] == 0.0 and b["all_restored_share"] == 0.0
    # the remainder is the interaction of the term effects, second order in them: with
    # eps = sum of effect maxima / a, |remainder| <~ a eps^2 (O(1) constant, ~6 periods)
    effects = sum(d["effect_max"] for d in b["terms"].values())
    assert b["remainder_max"] <= effects**2 / b["amplitude"], (
        f"remainder {b['remainder_max']:.3e} vs second-order bound {effects**2 / b['amplitude']:.3e}")
    # the reduction view: shares of the sum of reductions add to 1 whenever defined
    red = [d["reduction_share"] for d in b["terms"].values()]
    if b["sum_of_reductions"] > 0:
        assert sum(red) == pytest.approx(1.0, abs=1e-12)
    else:
        assert all(r is None for r in red)
    assert b["reduction_remainder"] == pytest.approx(
        b["paper_max_err"] - b["all_restored_max_err"] - b["sum_of_reductions"], abs=1e-18)


def test_without_self_weight_the_gravity_share_is_exactly_zero(budgets):
    g = budgets[False]["terms"]["gravity"]
    assert g["share"] == 0.0 and g["reduction"] == 0.0 and g["effect_max"] == 0.0
    assert g["max_err_restored"] == budgets[False]["paper_max_err"]


def test_with_self_weight_the_missing_cubic_gravity_term_dominates(budgets):
    # gravity is the only third-order truncation of Eq. (41); the other three are fifth
    # order, smaller by ~a^2 = 1e-2 times O(1-10) coefficient ratios at a = 0.1
    terms = budgets[True]["terms"]
    assert max(terms, key=lambda t: abs(terms[t]["share"])) == "gravity"
    others = max(terms[t]["effect_max"] for t in tr.TERMS if t != "gravity")
    assert others < 0.1 * terms["gravity"]["effect_max"]


# -- validity amplitudes ---------------------------------------------------------------
@pytest.fixture(scope="module")
def validity_g():
    return lim.validity_amplitudes(column(True), (0.01, 0.10), t_end=T_END,
                                  sweep_amplitudes=[0.03, 0.06, 0.12, 0.24, 0.5])


@pytest.mark.parametrize("k", [0, 1])
def test_validity_amplitude_brackets_the_threshold(validity_g, k):
    r = validity_g["results"][k]
    a, thr = r["amplitude"], r["threshold"]
    assert a is not None, r
    assert r["bracket"][0] <= a <= r["bracket"][1] and r["monotone_below"]
    p = column(True)
    below = lim.paper_relative_error(p, 0.99 * a, t_end=T_END)
    above = lim.paper_relative_error(p, 1.01 * a, t_end=T_END)
    # rel ~ a^2 near a*: +-1 % in a is +-2 % in rel, far more than the brentq tolerance
    # (VALIDITY_XTOL_REL = 1e-5 in a) and the 1e-10 integration error
    assert below < thr < above, f"threshold {thr}: rel(0.99 a*) = {below}, rel(1.01 a*) = {above}"


def test_validity_not_reached_without_self_weight():
    # without self-weight the paper model is a complete cubic truncation (error ~ a^5):
    # rel error ~a^4 stays below 1e-2 up to a = 0.5 rad over 10 s
    v = lim.validity_amplitudes(column(False), (0.01, 0.10), t_end=T_END,
                               sweep_amplitudes=[0.1, 0.25, 0.5])
    assert max(v["sweep_rel_err"]) < 0.01
    for r in v["results"]:
        assert r["amplitude"] is None and "not reached" in r["reason"]


# -- backbone ----------------------------------------------------------------------------
