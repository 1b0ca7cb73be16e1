"""Integrators of the analytic models (reference/integrate.py) and the closed-form RHS."""

from __future__ import annotations

import numpy as np
import pytest

from models.column import DEFAULT_COLUMN, ColumnState
from models.settings import RunSettings
from models.trajectory import DIVERGED
from reference.integrate import ORDER, integrate
from reference.models import MODELS, get_model
from reference.stability import flutter_load, modal_summary

F_HALF = 0.5 * flutter_load(DEFAULT_COLUMN)
PARAMS = DEFAULT_COLUMN.with_(F=F_HALF)
STATE0 = ColumnState(q=(0.1, 0.1))


# -- closed-form RHS ------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(MODELS))
def test_closed_form_rhs_equals_linalg_solve(name):
    """(R1 - c R2)/(3 - c^2), (3 R2 - c R1)/(3 - c^2) vs numpy.linalg.solve on the same R.
    Round-off: both ~1e-16 x |R| (|R| up to ~1e3 here) x the condition number of
    [[3, c], [c, 1]] (<= 7 for |c| <= 1); 1e-12 x max(1, |R|) bounds it."""
    model = get_model(name)(PARAMS)
    rng = np.random.default_rng(7)
    for i in range(100):
        y = rng.uniform(-1.5, 1.5, size=4) * np.array([1, 1, 5, 5])
        a, b = model.rhs(0.0, y), model.rhs_solve(0.0, y)
        scale = max(1.0, float(np.max(np.abs(model.residual(y)))))
        assert np.max(np.abs(a - b)) <= 1e-12 * scale, f"{name}, state {i} = {y}: {a} vs {b}"


@pytest.mark.parametrize("name", list(MODELS))
def test_batch_rhs_equals_single_state_rhs(name):
    """rhs on a (4, n) batch equals rhs state by state (same operations: exact equality up to
    the last bit is not promised by numpy's SIMD paths, so 1e-15 relative)."""
    model = get_model(name)(PARAMS)
    y = np.random.default_rng(3).uniform(-1, 1, size=(4, 32))
    batch = model.rhs(0.0, y)
    single = np.stack([model.rhs(0.0, y[:, j]) for j in range(y.shape[1])], axis=1)
    np.testing.assert_allclose(batch, single, rtol=1e-15, atol=1e-13)


# -- RK4: observed order on a step ladder -----------------------------------------------------
RK4_T_END = 1.0                      # s: ~2 periods of the fast mode, ~0.6 of the slow one
RK4_STEPS = (0.025, 0.0125, 0.00625, 0.003125)
ORDER_BAND = 0.2


def test_rk4_observed_order():
    """Error at the common grid 0, 0.025, ... against DOP853 at rtol 1e-13 (error ~1e-13, far
    below the RK4 errors 1e-3 ... 1e-7 of the ladder)."""
    model = get_model("exact")(PARAMS)
    ref = integrate(model, STATE0, RunSettings(t_end=RK4_T_END, dt=RK4_STEPS[0], rtol=1e-13, atol=1e-15))
    errs = []
    for dt in RK4_STEPS:
        tr = integrate(model, STATE0, RunSettings(t_end=RK4_T_END, dt=dt, method="RK4"))
        assert tr.ok, tr.message
        stride = round(RK4_STEPS[0] / dt)
        np.testing.assert_allclose(tr.t[::stride], ref.t, rtol=0, atol=1e-12)
        errs.append(np.max(np.abs(tr.y[::stride] - ref.y)))
    slope = np.polyfit(np.log(RK4_STEPS), np.log(errs), 1)[0]
    p = ORDER["RK4"]
    assert abs(slope - p) <= ORDER_BAND, f"RK4 observed order {slope:.3f}, declared {p}; errors {errs}"
    # absolute cap from the RK4 phase error of the fastest linear mode: per step (w h)^5/120,
    # over T/h steps T w^5 h^4 / 120 rad, times the largest state component
    w = max(modal_summary(PARAMS).frequencies)
    h = RK4_STEPS[-1]
    cap = RK4_T_END * w**5 * h**4 / 120 * np.max(np.abs(ref.y))
    assert errs[-1] <= cap, f"RK4 error {errs[-1]:.3g} at dt = {h} above the phase-error bound {cap:.3g}"


def test_rk4_requires_dt():
    with pytest.raises(ValueError, match="dt = None is out of range: is required for the fixed-step RK4"):
        integrate(get_model("exact")(PARAMS), STATE0, RunSettings(t_end=1.0, method="RK4"))


# -- DOP853 against Radau -----------------------------------------------------------------------
ADAPTIVE_T_END = 0.5   # s (Radau at rtol 1e-12 costs ~2 s per simulated second)


def _adaptive(method, rtol):
    s = RunSettings(t_end=ADAPTIVE_T_END, dt=0.01, rtol=rtol, atol=rtol * 1e-2, method=method)
    tr = integrate(get_model("exact")(PARAMS), STATE0, s)
    assert tr.ok, tr.message
    return tr


def test_dop853_agrees_with_radau():
    """Two unrelated schemes (explicit order 8, implicit order 5) at rtol 1e-12 agree to
    100 x rtol x max|y|: each controls its local error to rtol |y| per step, and over the
    ~1 period simulated the global error accumulates to a few tens of local errors. The
    agreement must also tighten with the tolerance (it would not if one scheme were wrong)."""
    dop, rad = _adaptive("DOP853", 1e-12), _adaptive("Radau", 1e-12)
    assert dop.settings["order"] == ORDER["DOP853"] and rad.settings["order"] == ORDER["Radau"]
    ymax = np.max(np.abs(dop.y))
    diff = np.max(np.abs(dop.y - rad.y))
    assert diff <= 100 * 1e-12 * ymax, f"DOP853 vs Radau at rtol 1e-12: {diff:.3g}"
    loose = np.max(np.abs(_adaptive("DOP853", 1e-7).y - _adaptive("Radau", 1e-7).y))
    assert diff < 1e-3 * loose, f"agreement did not tighten: {loose:.3g} at 1e-7, {diff:.3g} at 1e-12"


# -- a diverging run is reported, not NaN --------------------------------------------------------
@pytest.mark.parametrize("method", ["DOP853", "RK4"])
def test_flutter_run_is_reported_diverged(method):
    p = DEFAULT_COLUMN.with_(F=1.5 * flutter_load(DEFAULT_COLUMN))
    s = RunSettings(t_end=20.0, dt=0.005, method=method, max_angle=1.0)
    tr = integrate(get_model("linear")(p), ColumnState(q=(0.01, 0.0)), s)
    assert tr.status == DIVERGED, tr.status
    assert tr.t_fail is not None and 0 < tr.t_fail < 20.0
    assert np.all(np.isfinite(tr.y)) and np.max(np.abs(tr.q)) <= 1.0 + 1e-9
