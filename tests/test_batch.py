"""The batch path (reference.batch) against the single-trajectory path (reference.integrate).

Why a bound tied to rtol: both paths are DOP853 with the same step-size controller, which
keeps each step's local error below rtol |y| + atol. The two step sequences differ only by
round-off in the error estimate (numba sums the stages in another order than numpy.dot), so
each path's global error is at most the sum of its local errors, n_steps (rtol max|y| + atol),
and the two paths differ by at most twice that (the same controller takes the same number
of steps up to a few, so the batch's count stands for both).
"""

import functools
import math

import numpy as np
import pytest

import reference.batch as batch
from models.column import ColumnParams, ColumnState, ParameterError
from models.settings import RunSettings
from reference.batch import integrate_batch, integrate_jobs
from reference.integrate import integrate
from reference.models import get_model
from reference.stability import flutter_load

BACKENDS = (["numba"] if batch.numba_available() else []) + ["numpy"]

COLUMN = ColumnParams()
F_FLUTTER = flutter_load(COLUMN)                    # 199.4 N with self-weight
F_FLUTTER_G0 = flutter_load(COLUMN.with_(g=0.0))    # Ziegler's (7/2 - sqrt 2) k/L
T_END, DT, RTOL, ATOL = 3.0, 0.01, 1e-8, 1e-12
#: a bound below every member's swing but reached by the supercritical one (1.2 F_flutter
#: from 0.05 rad grows to a limit cycle with |q2| ~ 1.9 rad): it must stop there, alone
MAX_ANGLE = 1.5

#: (model, params, [q1, q2, q1dot, q2dot]): amplitudes 0.05 .. 0.5 rad, loads 0 .. 0.9 of the
#: flutter load, gravity on and off, four models, and one supercritical member (last)
MIXED = [
    ("exact", COLUMN.with_(F=0.5 * F_FLUTTER), (0.05, 0.05, 0.0, 0.0)),
    ("exact", COLUMN.with_(F=0.9 * F_FLUTTER), (0.3, -0.2, 0.0, 0.0)),
    ("paper", COLUMN.with_(g=0.0, F=0.3 * F_FLUTTER_G0), (0.2, 0.25, 0.5, 0.0)),
    ("consistent", COLUMN.with_(F=0.0), (0.5, 0.4, 0.0, 0.0)),
    ("linear", COLUMN.with_(F=0.7 * F_FLUTTER), (0.1, 0.0, 0.0, 1.0)),
    ("exact", COLUMN.with_(F=1.2 * F_FLUTTER), (0.05, 0.05, 0.0, 0.0)),
]
SUPERCRITICAL = len(MIXED) - 1


def _grid(t_end=T_END, dt=DT):
    return RunSettings(t_end=t_end, dt=dt).output_grid()


#: the xdist group of the tests reading the shared batches and single-path runs below: in a
#: parallel run (--dist loadgroup) they are scheduled on one worker, which computes each once
SHARED = "tests/test_batch.py::shared-runs"


def _run_mixed(backend, members=MIXED):
    """The batch of ``members`` with ``backend``: computed once per module and argument set
    (several tests read the same batch; they only read it)."""
    return _run_mixed_once(backend, tuple(members))


@functools.lru_cache(maxsize=None)
def _run_mixed_once(backend, members):
    return integrate_batch([m for m, _, _ in members], [p for _, p, _ in members],
                           [s for _, _, s in members], _grid(), rtol=RTOL, atol=ATOL,
                           max_angle=MAX_ANGLE, backend=backend)


@functools.lru_cache(maxsize=None)
def _single(model, params, y0, rtol=RTOL, atol=ATOL, t_end=T_END):
    """The single-trajectory path (solve_ivp): the same for every backend, computed once."""
    return integrate(get_model(model)(params), ColumnState.from_y(y0),
                     RunSettings(t_end=t_end, dt=DT, rtol=rtol, atol=atol, max_angle=MAX_ANGLE))


def local_error_budget(n_steps, rtol, atol, y):
    """n_steps (rtol max|y| + atol): the sum of the local errors DOP853 allows one path."""
    return n_steps * (rtol * float(np.max(np.abs(y))) + atol)


def assert_same_trajectory(batch_traj, single_traj, bound, case):
    """Same status, same samples, every field within ``bound`` (rad, rad/s)."""
    assert batch_traj.status == single_traj.status, (
        f"{case}: status {batch_traj.status!r} (batch) vs {single_traj.status!r} (single)")
    assert len(batch_traj.t) == len(single_traj.t), (
        f"{case}: {len(batch_traj.t)} samples (batch) vs {len(single_traj.t)} (single)")
    np.testing.assert_array_equal(batch_traj.t, single_traj.t, err_msg=f"{case}: grid")
    for field in ("q", "qdot"):
        diff = np.abs(getattr(batch_traj, field) - getattr(single_traj, field))
        i, j = np.unravel_index(np.argmax(diff), diff.shape)
        assert diff[i, j] <= bound, (
            f"{case}: {field}{j + 1} differs by {diff[i, j]:.3e} at t = {batch_traj.t[i]:.3f} s "
            f"> bound {bound:.3e}")


@pytest.mark.xdist_group(SHARED)
@pytest.mark.parametrize("backend", BACKENDS)
def test_mixed_batch_matches_single_path(backend):
    res = _run_mixed(backend)
    assert res.settings["backend"] == backend
    for i, (model, params, y0) in enumerate(MIXED):
        single = _single(model, params, y0)
        bound = 2 * local_error_budget(res.n_steps[i], RTOL, ATOL, single.y)
        case = f"[{backend}] member {i} ({model}, F = {params.F:.1f} N, g = {params.g:g}, y0 = {y0})"
        assert_same_trajectory(res.trajectory(i), single, bound, case)
        if i == SUPERCRITICAL:
            assert single.status == "diverged", f"{case}: the single path did not diverge"
            # t_fail: the time the angle reaches the bound; a state error delta moves it by
            # delta / |dq/dt| there
            j = int(np.argmax(np.abs(single.q[-1])))
            t_bound = bound / abs(single.qdot[-1, j])
            assert abs(res.t_fail[i] - single.t_fail) <= t_bound, (
                f"{case}: t_fail {res.t_fail[i]:.9f} s (batch) vs {single.t_fail:.9f} s "
                f"(single), bound {t_bound:.2e} s")
            assert "beyond the bound" in res.message[i]
        else:
            assert res.status[i] == "ok" and res.n_samples[i] == len(res.t), (
                f"{case}: {res.status[i]} with {res.n_samples[i]} of {len(res.t)} samples")


@pytest.mark.xdist_group(SHARED)
@pytest.mark.parametrize("backend", BACKENDS)
def test_diverging_member_does_not_touch_the_others(backend):
    """The other members' results do not depend on the supercritical one being in the batch."""
    with_it = _run_mixed(backend)
    without = _run_mixed(backend, MIXED[:SUPERCRITICAL])
    stopped = with_it.y[SUPERCRITICAL, with_it.n_samples[SUPERCRITICAL]:]
    # the samples after the stop are masked, never NaN or stale numbers in the output
    assert stopped.size and np.all(np.ma.getmaskarray(stopped)), "samples after the stop are not masked"
    assert not np.any(np.isnan(np.ma.getdata(with_it.y))), "NaN in the batch output"
    for i in range(SUPERCRITICAL):
        a, b = with_it.trajectory(i), without.trajectory(i)
        if backend == "numba":
            # a compiled loop per member: the same arithmetic, bit for bit
            np.testing.assert_array_equal(a.y, b.y, err_msg=f"member {i}")
        else:
            # lock step: BLAS may sum the stages of a different-sized batch in another
            # order, which can move a step size -> the rtol budget of the module docstring
            bound = 2 * local_error_budget(with_it.n_steps[i], RTOL, ATOL, a.y)
            assert_same_trajectory(a, b, bound, f"[numpy] member {i} with/without member "
                                   f"{SUPERCRITICAL}")


@pytest.mark.xdist_group(SHARED)
def test_backends_agree():
    if "numba" not in BACKENDS:
        pytest.skip("numba not installed")
    a, b = _run_mixed("numba"), _run_mixed("numpy")
    for i in range(len(MIXED)):
        bound = 2 * local_error_budget(max(a.n_steps[i], b.n_steps[i]), RTOL, ATOL,
                                       b.trajectory(i).y)
        assert_same_trajectory(a.trajectory(i), b.trajectory(i), bound, f"numba vs numpy, member {i}")


@pytest.mark.xdist_group(SHARED)
@pytest.mark.parametrize("backend", BACKENDS)
def test_error_against_tight_reference_falls_with_rtol(backend):
    """Tolerance proportionality of DOP853: global error ~ rtol^s with s = order / (estimator
    order + 1). scipy's estimator h e5^2 / sqrt(e5^2 + 0.01 e3^2) acts as the 7th-order one
    (err ~ h^8) at tight tolerances and as the 5th-order one (err ~ h^6) at loose ones, so
    s lies between 8/8 = 1 and 8/6 = 1.33; +-0.1 for the fit of six rungs."""
    members = [("exact", COLUMN.with_(F=0.5 * F_FLUTTER), (0.3, 0.1, 0.0, 0.0)),
               ("paper", COLUMN.with_(g=0.0, F=0.0), (0.2, -0.2, 0.0, 1.0)),
               ("exact", COLUMN.with_(F=0.8 * F_FLUTTER), (0.05, 0.05, 0.0, 0.0))]
    t_end = 2.0
    refs = [_single(m, p, y0, rtol=1e-13, atol=1e-15, t_end=t_end) for m, p, y0 in members]
    rtols = np.array([1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10])
    errs = []
    for rtol in rtols:
        res = integrate_batch([m for m, _, _ in members], [p for _, p, _ in members],
                              [s for _, _, s in members], _grid(t_end), rtol=rtol,
                              atol=rtol * 1e-3, backend=backend)
        order = res.settings["order"]
        err = [float(np.max(np.abs(res.y[i, :, :2] - refs[i].q))) for i in range(len(members))]
        for i, e in enumerate(err):
            cap = local_error_budget(res.n_steps[i], rtol, rtol * 1e-3, refs[i].y)
            assert e <= cap, f"[{backend}] rtol {rtol:g}, member {i}: error {e:.3e} > budget {cap:.3e}"
        errs.append(max(err))
    errs = np.array(errs)
    assert np.all(np.diff(errs) < 0), f"[{backend}] error does not fall with rtol: {errs}"
    slope = np.polyfit(np.log(rtols), np.log(errs), 1)[0]
    estimator_orders = (7, 5)
    lo, hi = (order / (p + 1) for p in estimator_orders)
    assert lo - 0.1 <= slope <= hi + 0.1, (
        f"[{backend}] observed slope {slope:.3f} of log err vs log rtol outside "
        f"[{lo - 0.1:.2f}, {hi + 0.1:.2f}]; errors {errs}")


def test_monkeypatched_paper_coefficient_is_compiled_in(monkeypatch):
    """The numba terms are keyed on the coefficients they read: a mutation (as the
    regression tests apply) changes the batch result exactly as the single path."""
    if "numba" not in BACKENDS:
        pytest.skip("numba not installed")
    import reference.models.paper as paper

    params, y0 = COLUMN.with_(F=0.5 * F_FLUTTER), (0.3, 0.1, 0.0, 0.0)
    before = integrate_batch("paper", params, y0, _grid(), rtol=RTOL, atol=ATOL, backend="numba")
    monkeypatch.setattr(paper, "FOLLOWER_CUBE", 1.0 / 5.0)
    after = integrate_batch("paper", params, y0, _grid(), rtol=RTOL, atol=ATOL, backend="numba")
    single = _single.__wrapped__("paper", params, y0)   # uncached: the mutated model
    bound = 2 * local_error_budget(after.n_steps[0], RTOL, ATOL, single.y)
    assert_same_trajectory(after.trajectory(0), single, bound, "paper with FOLLOWER_CUBE = 1/5")
    moved = float(np.max(np.abs(after.y[0] - before.y[0])))
    assert moved > bound, (f"the mutation moved the batch result by {moved:.2e}, within the "
                           f"integration error budget {bound:.2e}")


def test_integrate_jobs_is_a_drop_in_for_the_loop():
    params = COLUMN.with_(F=0.4 * F_FLUTTER)
    a = 0.2
    jobs = [(get_model(m)(params), ColumnState(q=(a, a)),
             RunSettings(t_end=2.0, dt=0.01, rtol=1e-10, atol=1e-10 * a))
            for m in ("exact", "paper", "consistent")]
    jobs.append((get_model("paper")(params), ColumnState(q=(0.1, 0.0)),
                 RunSettings(t_end=1.0, rtol=1e-9)))          # no dt: goes through integrate
    got = integrate_jobs(jobs)
    for k, ((model, state0, settings), traj) in enumerate(zip(jobs, got)):
        want = integrate(model, state0, settings)
        assert traj.source == want.source, f"job {k}: order of the results"
        if settings.dt is None:
            np.testing.assert_array_equal(traj.y, want.y, err_msg=f"job {k}: not batched")
            continue
        assert traj.settings["batch_backend"] in ("numba", "numpy")
        assert traj.settings["rtol"] == settings.rtol and traj.settings["atol"] == settings.atol
        n_steps = traj.settings["n_steps"]
        bound = 2 * local_error_budget(n_steps, settings.rtol, settings.atol, want.y)
        assert_same_trajectory(traj, want, bound, f"job {k} ({model.name})")


def test_auto_falls_back_to_numpy_without_numba(monkeypatch):
    monkeypatch.setattr(batch, "numba_available", lambda: False)
    res = integrate_batch("exact", COLUMN, (0.1, 0.1, 0.0, 0.0), _grid(0.5), backend="auto")
    assert res.settings["backend"] == "numpy" and res.status == ("ok",)
    with pytest.raises(ParameterError, match="backend"):
        integrate_batch("exact", COLUMN, (0.1, 0.1, 0.0, 0.0), _grid(0.5), backend="numba")


@pytest.mark.parametrize("kwargs, field", [
    (dict(t_eval=[0.5, 1.0]), "t_eval"),
    (dict(t_eval=[0.0, 1.0, 1.0]), "t_eval"),
    (dict(rtol=0.5), "rtol"),
    (dict(atol=-1.0), "atol"),
    (dict(rtol=[1e-9, 1e-9, 1e-9]), "rtol"),
    (dict(max_angle=0.0), "max_angle"),
    (dict(models="bogus"), "model"),
    (dict(params=[COLUMN] * 3), "states"),           # 3 parameter sets, 2 states
    (dict(states=[(4.0, 0.0, 0, 0), (0.1, 0.1, 0, 0)]), "q1"),
    (dict(backend="gpu"), "backend"),
])
def test_bad_input_names_the_field(kwargs, field):
    args = dict(models="exact", params=[COLUMN, COLUMN], states=[(0.1, 0.1, 0, 0)] * 2,
                t_eval=[0.0, 0.5, 1.0])
    args.update(kwargs)
    with pytest.raises(ParameterError) as info:
        integrate_batch(args.pop("models"), args.pop("params"), args.pop("states"),
                        args.pop("t_eval"), **args)
    assert info.value.field == field, f"{kwargs}: error names {info.value.field!r}: {info.value}"


@pytest.mark.xdist_group(SHARED)
def test_trajectory_never_holds_nan_and_reports_the_stop():
    res = _run_mixed(BACKENDS[0])
    tr = res.trajectory(SUPERCRITICAL)
    assert tr.status == "diverged" and tr.t_fail == pytest.approx(res.t_fail[SUPERCRITICAL])
    assert np.all(np.isfinite(tr.y)) and tr.t[-1] <= tr.t_fail
    assert np.max(np.abs(tr.q)) <= MAX_ANGLE
    assert math.isnan(res.t_fail[0]) and res.trajectory(0).t_fail is None


# -- the benchmark's bookkeeping (the benchmark itself measures; tests never time) ---------
def test_suite_time_split_known_answer(tmp_path):
    from crossval.bench import suite_timing, suite_time_split

    run = {"wall_time": 100.0, "jobs": 2, "studies": {"truncation": {"wall_time": 60.0}},
           "cases": [
               {"case": "a", "wall_time": 60.0, "simulators": {"exact": {"wall_time": 5.0},
                                                               "exudyn": {"wall_time": 40.0}}},
               {"case": "b", "cached": True, "wall_time": 0.0,
                "simulators": {"exact": {"wall_time": 0.0}}},
               {"case": "c", "wall_time": 50.0, "simulators": {"exact": {"wall_time": 5.0},
                                                               "pybullet": {"wall_time": 30.0}}}]}
    split = suite_time_split(run)
    # 100 s x 2 jobs = 200 worker-s; simulators 5 + 40 + 5 + 30 = 80; study 60; rest 60
    assert split["worker_seconds"] == 200.0
    assert split["simulators"] == {"exact": 10.0, "exudyn": 40.0, "pybullet": 30.0}
    assert split["harness"] == 60.0 and split["harness_share"] == 0.3 and split["met"] is False
    assert split["in_case_harness"] == 110.0 - 80.0
    assert (split["n_cases"], split["n_cached"]) == (3, 1)
    missing = suite_timing(tmp_path / "run.json")
    assert not missing["available"] and "run `crossval run` first" in missing["reason"]


def test_bench_cli_rejects_bad_n(capsys):
    from crossval.cli import EXIT_BAD_INPUT, main

    assert main(["bench", "--n", "0"]) == EXIT_BAD_INPUT
    assert "--n 0" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_quick_end_to_end(capsys, tmp_path):
    from crossval.cli import EXIT_OK, main

    assert main(["bench", "--quick", "--run-json", str(tmp_path / "none.json")]) == EXIT_OK
    out = capsys.readouterr().out
    for text in ("baseline", "single", "batch[numpy]", "exudyn", "pybullet",
                 "run `crossval run` first"):
        assert text in out, f"{text!r} missing from the benchmark output"


def _plain_python_coupling(q1, q2):
    return 1.0 - 0.5 * (q1 - q2) ** 2


def test_auto_falls_back_to_numpy_for_terms_numba_cannot_compile():
    if "numba" not in BACKENDS:
        pytest.skip("numba not installed")
    from reference.models import PaperModel

    class CallsPlainPython(PaperModel):
        """paper's coupling through a plain Python call: fine for numpy, untyped for numba."""
        name = "paper-plain-python"

        @staticmethod
        def coupling(q1, q2):
            return _plain_python_coupling(q1, q2)

    grid = _grid(0.5)
    with pytest.warns(RuntimeWarning, match="numba could not compile"):
        res = integrate_batch(CallsPlainPython, COLUMN, (0.1, 0.1, 0.0, 0.0), grid)
    assert res.settings["backend"] == "numpy" and res.models == ("paper-plain-python",)
    # the same equations as paper, so the same trajectory (bound: the rtol budget)
    ref = integrate_batch("paper", COLUMN, (0.1, 0.1, 0.0, 0.0), grid)
    bound = 2 * local_error_budget(ref.n_steps[0], batch.DEFAULT_RTOL, batch.DEFAULT_ATOL,
                                   ref.trajectory(0).y)
    assert_same_trajectory(res.trajectory(0), ref.trajectory(0), bound, "fallback vs numba")
    with pytest.raises(Exception, match="Untyped global name"):
        integrate_batch(CallsPlainPython, COLUMN, (0.1, 0.1, 0.0, 0.0), grid, backend="numba")


def test_suspect_members_compiled_and_numpy_passes_agree(monkeypatch):
    """The screen for bad kept samples: a NaN, an inf, an angle beyond the bound (in q,
    not in a rate), each inside the kept samples, are found by the compiled pass and by the
    numpy pass alike; the same defects after a member's n_samples are ignored by both."""
    import reference.batch as rb

    y = np.zeros((7, 50, 4))
    n_samples = np.full(7, 50)
    y[1, 10, 2] = np.nan                  # a rate NaN: suspect
    y[2, 20, 0] = np.inf                  # an angle inf: suspect
    y[3, 30, 1] = 1.6                     # q2 beyond 1.5 rad: suspect
    y[4, 30, 3] = 1.6                     # a rate of 1.6 rad/s is no angle: fine
    y[5, 40, 0] = np.nan
    n_samples[5] = 40                     # the NaN is past the kept samples: fine
    y[6, 0, 1] = -1.5                     # on the bound, not beyond: fine
    want = [1, 2, 3]
    assert rb._suspect_members(y, n_samples, 1.5).tolist() == want
    monkeypatch.setattr(rb, "numba_available", lambda: False)
    assert rb._suspect_members(y, n_samples, 1.5).tolist() == want


@pytest.mark.parametrize("backend", BACKENDS)
def test_wall_clock_budget_stops_every_member_with_status_budget(backend):
    """A batch whose members could not finish within the budget: 4 members of 10^6 s each
    (~10^8 DOP853 steps, hours of work) under max_wall_time = 0.3 s. What must happen: every
    member stops "budget" at some t in (0, t_end) with its samples so far (here: t = 0),
    the message names the wall-clock budget, and no member reaches t_end. Both backends;
    the compiled kernel reads the flag its timer thread raises (it runs without the GIL). A
    member not yet started when the budget is spent stops at t = 0; the first one runs."""
    p = ColumnParams()
    states = [(0.1 * (k + 1), 0.0, 0.0, 0.0) for k in range(4)]
    res = integrate_batch("exact", p, states, np.array([0.0, 1e6]), rtol=1e-9, atol=1e-12,
                          backend=backend, max_wall_time=0.3, max_steps=10**12)
    for i in range(4):
        assert res.status[i] == "budget", f"[{backend}] member {i}: {res.status[i]}"
        assert 0.0 <= res.t_fail[i] < 1e6, f"[{backend}] member {i}: t_fail {res.t_fail[i]}"
        assert "wall-clock budget of 0.3 s" in res.message[i], res.message[i]
        assert res.n_samples[i] == 1
    assert res.t_fail[0] > 0.0, f"[{backend}] member 0 never ran"
