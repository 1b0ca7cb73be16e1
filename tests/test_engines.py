"""Common tests of every engine build, parametrized over the engine registry.

The engines are the independent witnesses of the untruncated mechanics; here each one is
checked against the ``exact`` ODE (integrated far more tightly than any engine), against
known answers that need no ODE (linear frequencies, equilibrium, energy), and for the one
load that makes the problem non-conservative: the follower force.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from crossval.cli import main as cli_main
from models.column import DEFAULT_COLUMN, ColumnState, follower_direction, mechanical_energy, node_positions
from models.engines import OPTIONAL_ENGINES, engine_classes, get_engine
from models.settings import RunSettings
from reference.stability import flutter_load, linear_matrices, natural_frequencies

#: every registered engine that imports here (an optional one that is not installed, e.g.
#: drake, is left out)
ENGINE_NAMES = list(engine_classes())
#: as pytest parameters: an optional engine (drake: a Python force system evaluated at every
#: stage, ~7 s of CPU for this file) runs with ``-m slow`` only, to keep the default run short
ENGINE_PARAMS = [pytest.param(n, marks=pytest.mark.slow) if n in OPTIONAL_ENGINES else n
                 for n in ENGINE_NAMES]
#: the same with one xdist group per engine, for the tests that share that engine's canonical
#: run (``run`` below computes it once per process): in a parallel run (--dist loadgroup) they
#: are scheduled on one worker, so the run is integrated once there too
SHARED_RUN_PARAMS = [pytest.param(n, marks=([pytest.mark.slow] if n in OPTIONAL_ENGINES else [])
                                  + [pytest.mark.xdist_group(f"tests/test_engines.py::{n}")])
                     for n in ENGINE_NAMES]

#: the canonical case: 10 s, q0 = (0.1, 0.1) rad, F at half the flutter load, g on
T_END = 10.0
Q0 = (0.1, 0.1)
PARAMS = DEFAULT_COLUMN.with_(F=0.5 * flutter_load(DEFAULT_COLUMN))
OUT_DT = 1e-3  # s, output grid of adaptive engines (fixed-step engines output every step)



def floor_of(name):
    """The engine's declared accuracy floor (class data: setting, value, bound, reason)."""
    return get_engine(name).floor


def assert_close(name: str, field: str, case: str, got, want, atol: float, t=None):
    """One assert helper: says which engine, which field, which case and where it fails."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    err = np.abs(got - want)
    if err.size and np.max(err) > atol:
        i = np.unravel_index(np.argmax(err), err.shape)
        where = f" at t = {t[i[0]]:.6g} s (sample {i[0]})" if t is not None else f" at index {i}"
        raise AssertionError(f"{name}: {field} differs in case {case!r}{where}: "
                             f"got {got[i]:.12g}, want {want[i]:.12g}, |diff| = {err[i]:.3e} > {atol:.3e}")


#: the runs of this module by what determines them (engine, options, column, initial state,
#: effective settings): the canonical run at the finest rung of a fixed-step ladder is also the
#: floor run and the follower run of the dead-load test, so each engine integrates it once
_RUNS: dict[tuple, object] = {}


def run(name, setting=None, value=None, params=PARAMS, q0=Q0, qdot0=(0.0, 0.0), t_end=T_END,
        dt_out=OUT_DT, **engine_options):
    """(engine, trajectory) of ``name`` at ``setting`` = ``value`` (default: the engine's
    default step or tolerance); computed once per argument set (the engines are deterministic
    and the tests only read the trajectory)."""
    engine = get_engine(name)(**engine_options)
    kw = {"t_end": t_end}
    if engine.step_kind == "fixed":
        kw["dt"] = value if setting == "dt" else engine.default_dt  # step = output grid
    else:
        kw["dt"] = dt_out
        kw["rtol"] = value if setting == "rtol" else engine.default_rtol
    key = (name, tuple(sorted(engine_options.items())), params, tuple(q0), tuple(qdot0),
           tuple(sorted(kw.items())))
    if key not in _RUNS:
        _RUNS[key] = engine.simulate(params, ColumnState(q=q0, qdot=qdot0), RunSettings(**kw))
    return engine, _RUNS[key]


def error_vs_exact(tr, ref) -> float:
    """max |q - q_exact| over both angles and all samples of the run (``ref``: the dense
    reference of ``tests/conftest.py``)."""
    return float(np.max(np.abs(tr.q - ref(tr.t)[:2].T)))


# -- convergence ------------------------------------------------------------------
@pytest.mark.parametrize("name", SHARED_RUN_PARAMS)
def test_observed_order_matches_declared(name, exact_dense):
    """Error vs step (or tolerance) on the canonical run: log-log slope within +-0.3 of the
    order the engine declares; the errors must also stay below an absolute cap."""
    engine = get_engine(name)()
    ref = exact_dense(PARAMS, Q0, t_end=T_END)
    ladder, setting = list(engine.ladder_for()), engine.setting  # the engine's own class data
    errs = []
    for h in ladder:
        _, tr = run(name, setting, h)
        assert tr.ok, f"{name} at {setting}={h:g}: {tr.status} {tr.message}"
        errs.append(error_vs_exact(tr, ref))
    slope = np.polyfit(np.log(ladder), np.log(errs), 1)[0]
    assert abs(slope - engine.order) <= 0.3, (
        f"{name}: observed order {slope:.3f} vs declared {engine.order} "
        f"({setting} ladder {ladder}, errors {['%.3e' % e for e in errs]})")
    # absolute cap at the finest setting: for the fixed-step engines the floor's bound, scaled
    # from the floor's step by the declared order when the ladder ends above it; for the
    # adaptive engines the global error of a tolerance-proportional controller is C rtol with
    # C <= 1e2 here (exudyn-tree: atol = 100 rtol, ~6 periods), so 1e3 x rtol bounds it
    fl = engine.floor
    cap = (fl.bound * max(1.0, ladder[-1] / fl.value) ** engine.order
           if engine.step_kind == "fixed" else 1e3 * ladder[-1])
    assert errs[-1] <= cap, (f"{name}: error {errs[-1]:.3e} rad at {setting}={ladder[-1]:g} "
                             f"exceeds the cap {cap:.1e} rad")


@pytest.mark.parametrize("name", SHARED_RUN_PARAMS)
def test_accuracy_floor(name, exact_dense):
    """Each engine's declared floor on the canonical run (``Engine.floor``, its reason beside
    it there): e.g. exudyn-tree at rtol 1e-12 within 1e-8 rad, pybullet at dt = 1e-4 s within
    2e-4 rad, mujoco at dt = 1e-3 s within 1e-8 rad, pinocchio at rtol 1e-12 within 1e-10."""
    setting, value, floor, _reason = dataclasses.astuple(floor_of(name))
    _, tr = run(name, setting, value)
    assert tr.ok, f"{name}: {tr.status} {tr.message}"
    err = error_vs_exact(tr, exact_dense(PARAMS, Q0, t_end=T_END))
    assert err <= floor, f"{name} at {setting}={value:g}: max |q - q_exact| = {err:.3e} rad > floor {floor:g}"


# -- known answers without any ODE -------------------------------------------------
def _mode_shapes(params):
    M, K = linear_matrices(params)
    lam, vec = scipy.linalg.eig(K, M)
    order = np.argsort(lam.real)
    return [np.real(vec[:, i]) / np.max(np.abs(np.real(vec[:, i]))) for i in order]


@pytest.mark.parametrize("name", ENGINE_PARAMS)
@pytest.mark.parametrize("mode", [0, 1])
def test_linear_frequencies_at_zero_load(name, mode):
    """F = 0, amplitude 1e-3 rad along one linear mode shape: the oscillation frequency equals
    that linear eigenfrequency to 1e-3 relative (nonlinear shift ~ a^2 = 1e-6; the engines'
    period errors at default settings are below 1e-5; zero-crossing interpolation on a
    <= 1e-3 s grid resolves each crossing to far below 1e-6 of a period, and 2 periods give
    one whole period between the first and the last crossing used: the period to < 1e-6).
    Measured at 2 periods: |rel| <= 1.9e-6 over every engine and mode (exudyn-tree, mode
    1), the same to 3 digits as over 4 periods (3 whole periods) -- 500x inside 1e-3."""
    from crossval.metrics import dominant_frequency

    params = DEFAULT_COLUMN.with_(F=0.0)
    omega = natural_frequencies(params)[mode]
    shape = _mode_shapes(params)[mode]
    periods = 2   # from a turning point: crossings at 1/4, 3/4, 5/4, 7/4 periods -> 1 whole period
    t_end = periods * 2 * math.pi / omega
    _, tr = run(name, params=params, q0=tuple(1e-3 * shape), t_end=t_end)
    assert tr.ok, f"{name}: {tr.status} {tr.message}"
    got = dominant_frequency(tr.t, tr.q[:, 0])
    assert abs(got / omega - 1) <= 1e-3, (
        f"{name}: mode {mode + 1} frequency {got:.8g} rad/s vs linear {omega:.8g} rad/s "
        f"(rel {got / omega - 1:.2e})")


@pytest.mark.parametrize("name", ENGINE_PARAMS)
def test_straight_column_stays_put(name):
    """q0 = 0, qdot0 = 0 is an equilibrium (the follower force is axial, the weight vertical):
    only round-off can move it; 1e-9 rad bounds round-off growth in a stable configuration
    (F = half the flutter load). Over 2.5 s, 1.5 periods of the slow mode (1.60 s at this
    load): a force or torque that is not zero at the equilibrium moves the column within
    a period, and nothing grows in a stable column. Measured: every engine stays at exactly
    0.0 rad, over 2.5 s as over 10 s."""
    _, tr = run(name, q0=(0.0, 0.0), t_end=2.5)
    assert tr.ok, f"{name}: {tr.status} {tr.message}"
    assert_close(name, "q", "straight column", tr.q, np.zeros_like(tr.q), 1e-9, tr.t)


@pytest.mark.parametrize("name", ENGINE_PARAMS)
def test_energy_conserved_without_follower_force(name):
    """F = 0: the only non-conservative load is gone, so T + U + V_g is constant up to the
    integrator's error. The energy error must fall with the engine's own order when the step
    (tolerance) is refined, and be below 1e-3 of the oscillation energy at the finer setting.
    Span 2.5 s: over a period of the slow mode (2.14 s), where the fixed-step schemes'
    bounded energy error reaches its maximum -- measured against 5 s: exudyn 9.52e-10 at
    both, pybullet 2.58e-4 vs 2.62e-4 (4x inside 1e-3), slopes 1.940 and 1.001 at both;
    the adaptive engines' error grows ~ t (exudyn-tree 1.9e-6 vs 3.8e-6, 500x inside),
    slopes 0.872 / 5.00 / 1.006 vs 0.873 / 5.00 / 0.966 (exudyn-tree, mujoco, pinocchio)."""
    engine = get_engine(name)()
    params = DEFAULT_COLUMN.with_(F=0.0)
    # the two finest steps of the engine's ladder (adaptive: a decade and two apart)
    full = engine.ladder_for()
    ladder = list(full[-2:]) if engine.step_kind == "fixed" else [full[-3], full[-1]]
    setting = engine.setting
    drifts = []
    for h in ladder:
        _, tr = run(name, setting, h, params=params, t_end=2.5)
        assert tr.ok, f"{name}: {tr.status} {tr.message}"
        E = mechanical_energy(params, tr.y)
        E_rest = mechanical_energy(params, np.zeros(4))
        drifts.append(float(np.max(np.abs(E - E[0])) / abs(E[0] - E_rest)))
    slope = math.log(drifts[0] / drifts[1]) / math.log(ladder[0] / ladder[1])
    assert drifts[1] <= 1e-3, f"{name}: relative energy error {drifts[1]:.3e} at {setting}={ladder[1]:g}"
    # symplectic/energy-consistent schemes can do better than their order, never worse
    assert slope >= engine.order - 0.3 or drifts[1] < 1e-10, (
        f"{name}: energy error falls with order {slope:.2f} (< declared {engine.order}); "
        f"errors {drifts} on {setting} {ladder}")


# -- the load really follows ---------------------------------------------------------
STATES = [(0.0, 0.0), (0.1, -0.2), (0.4, 0.9), (-0.7, 0.3), (1.2, -1.0)]


@pytest.mark.parametrize("name", ENGINE_PARAMS)
@pytest.mark.parametrize("q", STATES)
def test_tip_force_points_from_C_to_B(name, q):
    """At each state the force the engine applies acts at C and points along C->B of the
    *current* configuration (1e-9 rad: round-off of the engine's pose and force evaluation)."""
    engine = get_engine(name)()
    point, force = engine.tip_force(PARAMS, ColumnState(q=q))
    _, B, C = node_positions(q[0], q[1], PARAMS.L)
    assert_close(name, "point of application", f"q={q}", point, C, 1e-9)
    want = follower_direction(q[1])
    angle = math.atan2(want[0] * force[1] - want[1] * force[0], float(np.dot(want, force)))
    assert abs(angle) <= 1e-9, f"{name}: tip force at q={q} is {angle:.3e} rad off C->B"
    assert abs(np.linalg.norm(force) / PARAMS.F - 1) <= 1e-12, f"{name}: |F| = {np.linalg.norm(force)}"


@pytest.mark.parametrize("name", SHARED_RUN_PARAMS)
def test_dead_load_changes_the_trajectory(name, exact_dense):
    """Replace the follower force by a dead load of fixed direction: the trajectory changes by
    far more than the engine's own error, while the follower version matches ``exact``."""
    ref = exact_dense(PARAMS, Q0, t_end=T_END)
    _, follower = run(name)
    _, dead = run(name, tip_load="dead")
    err_follower = error_vs_exact(follower, ref)
    err_dead = error_vs_exact(dead, ref) if len(dead.t) else math.inf
    assert follower.ok and err_follower <= floor_of(name).bound * 10, (
        f"{name}: follower run error {err_follower:.3e} rad")
    assert err_dead >= 100 * err_follower and err_dead > 1e-2, (
        f"{name}: dead load error {err_dead:.3e} rad is not distinguishable from the "
        f"follower error {err_follower:.3e} rad")


# -- bad settings ---------------------------------------------------------------------
@pytest.mark.parametrize("argv,field", [
    (["--engine", "pybullet", "--dt", "0"], "dt"),
    (["--engine", "exudyn", "--dt", "-1e-3"], "dt"),
    (["--engine", "exudyn", "--dt", "5"], "dt"),
    (["--engine", "exudyn-tree", "--rtol", "0"], "rtol"),
    (["--engine", "mujoco", "--dt", "0.2"], "dt"),
    (["--engine", "pinocchio", "--rtol", "0.5"], "rtol"),
    (["--engine", "bullet3"], "engine"),
])
def test_bad_engine_settings_exit_2(argv, field, tmp_path, capsys):
    out = tmp_path / "run.csv"
    code = cli_main(["simulate", *argv, "--q0", "0.1,0.1", "--t-end", "1", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2, f"{argv}: exit {code}, stderr {err!r}"
    assert field in err and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert not out.exists(), f"{argv}: output written despite bad input"
