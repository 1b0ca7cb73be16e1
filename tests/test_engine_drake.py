"""Engine-specific tests of the optional Drake build (models/engines/drake_column.py); the
whole module is skipped where ``drake`` is not installed (extra ``[drake]``).

Common tests are in tests/test_engines.py (they include drake when it imports). Here: the
plant read back, its derivative against the exact equations, and the figures that make the
error-controlled RK5 untrustworthy (slow).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pydrake", reason="drake is an optional extra (pip install drake)")

from models.column import ColumnState, ParameterError  # noqa: E402
from models.engines import get_engine  # noqa: E402
from models.engines.drake_column import DrakeColumn, DrakeColumnBuild  # noqa: E402
from models.engines.ladder import Q0, canonical_params, error_vs_exact  # noqa: E402
from models.settings import RunSettings  # noqa: E402
from reference.models import ExactModel  # noqa: E402

PARAMS = canonical_params().with_(c1=0.2, c2=0.1)


def test_registered_and_plant_read_back():
    assert get_engine("drake") is DrakeColumn
    b = DrakeColumnBuild(PARAMS, ColumnState(q=Q0))
    plant = b.plant
    assert plant.time_step() == 0.0 and plant.num_positions() == 2 and plant.num_velocities() == 2
    for body, mass in zip(b.bodies, (2 * PARAMS.m, PARAMS.m)):
        M = body.default_spatial_inertia()
        assert M.get_mass() == mass
        np.testing.assert_array_equal(M.get_com(), [0, 0, PARAMS.L])
        # rotational inertia about the centre of mass: zero (an exact point mass)
        np.testing.assert_allclose(M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3(),
                                   np.zeros((3, 3)), atol=1e-15)
    j1, j2 = (plant.GetJointByName(n) for n in ("j1", "j2"))
    np.testing.assert_array_equal(j1.revolute_axis(), [0, 1, 0])
    assert (j1.default_damping(), j2.default_damping()) == (PARAMS.c1, PARAMS.c2)
    np.testing.assert_allclose(b.absolute_state(), [*Q0, 0, 0], atol=1e-15)


def test_derivatives_equal_the_exact_equations():
    """Prediction: Drake's continuous plant with revolute springs, joint dampers and the
    follower system is the exact Eq. (31) with the Rayleigh dampers, so its time derivative
    equals ``exact``'s to round-off (1e-11 relative to the largest acceleration)."""
    exact = ExactModel(PARAMS)
    for y in np.random.default_rng(7).uniform(-2, 2, size=(20, 4)):
        b = DrakeColumnBuild(PARAMS, ColumnState(q=tuple(y[:2]), qdot=tuple(y[2:])))
        xdot = b.diagram.EvalTimeDerivatives(b.context).get_vector().CopyToVector()
        got = np.concatenate([np.cumsum(xdot[:2]), np.cumsum(xdot[2:])])
        want = exact.rhs(0.0, y)
        assert np.max(np.abs(got - want)) <= 1e-11 * max(1.0, np.max(np.abs(want))), (y, got, want)


def test_integrator_option_and_bad_input():
    assert DrakeColumn().order == 5 and DrakeColumn(integrator="RK2").order == 2
    with pytest.raises(ParameterError, match="integrator"):
        DrakeColumn(integrator="radau3")
    with pytest.raises(ParameterError, match="dt"):
        DrakeColumn().simulate(PARAMS, ColumnState(q=Q0), RunSettings(t_end=1.0, dt=0.08))


@pytest.mark.slow
def test_error_controlled_rk5_is_not_monotone_in_its_accuracy(exact_dense):
    """Why error-controlled RK5 is not offered: on the canonical run (output every 0.01 s)
    a tighter target accuracy does not give a smaller error. Measured: 8.3e-8 rad for every
    accuracy from 1e-3 to 1e-7 (the step is capped by the output grid; the controller never
    acts), then ~2.8e-6 rad at 1e-8: at least 10x worse at a 10x tighter request."""
    from pydrake.all import ResetIntegratorFromFlags
    P = canonical_params()
    ref = exact_dense(P, Q0, t_end=10.0)
    errs = {}
    for acc in (1e-7, 1e-8):
        b = DrakeColumnBuild(P, ColumnState(q=Q0))
        integ = ResetIntegratorFromFlags(b.simulator, "runge_kutta5", 0.1)
        integ.set_fixed_step_mode(False)
        integ.set_target_accuracy(acc)
        b.simulator.Initialize()
        t = np.arange(1001) * 0.01
        q = []
        for ti in t:
            b.simulator.AdvanceTo(float(ti))
            q.append(b.absolute_state()[:2])
        errs[acc] = float(np.max(np.abs(np.array(q) - ref(t)[:2].T)))
    assert errs[1e-8] >= 10 * errs[1e-7], errs


def test_default_floor_figure(exact_dense):
    """At the default (RK5, dt = 5e-3 s) over 2 s: error ~1e-9 rad, order-5 truncation;
    the 10 s floor is checked in the common tests."""
    tr = DrakeColumn().simulate(canonical_params(), ColumnState(q=Q0), RunSettings(t_end=2.0))
    assert tr.ok and tr.settings["dt"] == DrakeColumn.default_dt
    assert error_vs_exact(tr, exact_dense(canonical_params(), Q0, t_end=2.0)) <= 1e-8
