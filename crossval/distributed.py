"""Running suites and batch sweeps on a Dask cluster (``distributed``), with the same results.

Public API:

- ``connect(address)`` -> ``distributed.Client``: ``address`` is ``tcp://HOST:PORT`` of a
  running ``dask scheduler`` (or a ``Client``/``LocalCluster`` given as is);
- ``dask_executor(address)`` -> an executor for ``crossval.runner.run_suite(...,
  executor=...)`` (the seam of ``crossval.executor``): every suite task -- a case or a study
  -- is one Dask task; ``crossval run SUITE --scheduler tcp://HOST:PORT`` uses it;
- ``batch_summary_on(address, models, params, states, t_eval, ...)``: the members of
  ``reference.batch.integrate_batch_summary`` in chunks, one Dask task per chunk, the
  summaries put back together in member order; ``batch_on(...)`` likewise for
  ``integrate_batch`` (full trajectories, as one ``BatchResult``).

What stays the same as a local run, and why:

- results: a task runs the same function on the same input as the local path (a chunk of
  members is integrated member by member, independently of its neighbours), so the
  numbers are the same bits; the tests prove it on the smoke suite and on a mixed batch;
- the cache stays on the client: ``run_suite`` looks cases up and stores them in the
  results directory of the client machine; workers only compute and send results back;
- code: every task returns the code fingerprint and package versions of the worker that ran
  it, and the client refuses a result computed by other code than its own (a worker with
  another checkout would otherwise fill the cache with results under the wrong key);
- provenance: the executor records itself (``provenance`` attribute: backend, scheduler,
  workers, threads) beside the job count; nothing in the metrics depends on it.

Lost workers: the scheduler re-runs the tasks of a worker that dies (the nanny starts a
new one); each task's result reaches the client once, from its future, and the client
checks that every task came back exactly once (``TaskAccountingError`` otherwise). A task
that keeps killing workers fails after ``distributed.scheduler.allowed-failures`` attempts
with ``KilledWorker``; the cases stored before it are kept and the next run resumes.
"""

from __future__ import annotations

import functools
import time
from typing import Iterator

import numpy as np

from models.column import ParameterError

#: members per Dask task of ``batch_summary_on`` / ``batch_on`` (default): large enough that
#: scheduling (~1 ms per task) is noise next to ~0.1 s of integration, small enough that a
#: lost worker costs little and both workers stay busy to the end
CHUNK_MEMBERS = 500


#: numba threads of a batch call inside any task of ours unless it says ``workers=``: one
#: per Dask thread -- a worker runs as many tasks at once as it has threads, so more kernel
#: threads per task would oversubscribe its cores (``dask worker --nthreads`` is the knob)
TASK_THREADS = 1


class TaskAccountingError(RuntimeError):
    """A task came back twice, or not at all: the run is not trusted."""


class CodeMismatchError(RuntimeError):
    """A worker computed a result with other code or package versions than the client's."""


@functools.lru_cache(maxsize=1)
def code_identity() -> tuple[str, str]:
    """(code fingerprint, sha256 of the package versions) of this process's checkout."""
    import hashlib
    import json

    from crossval.provenance import code_fingerprint, package_versions
    versions = json.dumps(package_versions(), sort_keys=True)
    return code_fingerprint(), hashlib.sha256(versions.encode()).hexdigest()


def _check_identity(identity, mine, where: str) -> None:
    if identity != mine:
        raise CodeMismatchError(
            f"{where}: the worker's code fingerprint or package versions differ from the "
            f"client's ({identity} vs {mine}); install the same checkout and packages on "
            "every worker")


#: s to wait for a TCP connection, and for a Dask scheduler's first bytes, before giving up
CONNECT_TIMEOUT = 5.0
_ADDRESS_RULE = ("must be an address like tcp://HOST:PORT (the one `dask scheduler` prints; "
                 "other protocols -- tls, ucx, inproc -- are not offered)")


def check_address(address: str) -> tuple[str, int]:
    """(host, port) of ``tcp://HOST:PORT`` (HOST a name, an IPv4 address or [IPv6]; PORT
    1-65535; nothing after it); ParameterError naming the address otherwise."""
    import re
    m = re.fullmatch(r"tcp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})", address)
    if m is None or not 1 <= int(m.group(2)) <= 65535:
        raise ParameterError("scheduler", address, _ADDRESS_RULE)
    return m.group(1).strip("[]"), int(m.group(2))


def probe_scheduler(address: str, host: str, port: int, timeout: float | None = None) -> None:
    """ParameterError unless something at ``host:port`` accepts a TCP connection and speaks
    first within ``timeout`` s, as a Dask scheduler does (it sends its handshake on accept);
    a server of another protocol (HTTP waits for a request) would otherwise hang the client."""
    import socket
    timeout = CONNECT_TIMEOUT if timeout is None else timeout
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            first = sock.recv(16)
    except socket.timeout:
        raise ParameterError("scheduler", address, f"the server there did not speak the Dask "
                             f"protocol within {timeout:g} s (not a Dask scheduler?)") from None
    except OSError as exc:
        raise ParameterError("scheduler", address, f"no Dask scheduler answers there "
                             f"({exc.strerror or exc}); start one with `dask scheduler`") from None
    if not first or first.startswith(b"HTTP"):
        raise ParameterError("scheduler", address, "the server there is not a Dask scheduler "
                             "(it closed the connection or spoke HTTP)")


def connect(address):
    """A ``distributed.Client`` for ``address``: "tcp://HOST:PORT", a Client, or a cluster."""
    from distributed import Client
    if isinstance(address, Client):
        return address
    if not isinstance(address, str):
        return Client(address)            # a LocalCluster or another cluster object
    host, port = check_address(address)
    probe_scheduler(address, host, port)
    try:
        return Client(address, timeout="10s")
    except OSError as exc:
        raise ParameterError("scheduler", address, f"no Dask scheduler answers there ({exc}); "
                             "start one with `dask scheduler`") from None


def describe(address) -> dict:
    """The cluster for provenance (never part of a result or a cache key): backend, the
    scheduler address, and the workers and threads it has now."""
    client = connect(address)
    info = client.scheduler_info(n_workers=-1)["workers"]
    where = address if isinstance(address, str) else client.scheduler.address
    return {"backend": "dask", "scheduler": str(where), "workers": len(info),
            "threads": int(sum(w["nthreads"] for w in info.values()))}


def _run_remote(fn, item, identity):
    """What a worker runs: the task, with the batch path's default threads at
    ``TASK_THREADS`` (``reference.batch.default_workers``), and the identity of the code
    that ran it (``identity()``, computed once per process: it is cached)."""
    from reference.batch import default_workers
    with default_workers(TASK_THREADS):
        return identity(), fn(item)


def _gather(client, fn, items, keys, identity=code_identity) -> Iterator[tuple[int, object]]:
    """Submit ``fn(item)`` per item; yield (index, result) as they finish, each exactly once."""
    from distributed import as_completed
    mine = identity()
    futures = {client.submit(_run_remote, fn, item, identity, key=key, pure=False): i
               for i, (item, key) in enumerate(zip(items, keys))}
    seen: set[int] = set()
    try:
        for fut in as_completed(futures):
            i = futures[fut]
            if i in seen:
                raise TaskAccountingError(f"task {keys[i]!r} came back twice")
            got, result = fut.result()
            _check_identity(got, mine, f"task {keys[i]!r}")
            seen.add(i)
            fut.release()
            yield i, result
    finally:
        for fut in futures:
            if not fut.done():
                fut.cancel()
    missing = [keys[i] for i in range(len(items)) if i not in seen]
    if missing:
        raise TaskAccountingError(f"{len(missing)} task(s) never came back: {missing[:5]}")


def run_tasks(address, fn, items, *, name: str = "task",
              identity=code_identity) -> Iterator[tuple[int, object]]:
    """``fn(item)`` for every item, one Dask task each: (index, result) pairs as they finish,
    each index exactly once (``TaskAccountingError`` otherwise).

    ``fn`` and the items must pickle (a module-level function). ``identity``: a cached
    function of no argument naming the code that computes ``fn``'s results (default the
    suite cases' ``code_identity``; a study with its own cache key passes its own); a
    worker whose identity differs from the client's raises ``CodeMismatchError``.
    """
    client = connect(address)
    run_id = f"{time.time_ns():x}"
    items = list(items)
    return _gather(client, fn, items, [f"crossval-{name}-{i}-{run_id}" for i in range(len(items))],
                   identity)


# -- suites ---------------------------------------------------------------------------------
def _task_key(task, run_id: str) -> str:
    kind, spec = task[:2]
    return f"crossval-{kind}-{getattr(spec, 'name', None) or spec.kind}-{run_id}"


class DaskExecutor:
    """``executor(tasks, jobs)`` of ``crossval.executor`` running each task on the cluster.

    ``jobs`` is ignored (the cluster's workers decide the parallelism). ``provenance``:
    the backend, the scheduler address, the workers and threads it had when a run began,
    and the batch kernel's threads per task.
    """

    def __init__(self, address):
        self.client = connect(address)
        self.address = address if isinstance(address, str) else self.client.scheduler.address
        self.provenance = self._provenance()

    def _provenance(self) -> dict:
        return {**describe(self.client), "scheduler": str(self.address),
                "batch_threads_per_task": TASK_THREADS}

    def __call__(self, tasks: list, jobs: int = 0) -> Iterator[tuple]:
        tasks = list(tasks)
        self.provenance = self._provenance()
        run_id = f"{time.time_ns():x}"
        keys = [_task_key(t, run_id) for t in tasks]
        from crossval.executor import execute_task
        return (result for _, result in _gather(self.client, execute_task, tasks, keys))


def dask_executor(address) -> DaskExecutor:
    """The executor for ``run_suite(..., executor=dask_executor("tcp://HOST:PORT"))``."""
    return DaskExecutor(address)


# -- batch sweeps ---------------------------------------------------------------------------
#: the last ``TAPER_CHUNKS`` x chunk members of a sweep go out in pieces of chunk /
#: ``TAPER``: the workers then run out of work within a short piece of each other instead of
#: one idling while the other finishes a whole chunk (measured: an idle tail of ~half a
#: chunk, 5 % of a 10^4-member run on 2 workers)
TAPER_CHUNKS, TAPER = 2, 4


def _chunks(n: int, chunk: int) -> list[slice]:
    """Slices of at most ``chunk`` members in member order, the last ones tapered."""
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ParameterError("chunk", chunk, "must be an integer >= 1 (members per task)")
    full = max(0, -(-(n - TAPER_CHUNKS * chunk) // chunk))    # whole chunks first
    piece = max(1, -(-chunk // TAPER))
    bounds = [k * chunk for k in range(full)] + list(range(full * chunk, n, piece))
    return [slice(lo, hi) for lo, hi in zip(bounds, bounds[1:] + [n])]


def _summary_task(args):
    from reference.batch import integrate_batch_summary
    models, params, states, t_eval, kw = args
    return integrate_batch_summary(models, params, states, t_eval, **kw)


def _batch_task(args):
    from reference.batch import integrate_batch
    models, params, states, t_eval, kw = args
    return integrate_batch(models, params, states, t_eval, **kw)


def _chunk_items(models, params, states, t_eval, chunk, kw):
    """The tasks' inputs: (models, params, states, t_eval, keyword arguments) per chunk, with
    per-member tolerances cut to the chunk; and the batch size."""
    from reference.batch import (DEFAULT_ATOL, DEFAULT_RTOL, batch_members, member_tolerances,
                                 specialize_pays)
    models_l, params_l, Y0 = batch_members(models, params, states)
    n = len(models_l)
    if kw.get("specialize") is None:   # decided on the whole sweep, not on one chunk
        kw = {**kw, "specialize": specialize_pays(n, float(np.asarray(t_eval)[-1]))}
    tol = {k: member_tolerances(k, kw.get(k, d), n) for k, d in (("rtol", DEFAULT_RTOL),
                                                                    ("atol", DEFAULT_ATOL))}
    return [(models_l[sl], params_l[sl], Y0[sl], t_eval,
             {**kw, "rtol": tol["rtol"][sl], "atol": tol["atol"][sl]})
            for sl in _chunks(n, chunk)], n, tol


def _tol_setting(values: np.ndarray):
    return float(values[0]) if np.all(values == values[0]) else values.tolist()


def batch_summary_on(address, models, params, states, t_eval, *, chunk: int = CHUNK_MEMBERS,
                     **kw):
    """``integrate_batch_summary`` on a Dask cluster: chunks of ``chunk`` members as tasks.

    ``kw``: the keyword arguments of ``integrate_batch_summary`` (window, rtol, atol,
    max_angle, backend, workers -- numba threads per task, default ``TASK_THREADS`` --,
    specialize). Returns one ``BatchSummary`` in member order whose arrays are the
    same bits as the local call's.
    """
    from reference.batch import BatchSummary
    ordered, settings, start = _run_chunks(address, _summary_task, "summary", models, params,
                                           states, t_eval, chunk, kw)
    fields = ("max_abs", "y_last", "t_last", "n_samples", "t_fail", "nfev", "n_steps")
    return BatchSummary(window=ordered[0].window, settings=settings,
                        wall_time=time.perf_counter() - start, **_joined(ordered),
                        **{f: np.concatenate([getattr(p, f) for p in ordered]) for f in fields})


def batch_on(address, models, params, states, t_eval, *, chunk: int = CHUNK_MEMBERS, **kw):
    """``integrate_batch`` on a Dask cluster (full trajectories): one ``BatchResult``."""
    from reference.batch import BatchResult
    ordered, settings, start = _run_chunks(address, _batch_task, "batch", models, params,
                                           states, t_eval, chunk, kw)
    fields = ("n_samples", "t_fail", "nfev", "n_steps", "states0")
    return BatchResult(t=ordered[0].t, y=np.concatenate([np.ma.getdata(p.y) for p in ordered]),
                       params=tuple(s for p in ordered for s in p.params), settings=settings,
                       wall_time=time.perf_counter() - start, **_joined(ordered),
                       **{f: np.concatenate([np.asarray(getattr(p, f)) for p in ordered])
                          for f in fields})


def _run_chunks(address, task, prefix, models, params, states, t_eval, chunk, kw):
    """The chunks as tasks on the cluster: (chunk results in member order, the settings of the
    whole batch, start time)."""
    start = time.perf_counter()
    items, n, tol = _chunk_items(models, params, states, t_eval, chunk, kw)
    parts = dict(run_tasks(address, task, items, name=prefix))
    ordered = [parts[i] for i in range(len(items))]
    settings = {**ordered[0].settings, "batch_size": n, "dask_chunk": int(chunk),
                "rtol": _tol_setting(tol["rtol"]), "atol": _tol_setting(tol["atol"]),
                "backend": "+".join(sorted({b for p in ordered
                                            for b in p.settings["backend"].split("+")}))}
    return ordered, settings, start


def _joined(ordered) -> dict:
    """The per-member tuples of the chunk results, joined in member order."""
    return {f: tuple(x for p in ordered for x in getattr(p, f))
            for f in ("status", "message", "models")}


def _warm_process(models, specialize) -> bool:
    """What a process pays once: the code identity (it imports every engine to read their
    package versions, ~1-2 s) and the batch kernel's compile (a few seconds)."""
    from models.column import ColumnParams
    from reference.batch import integrate_batch
    code_identity()
    for m in models:
        integrate_batch(m, ColumnParams(), (0.1, 0.1, 0.0, 0.0), np.array([0.0, 0.01]),
                        specialize=specialize)
    return True


def warm_up(client, models=("exact",), specialize: bool | None = None) -> float:
    """Pay every process's one-time costs now -- in the client and in each worker --
    so that a timed run measures integration, not imports and compiling; returns the wall
    time it took. Without it the first task of each worker pays them."""
    start = time.perf_counter()
    code_identity()
    client.run(_warm_process, tuple(models), specialize)
    return time.perf_counter() - start


#: timed repetitions of each side in ``benchmark_sweep``, alternating local and Dask so that
#: both see the same load drift; the minimum of each is compared
BENCH_REPEATS = 5


def _task_stream_summary(records, wall: float) -> dict:
    """Where a Dask run's wall time went, from ``distributed.get_task_stream`` records:
    compute time in the workers, the share of (wall x workers) they spent computing, the
    first task's and the median task's compute time, the idle tail (last worker done first
    until the end of the run) and the gaps between a worker's tasks."""
    per_worker: dict = {}
    for r in records:
        for s in r["startstops"]:
            if s["action"] == "compute":
                per_worker.setdefault(r["worker"], []).append((s["start"], s["stop"]))
    if not per_worker:
        return {}
    spans = [sorted(v) for v in per_worker.values()]
    durations = np.array([b - a for v in spans for a, b in v])
    ends = [v[-1][1] for v in spans]
    gaps = sum(v[i + 1][0] - v[i][1] for v in spans for i in range(len(v) - 1))
    return {"tasks": int(durations.size), "workers": len(spans),
            "compute_s": float(durations.sum()),
            "busy_share": float(durations.sum() / (wall * len(spans))),
            "first_task_s": float(max(v[0][1] - v[0][0] for v in spans)),
            "median_task_s": float(np.median(durations)),
            "tail_s": float(max(ends) - min(ends)), "gaps_s": float(gaps)}


def benchmark_sweep(n: int, workload, t_eval, rtol: float, atol: float,
                    repeats: int = BENCH_REPEATS) -> dict:
    """The benchmark's Dask row: a LocalCluster of 2 single-thread worker processes on
    127.0.0.1 against the local all-thread run of the same n-member summary sweep.

    The cluster start and the warm-up (``warm_up``: imports, code identity, kernel compile
    in every process) are timed apart; then local and Dask runs alternate ``repeats`` times
    and the fastest of each is compared (a shared machine's load drifts during a run)."""
    import logging

    from distributed import LocalCluster, get_task_stream

    from reference.batch import available_workers, integrate_batch_summary
    params, states = workload(n)
    kw = dict(rtol=rtol, atol=atol, specialize=True)
    integrate_batch_summary("exact", params[:2], states[:2], t_eval, **kw)
    local_walls, dask_walls, streams, identical = [], [], [], True
    t0 = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.CRITICAL) as cluster, \
            connect(cluster) as client:
        startup = time.perf_counter() - t0
        warm = warm_up(client, specialize=True)
        chunk = max(1, min(CHUNK_MEMBERS, n // 8))
        for _ in range(repeats):
            t0 = time.perf_counter()
            local = integrate_batch_summary("exact", params, states, t_eval, **kw)
            local_walls.append(time.perf_counter() - t0)
            with get_task_stream(client) as ts:
                t0 = time.perf_counter()
                remote = batch_summary_on(client, "exact", params, states, t_eval, chunk=chunk,
                                          workers=1, **kw)
                dask_walls.append(time.perf_counter() - t0)
            streams.append(_task_stream_summary(ts.data, dask_walls[-1]))
            identical &= all(np.array_equal(getattr(local, f), getattr(remote, f),
                                            equal_nan=True)
                             for f in ("max_abs", "y_last", "t_last", "n_samples", "t_fail",
                                       "nfev", "n_steps")) and local.status == remote.status
    local_wall, dask_wall = min(local_walls), min(dask_walls)
    return {"available": True, "members": n, "chunk": chunk, "local_threads": available_workers(),
            "repeats": repeats, "local_walls_s": local_walls, "dask_walls_s": dask_walls,
            "local_wall_s": local_wall, "local_traj_per_s": n / local_wall,
            "dask_wall_s": dask_wall, "dask_traj_per_s": n / dask_wall,
            "startup_s": startup, "warmup_s": warm, "identical": bool(identical),
            "task_stream": streams[int(np.argmin(dask_walls))],
            "ratio": local_wall / dask_wall,
            "paired_ratio_median": float(np.median(np.divide(local_walls, dask_walls)))}
