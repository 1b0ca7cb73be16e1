"""The compiled DOP853 route of one analytic run (reference/integrate_compiled.py) against
``reference.integrate.integrate`` (scipy's solve_ivp), and when it must not be taken.

Theory: the kernel is scipy's DOP853 -- tableau, initial step, error norm, controller,
dense output, bound event -- so the accepted step sequence is the same and the two runs
differ only by round-off (stage sums in another order, numba's libm for the terms): each
step adds ~1e-16 |y| of difference, which the column's dynamics carry on like any
perturbation of the state (most near the flutter load). Expected: the same number of
accepted steps, the same status, the same t_fail to the root tolerance of the event
location (4 eps relative), trajectories equal to ~1e-11 rad.
"""

from __future__ import annotations

import numpy as np
import pytest

import reference.models.paper as paper_model
from models.column import DEFAULT_COLUMN, ColumnState
from models.settings import RunSettings
from models.trajectory import BUDGET, DIVERGED, OK
from reference.integrate import integrate, simulate_model
from reference.integrate_compiled import compiled_reason, integrate_compiled
from reference.models import MODELS, get_model
from reference.stability import flutter_load

F_FLUTTER = flutter_load(DEFAULT_COLUMN)
#: near the flutter load (0.95, where round-off differences grow most: measured up to
#: 6.5e-11 rad at rtol 1e-10) and beyond it (1.2: the run diverges at the bound 1.5 rad)
RUNS = {"near_flutter": (0.95, (0.2, -0.1), OK), "beyond_flutter": (1.2, (0.01, 0.0), DIVERGED)}
#: rad: round-off carried by the dynamics over 10 s (see the module docstring); measured
#: <= 6.5e-11 rad for these runs at rtol 1e-10, 1e-9 leaves 15x -- and is 1e-6 of the
#: paper-vs-exact differences (>= 1e-3 rad here), so a wrong term or coefficient fails it
Q_TOL = 1e-9
#: relative: t_fail is the root of the bound event on the dense output, located to 4 eps
#: relative by both (brentq in solve_ivp, bisection in the kernel); 1e-12 leaves room for
#: the round-off difference of the dense output itself near the crossing
T_FAIL_RTOL = 1e-12


def _settings(**kw):
    return RunSettings(**{"t_end": 10.0, "dt": 0.01, "rtol": 1e-10, "max_angle": 1.5, **kw})


def _assert_same_run(a, b, what: str) -> None:
    """The one assert helper: b (compiled) is a's run (scipy) within round-off."""
    assert b is not None, f"{what}: not run compiled"
    assert (b.status, b.settings["steps"], len(b.t)) == (a.status, a.settings["steps"], len(a.t)), (
        f"{what}: compiled {b.status}, {b.settings['steps']} steps, {len(b.t)} samples; "
        f"solve_ivp {a.status}, {a.settings['steps']} steps, {len(a.t)} samples")
    dq = float(np.max(np.abs(a.q - b.q)))
    assert dq <= Q_TOL, f"{what}: max |q_compiled - q_solve_ivp| = {dq:.3g} rad > {Q_TOL:g}"
    if a.status == DIVERGED:
        assert abs(a.t_fail - b.t_fail) <= T_FAIL_RTOL * a.t_fail, (
            f"{what}: t_fail {b.t_fail!r} vs {a.t_fail!r} s")
        assert b.message == a.message, f"{what}: {b.message!r} vs {a.message!r}"


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("run", list(RUNS))
def test_compiled_run_is_the_solve_ivp_run_within_round_off(name, run):
    frac, q0, status = RUNS[run]
    model = get_model(name)(DEFAULT_COLUMN.with_(F=frac * F_FLUTTER))
    a = integrate(model, ColumnState(q=q0), _settings())
    b = integrate_compiled(model, ColumnState(q=q0), _settings())
    assert a.status == status, a.message
    assert b.settings["backend"] == "numba"
    _assert_same_run(a, b, f"{name}, {run}")


def test_step_budget_stops_compiled_run_with_its_samples():
    # 30 accepted steps of ~44 per simulated second (measured above: 531 steps in 10 s)
    model = get_model("exact")(DEFAULT_COLUMN.with_(F=0.5 * F_FLUTTER))
    s = _settings(max_steps=30)
    b = integrate_compiled(model, ColumnState(q=(0.1, 0.1)), s)
    a = integrate(model, ColumnState(q=(0.1, 0.1)), s)
    assert b.status == a.status == BUDGET, (b.message, a.message)
    assert "DOP853: step budget of 30 steps spent at t = " in b.message, b.message
    assert b.settings["steps"] == 30 and 0.0 < b.t_fail < s.t_end
    # the kernel stops after step 30, solve_ivp's event after step 31 (module docstring):
    # the samples of the compiled run are the first of the solve_ivp run's
    assert 1 < len(b.t) <= len(a.t) and b.t[-1] <= b.t_fail
    assert float(np.max(np.abs(b.q - a.q[:len(b.t)]))) <= Q_TOL


def test_wall_clock_budget_stops_compiled_run(monkeypatch):
    # 1e4 s at ~45 steps per simulated second is ~4.5e5 steps (>= 0.5 s of the kernel):
    # a budget of 0.05 s (the floor lowered for the test) stops it with its samples
    import reference.integrate_compiled as ic
    monkeypatch.setattr(ic, "MIN_WALL_BUDGET", 0.05)
    model = get_model("linear")(DEFAULT_COLUMN.with_(F=0.5 * F_FLUTTER))
    s = RunSettings(t_end=1e4, dt=1.0, rtol=1e-10, max_wall_time=0.05)
    b = integrate_compiled(model, ColumnState(q=(0.1, 0.1)), s)
    assert b.status == BUDGET and "DOP853: wall-clock budget of 0.05 s spent at t = " in b.message, b.message
    assert len(b.t) >= 1 and b.t_fail < s.t_end and b.settings["max_wall_time"] == 0.05


def test_planted_coefficient_is_compiled_in(monkeypatch):
    # the paper model's follower cube changed in-process: the compiled run follows it (the
    # same run as solve_ivp's of the mutated model, far from the unmutated one)
    model = get_model("paper")(DEFAULT_COLUMN.with_(F=0.95 * F_FLUTTER))
    state = ColumnState(q=(0.2, -0.1))
    before = integrate_compiled(model, state, _settings())
    monkeypatch.setattr(paper_model, "FOLLOWER_CUBE", 1.0 / 5.0)
    after = integrate_compiled(model, state, _settings())
    _assert_same_run(integrate(model, state, _settings()), after, "paper, FOLLOWER_CUBE 1/5")
    assert float(np.max(np.abs(after.q - before.q))) > 1e3 * Q_TOL


def _absolute_rate_damper(self, y):
    r1, r2 = CLOSED_RESIDUAL(self, y)
    return r1, r2 - self.w_c2 * y[3]


CLOSED_RESIDUAL = get_model("exact").residual


@pytest.mark.parametrize("why,setup", [
    ("method", lambda mp: (DEFAULT_COLUMN, _settings(method="Radau"))),
    ("output grid", lambda mp: (DEFAULT_COLUMN, RunSettings(t_end=1.0))),
    ("wall-clock budget", lambda mp: (DEFAULT_COLUMN, _settings(max_wall_time=0.5))),
    ("chain", lambda mp: (DEFAULT_COLUMN.with_(N=3), _settings())),
    ("general", lambda mp: (DEFAULT_COLUMN.with_(mu=3.0), _settings())),
    ("residual", lambda mp: (mp.setattr(get_model("exact"), "residual", _absolute_rate_damper)
                             or DEFAULT_COLUMN.with_(c2=0.5), _settings())),
])
def test_runs_the_kernel_cannot_compute_go_through_solve_ivp(why, setup, monkeypatch):
    params, s = setup(monkeypatch)
    s = RunSettings(**{**s.__dict__, "t_end": 1.0}) if s.dt is not None else s
    model = get_model("exact")(params)
    reason = compiled_reason(model, s)
    assert reason is not None, f"{why}: would run compiled"
    assert integrate_compiled(model, ColumnState.from_y(np.r_[[0.1] * params.N, [0.0] * params.N]), s) is None
    # simulate_model(compiled=True) then gives integrate's run, bit for bit
    state = ColumnState.from_y(np.r_[[0.1] * params.N, [0.0] * params.N])
    a = simulate_model("exact", params, state, s, compiled=True)
    b = integrate(model, state, s)
    assert "backend" not in a.settings and np.array_equal(a.y, b.y), why
