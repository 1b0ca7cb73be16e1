"""Running the tasks of a suite: the seam where an execution backend plugs in.

A task is ``("case", CaseSpec)`` or ``("study", StudySpec[, context])``; ``context`` is a
dict of keywords a study's run function may take (it gets those its signature names):
``workdir`` (str, the study's own cache folder ``cache/<name>`` in the results folder);
``cases`` (a ``crossval.results.CaseResults``: the suite's cases and their stored
trajectories, given to a study that measures them, ``StudyType.needs_cases``, which runs
after the cases);
``execute_task(task)`` runs
one and returns ``(kind, name, payload)`` -- it never raises for a failure of the task
itself (a case payload then holds "exception" and "traceback", a study payload status
"error" and its message). An **executor** is any function

    executor(tasks: list[Task], jobs: int) -> Iterable[(kind, name, payload)]

that runs ``execute_task`` on every task and yields the results as they finish, in any
order. ``run_suite`` stores each result as soon as it arrives, so an executor that yields
early lets an interrupted run keep what finished. ``joblib_executor`` (loky processes) is
the default; ``serial_executor`` runs in this process (one job, or a single task). Another
backend (e.g. a Dask cluster) is a function of the same signature passed as
``run_suite(..., executor=...)`` or registered in ``EXECUTORS``.

Every study runs inside ``crossval.progress.task(name)``: its long loops report their units
(cells, rows, runs) with ``crossval.progress.steps`` under the study's name, a bar with ETA
on a terminal, a line every few seconds otherwise.
"""

from __future__ import annotations

import os
import time
import traceback
from typing import Callable, Iterable, Iterator

from crossval.serialize import jsonable
from crossval.suite import STUDIES, StudySpec, study_config_class

Task = tuple  # ("case", CaseSpec) | ("study", StudySpec[, workdir])
Executor = Callable[[list, int], Iterable[tuple]]


def run_study(spec: StudySpec) -> dict:
    """Run a study table of the suite (``crossval.studies.registry``); its result as JSON-able
    data (the ``as_dict()`` of a typed study result)."""
    return run_study_payload(spec)[0]


def run_study_payload(spec: StudySpec, context: dict | None = None
                      ) -> tuple[dict, dict[str, bytes], object]:
    """(result as JSON-able data, the result's side files, the typed result) of a study.

    context: keywords for the run function, of which it gets those its signature names
    (``workdir``: a folder of the results folder for the study's own cache). A result with a
    ``files()`` method returns its side files: {path relative to the study's folder
    ``<name>/``: bytes} (``crossval.results.ResultsDir.store_study`` writes and seals them)."""
    import inspect
    cfg_cls = study_config_class(spec.kind)
    config = cfg_cls(**spec.config) if cfg_cls is not None else dict(spec.config)
    fn = STUDIES[spec.kind].run_function()
    names = inspect.signature(fn).parameters
    kw = {k: v for k, v in (context or {}).items() if k in names}
    result = fn(spec.params, config, **kw)
    files = result.files() if callable(getattr(result, "files", None)) else {}
    return (jsonable(result.as_dict() if hasattr(result, "as_dict") else result), dict(files),
            result)


def _execute_case(spec) -> dict:
    from crossval import cases  # looked up at call time: tests may replace cases.run_case
    try:
        return cases.run_case(spec)
    except Exception as exc:  # a bug outside the simulators: this case only
        return {"exception": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=6)}


def _execute_study(spec: StudySpec, context: dict | None = None) -> dict:
    """The payload of a study: result, side files, status ("ok"; "error" with the message of
    the exception; or the result's own ``status`` and ``message`` when it has them, e.g.
    "budget": stored and shown, never reused from the cache), wall time."""
    from crossval import progress
    from crossval.study_budget import StudyBudgetSpent, enforce
    start = time.perf_counter()
    try:
        # the study's own loops report under its name; its budget (the table's
        # max_wall_time / max_steps) is checked at each unit they report and by a timer
        with progress.task(spec.kind), enforce(getattr(spec, "budget", None)):
            result, files, typed = run_study_payload(spec, context)
        status = getattr(typed, "status", "ok")
        status = status if isinstance(status, str) and status else "ok"
        message = getattr(typed, "message", "") if status != "ok" else ""
        return {"result": result, "files": files, "status": status,
                "message": message if isinstance(message, str) else str(message),
                "wall_time": time.perf_counter() - start}
    except StudyBudgetSpent as exc:   # stored with its status and time; never reused
        return {"result": None, "status": "budget", "message": str(exc),
                "wall_time": time.perf_counter() - start}
    except Exception as exc:
        return {"result": None, "status": "error", "message": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=6),
                "wall_time": time.perf_counter() - start}


def execute_task(task: Task) -> tuple[str, str, dict]:
    """One task -> (kind, name, payload); see the module docstring."""
    kind, spec = task[:2]
    if kind == "case":
        return kind, spec.name, _execute_case(spec)
    return kind, spec.kind, _execute_study(spec, task[2] if len(task) > 2 else None)


def serial_executor(tasks: list, jobs: int = 1) -> Iterator[tuple]:
    """Every task in this process, in order."""
    return (execute_task(t) for t in tasks)


def joblib_executor(tasks: list, jobs: int) -> Iterable[tuple]:
    """The tasks over ``jobs`` loky worker processes, results as they finish; serial when
    one job or one task would not gain from a pool."""
    if jobs == 1 or len(tasks) <= 1:
        return serial_executor(tasks)
    from joblib import Parallel, delayed, parallel_config

    from crossval.lifecycle import watch_parent
    # each worker starts a watchdog first thing: it ends when this process is gone
    with parallel_config(backend="loky", initializer=watch_parent, initargs=(os.getpid(),)):
        return Parallel(n_jobs=min(jobs, len(tasks)), return_as="generator_unordered")(
            delayed(execute_task)(t) for t in tasks)


def executor_provenance(executor, jobs: int, n_tasks: int) -> dict:
    """What ran the tasks, for run.json (never part of a result or a cache key): the
    executor's own ``provenance`` attribute if it has one (``crossval.distributed``), else
    the backend, its processes and the batch kernel's threads per process (joblib/loky sets
    ``NUMBA_NUM_THREADS`` = cores // processes in its workers unless it is set already)."""
    info = getattr(executor, "provenance", None)
    if info is not None:
        return dict(info)
    from reference.batch import available_workers
    pool = executor is joblib_executor and jobs > 1 and n_tasks > 1
    if not pool:
        return {"backend": "serial" if executor is serial_executor or executor is joblib_executor
                else getattr(executor, "__name__", type(executor).__name__),
                "processes": 1, "batch_threads_per_process": available_workers()}
    processes = min(jobs, n_tasks)
    threads = int(os.environ.get("NUMBA_NUM_THREADS", max((os.cpu_count() or 1) // processes, 1)))
    return {"backend": "joblib", "processes": processes, "batch_threads_per_process": threads}


def map_tasks(fn, items, *, jobs: int = 1, scheduler=None, name: str = "task", identity=None,
              verbose: int = 0) -> list:
    """``[fn(item) for item in items]`` for a study's sweep, in item order: on the Dask
    cluster at ``scheduler`` (``tcp://HOST:PORT``, a ``Client`` or a cluster; one task per
    item, each exactly once, refused if computed by other code: ``identity``, default
    ``crossval.distributed.code_identity``), else over ``jobs`` loky processes (joblib;
    serial for one). ``fn`` is a module-level function (it is pickled)."""
    items = list(items)
    if scheduler is None:
        from joblib import Parallel, delayed
        return Parallel(n_jobs=jobs, verbose=verbose)(delayed(fn)(item) for item in items)
    from crossval import distributed
    kw = {} if identity is None else {"identity": identity}
    done = dict(distributed.run_tasks(scheduler, fn, items, name=name, **kw))
    return [done[i] for i in range(len(items))]


#: executors by name (the default first)
EXECUTORS: dict[str, Executor] = {"joblib": joblib_executor, "serial": serial_executor}
DEFAULT_EXECUTOR = "joblib"
