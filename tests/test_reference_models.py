"""The analytic models (reference/models) against the SymPy derivation, and their truncation order."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from models.column import DEFAULT_COLUMN, ColumnParams
from reference import derivation as D
from reference import paper_equations as PE
from reference.batch import integrate_batch
from reference.models import MODELS, get_model
from reference.models import paper as paper_module
from reference.stability import flutter_load

RNG_SEED = 20240611


def random_states(n, amplitude=1.0, seed=RNG_SEED):
    """n states y = [q1, q2, q1', q2'] with |q| <= amplitude rad, |q'| <= 3 amplitude rad/s."""
    rng = np.random.default_rng(seed)
    y = rng.uniform(-1.0, 1.0, size=(4, n)) * amplitude
    y[2:] *= 3.0
    return y


PARAM_SETS = [DEFAULT_COLUMN.with_(F=120.0), ColumnParams(m=0.3, L=2.0, k=40.0, g=9.81, F=7.0),
              ColumnParams(m=2.0, L=0.5, k=10.0, g=0.0, F=25.0)]


# -- symbolic: the polynomial models are the derived equations ---------------------------------
def test_consistent_model_is_D9():
    assert D.is_zero(D.model_class_equations(MODELS["consistent"]) - D.derive().eom_consistent)


def test_paper_model_is_eq41_as_printed():
    assert D.is_zero(D.model_class_equations(MODELS["paper"]) - PE.printed_equations()["(41)"])


def test_linear_model_is_the_derived_linearization():
    dv = D.derive()
    lin = dv.M0 * sp.Matrix(D.QDD) + (dv.K + dv.K_F) * sp.Matrix(D.Q)
    assert D.is_zero(D.model_class_equations(MODELS["linear"]) - lin)


def test_symbolic_comparison_can_fail(monkeypatch):
    """Mutating one printed coefficient of the paper model is detected."""
    monkeypatch.setattr(paper_module, "INERTIA_HALF", 0.4)
    assert not D.is_zero(D.model_class_equations(MODELS["paper"]) - PE.printed_equations()["(41)"])


# -- numeric: exact (numpy trig functions) and the full RHS assembly ----------------------------
def _assert_rhs_close(got, ref, scale, what):
    """Both sides evaluate the same formulas in a different order (closed-form 2x2 inverse vs
    numpy.linalg.solve of lambdified M, R): round-off ~1e-16 x the largest term of R (here up to
    k/(mL^2) |q| ~ 1e3), times the mass-matrix condition number (<= 7): 1e-12 x scale bounds it."""
    err = np.max(np.abs(got - ref))
    assert err <= 1e-12 * scale, f"{what}: max |rhs difference| = {err:.3g} > {1e-12 * scale:.3g}"


@pytest.mark.parametrize("params", PARAM_SETS, ids=["default", "light-long", "weightless"])
@pytest.mark.parametrize("name,derived", [("exact", D.exact_rhs), ("consistent", D.consistent_rhs)])
def test_model_rhs_equals_derived_rhs_on_random_states(params, name, derived):
    y = random_states(400)
    model = get_model(name)(params)
    got = model.rhs(0.0, y)
    ref = derived(params)(0.0, y)
    scale = max(1.0, model.w_k + model.w_g + model.w_F) * np.max(np.abs(y))
    _assert_rhs_close(got, ref, scale, f"{name} at {params}")


def test_exact_model_terms_equal_derived_terms():
    """The four term functions of ``exact`` (numpy) vs D7's, lambdified (round-off 1e-15)."""
    ft = D.four_terms(D.derive().eom_exact)
    y = random_states(200, amplitude=3.0)
    q1v, q2v = y[0], y[1]
    ex = MODELS["exact"]
    fn = lambda e: np.broadcast_to(sp.lambdify((D.q1, D.q2), e, "numpy")(q1v, q2v), q1v.shape)  # noqa: E731
    for term, got in (("coupling", ex.coupling(q1v, q2v)), ("gyroscopic", ex.gyroscopic(q1v, q2v)),
                      ("follower", ex.follower(q1v, q2v))):
        np.testing.assert_allclose(got, fn(ft[term]), rtol=0, atol=1e-15, err_msg=term)
    G1, G2 = ex.gravity(q1v, q2v)
    np.testing.assert_allclose(G1, fn(ft["gravity"][0]), rtol=0, atol=4e-15, err_msg="gravity G1")
    np.testing.assert_allclose(G2, fn(ft["gravity"][1]), rtol=0, atol=1e-15, err_msg="gravity G2")


def test_numeric_comparison_can_fail():
    """The random-state comparison distinguishes exact from consistent at large angles."""
    y = random_states(50, amplitude=1.0)
    p = PARAM_SETS[0]
    diff = np.max(np.abs(get_model("consistent")(p).rhs(0.0, y) - D.exact_rhs(p)(0.0, y)))
    assert diff > 1e-3


# -- declared truncation metadata against the derivation ----------------------------------------
@pytest.mark.parametrize("name", [n for n in MODELS if n != "exact"])
@pytest.mark.parametrize("gravity", [9.81, 0.0])
def test_error_order_is_the_lowest_neglected_order(name, gravity):
    """error_order() = lowest order of (exact EOM - model EOM), from the derivation."""
    params = DEFAULT_COLUMN.with_(g=gravity, F=50.0)
    neglected = D.derive().eom_exact - D.model_class_equations(MODELS[name])
    if gravity == 0.0:
        neglected = neglected.subs(D.g, 0)
    assert get_model(name)(params).error_order() == D.lowest_order(neglected)


def test_exact_has_no_error_order():
    assert get_model("exact")(DEFAULT_COLUMN).error_order() is None


# -- truncation order measured on trajectories -------------------------------------------------
AMPLITUDES = np.array([0.01, 0.02, 0.05, 0.1, 0.2])   # rad, q0 = (a, a)
T_END = 10.0                                          # s (100 time scales)
LOAD_FRACTION = 0.5                                   # F / flutter load
TRUNC_RTOL = 1e-13
SLOPE_BAND = 0.3


def _batch_q(name, params, amplitudes, rtol):
    """q(t) (2, n, 1001) on a 0.01 s grid for q0 = (a, a), all amplitudes in one batch of the
    project's DOP853 batch path (reference.batch: scipy's tableau, error norm and step
    control, per member; checked against solve_ivp in tests/test_batch.py), compiled:
    atol of each member = 1e-3 rtol a, so each amplitude is controlled relative to itself."""
    amplitudes = np.asarray(amplitudes, dtype=float)
    states = [(a, a, 0.0, 0.0) for a in amplitudes]
    res = integrate_batch(name, params, states, np.linspace(0.0, T_END, 1001), rtol=rtol,
                          atol=1e-3 * rtol * amplitudes, backend="auto")
    assert all(st == "ok" for st in res.status), res.message
    return np.moveaxis(np.ma.getdata(res.y)[:, :, :2], 2, 0)


@pytest.fixture(scope="module")
def truncation_runs():
    out = {}
    for gravity in (9.81, 0.0):
        p = DEFAULT_COLUMN.with_(g=gravity)
        p = p.with_(F=LOAD_FRACTION * flutter_load(p))
        out[gravity] = {"params": p, "exact_loose": _batch_q("exact", p, AMPLITUDES[:1], 1e-12)}
        for name in ("exact", "paper", "consistent", "linear"):
            out[gravity][name] = _batch_q(name, p, AMPLITUDES, TRUNC_RTOL)
    return out


@pytest.mark.parametrize("gravity", [9.81, 0.0], ids=["g", "g0"])
@pytest.mark.parametrize("name", ["paper", "consistent", "linear"])
def test_truncation_error_order(truncation_runs, name, gravity):
    """max_t |q_model - q_exact| ~ a^p for q0 = (a, a), a = 0.01 ... 0.2 rad, F = 0.5 flutter load.

    Theory (model.error_order(), checked against the derivation above): the error e obeys, to
    leading order, the linearized column (stable at half the flutter load) forced by the
    neglected EOM terms, which are O(a^p) along an O(a) trajectory, so e = O(a^p) over a
    fixed 10 s:
      consistent: neglected terms are fifth order -> p = 5 (with and without gravity);
      paper, g > 0: the cubic self-weight terms m g L (q1^3/2, q2^3/6) are missing -> p = 3;
      paper, g = 0: identical to consistent -> p = 5;
      linear: the cubic terms are missing -> p = 3.
    Band +-0.3: the nonlinear frequency shift (relative O(a^2)) bends the log-log line at the
    large-amplitude end only slightly (measured local slopes within 0.01 of p).
    """
    run = truncation_runs[gravity]
    model = get_model(name)(run["params"])
    p = model.error_order()
    err = np.max(np.abs(run[name] - run["exact"]), axis=(0, 2))
    # integration error of the reference at the smallest amplitude, estimated as the change
    # from rtol 1e-12 to 1e-13 (an upper bound of the 1e-13 error): must be far below err
    integ = np.max(np.abs(run["exact_loose"][:, 0] - run["exact"][:, 0]))
    assert integ < 1e-2 * err[0], (f"{name}, g={gravity}: integration error {integ:.2g} is not "
                                   f"negligible against the truncation error {err[0]:.2g} at a = 0.01")
    slope = np.polyfit(np.log(AMPLITUDES), np.log(err), 1)[0]
    assert abs(slope - p) <= SLOPE_BAND, (f"{name}, g={gravity}: observed slope {slope:.3f}, "
                                          f"predicted {p}; errors {err}")
    # absolute cap: at the smallest amplitude the truncation error is below 0.1 % of the
    # amplitude (the small-amplitude regime in which the power law is meant)
    assert err[0] < 1e-3 * AMPLITUDES[0], f"{name}, g={gravity}: error {err[0]:.3g} at a = 0.01"
