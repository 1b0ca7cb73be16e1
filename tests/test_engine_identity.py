"""The engines' native stepping paths give the trajectories of the per-step Python loops.

MuJoCo steps through ``mujoco.rollout`` (1000 steps per call), Exudyn's redundant build
records with its own sensors (no Python call per step), Pinocchio's right-hand side works on
floats for the two-bar column. Theory: each of them performs the same floating-point
operations in the same order as the loop it replaces (the same ``mj_step``; the same Newmark
steps, with the recorded values copied by C++ instead of Python; the same element-wise
operations as ``np.diff`` / ``-k theta - c theta'`` / ``np.cumsum``), so the trajectories
must agree BIT FOR BIT -- sha256 of t, q, qdot and the outcome -- and a run that leaves the
bounds must stop with the same samples, status and t_fail.

Two kinds of evidence: (1) digests recorded from the code before the native paths existed
(``tests/golden/engine_trajectories_sha256.json``, written by
``python -m tests.engine_identity_cases``), compared where the platform (CPU, OS, library
versions) is the one they were recorded on -- bits depend on it; (2) the native path
against the per-step reference path kept in each engine, on any platform.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from models.column import ColumnParams, ColumnState
from models.settings import RunSettings
from tests.conftest import TESTS_DIR
from tests.engine_identity_cases import CASES, digest, platform_tag, run_case

RECORDED = json.loads((TESTS_DIR / "golden" / "engine_trajectories_sha256.json").read_text())
#: the slow cases (PyBullet's Python loop at dt = 1e-4: a few s each); its stepping is unchanged
SLOW = {"pybullet"}
HALF = ColumnParams(F=99.70)
Q0 = ColumnState(q=(0.1, 0.1))


def _assert_same(field: str, a, b) -> None:
    assert digest(a) == digest(b), (
        f"{field}: trajectories differ (status {a.status} vs {b.status}, {len(a.t)} vs "
        f"{len(b.t)} samples, max |dq| = "
        f"{np.max(np.abs(a.q[:min(len(a.q), len(b.q))] - b.q[:min(len(a.q), len(b.q))])):.3g})")


@pytest.mark.parametrize("case", [pytest.param(c, id=c[0], marks=[pytest.mark.slow] if c[1] in SLOW
                                               else []) for c in CASES])
def test_digest_as_recorded_before_the_native_paths(case):
    if RECORDED["platform"] != platform_tag():
        pytest.skip(f"digests recorded on {RECORDED['platform']}; bits depend on the platform "
                    f"(here {platform_tag()}); the path-against-path tests below still apply")
    traj = run_case(case)
    want = RECORDED["digests"][case[0]]
    assert (traj.status, len(traj.t), traj.t_fail) == (want["status"], want["samples"],
                                                       want["t_fail"]), case[0]
    assert digest(traj) == want["sha256"], f"{case[0]}: sha256 of t, q, qdot differs from the recorded one"


@pytest.mark.parametrize("params,settings", [
    (HALF, RunSettings(t_end=10.0)),                                   # the canonical run
    (HALF, RunSettings(t_end=3.0004)),                                 # last partial step
    (ColumnParams(F=300.0), RunSettings(t_end=5.0, max_angle=0.6)),    # diverges at ~0.49 s
    (ColumnParams(F=20.0, c1=0.3, N=3), RunSettings(t_end=2.0)),       # damped chain
], ids=["canonical", "partial", "diverged", "chain3"])
def test_mujoco_rollout_is_the_mj_step_loop(params, settings):
    from models.engines.mujoco_column import MujocoColumn
    q0 = ColumnState(q=(0.1,) * params.N)
    fast = MujocoColumn().simulate(params, q0, settings)
    loop = MujocoColumn().simulate(params, q0, settings, stepping="loop")
    assert fast.settings["steps_taken"] > 0   # the rollout path did run
    assert "steps_taken" not in loop.settings
    _assert_same("mujoco rollout vs loop", fast, loop)


def test_mujoco_old_grid_step_wobble_is_round_off():
    """Before the rollout path the loop set MuJoCo's step to grid[i+1] - grid[i] whenever it
    differed from dt by more than 1e-15 s -- which the grid's own round-off does beyond
    t ~ 8 s (1 ulp of 8 s is 1.8e-15 s) -- so those steps were dt(1 + ~2e-12). Now every
    step is dt (a last partial step aside). Theory: a relative step change of 2e-12 on a
    motion with |q'| < 1 rad/s moves q by ~2e-15 rad per affected step, at most ~2000 steps
    of a 10-s run: bound 1e-11 rad (measured ~1.5e-15 rad: the changes alternate in sign)."""
    import mujoco
    from models.engines.mujoco_column import MujocoColumn, MujocoColumnBuild, mjcf
    settings = RunSettings(t_end=10.0, dt=1e-3)
    new = MujocoColumn().simulate(HALF, Q0, settings)
    grid = settings.output_grid()
    build = MujocoColumnBuild(HALF, Q0, 1e-3)
    build.model = mujoco.MjModel.from_xml_string(mjcf(HALF, 1e-3))   # its own: it is mutated
    build.data = mujoco.MjData(build.model)
    build.data.ctrl[0] = HALF.F
    build.set_state(Q0)
    old = np.empty((len(grid), 4))
    old[0] = build.absolute_state()
    for i in range(len(grid) - 1):
        h = float(grid[i + 1] - grid[i])
        if abs(h - build.model.opt.timestep) > 1e-15:
            build.model.opt.timestep = h
        mujoco.mj_step(build.model, build.data)
        old[i + 1] = build.absolute_state()
    wobbled = np.abs(np.diff(grid) - 1e-3) > 1e-15
    assert wobbled.any() and not wobbled[:7000].any()   # the old loop's step did wobble, late
    assert np.array_equal(new.q[:7000], old[:7000, :2])
    assert np.max(np.abs(new.q - old[:, :2])) <= 1e-11


@pytest.mark.parametrize("params,settings", [
    (HALF, RunSettings(t_end=1.0)),
    (HALF, RunSettings(t_end=0.50004)),                                # last partial step
    (ColumnParams(F=300.0), RunSettings(t_end=5.0, dt=1e-3, max_angle=0.6)),
    (ColumnParams(F=20.0, c2=0.2, N=3), RunSettings(t_end=0.5)),
], ids=["canonical", "partial", "diverged", "chain3"])
def test_exudyn_sensors_record_what_the_callback_did(params, settings):
    from models.engines.exudyn_redundant import ExudynRedundantColumn
    q0 = ColumnState(q=(0.1,) * params.N)
    fast = ExudynRedundantColumn().simulate(params, q0, settings)
    ref = ExudynRedundantColumn().simulate(params, q0, settings, recording="callback")
    assert fast.settings["steps_taken"] > 0
    _assert_same("exudyn sensors vs callback", fast, ref)


@pytest.mark.parametrize("params,settings,kw", [
    (HALF, RunSettings(t_end=2.0, dt=0.01), {}),                       # dense output on a grid
    (HALF, RunSettings(t_end=2.0), {}),                                # the accepted steps
    (ColumnParams(F=300.0), RunSettings(t_end=10.0, dt=0.01, max_angle=0.6), {}),   # diverges
    (ColumnParams(F=300.0), RunSettings(t_end=10.0, max_angle=0.6), {}),
    (ColumnParams(F=20.0, c1=0.3, c2=0.2, N=3), RunSettings(t_end=1.0, dt=0.01), {}),
    (ColumnParams(F=20.0), RunSettings(t_end=1.0, dt=0.01), {"tip_load": "dead"}),
    (HALF, RunSettings(t_end=10.0, max_steps=57), {}),                 # step budget, mid-run
    (HALF, RunSettings(t_end=10.0, dt=0.01, max_steps=130), {}),
], ids=["grid", "steps", "diverged-grid", "diverged-steps", "chain3-damped", "dead",
        "budget-steps", "budget-grid"])
def test_exudyn_tree_sensors_record_what_the_callback_did(params, settings, kw):
    """The tree's sensors store the same doubles Exudyn's systemData holds after each
    accepted step (q, q', and the end-of-step q'' the dense output reads), the step budget
    is charged after every step in both paths, and the sensor record is cut at its first
    bad sample: the same trajectory bit for bit, with the same status and t_fail."""
    from models.engines.exudyn_tree import ExudynTreeColumn
    q0 = ColumnState(q=(0.1,) * params.N)
    fast = ExudynTreeColumn(**kw).simulate(params, q0, settings)
    ref = ExudynTreeColumn(**kw).simulate(params, q0, settings, recording="callback")
    assert fast.settings["steps_taken"] > 0      # the sensor path did run
    assert "steps_taken" not in ref.settings
    if settings.max_steps is not None:
        assert fast.status == "budget", fast.message
    _assert_same("exudyn-tree sensors vs callback", fast, ref)
    assert fast.message == ref.message


def test_exudyn_tree_bad_run_stops_at_the_first_check_that_finds_it_out():
    """F = 1.5 flutter loads leaves |q| <= 0.6 rad at t ~ 0.49 s, in growing oscillations
    that come back inside between excursions. Without dt the record is the accepted steps
    and the step sequence does not depend on max_angle, so a run with no effective bound
    gives every sample the bounded run passes through. Sample m - 1 is the state at
    post-step call m (the initial state is call 1). Theory: the bounded run's record ends
    at the first bad sample k; the solver stops at the first call m that is a multiple of
    ``CHECK_EVERY``, m >= k + 1, whose sample m - 1 is out of the bound -- not necessarily
    the first multiple after k (an excursion may have come back inside by then)."""
    from models.engines.exudyn_tree import ExudynTreeColumn
    params, bound = ColumnParams(F=300.0), 0.6
    traj = ExudynTreeColumn().simulate(params, Q0, RunSettings(t_end=10.0, max_angle=bound))
    free = ExudynTreeColumn().simulate(params, Q0, RunSettings(t_end=10.0, max_angle=1e3))
    assert traj.status == "diverged" and 0.3 < traj.t_fail < 0.7, traj.message
    k, every = len(traj.t), ExudynTreeColumn.CHECK_EVERY
    assert traj.settings["check_every"] == every
    assert np.array_equal(free.t[:k], traj.t) and free.t[k] == traj.t_fail
    out = np.max(np.abs(free.q), axis=1) > bound
    assert not out[:k].any() and out[k]
    m = next(m for m in range(every, len(free.t) + 1, every) if m >= k + 1 and out[m - 1])
    assert traj.settings["steps_taken"] == m


@pytest.mark.parametrize("engine,dt", [("mujoco", 1e-3), ("exudyn", 1e-4)])
def test_a_run_that_blows_up_stops_within_check_every_steps(engine, dt):
    """F = 1.5 flutter loads: the motion leaves |q| <= 0.6 rad at t ~ 0.49 s. The state is
    checked every ``check_every`` steps, so stepping stops at most that many steps after
    the first bad sample (not at t_end = 10 s); the record ends before it."""
    from models.engines import get_engine
    traj = get_engine(engine)().simulate(ColumnParams(F=300.0), Q0,
                                         RunSettings(t_end=10.0, dt=dt, max_angle=0.6))
    assert traj.status == "diverged" and 0.3 < traj.t_fail < 0.7, traj.message
    assert traj.t[-1] < traj.t_fail and np.max(np.abs(traj.q)) <= 0.6
    bad_step = round(traj.t_fail / dt)
    assert bad_step <= traj.settings["steps_taken"] <= bad_step + traj.settings["check_every"]


@pytest.mark.parametrize("params,tip_load", [(HALF, "follower"),
                                             (ColumnParams(F=50.0, c1=0.3, c2=0.2), "follower"),
                                             (ColumnParams(F=30.0, N=3, c2=0.1), "follower"),
                                             (ColumnParams(F=20.0), "dead")])
def test_pinocchio_rhs_is_its_reference_to_the_bit(params, tip_load):
    from models.engines.pinocchio_column import PinocchioColumnBuild
    build = PinocchioColumnBuild(params, tip_load, ColumnState(q=(0.1,) * params.N))
    rng = np.random.default_rng(7)
    for y in rng.uniform(-1.0, 1.0, size=(50, 2 * params.N)):
        assert np.array_equal(build.rhs(0.0, y), build.rhs_reference(0.0, y)), y


@pytest.mark.parametrize("params,settings,kw", [
    (HALF, RunSettings(t_end=1.0), {}),                                # default dt = 1e-4 s
    (HALF, RunSettings(t_end=0.50004, dt=1e-3), {}),                   # last partial step
    (ColumnParams(F=300.0), RunSettings(t_end=5.0, dt=1e-3, max_angle=0.6), {}),   # diverges
    (ColumnParams(F=20.0, c1=0.3, c2=0.2), RunSettings(t_end=0.5, dt=1e-3), {}),   # dampers
    (ColumnParams(F=20.0), RunSettings(t_end=0.5, dt=1e-3), {"tip_load": "dead"}),
    (ColumnParams(F=20.0, c1=0.3, N=3), RunSettings(t_end=0.5, dt=1e-3), {}),
    (ColumnParams(F=10.0, N=4), RunSettings(t_end=0.3, dt=1e-3), {"tip_load": "dead"}),
], ids=["canonical", "partial", "diverged", "damped", "dead", "chain3", "chain4-dead"])
def test_pybullet_local_loop_is_the_method_loop(params, settings, kw):
    """The local loop makes the PyBullet calls of ``joint_state``, ``apply_loads`` and
    ``step`` with the same arguments in the same order and sums the absolute angles in
    ``np.cumsum``'s order: the same trajectory bit for bit, with the same status, t_fail
    and message."""
    from models.engines.pybullet_column import PyBulletColumn
    q0 = ColumnState(q=(0.1,) * params.N)
    fast = PyBulletColumn(**kw).simulate(params, q0, settings)
    ref = PyBulletColumn(**kw).simulate(params, q0, settings, stepping="methods")
    if settings.max_angle < 1.0:
        assert fast.status == "diverged", fast.message
    _assert_same("pybullet local loop vs methods", fast, ref)
    assert (fast.status, fast.t_fail, fast.message) == (ref.status, ref.t_fail, ref.message)


def test_fixed_step_record_loop_keeps_exactly_the_good_states():
    """The record loop's per-step test keeps exactly the states ``bad_state_reason`` keeps
    (finite rates, however large; every |q| <= max_angle) and ends the run, with that
    function's reason, at a non-finite rate, an angle beyond the bound or a NaN angle."""
    from models.trajectory import FixedStepRecorder, bad_state_reason
    big = float(np.finfo(float).max)
    for n_links in (2, 3):
        for rates, q_last in [((big, big), 0.1), ((-big, big), 0.6), ((math.inf, 0.0), 0.1),
                              ((math.nan, 0.0), 0.1), ((0.0, -math.inf), 0.1), ((0.0, 0.0), 0.7),
                              ((0.0, 0.0), -0.7), ((0.0, 0.0), math.nan), ((1.0, 2.0), -0.6)]:
            state = tuple([0.1] * (n_links - 1) + [q_last] + list(rates) + [0.0] * (n_links - 2))
            states = [(0.0,) * 2 * n_links, state, (0.0,) * 2 * n_links]
            rec = FixedStepRecorder("t", np.arange(3) * 0.1, n_links,
                                    RunSettings(t_end=0.2, dt=0.1, max_angle=0.6))
            rec.run(lambda: states[rec.filled], lambda i: None)
            reason = bad_state_reason(state, 0.6)
            assert rec.filled == (1 if reason else 3), (n_links, state, rec.filled, rec.message)
            assert rec.status == ("diverged" if reason else "ok"), (state, rec.status)
            assert rec.message == (f"{reason} at t = 0.1 s" if reason else ""), rec.message
