"""Batch sweeps and suites on a real Dask cluster (``distributed.LocalCluster`` on 127.0.0.1,
two worker processes; no mocks): the same bits as the local run, every task exactly once,
and a worker killed mid-run costs time, not results.

What theory predicts: a task is the same function on the same input as the local path --
a chunk of members is integrated member by member, and no member's arithmetic depends on
its neighbours in the batch (``tests/test_batch_parallel.py``) -- so splitting the members
into tasks and running them in other processes cannot change a bit. A killed worker's
tasks are re-run from their inputs by the scheduler, so they too give the same bits.
"""

import os
import signal
import threading
import time

import numpy as np
import pytest

from crossval import distributed as cd
from models.column import ColumnParams, ParameterError
from reference.batch import integrate_batch, integrate_batch_summary
from reference.stability import flutter_load

pytest.importorskip("distributed")
#: a LocalCluster takes a few seconds to start and its workers compile the kernel: slow set
pytestmark = [pytest.mark.slow, pytest.mark.serial]  # a cluster on local ports

COLUMN = ColumnParams()
F_FL = flutter_load(COLUMN)
MAX_ANGLE = 1.2     # reached by the supercritical members (1.5 F_flutter from 0.3 rad)


def sweep(n, t_end, seed=7):
    """n exact-model members, loads 0.1 .. 0.9 F_flutter, every 5th one supercritical (it
    stops early, diverged), amplitudes 0.05 .. 0.5 rad; the output grid."""
    rng = np.random.default_rng(seed)
    params, states = [], []
    for i in range(n):
        ratio = 1.5 if i % 5 == 4 else rng.uniform(0.1, 0.9)
        params.append(COLUMN.with_(F=ratio * F_FL))
        a = 0.3 if ratio > 1 else rng.uniform(0.05, 0.5)
        states.append((a, -0.5 * a, 0.0, 0.0))
    return params, np.array(states), np.arange(int(round(t_end / 0.01)) + 1) * 0.01


SUMMARY_FIELDS = ("max_abs", "y_last", "t_last", "n_samples", "t_fail", "nfev", "n_steps")


def assert_same_summary(a, b, case):
    for f in SUMMARY_FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f"{case}: {f}")
    assert a.status == b.status and a.message == b.message, f"{case}: status"


def test_batch_on_the_cluster_same_bits(local_cluster):
    params, states, grid = sweep(60, 2.0)
    kw = dict(rtol=1e-9, atol=1e-12, max_angle=MAX_ANGLE, window=(1.0, 2.0))
    local = integrate_batch_summary("exact", params, states, grid, **kw)
    remote = cd.batch_summary_on(local_cluster, "exact", params, states, grid, chunk=7,
                                 workers=1, **kw)
    assert "diverged" in local.status and "ok" in local.status
    assert_same_summary(remote, local, "dask summary vs local")
    assert remote.settings["dask_chunk"] == 7 and remote.settings["batch_size"] == 60
    kw.pop("window")
    full_local = integrate_batch("exact", params[:20], states[:20], grid, **kw)
    full = cd.batch_on(local_cluster, "exact", params[:20], states[:20], grid, chunk=6, **kw)
    np.testing.assert_array_equal(np.ma.getdata(full.y), np.ma.getdata(full_local.y))
    np.testing.assert_array_equal(full.n_samples, full_local.n_samples)
    assert full.status == full_local.status


def test_bad_scheduler_address_and_chunk_name_the_field(local_cluster):
    with pytest.raises(ParameterError, match="scheduler"):
        cd.connect("localhost:8786")          # no protocol: not an address `dask scheduler` prints
    with pytest.raises(ParameterError, match="chunk"):
        cd.batch_summary_on(local_cluster, "exact", COLUMN, (0.1, 0.1, 0.0, 0.0),
                            np.array([0.0, 0.1]), chunk=0)


def test_a_worker_killed_mid_run_loses_and_duplicates_nothing(local_cluster):
    """SIGKILL one worker process while it is integrating a chunk: the nanny starts a new
    one, the scheduler re-runs the lost chunks, and every chunk comes back once, with the
    bits of the local run."""
    params, states, grid = sweep(480, 20.0, seed=11)
    kw = dict(rtol=1e-9, atol=1e-12, max_angle=MAX_ANGLE, window=(10.0, 20.0))
    cd.warm_up(local_cluster)
    pids = local_cluster.run(os.getpid)
    killed = {}

    def killer():
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not killed:
            busy = {w: keys for w, keys in local_cluster.processing().items()
                    if any(str(k).startswith("crossval-summary") for k in keys)}
            done = local_cluster.run_on_scheduler(lambda dask_scheduler: sum(
                1 for ts in dask_scheduler.tasks.values()
                if ts.key.startswith("crossval-summary") and ts.state == "memory"))
            if busy and done >= 1:
                worker = sorted(busy)[0]
                os.kill(pids[worker], signal.SIGKILL)
                killed.update(worker=worker, busy=list(busy[worker]), done=done)
                return
            time.sleep(0.01)

    thread = threading.Thread(target=killer)
    thread.start()
    remote = cd.batch_summary_on(local_cluster, "exact", params, states, grid, chunk=30,
                                 workers=1, **kw)
    thread.join()
    assert killed, "no worker was killed while it held a chunk: the test proved nothing"
    local = integrate_batch_summary("exact", params, states, grid, **kw)
    assert len(remote) == len(local) == 480
    assert_same_summary(remote, local, f"after killing {killed}")
    # the nanny restarted the worker: the cluster is back to two
    deadline = time.monotonic() + 60.0
    while len(local_cluster.scheduler_info()["workers"]) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert len(local_cluster.scheduler_info()["workers"]) == 2


# -- suites -----------------------------------------------------------------------------------
#: fields that are timings of this run, not results (they differ between two local runs too)
TIMING_FIELDS = ("wall_time", "engine_wall_time")
#: a cache record's seal over its record, which holds the timings: differs with them (the
#: seal over the arrays, ``arrays_sha256``, is compared)
TIMING_DERIVED = ("record_sha256",)


def _without_timings(obj):
    if isinstance(obj, dict):
        return {k: _without_timings(v) for k, v in obj.items()
                if k not in TIMING_FIELDS + TIMING_DERIVED}
    if isinstance(obj, list):
        return [_without_timings(v) for v in obj]
    return obj


def _csv_without(path, column):
    import csv
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    drop = rows[0].index(column)
    return [[v for j, v in enumerate(r) if j != drop] for r in rows]


def test_smoke_suite_on_the_cluster_is_the_local_run(local_cluster, tmp_path):
    """The smoke suite run on the cluster: metrics.csv byte for byte the local run's, every
    stored trajectory array and every cache record (timings aside) equal; the cache stays
    with the client: a second run on the cluster reuses it and sends no task."""
    import json

    from crossval.runner import run_suite
    from crossval.suite import load_suite

    suite = load_suite("smoke")
    local = run_suite(suite, tmp_path / "local", jobs=1, progress=False).out_dir
    executor = cd.dask_executor(local_cluster)
    remote = run_suite(suite, tmp_path / "dask", executor=executor, progress=False).out_dir
    assert (remote / "metrics.csv").read_bytes() == (local / "metrics.csv").read_bytes()
    assert _csv_without(remote / "cases.csv", "wall_time") == _csv_without(local / "cases.csv",
                                                                           "wall_time")
    for npz in sorted((local / "trajectories").glob("*.npz")):
        a, b = np.load(npz), np.load(remote / "trajectories" / npz.name)
        assert sorted(a.files) == sorted(b.files), npz.name
        for k in a.files:
            np.testing.assert_array_equal(b[k], a[k], err_msg=f"{npz.name}: {k}")
    records = sorted((local / "cache").rglob("*.json"))
    assert records
    for rec in records:
        other = remote / rec.relative_to(local)
        if "arrays_sha256" in json.loads(rec.read_text()):
            assert json.loads(other.read_text())["arrays_sha256"] == \
                json.loads(rec.read_text())["arrays_sha256"], str(rec.relative_to(local))
        assert _without_timings(json.loads(other.read_text())) == \
            _without_timings(json.loads(rec.read_text())), str(rec.relative_to(local))
    run_local, run_dask = (json.loads((d / "run.json").read_text()) for d in (local, remote))
    assert [c["key"] for c in run_dask["cases"]] == [c["key"] for c in run_local["cases"]]
    assert run_dask["checks"] == run_local["checks"]
    assert run_dask["executor"]["backend"] == "dask" and run_dask["executor"]["workers"] == 2
    assert run_dask["executor"]["batch_threads_per_task"] == cd.TASK_THREADS
    # the second run finds every case in the client's cache: nothing reaches the cluster
    def transitions():
        return local_cluster.run_on_scheduler(lambda dask_scheduler: dask_scheduler.transition_counter)
    before = transitions()
    again = run_suite(suite, tmp_path / "dask", executor=executor, progress=False)
    assert again.cached == {c.name for c in suite.cases} | {f"[{k}]" for k in again.studies}
    assert transitions() == before, "a cached run sent tasks to the cluster"


# -- maps (crossval map --scheduler) ----------------------------------------------------------
def _scheduler_transitions(client):
    """The scheduler's task transition counter once the released tasks of earlier runs are
    forgotten (their last transitions arrive after the results)."""
    deadline = time.monotonic() + 30.0
    while client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)) and \
            time.monotonic() < deadline:
        time.sleep(0.05)
    return client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.transition_counter)


def test_map_chunks_on_the_cluster_are_the_local_map(local_cluster, tmp_path):
    """A map whose chunks of cells run as Dask tasks: the same cell records (cells.json byte
    for byte), classes, amplitudes and table rows as the local map; the cache stays with the
    client (a rerun on the cluster finds every cell and sends no task)."""
    from crossval.postflutter.maps import MapSpec, run_map

    # 7 x 7 cells of 20 s on the load-gamma plane (bounded, post-flutter and escaped cells),
    # chunks of 8 cells: 7 tasks, the last one short
    spec = MapSpec("load-gamma", "exact", n=7, t_end=20.0)
    local = run_map(spec, tmp_path / "local", chunk=8)
    remote = run_map(spec, tmp_path / "dask", chunk=8, scheduler=local_cluster)
    assert remote.n_computed == local.n_computed == 49
    assert len(set(local.klass.ravel().tolist())) >= 2, "a map of one class proves little"
    assert (tmp_path / "dask" / "exact" / "cells" / "cells.json").read_bytes() == \
        (tmp_path / "local" / "exact" / "cells" / "cells.json").read_bytes()
    np.testing.assert_array_equal(remote.klass, local.klass)
    np.testing.assert_array_equal(remote.amp, local.amp)
    np.testing.assert_array_equal(remote.t_fail, local.t_fail)
    assert remote.rows == local.rows
    before = _scheduler_transitions(local_cluster)
    again = run_map(spec, tmp_path / "dask", chunk=8, scheduler=local_cluster)
    assert again.n_cached == 49 and again.n_computed == 0
    assert _scheduler_transitions(local_cluster) == before, "a cached map sent tasks"


def test_crossval_map_with_scheduler_writes_the_local_tables(local_cluster, tmp_path):
    """``crossval map ... --scheduler tcp://HOST:PORT`` (the CLI, a real scheduler address):
    the tables byte for byte the local command's; map.json the same classes and the cluster
    as its executor."""
    import json

    from crossval.cli import EXIT_OK, main

    address = local_cluster.scheduler.address
    args = ["map", "--plane", "load-amplitude", "--model", "exact", "--model", "paper",
            "--n", "4", "--t-end", "20"]
    assert main(args + ["--out", str(tmp_path / "local")]) == EXIT_OK
    assert main(args + ["--out", str(tmp_path / "dask"), "--scheduler", address]) == EXIT_OK
    for name in ("exact.csv", "paper.csv", "exact/cells/cells.json", "paper/cells/cells.json"):
        assert (tmp_path / "dask" / name).read_bytes() == (tmp_path / "local" / name).read_bytes(), name
    summary = {d: json.loads((tmp_path / d / "map.json").read_text()) for d in ("local", "dask")}
    for model in ("exact", "paper"):
        assert summary["dask"]["maps"][model]["fractions"] == summary["local"]["maps"][model]["fractions"]
    assert summary["dask"]["disagreement"] == summary["local"]["disagreement"]
    assert summary["dask"]["executor"]["backend"] == "dask"
    assert summary["dask"]["executor"]["scheduler"] == address
    assert summary["dask"]["executor"]["workers"] == 2
    assert summary["local"]["executor"]["backend"] == "local"


def test_a_worker_with_other_code_is_refused(local_cluster, tmp_path):
    """The identity a task returns is the client's check: a worker whose map code identity
    differs (here: patched in the worker processes) gets its chunk refused, and nothing it
    computed reaches the cache."""
    from crossval.postflutter.maps import MapSpec, run_map

    def patch():
        from crossval.postflutter import maps
        maps.process_identity.cache_clear()
        maps.process_identity()["code"] = "another checkout"
        return True

    def unpatch():
        from crossval.postflutter import maps
        maps.process_identity.cache_clear()
        return True

    local_cluster.run(patch)
    try:
        with pytest.raises(cd.CodeMismatchError, match="fingerprint"):
            run_map(MapSpec("load-gamma", "exact", n=2, t_end=2.0), tmp_path, scheduler=local_cluster)
    finally:
        local_cluster.run(unpatch)
    assert not list(tmp_path.rglob("*.json")), "a refused chunk reached the cache"


def test_engine_cells_on_the_cluster_are_the_local_rows(local_cluster, tmp_path):
    """``run_engine_cells(..., scheduler=...)``: every (engine, cell) run is a Dask task;
    the rows and the per-engine comparison are the local run's, timings aside."""
    from crossval.postflutter.engine_cells import run_engine_cells
    from crossval.postflutter.maps import MapSpec, run_map
    from models.engines import ENGINES

    engine = "mujoco" if "mujoco" in ENGINES else next(iter(ENGINES))
    exact_map = run_map(MapSpec("load-gamma", "exact", n=4, t_end=10.0), tmp_path / "map")
    local = run_engine_cells(exact_map, tmp_path / "local", n_cells=3, engines=[engine])
    remote = run_engine_cells(exact_map, tmp_path / "dask", n_cells=3, engines=[engine],
                              scheduler=local_cluster)
    assert len(local["rows"]) >= 4                      # exact + engine at >= 2 cells
    assert _without_timings_wall(remote["rows"]) == _without_timings_wall(local["rows"])
    assert remote["comparison"] == local["comparison"]
    assert remote["executor"]["backend"] == "dask" and remote["executor"]["workers"] == 2


def _without_timings_wall(rows):
    """The rows without their "wall" (a timing of this run, not a result)."""
    return [{k: v for k, v in r.items() if k != "wall"} for r in rows]


def test_a_batch_call_in_a_task_takes_one_thread_unless_told(local_cluster):
    """Inside our tasks ``workers=None`` means ``TASK_THREADS`` (a worker runs one task per
    Dask thread: all cores per task would oversubscribe them); ``workers=2`` is kept."""
    def threads(workers):
        import numpy as np

        from models.column import ColumnParams
        from reference.batch import integrate_batch
        return integrate_batch("exact", ColumnParams(), (0.1, 0.1, 0.0, 0.0),
                               np.array([0.0, 0.01]), workers=workers).settings["threads"]

    got = dict(cd.run_tasks(local_cluster, threads, [None, 2], name="threads"))
    cores = local_cluster.run(lambda: __import__("reference.batch", fromlist=["x"]).available_workers())
    assert got[0] == cd.TASK_THREADS
    assert got[1] == min(2, min(cores.values()))


def test_work_precision_and_ladder_runs_on_the_cluster_are_the_local_ones(local_cluster):
    """Every run of the work-precision study and of an engine ladder is one Dask task; the
    records are the local serial run's but for the timing fields, and the study stores
    that it ran on the cluster's two worker threads."""
    from crossval import workprecision as wp
    from models.engines import get_engine
    from models.engines.ladder import convergence_ladder
    from tests.test_workprecision import _without_timing
    cfg = wp.WorkPrecisionConfig(t_end=0.5, engines=("mujoco",),
                                 engine_dts={"mujoco": (4e-3, 2e-3)}, dop853_rtols=(1e-6,),
                                 radau_rtols=(1e-4,), rk4_dts=(1e-2,))
    local = wp.run_workprecision(config=cfg)
    remote = wp.run_workprecision(config=cfg, scheduler=local_cluster)
    assert remote.timing["backend"] == "dask" and remote.timing["concurrent_runs"] == 2
    assert _without_timing(remote.as_dict()) == _without_timing(local.as_dict())
    engine = get_engine("mujoco")(integrator="RK4")
    rows, order = convergence_ladder(engine)
    rows_d, order_d = convergence_ladder(engine, scheduler=local_cluster)
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_per_s"} for r in rs]  # noqa: E731
    assert strip(rows) == strip(rows_d) and order == order_d
