"""The batch path on all cores: same bits as one core, summaries equal to the trajectories.

What theory predicts: every member is integrated by one call of the same compiled function
on its own scratch arrays, and the threads only decide *which* thread makes that call. No
arithmetic is shared between members (no reduction across the batch), and the kernel is
compiled without fast-math (no reassociation, no FMA contraction), so the result cannot
depend on the thread count, on the order the members are handed out, or on whether the
model's terms are inlined into the kernel (``specialize``) or called through function
pointers: the comparison is exact equality, no tolerance. A race (two members sharing
scratch space) or a thread-dependent path would show up as a difference here.
"""

import math

import numpy as np
import pytest

import reference.batch as batch
from models.column import ColumnParams, ParameterError
from reference.batch import available_workers, integrate_batch, integrate_batch_summary, summarize
from reference.stability import flutter_load

pytestmark = pytest.mark.skipif(not batch.numba_available(), reason="numba not installed")

COLUMN = ColumnParams()
F_FL = flutter_load(COLUMN)
F_FL_G0 = flutter_load(COLUMN.with_(g=0.0))
T_END, DT, RTOL, ATOL = 2.0, 0.01, 1e-9, 1e-12
#: below the swing of the supercritical members (1.5 F_flutter from 0.3 rad grows past it
#: within 2 s), above every subcritical member's amplitude (<= 0.5 rad)
MAX_ANGLE = 1.2
GRID = np.arange(int(round(T_END / DT)) + 1) * DT
MODELS = ("exact", "paper", "consistent", "linear")


def mixed_batch(n=40):
    """n members cycling through the four models, loads 0.1 .. 1.5 F_flutter (g on and off),
    amplitudes 0.05 .. 0.5 rad: the supercritical ones diverge (stop early) at MAX_ANGLE,
    so the members differ in cost and the dynamic schedule interleaves them."""
    rng = np.random.default_rng(14)
    models, params, states = [], [], []
    for i in range(n):
        g = COLUMN.g if i % 2 == 0 else 0.0
        ratio = 1.5 if i % 5 == 4 else rng.uniform(0.1, 0.9)
        models.append(MODELS[i % len(MODELS)])
        params.append(COLUMN.with_(g=g, F=ratio * (F_FL if g else F_FL_G0)))
        a = 0.3 if ratio > 1 else rng.uniform(0.05, 0.5)
        states.append((a, -0.5 * a, 0.0, 0.2))
    return models, params, np.array(states)


def assert_same_bits(a, b, case):
    """Every array of two BatchResults equal bit for bit (masked samples compared as data)."""
    for name in ("n_samples", "t_fail", "nfev", "n_steps"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=f"{case}: {name}")
    np.testing.assert_array_equal(np.ma.getmaskarray(a.y), np.ma.getmaskarray(b.y),
                                  err_msg=f"{case}: mask of y")
    np.testing.assert_array_equal(np.ma.getdata(a.y), np.ma.getdata(b.y), err_msg=f"{case}: y")
    assert a.status == b.status, f"{case}: status"
    assert a.message == b.message, f"{case}: message"


def _run(members, **kw):
    models, params, states = members
    return integrate_batch(models, params, states, GRID, rtol=RTOL, atol=ATOL,
                           max_angle=MAX_ANGLE, backend="numba", **kw)


@pytest.fixture(scope="module")
def members():
    return mixed_batch()


@pytest.fixture(scope="module")
def single_core(members):
    return _run(members, workers=1, specialize=False)


def test_the_mixed_batch_has_diverged_members(single_core):
    """The batch is the hard case: some members stop early (diverged), most run through."""
    diverged = sum(s == "diverged" for s in single_core.status)
    assert 0 < diverged < len(single_core), single_core.status
    assert single_core.settings["threads"] == 1


@pytest.mark.skipif(available_workers() < 2, reason="one core: nothing runs in parallel")
def test_all_cores_bit_identical_to_one_core(members, single_core):
    par = _run(members, workers=None, specialize=False)
    assert par.settings["threads"] == available_workers() >= 2
    assert_same_bits(par, single_core, f"{par.settings['threads']} threads vs 1")


@pytest.mark.skipif(available_workers() < 2, reason="one core: nothing runs in parallel")
def test_specialized_kernel_bit_identical(members, single_core):
    """Terms inlined into the kernel (compiled for one model: ``exact``, ~3 s), all cores,
    against the generic kernel on one core, on the exact members of the mixed batch."""
    models, params, states = members
    sel = [i for i, m in enumerate(models) if m == "exact"]
    spec = integrate_batch("exact", [params[i] for i in sel], states[sel], GRID, rtol=RTOL,
                           atol=ATOL, max_angle=MAX_ANGLE, backend="numba", workers=None,
                           specialize=True)
    assert spec.settings["specialized"] and spec.settings["threads"] >= 2
    one = _run(([models[i] for i in sel], [params[i] for i in sel], states[sel]), workers=1,
               specialize=False)
    assert "diverged" in one.status
    assert_same_bits(spec, one, "specialized, all threads vs generic, 1 thread")


def test_summary_is_the_trajectories_reduced(members, single_core):
    """Chunked summaries (chunks of 7 members: the last one partial) equal the reduction of
    the one-call trajectories, and the maxima are what the trajectories say."""
    models, params, states = members
    window = (1.0, T_END)
    summ = integrate_batch_summary(models, params, states, GRID, window=window, rtol=RTOL,
                                   atol=ATOL, max_angle=MAX_ANGLE, backend="numba", chunk=7)
    whole = summarize(single_core, window)
    for name, value in whole.items():
        np.testing.assert_array_equal(getattr(summ, name), value, err_msg=f"summary: {name}")
    for name in ("n_samples", "t_fail", "nfev", "n_steps"):
        np.testing.assert_array_equal(getattr(summ, name), getattr(single_core, name),
                                      err_msg=f"summary: {name}")
    assert summ.status == single_core.status and summ.settings["chunk"] == 7
    for i in range(len(summ)):
        tr = single_core.trajectory(i)
        late = tr.y[tr.t >= window[0]]
        if late.size:
            assert np.array_equal(summ.max_abs[i], np.max(np.abs(late), axis=0)), f"member {i}"
        else:   # stopped before the window: no maximum, NaN (never 0)
            assert tr.status == "diverged" and np.all(np.isnan(summ.max_abs[i])), f"member {i}"
        np.testing.assert_array_equal(summ.y_last[i], tr.y[-1], err_msg=f"member {i}: y_last")


@pytest.mark.parametrize("kw, field", [
    (dict(workers=0), "workers"), (dict(workers=1.5), "workers"), (dict(specialize="yes"), "specialize"),
])
def test_bad_parallel_settings_name_the_field(kw, field):
    with pytest.raises(ParameterError, match=field):
        integrate_batch("exact", COLUMN, (0.1, 0.1, 0.0, 0.0), GRID[:3], backend="numba", **kw)


@pytest.mark.parametrize("kw, field", [
    (dict(window=(1.0, 0.5)), "window"), (dict(window=(0.0, 99.0)), "window"),
    (dict(window="late"), "window"), (dict(chunk=0), "chunk"),
])
def test_bad_summary_settings_name_the_field(kw, field):
    with pytest.raises(ParameterError, match=field):
        integrate_batch_summary("exact", COLUMN, (0.1, 0.1, 0.0, 0.0), GRID[:3], **kw)


def test_summary_of_a_member_that_never_leaves_the_start():
    """One sample only (t_eval = [0, dt]) and a window on it: max |y| is |y0| exactly."""
    y0 = (0.1, -0.2, 0.3, -0.4)
    s = integrate_batch_summary("exact", COLUMN, y0, GRID[:2], window=(0.0, 0.0 + DT / 2))
    assert np.array_equal(s.max_abs[0], np.abs(y0)) and not math.isnan(s.t_last[0])


def test_run_scheduler_address_is_checked_before_anything_runs(tmp_path, capsys):
    """A malformed --scheduler is bad input (exit 2, the flag named, nothing written)."""
    pytest.importorskip("distributed")
    from crossval.cli import EXIT_BAD_INPUT, main
    out = tmp_path / "results"
    assert main(["run", "smoke", "--out", str(out), "--scheduler", "localhost:8786"]) == EXIT_BAD_INPUT
    assert "--scheduler" in capsys.readouterr().err and not out.exists()


def test_map_scheduler_address_is_checked_before_anything_runs(tmp_path, capsys):
    """``crossval map --scheduler`` too: a malformed address is bad input, nothing written."""
    pytest.importorskip("distributed")
    from crossval.cli import EXIT_BAD_INPUT, main
    out = tmp_path / "maps"
    assert main(["map", "--n", "2", "--t-end", "2", "--model", "exact", "--out", str(out),
                 "--scheduler", "localhost:8786"]) == EXIT_BAD_INPUT
    assert "--scheduler" in capsys.readouterr().err and not out.exists()


def test_default_workers_bounds_the_threads_of_workers_none_only():
    """``default_workers(n)`` (what a Dask task runs under): ``workers=None`` takes at most
    n threads inside the block and every thread again after it; an explicit ``workers``
    is kept; the bits do not change; a bad n names the field."""
    from reference.batch import available_workers, default_workers
    grid = GRID[:101]
    outside = integrate_batch("exact", COLUMN, (0.1, 0.1, 0.0, 0.0), grid)
    with default_workers(1):
        inside = integrate_batch("exact", COLUMN, (0.1, 0.1, 0.0, 0.0), grid)
        explicit = integrate_batch("exact", COLUMN, (0.1, 0.1, 0.0, 0.0), grid,
                                   workers=available_workers())
    assert inside.settings["threads"] == 1
    assert outside.settings["threads"] == explicit.settings["threads"] == available_workers()
    assert integrate_batch("exact", COLUMN, (0.1, 0.1, 0.0, 0.0), grid).settings["threads"] \
        == available_workers()
    np.testing.assert_array_equal(np.ma.getdata(inside.y), np.ma.getdata(outside.y))
    with pytest.raises(ParameterError, match="default_workers"):
        with default_workers(0):
            pass


@pytest.mark.parametrize("n, chunk", [(10_000, 500), (480, 30), (1001, 500), (1000, 500),
                                      (60, 7), (7, 1), (1, 500)])
def test_dask_chunks_cover_every_member_once_in_order(n, chunk):
    """The Dask tasks of a batch sweep (``crossval.distributed._chunks``): consecutive slices
    of at most ``chunk`` members from 0 to n, the last 2 chunks' worth in pieces of a quarter
    chunk (the workers then finish within a short piece of each other)."""
    from crossval.distributed import TAPER, TAPER_CHUNKS, _chunks
    slices = _chunks(n, chunk)
    assert slices[0].start == 0 and slices[-1].stop == n
    assert all(a.stop == b.start for a, b in zip(slices, slices[1:]))
    sizes = [s.stop - s.start for s in slices]
    assert min(sizes) >= 1 and max(sizes) <= chunk
    piece = -(-chunk // TAPER)
    tail = [s for s in slices if s.start >= n - TAPER_CHUNKS * chunk]
    assert TAPER_CHUNKS >= 1 and tail, "no tapered tail"
    assert all(s.stop - s.start <= piece for s in tail), "the last members are not tapered"
