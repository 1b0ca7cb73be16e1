"""The column (models/column.py): validated parameters and state, kinematics, energy."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from models.column import (DEFAULT_COLUMN, ColumnParams, ColumnState, ParameterError,
                           follower_direction, mechanical_energy, node_positions, node_velocities)

# -- ColumnParams validation ---------------------------------------------------------------------
#: field -> (bad values, text of the allowed range that the message must show)
BAD_PARAMS = {
    "m": ([0.0, -1.0, float("nan"), float("inf"), "heavy", None, True], ("> 0", "kg")),
    "L": ([0.0, -0.5, float("-inf"), "long"], ("> 0", "m")),
    "k": ([0.0, -100.0, float("nan")], ("> 0", "N m/rad")),
    "g": ([-9.81, float("nan"), "earth"], (">= 0", "m/s^2")),
    "F": ([-1.0, float("inf"), [1.0]], (">= 0", "N")),
}
BAD_PARAM_CASES = [(f, v, allowed) for f, (vals, allowed) in BAD_PARAMS.items() for v in vals]


@pytest.mark.parametrize("field,value,allowed", BAD_PARAM_CASES,
                         ids=[f"{f}={v!r}" for f, v, _ in BAD_PARAM_CASES])
def test_params_reject_bad_values(field, value, allowed):
    with pytest.raises(ParameterError) as exc:
        ColumnParams(**{field: value})
    err = exc.value
    assert err.field == field
    msg = str(err)
    assert msg.startswith(f"{field} = {value!r}"), msg
    for part in allowed:
        assert part in msg, f"{field}: allowed range {part!r} missing in {msg!r}"
    assert "\n" not in msg


@pytest.mark.parametrize("field", ["g", "F"])
def test_zero_gravity_and_zero_load_are_allowed(field):
    assert getattr(ColumnParams(**{field: 0.0}), field) == 0.0


def test_params_are_frozen_and_keyword_only():
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULT_COLUMN.m = 2.0
    with pytest.raises(TypeError):
        ColumnParams(1.0, 1.0)


def test_params_store_floats_and_with_revalidates():
    p = ColumnParams(m=2, L=3, k=5, g=0, F=1)
    # every physical field a float; N (number of links) an int
    assert all(isinstance(v, float) for k, v in p.as_dict().items() if k != "N")
    assert type(p.N) is int and p.N == 2
    assert p.with_(F=4.0).F == 4.0 and p.F == 1.0
    with pytest.raises(ParameterError, match="^k = -1"):
        p.with_(k=-1)
    assert ColumnParams(**p.as_dict()) == p
    assert ColumnParams.field_names()[:7] == ("m", "L", "k", "g", "F", "c1", "c2")
    assert "N" in ColumnParams.field_names()


def test_default_column_is_the_documented_one():
    p = DEFAULT_COLUMN
    assert (p.m, p.L, p.k, p.g, p.F) == (1.0, 1.0, 100.0, 9.81, 0.0)


@pytest.mark.parametrize("m,L,k,g,F", [(1.0, 1.0, 100.0, 9.81, 50.0), (0.3, 2.5, 7.0, 1.62, 0.4),
                                       (12.0, 0.1, 3e3, 0.0, 1e4)])
def test_dimensionless_groups(m, L, k, g, F):
    p = ColumnParams(m=m, L=L, k=k, g=g, F=F)
    # one multiplication/division each: exact to a few ulps
    assert p.f == pytest.approx(F * L / k, rel=1e-15)
    assert p.gamma == pytest.approx(m * g * L / k, rel=1e-15)
    assert p.time_scale == pytest.approx(math.sqrt(m * L * L / k), rel=1e-15)
    assert p.tau(2.0 * p.time_scale) == pytest.approx(2.0, rel=1e-15)
    assert p.dimensionless() == {"f": p.f, "gamma": p.gamma, "time_scale": p.time_scale}


def test_default_column_groups():
    assert DEFAULT_COLUMN.gamma == pytest.approx(0.0981, rel=1e-14)
    assert DEFAULT_COLUMN.time_scale == pytest.approx(0.1, rel=1e-14)


# -- ColumnState validation ----------------------------------------------------------------------
BAD_STATES = [
    (dict(q=()), "q", "one per link"),
    (dict(q=0.1), "q", "one per link"),
    (dict(q=(0.1, 0.1), qdot=(1.0,)), "qdot", "2 numbers"),
    (dict(q=(4.0, 0.0)), "q1", "<= 3.14159 rad"),
    (dict(q=(0.0, -3.2)), "q2", ">= -3.14159"),
    (dict(q=("a", 0.0)), "q1", "finite number"),
    (dict(q=(0.0, float("nan"))), "q2", "finite number"),
    (dict(q=(0.0, 0.0), qdot=(float("inf"), 0.0)), "qdot1", "finite number"),
]


@pytest.mark.parametrize("q", [(0.1,), (0.1, 0.2, 0.3)])
def test_state_of_another_link_count_is_refused_where_it_meets_the_column(q):
    """A state has one angle per link of *its* chain; against the two-bar column (N = 2) a
    1- or 3-vector is refused, naming q0 and N, before anything runs."""
    from models.column import check_state_matches
    state = ColumnState(q=q)
    assert state.qdot == (0.0,) * len(q)
    with pytest.raises(ParameterError, match=r"^q0 = .*2 numbers .*N = 2"):
        check_state_matches(ColumnParams(), state)
    check_state_matches(ColumnParams(N=len(q)), state)


@pytest.mark.parametrize("kwargs,field,allowed", BAD_STATES, ids=[f"{f}-{i}" for i, (_, f, _) in
                                                                  enumerate(BAD_STATES)])
def test_state_rejects_bad_values(kwargs, field, allowed):
    with pytest.raises(ParameterError) as exc:
        ColumnState(**kwargs)
    assert exc.value.field == field
    assert str(exc.value).startswith(f"{field} = ")
    assert allowed in str(exc.value), str(exc.value)


def test_state_vector_round_trip():
    s = ColumnState(q=(0.1, -0.2), qdot=(0.3, 0.4))
    np.testing.assert_array_equal(s.y, [0.1, -0.2, 0.3, 0.4])
    assert ColumnState.from_y(s.y) == s
    assert ColumnState(q=[1, 2]).q == (1.0, 2.0) and ColumnState(q=(0, 0)).qdot == (0.0, 0.0)


# -- kinematics ----------------------------------------------------------------------------------
def test_node_positions_straight_and_tilted():
    L = 1.7
    A, B, C = node_positions(0.0, 0.0, L)
    np.testing.assert_array_equal(A, [0.0, 0.0])
    np.testing.assert_array_equal(B, [0.0, L])       # the column stands up (y up)
    np.testing.assert_array_equal(C, [0.0, 2 * L])
    _, B, C = node_positions(math.pi / 2, math.pi / 2, L)
    # sin/cos of pi/2 in floats: 1e-16 L
    np.testing.assert_allclose(B, [L, 0.0], atol=1e-15)
    np.testing.assert_allclose(C, [2 * L, 0.0], atol=1e-15)


def test_bar_lengths_are_rigid():
    rng = np.random.default_rng(1)
    q = rng.uniform(-math.pi, math.pi, size=(2, 100))
    A, B, C = node_positions(q[0], q[1], 2.5)
    # sin^2 + cos^2 = 1 to round-off
    np.testing.assert_allclose(np.linalg.norm(B - A, axis=-1), 2.5, rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(C - B, axis=-1), 2.5, rtol=1e-15)


def test_node_positions_equal_the_derivation():
    from reference import derivation as D
    import sympy as sp
    L = 0.8
    rng = np.random.default_rng(2)
    q = rng.uniform(-2, 2, size=(2, 20))
    _, B, C = node_positions(q[0], q[1], L)
    for node, got in (("B", B), ("C", C)):
        f = sp.lambdify((D.q1, D.q2, D.L), list(D.derive().positions[node]), "numpy")
        ref = np.stack(f(q[0], q[1], L), axis=-1)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-15)


def test_node_velocities_are_time_derivatives_of_positions():
    """Central difference along a straight-line path q(t) = q0 + qdot t, step 1e-6 s:
    truncation (h^2/6)|r'''| ~ 1e-12, round-off eps/h ~ 1e-10 m/s."""
    rng = np.random.default_rng(3)
    q0 = rng.uniform(-2, 2, size=(2, 10))
    qd = rng.uniform(-3, 3, size=(2, 10))
    L, h = 1.3, 1e-6
    vB, vC = node_velocities(q0[0], q0[1], qd[0], qd[1], L)
    _, Bp, Cp = node_positions(q0[0] + h * qd[0], q0[1] + h * qd[1], L)
    _, Bm, Cm = node_positions(q0[0] - h * qd[0], q0[1] - h * qd[1], L)
    np.testing.assert_allclose(vB, (Bp - Bm) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(vC, (Cp - Cm) / (2 * h), atol=1e-8)


def test_follower_direction_points_from_C_to_B():
    rng = np.random.default_rng(4)
    q = rng.uniform(-3, 3, size=(2, 50))
    _, B, C = node_positions(q[0], q[1], 1.0)
    np.testing.assert_allclose(follower_direction(q[1]), B - C, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(follower_direction(q[1]), axis=-1), 1.0, rtol=1e-15)


# -- energy --------------------------------------------------------------------------------------
def test_energy_equals_the_derivation():
    from reference import derivation as D
    p = ColumnParams(m=0.7, L=1.4, k=35.0, g=9.81, F=3.0)
    y = np.random.default_rng(5).uniform(-2, 2, size=(200, 4))
    # same formula, different grouping: round-off ~1e-15 x the largest term (~1e2 J)
    np.testing.assert_allclose(mechanical_energy(p, y), D.energy(p, y), rtol=0, atol=1e-12)


def test_energy_at_rest_and_shape():
    p = DEFAULT_COLUMN
    assert mechanical_energy(p, [0, 0, 0, 0]) == pytest.approx(4 * p.m * p.g * p.L, rel=1e-15)
    assert mechanical_energy(p, np.zeros((3, 7, 4))).shape == (3, 7)


def test_energy_is_conserved_without_load_and_not_with_it():
    """Along an exact-model run (DOP853, rtol 1e-12) T + U + V_g is constant to the
    integration error (~1e-10 relative over 5 s); with the follower force it is not."""
    from models.settings import RunSettings
    from reference.integrate import integrate
    from reference.models import get_model

    s = RunSettings(t_end=5.0, dt=0.01, rtol=1e-12, atol=1e-14)
    s0 = ColumnState(q=(0.3, -0.2), qdot=(0.5, 0.0))
    p = DEFAULT_COLUMN
    tr = integrate(get_model("exact")(p), s0, s)
    E = mechanical_energy(p, tr.y)
    drift = np.max(np.abs(E - E[0])) / abs(E[0])
    assert drift < 1e-9, f"energy drift {drift:.3g} at F = 0"
    pF = p.with_(F=100.0)
    trF = integrate(get_model("exact")(pF), s0, s)
    EF = mechanical_energy(pF, trF.y)
    assert np.max(np.abs(EF - EF[0])) / abs(EF[0]) > 1e3 * drift, "the follower load does work"
