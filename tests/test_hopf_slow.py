"""Slow: the unstable cycle in every model and engine, and the Lyapunov study.

    python -m pytest -m slow -s tests/test_hopf_slow.py

Predictions stated before measuring:
* subcritical column (crossval.bistability_study) at F = 0.99 F_c: exact's bisection brackets
  the unstable cycle's q2-amplitude A*; the normal form's A* = c2 sqrt(1 - F/F_c) is its
  leading order, so |A*_bracket / A*_nf - 1| = O(1 - F/F_c): a few percent at 0.99, about
  half that at 0.995; the consistent cubic brackets the same A* to O(A*^4) ~ 1 %;
* in every engine, at the same load, a start at 0.7 x exact's lower bracket decays at the
  rate of exact (within the engine's error bar from a refined run) and one at 1.3 x the upper
  bracket grows and swings over (|q| > pi), at both steps; the consistent cubic decays and
  swings over likewise (its rate differs from exact's by its truncation, not tested);
* Lyapunov: lambda_max within its convergence error of 0 on the tori (<= 1.05 F_fl) and
  positive by more than three errors from 1.1 F_fl.
"""


import pytest

from models.engines import ENGINES, unavailable_engines

pytestmark = pytest.mark.slow
ENGINES_HERE = [e for e in ENGINES if e not in unavailable_engines()]


@pytest.fixture(scope="module")
def brackets():
    from crossval.bistability_study import bracket
    return {(m, r): bracket(m, r) for m in ("exact", "consistent") for r in (0.99, 0.995)}


def test_unstable_cycle_bracket_against_normal_form(brackets):
    off = {}
    for (m, r), b in brackets.items():
        assert b.lo < b.hi
        mid = 0.5 * (b.lo + b.hi)
        off[(m, r)] = abs(mid / b.predicted - 1.0)
    # O(1 - F/F_c): < 5 x (1 - F/F_c) and shrinking towards F_c
    for m in ("exact", "consistent"):
        assert off[(m, 0.99)] < 5 * 0.01 and off[(m, 0.995)] < off[(m, 0.99)]
    e, c = brackets[("exact", 0.99)], brackets[("consistent", 0.99)]
    assert abs(0.5 * (e.lo + e.hi) - 0.5 * (c.lo + c.hi)) < 0.02 * e.hi


@pytest.mark.parametrize("name", ["exact", "consistent"] + ENGINES_HERE)
def test_small_start_decays_large_start_swings_over(name, brackets):
    from crossval.bistability_study import ENGINE_RATIO, two_starts
    e = brackets[("exact", ENGINE_RATIO)]
    ref = two_starts("exact", ENGINE_RATIO, 0.7 * e.lo, 1.3 * e.hi)
    r = two_starts(name, ENGINE_RATIO, 0.7 * e.lo, 1.3 * e.hi)
    s = r["small"]
    assert s["status"] == "ok" and s["rate"] + s["error_bar"] < 0
    if name == "consistent":
        # another model: its decay rate differs from exact's by its truncation (the r^5 term
        # of the envelope, ~6.5e-8 of 0.04 1/s measured), not by an integration error; only
        # the outcome (decay / swing-over) is the prediction
        pass
    elif s.get("rate_extrapolated") is not None:
        # fixed step: Richardson removes the leading error; what is left is of higher order,
        # below the leading term |r(h) - r(h/2)| itself
        lead = abs(s["rate"] - s["rate_refined"])
        assert abs(s["rate_extrapolated"] - ref["small"]["rate"]) <= lead + ref["small"]["error_bar"]
    else:
        assert abs(s["rate"] - ref["small"]["rate"]) <= s["error_bar"] + ref["small"]["error_bar"]
    big = r["large"]
    assert big["status"] == "diverged" and big["status_refined"] == "diverged"


def test_lyapunov_exponents_tori_and_chaos():
    from crossval.lyapunov_study import LyapunovConfig, run_lyapunov
    res = run_lyapunov(LyapunovConfig(load_ratios=(1.02, 1.05, 1.1, 1.2), t_end=400.0))
    for est in res.estimates:
        assert est.status == "ok"
        if est.load_ratio <= 1.05:
            assert abs(est.lambda_max) <= 2 * est.error, est      # ~0 on a torus
        else:
            assert est.lambda_max > 3 * est.error, est             # chaos
