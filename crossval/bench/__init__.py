"""``crossval bench``: throughput of the analytic integration paths, cost of the engines,
and where the default suite's wall time goes -- measured in one run, never typed in.

1. **Analytic paths** on one sweep-like workload: n members of the ``exact`` model over
   ``T_END`` = 10 s at rtol ``RTOL`` = 1e-9 (atol 1e-12), output every ``DT_OUT``; initial
   amplitudes log-uniform in [0.01, 0.5] rad, loads uniform in [0, 0.9] of the flutter
   load, self-weight on for even and off for odd members (seeded, reproducible).

   Two baselines, on the first ``n_subset`` members (they are slow):

   - *baseline*: ``solve_ivp`` DOP853 with the RHS that calls ``numpy.linalg.solve``
     (``TwoBarColumnModel.rhs_solve``);
   - *scalar*: ``solve_ivp`` DOP853 with the closed-form RHS written out in plain Python on
     scalars (``scalar_rhs``: what a careful user writes in a few lines) -- the honest one;

   and the project's paths: *single* (``reference.integrate.integrate``, same subset) and
   the batch path ``reference.batch.integrate_batch`` on all n members: numpy backend;
   numba on 1 thread and on all threads (``workers``), through the cached generic kernel
   and specialized on the model's terms (``specialize=True``); and a process pool over
   chunks (joblib/loky, one single-thread numba process per core) to compare with the
   threads. First calls (compiling, starting processes) are timed apart as ``warmup_s``.

   Accuracy: the max angle error of each path against a tight reference -- ``solve_ivp``
   DOP853 at rtol ``REF_RTOL`` = 1e-13 (an implementation independent of the batch path)
   on the subset; for the batch paths also over all n members against the batch path at
   REF_RTOL. Throughput: trajectories per second of wall-clock time (the machine may be
   shared: the 1-minute load average is recorded at the start and the end) and per second
   of this process's CPU time (all its threads).
2. **Where a member's time goes** (specialized kernel, 1 thread): the kernel alone on the
   same members with output grids of 2, 1001 and 10001 points: steps = the 2-point run;
   sampling = (10001-point - 1001-point) / 9000 per sample; dense-output stages = the
   1001-point run minus steps minus its samples; the Python around the kernel
   (validation, results) = ``integrate_batch`` minus the kernel.
3. **Scaling and memory**: ``integrate_batch_summary`` (summaries, no trajectories) on
   10^3, 10^4, 10^5 members (--quick: 10^3, 10^4), all threads: time per member should stay
   flat. Peak RSS of 10^4 members, with trajectories and with summaries, each measured in a
   fresh process (``ru_maxrss`` after the run minus before it).
4. **Dask**: a ``distributed.LocalCluster`` of 2 single-thread worker processes on
   127.0.0.1 runs the 10^4-member summary sweep through ``crossval.distributed`` (chunks of
   members as tasks); compared with the local all-thread run of the same sweep, and its
   result checked bit for bit against it. Cluster start and warm-up (imports, code
   identity, compile in every process) are timed apart; local and Dask runs then alternate
   ``crossval.distributed.BENCH_REPEATS`` (5) times and the fastest of each is compared;
   the Dask task stream says where its time went (workers' busy share, first task, idle
   tail).
5. **Engines** (every registered engine, then its other integrators): wall-clock cost per simulated second at
   each engine's default settings on one subcritical case, and its max angle error
   against ``exact``; "unavailable: <reason>" when an engine cannot run.
6. **Suite split** from ``reports/default/run.json`` (``crossval run``): worker-seconds in
   the simulators (per simulator), in the studies, and the rest -- the harness.

Targets (reported as MET / NOT MET with the measured figure, never asserted by tests):
all-core batch >= 5,000 trajectories/s (10 s at rtol 1e-9, output every 0.01 s, n >= 1000);
all-core batch >= 200 x the scalar-RHS solve_ivp loop and >= 100 x the linalg.solve
baseline (wall clock); the Dask LocalCluster of 2 workers within 20 % of the local all-core
throughput on 10^4 members; harness < 10 % of the suite's wall time.

Modules: ``common`` (workload, constants, timing), ``analytic`` (items 1-4), ``engine_cost``
(item 5), ``engines`` (the engines' glue factors: ``crossval bench engines``), ``peers``
(diffrax: ``crossval bench peers``), ``suite`` (item 6), ``run`` (run and format).
"""

from __future__ import annotations

from crossval.bench.common import (ATOL, DT_OUT, RTOL, T_END, _grid, scalar_rhs,  # noqa: F401
                                   workload)
from crossval.bench.run import format_benchmark, run_benchmark  # noqa: F401
from crossval.bench.suite import suite_time_split, suite_timing  # noqa: F401
