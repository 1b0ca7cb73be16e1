"""Engine-specific tests of the Pinocchio build (models/engines/pinocchio_column.py).

Common tests are in tests/test_engines.py. Here: the model read back from Pinocchio, its
forward dynamics against the exact equations (Pinocchio is built from joints and point
masses only, so agreement is a real check of both), the local-frame follower force, and the
issue's figure: against ``exact`` at rtol 1e-12, below 1e-10 rad over the canonical 10 s.
"""

from __future__ import annotations

import numpy as np
import pytest

from models.column import ColumnState, ParameterError
from models.engines import get_engine
from models.engines.ladder import Q0, canonical_params, error_vs_exact, settings_for
from models.engines.pinocchio_column import PinocchioColumn, PinocchioColumnBuild, joint_torques
from reference.models import ExactModel

PARAMS = canonical_params()


def test_registered_and_model_read_back():
    assert get_engine("pinocchio") is PinocchioColumn
    b = PinocchioColumnBuild(PARAMS)
    m = b.model
    assert (m.nq, m.nv, m.njoints) == (2, 2, 3)
    assert [m.joints[i].shortname() for i in (1, 2)] == ["JointModelRY"] * 2
    np.testing.assert_array_equal([m.inertias[i].mass for i in (1, 2)], [2 * PARAMS.m, PARAMS.m])
    for i in (1, 2):
        np.testing.assert_array_equal(m.inertias[i].lever, [0, 0, PARAMS.L])
        np.testing.assert_array_equal(m.inertias[i].inertia, np.zeros((3, 3)))  # exact point mass
    np.testing.assert_array_equal(m.jointPlacements[2].translation, [0, 0, PARAMS.L])
    np.testing.assert_array_equal(m.gravity.linear, [0, 0, -PARAMS.g])


def test_forward_dynamics_equals_the_exact_equations():
    """Prediction: ABA on the point-mass chain with joint-torque springs and the local-frame
    follower force is the exact Eq. (31) (no truncation), so its state derivative equals
    ``exact``'s to round-off (1e-11 relative to the largest acceleration, ~1e3 rad/s^2 at
    these states: a few ulps of the spring and load terms)."""
    rng = np.random.default_rng(13)
    build, exact = PinocchioColumnBuild(PARAMS), ExactModel(PARAMS)
    for y in rng.uniform(-2, 2, size=(50, 4)):
        got, want = build.rhs(0.0, y), exact.rhs(0.0, y)
        assert np.max(np.abs(got - want)) <= 1e-11 * max(1.0, np.max(np.abs(want))), (y, got, want)


def test_spring_and_damper_torques_in_one_place():
    """tau_i = -k_i theta_i - c_i theta_i' on the RELATIVE joint angles and rates (Eq. 10:
    -k q1 at A, -k (q2 - q1) at B; dampers -c1 q1' at A, -c2 (q2' - q1') at B)."""
    P = PARAMS.with_(c1=0.5, c2=0.25)
    links = PinocchioColumnBuild(P).links
    np.testing.assert_array_equal(joint_torques(links, np.array([0.1, -0.3]), np.array([4.0, 8.0])),
                                  [-P.k * 0.1 - 0.5 * 4.0, P.k * 0.3 - 0.25 * 8.0])


@pytest.mark.parametrize("c1,c2", [(0.5, 0.0), (0.0, 0.5), (0.3, 0.2)])
def test_damped_dynamics_equal_the_damped_exact_equations(c1, c2):
    """With dampers the ABA derivative equals the damped ``exact`` model's (its damper forces
    derived from the Rayleigh function, reference/derivation_damping.py) to round-off."""
    P = PARAMS.with_(c1=c1, c2=c2)
    rng = np.random.default_rng(11)
    build, exact = PinocchioColumnBuild(P), ExactModel(P)
    for y in rng.uniform(-2, 2, size=(20, 4)):
        got, want = build.rhs(0.0, y), exact.rhs(0.0, y)
        assert np.max(np.abs(got - want)) <= 1e-11 * max(1.0, np.max(np.abs(want))), (y, got, want)


def test_follower_force_is_constant_in_the_local_frame():
    """The external force handed to ``aba`` never changes (body-fixed), while its world image
    turns with the bar: at two poses the local vectors are identical, the world ones rotated
    by the change of q2."""
    b = PinocchioColumnBuild(PARAMS)
    f_local = b.fext[b.tip_joint].linear.copy()
    _, f1 = b.tip_force(ColumnState(q=(0.1, 0.2)))
    _, f2 = b.tip_force(ColumnState(q=(0.1, 0.7)))
    np.testing.assert_array_equal(b.fext[b.tip_joint].linear, f_local)
    np.testing.assert_array_equal(f_local, [0, 0, -PARAMS.F])
    ang = np.arctan2(f1[0] * f2[2] - f1[2] * f2[0], f1 @ f2)
    assert abs(abs(ang) - 0.5) <= 1e-14


def test_against_exact_at_rtol_1e12():
    """Issue figure: at rtol 1e-12 (atol 1e-14) DOP853 on Pinocchio's dynamics is below 1e-10
    rad from ``exact`` (DOP853, rtol 1e-13) over the canonical 10 s. Prediction: tolerance
    proportionality gives ~C x 1e-12 with C ~ 1 (measured C = 0.5..0.6 on the rtol ladder);
    measured 6.4e-13 rad. At rtol 1e-13 the two runs would take the same steps on the same
    equations and agree to ~2e-15 -- a statement about shared round-off, not accuracy, hence
    the comparison at 1e-12."""
    e = PinocchioColumn()
    tr = e.simulate(PARAMS, ColumnState(q=Q0), settings_for(e, 1e-12))
    assert tr.ok, tr.message
    err = error_vs_exact(tr)
    assert err < 1e-10, f"pinocchio at rtol 1e-12: {err:.3e} rad from exact"


def test_integrator_option_and_bad_input():
    e = PinocchioColumn(integrator="RK4")
    assert e.step_kind == "fixed" and e.order == 4 and e.setting == "dt"
    assert PinocchioColumn().step_kind == "adaptive" and PinocchioColumn().order == 1
    with pytest.raises(ParameterError, match="integrator"):
        PinocchioColumn(integrator="Euler")
    with pytest.raises(ParameterError, match="settings"):
        PinocchioColumn().simulate(PARAMS, ColumnState(q=Q0), {"t_end": 1.0})


def test_flutter_run_stops_as_diverged():
    from models.column import DEFAULT_COLUMN
    from models.settings import RunSettings
    from reference.stability import flutter_load
    P = DEFAULT_COLUMN.with_(F=1.3 * flutter_load(DEFAULT_COLUMN))
    tr = PinocchioColumn().simulate(P, ColumnState(q=Q0), RunSettings(t_end=30.0, dt=0.01, rtol=1e-8,
                                                                      max_angle=1.0))
    assert tr.status == "diverged" and 0 < tr.t_fail < 30.0 and np.all(np.abs(tr.q) <= 1.0)
