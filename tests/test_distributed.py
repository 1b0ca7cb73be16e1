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
pytestmark = pytest.mark.slow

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
