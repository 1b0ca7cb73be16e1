"""Dynamic stability maps: a grid of long runs of one analytic model, each cell classified.

Planes (``PLANES``)
-------------------
* ``load-amplitude``: x = F / F_fl in [0.5, 1.5] (linear), y = a0 in [0.01, 1.0] rad
  (logarithmic), initial state at rest at q = (a0, a0); the default column (self-weight on).
* ``load-gamma``: x = f = F L / k in [0, 6], y = gamma = m g L / k in [0, 0.5] (both linear),
  at the fixed initial amplitude a0 = ``LOAD_GAMMA_A0``; g = gamma k / (m L).

Each cell is one run of ``t_end`` s (default 200), DOP853 at rtol 1e-9, bounded at
|q| <= pi (a bar swung to the hanging position), sampled only at t = 0 and on the late
window [t_end / 2, t_end] every ``dt_out`` (0.05 s; the parabola-refined window maximum is
then good to (omega h)^3 / (9 sqrt 3) ~ 3e-3 relative at omega ~ 7.4 rad/s).

Classes (thresholds stated, ``classify``)
-----------------------------------------
* ``ESCAPED`` (2) -- "swing-over or blow-up": the run did not reach t_end (a bar beyond
  |q| = pi, a non-finite state, or the integrator gave up: for a truncated model a singular
  mass matrix or a runaway solution);
* ``UNFINISHED`` (3) -- stopped by its step budget (``models.settings.DEFAULT_MAX_STEPS``,
  ~100x the steps a 200-s cell takes, or ``--max-steps``), or not run because the map's
  wall-time budget ran out: not a physical outcome, reported apart (none at the defaults);
* ``NEAR`` (0) -- "bounded near the equilibrium": reached t_end with the late-window
  amplitude of q1 at most ``NEAR_RATIO`` = 3 times the initial amplitude a0. The linear
  motion from rest at (a0, a0) stays within 1.0 a0 (q1) up to 0.95 F_fl and 1.87 a0 at
  0.99 F_fl (modal superposition, ``reference.stability``); only within ~0.5 % below the
  flutter load does the linear transient alone exceed 3 a0 (5.7 a0 at 0.999 F_fl);
* ``BUCKLED`` (4) -- "post-buckling": reached t_end and q1 kept ONE SIGN over the whole late
  window (``min_q1 * max_q1 > 0``): the motion settled about a buckled equilibrium instead of
  oscillating through the upright. Checked before NEAR/POST: a small oscillation about a
  buckled state is post-buckling, not "near the equilibrium". Where the straight column is
  statically unstable (det K < 0, ``region`` "divergence") the upright is a saddle and this is
  what bounded motion does;
* ``POST`` (1) -- "bounded post-flutter motion": reached t_end, passes the upright, with a
  late-window amplitude of q1 above 3 a0 (the motion grew away from its start and stayed
  bounded).

Every cell also carries its linear ``region`` (``reference.stability.classify`` of its
column: "stable", "flutter" or "divergence"), and ``disagreement`` reports the disagreement
of two maps per class of the reference map and per region; ``linear_boundaries`` gives the
flutter and divergence boundaries drawn on every map.

Cache
-----
Every cell has a key: sha256 of its content (model, parameters, initial state, t_end,
grid, tolerances, bound) plus package versions and a fingerprint of the code that computes
it. Computed cells are written in chunks, each file atomically, each cell with the sha256
of its own record; on reading, a cell whose record does not hash to its stored sha256, or a
file that does not parse, is recomputed, never used. A map of another size or range reuses
every cell whose key it shares; an interrupted map resumes from its finished chunks.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Iterator

import numpy as np

# the stored cells (re-exported here: cache, fingerprint, budgets, the chunk task)
from crossval.postflutter.cell_store import (MAX_WALL_TIME, NOT_IN_CELLS,  # noqa: F401
                                             NOT_RUN, CellCache, cell_record_problem,
                                             cells_fingerprint, check_map_budgets,
                                             measure_chunk_budget, process_identity)
from crossval.postflutter.cells import (MAP_ATOL, MAP_DT_OUT, MAP_RTOL, SWING_OVER, cell_key,
                                        late_grid)
from models.column import DEFAULT_COLUMN, ColumnParams, ParameterError
from models.settings import DEFAULT_MAX_STEPS
from models.trajectory import BUDGET, OK, atomic_write

PLANES = ("load-amplitude", "load-gamma")
NEAR, POST, ESCAPED, UNFINISHED, BUCKLED = 0, 1, 2, 3, 4
CLASS_NAMES = {NEAR: "bounded near the equilibrium", POST: "bounded post-flutter motion",
               ESCAPED: "swing-over or blow-up", UNFINISHED:
               "not finished (step or wall-time budget)",
               BUCKLED: "post-buckling (settled about a buckled equilibrium)"}
#: linear regions of the straight column (``reference.stability.classify``)
REGIONS = ("stable", "flutter", "divergence")
#: late-window amplitude of q1 over a0 above which a bounded motion is "post-flutter"
NEAR_RATIO = 3.0
#: rad, the fixed initial amplitude of the load-gamma plane
LOAD_GAMMA_A0 = 0.05
#: the models mapped by default (the truncation question: paper vs exact, and consistent)
DEFAULT_MODELS = ("exact", "paper", "consistent")
CHUNK = 500                       # cells per batch call and per cache file


@dataclass(frozen=True)
class MapSpec:
    """One map: plane, model, n x n cells, run length and integration settings.

    x_range, y_range: axis ranges (load-amplitude: F/F_fl and a0 in rad; load-gamma: f and
    gamma); None takes the plane's default.
    """

    plane: str
    model: str
    n: int = 100
    t_end: float = 200.0
    x_range: tuple[float, float] | None = None
    y_range: tuple[float, float] | None = None
    dt_out: float = MAP_DT_OUT
    rtol: float = MAP_RTOL
    atol: float = MAP_ATOL
    base: ColumnParams = DEFAULT_COLUMN

    def __post_init__(self):
        from reference.models import MODELS
        if self.plane not in PLANES:
            raise ParameterError("plane", self.plane, f"must be one of {', '.join(PLANES)}")
        if self.model not in MODELS:
            raise ParameterError("model", self.model, f"must be one of {', '.join(MODELS)}")
        if not (isinstance(self.n, int) and 2 <= self.n <= 1000):
            raise ParameterError("n", self.n, "must be an integer in [2, 1000]")
        if not (math.isfinite(self.t_end) and self.t_end > 2 * self.dt_out):
            raise ParameterError("t_end", self.t_end, f"must be a duration > {2 * self.dt_out:g} s")
        # the late window of a chunk of cells is allocated at once: its size is checked first
        from crossval.budgets import check_bytes
        k = 0.5 * self.t_end / self.dt_out + 2
        check_bytes(f"the late window of {k:.3g} samples x {CHUNK} cells per chunk x 4 states",
                    "t_end", self.t_end, k * CHUNK * 4 * 8.0)
        xr = self.x_range or ((0.5, 1.5) if self.plane == PLANES[0] else (0.0, 6.0))
        yr = self.y_range or ((0.01, 1.0) if self.plane == PLANES[0] else (0.0, 0.5))
        for name, (lo, hi) in (("x_range", xr), ("y_range", yr)):
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
                raise ParameterError(name, (lo, hi), "must be two finite numbers 0 <= lo < hi")
        if self.plane == PLANES[0] and not (0 < yr[0] and yr[1] <= math.pi):
            raise ParameterError("y_range", yr, "initial amplitudes must lie in (0, pi] rad")
        object.__setattr__(self, "x_range", tuple(map(float, xr)))
        object.__setattr__(self, "y_range", tuple(map(float, yr)))

    @property
    def x(self) -> np.ndarray:
        return np.linspace(*self.x_range, self.n)

    @property
    def y(self) -> np.ndarray:
        if self.plane == PLANES[0]:
            return np.geomspace(*self.y_range, self.n)
        return np.linspace(*self.y_range, self.n)

    @property
    def labels(self) -> tuple[str, str]:
        return (("F / F_fl", "initial amplitude a0 (rad)") if self.plane == PLANES[0]
                else ("f = F L / k", "gamma = m g L / k"))

    @cached_property
    def flutter_load(self) -> float:
        """N, the flutter load of the base column (the load unit of the load-amplitude plane)."""
        from reference.stability import flutter_load
        F_fl = flutter_load(self.base)
        if F_fl is None:
            raise ParameterError("base", self.base.as_dict(), "the column has no flutter load")
        return F_fl

    def cell_inputs(self, x: float, y: float) -> tuple[ColumnParams, np.ndarray]:
        """(parameters, initial state [q1, q2, q1', q2']) of the cell at (x, y)."""
        b = self.base
        if self.plane == PLANES[0]:
            return b.with_(F=x * self.flutter_load), np.array([y, y, 0.0, 0.0])
        p = b.with_(g=y * b.k / (b.m * b.L), F=x * b.k / b.L)
        return p, np.array([LOAD_GAMMA_A0, LOAD_GAMMA_A0, 0.0, 0.0])

    def t_eval(self) -> np.ndarray:
        return late_grid(self.t_end, self.dt_out)

    def content(self) -> dict:
        return {"plane": self.plane, "model": self.model, "n": self.n, "t_end": self.t_end,
                "x_range": list(self.x_range), "y_range": list(self.y_range),
                "dt_out": self.dt_out, "rtol": self.rtol, "atol": self.atol,
                "base": self.base.as_dict()}


# -- cells ------------------------------------------------------------------------------
def classify(rec: dict, a0: float) -> int:
    """NEAR / POST / ESCAPED / UNFINISHED of a cell record (thresholds: module docstring)."""
    if rec["status"] == BUDGET:
        return UNFINISHED
    if rec["status"] != OK:
        return ESCAPED
    lo, hi = rec.get("min_q1"), rec.get("max_q1")
    if lo is not None and hi is not None and lo * hi > 0:
        return BUCKLED
    return NEAR if rec["amp_q1"] <= NEAR_RATIO * a0 else POST


def region(params: ColumnParams) -> str:
    """The linear region of the cell's straight column: "stable", "flutter", "divergence"."""
    from reference.stability import classify as linear_class
    return linear_class(params)


def linear_boundaries(spec: "MapSpec") -> dict[str, list]:
    """The linear boundaries on the plane of ``spec``, in its axis units: name -> [[x...],
    [y...]]. load-gamma: the lower and upper flutter boundaries f(gamma) and the divergence
    boundary det K = 0 (f = 5 - 3 gamma - 1/gamma) sampled on the map's gamma grid;
    load-amplitude: the flutter and divergence loads over F_fl (vertical lines; the
    divergence one is outside the default x range, 2.31)."""
    from reference.stability import divergence_boundaries, divergence_load, flutter_boundaries
    b = spec.base
    if spec.plane == PLANES[0]:
        ys = [float(spec.y.min()), float(spec.y.max())]
        out = {"flutter": [[1.0, 1.0], ys]}
        Fd = divergence_load(b)
        if Fd is not None:
            out["divergence"] = [[Fd / spec.flutter_load] * 2, ys]
        return out
    curves: dict[str, list] = {"flutter (lower)": [[], []], "flutter (upper)": [[], []],
                               "divergence (det K = 0)": [[], []]}
    for gam in spec.y:
        p = b.with_(g=float(gam) * b.k / (b.m * b.L))
        fl = sorted(F * b.L / b.k for F in flutter_boundaries(p))
        for name, f in zip(("flutter (lower)", "flutter (upper)"), fl):
            curves[name][0].append(f)
            curves[name][1].append(float(gam))
        for F in divergence_boundaries(p):
            curves["divergence (det K = 0)"][0].append(F * b.L / b.k)
            curves["divergence (det K = 0)"][1].append(float(gam))
    return {k: v for k, v in curves.items() if v[0]}


# -- the map ------------------------------------------------------------------------------
@dataclass
class MapResult:
    """A finished map.

    x (n,), y (n,): axis values; klass (n, n) int (NEAR/POST/ESCAPED) indexed [i_x, i_y];
    amp (n, n, 2) rad, late-window max |q1|, |q2| (NaN where escaped); t_fail (n, n) s
    (NaN where bounded); a0 (n, n) rad; records: one dict per cell (tidy rows)
    """

    spec: MapSpec
    x: np.ndarray
    y: np.ndarray
    klass: np.ndarray
    amp: np.ndarray
    t_fail: np.ndarray
    a0: np.ndarray
    rows: list[dict] = field(default_factory=list)
    #: (n, n) int, index into REGIONS of each cell's linear region (None: not computed)
    regions: np.ndarray | None = None
    n_computed: int = 0
    n_cached: int = 0
    wall_time: float = 0.0
    compute_time: float = 0.0
    #: "ok", or "budget": the map's wall-time budget ran out (its cells not computed by then
    #: are class UNFINISHED, record status "budget"); message says how many
    status: str = "ok"
    message: str = ""

    def fractions(self) -> dict[str, float]:
        return {CLASS_NAMES[c]: float(np.mean(self.klass == c)) for c in CLASS_NAMES}


def _chunk_results(items: list, scheduler) -> Iterator[tuple[int, list[dict]]]:
    """(chunk index, records) of every chunk as it finishes: here, in order, or on the Dask
    cluster at ``scheduler`` (one task per chunk, one numba thread per task, each chunk
    exactly once, computed by code whose ``process_identity`` is this process's)."""
    if scheduler is None:
        return ((k, measure_chunk_budget(item)) for k, item in enumerate(items))
    from crossval.distributed import run_tasks
    return run_tasks(scheduler, measure_chunk_budget, items, name=f"map-{items[0][0]}",
                     identity=process_identity)


def run_map(spec: MapSpec, out_dir: str | Path, *, force: bool = False,
            chunk: int = CHUNK, scheduler=None, cache_top=None, progress=None,
            deadline: float | None = None, max_steps: int = DEFAULT_MAX_STEPS) -> MapResult:
    """Compute (or reuse from ``out_dir``'s cache, ``<out_dir>/<model>/cells``) every cell of
    ``spec``; returns the map.

    scheduler: None (this process, all cores) or a Dask cluster (``tcp://HOST:PORT``, a
    ``Client`` or ``LocalCluster``): the chunks of cells become tasks there; the cache, the
    keys and the records stay here and are the same as a local run's. cache_top: the folder
    no link below which is followed (default ``out_dir``); progress: None or
    ``progress(done, total)`` after every chunk; max_steps: step budget per cell (accepted
    steps; a cell that needs more is "not finished"; a budget other than the default is part
    of the cells' keys); deadline: a ``time.perf_counter()`` value checked before every chunk
    (so it is overrun by at most one chunk): the cells not computed by then are "not
    finished" (status "budget", never cached) and the map's ``status`` is "budget"."""
    check_map_budgets(max_steps, None)
    start = time.perf_counter()
    cache = CellCache(Path(out_dir) / spec.model, Path(cache_top or out_dir))
    identity = process_identity()
    if max_steps != DEFAULT_MAX_STEPS:
        identity = {**identity, "max_steps": int(max_steps)}
    stored = {} if force else cache.load()
    if cache.dropped:
        import sys
        print(f"crossval: map {spec.model}: {len(cache.dropped)} stored cell(s) not reused "
              f"({cache.dropped[0]}); computing them again", file=sys.stderr)
    xs, ys = spec.x, spec.y
    cells = []
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            params, y0 = spec.cell_inputs(float(x), float(y))
            key = cell_key(spec.model, params, y0, spec.t_end, spec.dt_out, spec.rtol,
                           spec.atol, identity)
            cells.append((i, j, params, y0, key))
    todo = [c for c in cells if c[4] not in stored]
    t_eval = spec.t_eval()
    parts = [todo[k:k + chunk] for k in range(0, len(todo), chunk)]
    items = [(spec.model, [c[2] for c in part], np.array([c[3] for c in part]), t_eval,
              spec.rtol, spec.atol, None, int(max_steps)) for part in parts]
    t0, storing, computed, status, message = time.perf_counter(), 0.0, 0, OK, ""
    if deadline is not None and scheduler is None:
        results = _until(items, deadline)
    else:
        results = _chunk_results(items, scheduler) if items else ()
    for k, records in results:
        t1 = time.perf_counter()
        pairs = [(c[4], rec) for c, rec in zip(parts[k], records)]
        stored.update(pairs)
        computed += len(pairs)
        cache.store(f"chunk-{time.time_ns()}", pairs)
        storing += time.perf_counter() - t1
        if progress:
            progress(computed, len(todo))
        if scheduler is not None and deadline is not None and time.perf_counter() > deadline:
            break                   # on a cluster: the deadline is checked as chunks arrive
    if computed < len(todo):
        status = BUDGET
        message = (f"wall-time budget reached: {computed} of {len(todo)} cells computed, "
                   f"{len(todo) - computed} not finished")
    stepped = sum(1 for c in cells if stored.get(c[4], NOT_RUN)["status"] == BUDGET
                  and c[4] in stored)
    if stepped:
        status = BUDGET
        message = "; ".join(m for m in (message, f"{stepped} cell(s) stopped by the step "
                                        f"budget of {max_steps:,} steps") if m)
    compute = time.perf_counter() - t0 - storing
    if computed:
        cache.compact("cells", stored)
    n = spec.n
    klass = np.zeros((n, n), dtype=int)
    amp = np.full((n, n, 2), np.nan)
    t_fail = np.full((n, n), np.nan)
    a0 = np.zeros((n, n))
    rows = []
    for i, j, params, y0, key in cells:
        rec = stored.get(key, NOT_RUN)
        a = float(np.max(np.abs(y0[:2])))
        klass[i, j] = classify(rec, a)
        a0[i, j] = a
        if rec["status"] == OK:
            amp[i, j] = rec["amp_q1"], rec["amp_q2"]
        elif rec["t_fail"] is not None:
            t_fail[i, j] = rec["t_fail"]
        rows.append({"model": spec.model, "plane": spec.plane, "i": i, "j": j,
                     "x": float(xs[i]), "y": float(ys[j]), "F": params.F, "g": params.g,
                     "f": params.f, "gamma": params.gamma, "a0": a, **rec,
                     "region": region(params),
                     "class": int(klass[i, j]), "class_name": CLASS_NAMES[int(klass[i, j])]})
    regions = np.array([[REGIONS.index(rows[i * n + j]["region"]) for j in range(n)]
                        for i in range(n)])
    return MapResult(spec, xs, ys, klass, amp, t_fail, a0, rows, regions=regions,
                     n_computed=computed,
                     n_cached=len(cells) - len(todo), wall_time=time.perf_counter() - start,
                     compute_time=compute, status=status, message=message)


def _until(items: list, deadline: float) -> Iterator[tuple[int, list[dict]]]:
    """The chunks here, in order, as long as the deadline has not passed before a chunk."""
    for k, item in enumerate(items):
        if time.perf_counter() > deadline:
            return
        yield k, measure_chunk_budget(item)


def disagreement(a: MapResult, b: MapResult) -> dict:
    """Where the classes of two maps of one plane and grid differ.

    cells: number of cells; fraction: of all cells; area: fraction x the plane's area in
    its axis units (load-amplitude: F/F_fl x decades of a0; load-gamma: f x gamma);
    amplitude: over the cells bounded in both, the relative difference of the late-window
    amplitude of q1 of ``a`` against ``b`` (median, max, share above 5 %).
    """
    if a.spec.plane != b.spec.plane or a.klass.shape != b.klass.shape or not (
            np.allclose(a.x, b.x) and np.allclose(a.y, b.y)):
        raise ParameterError("maps", (a.spec.model, b.spec.model),
                             "must share plane and grid to be compared")
    differ = a.klass != b.klass
    frac = float(differ.mean())
    xr, yr = a.spec.x_range, a.spec.y_range
    height = math.log10(yr[1] / yr[0]) if a.spec.plane == PLANES[0] else yr[1] - yr[0]
    pairs = {f"{CLASS_NAMES[p]} -> {CLASS_NAMES[q]}": int(np.sum((a.klass == p) & (b.klass == q)))
             for p in CLASS_NAMES for q in CLASS_NAMES if p != q}
    both = np.isfinite(a.amp[..., 0]) & np.isfinite(b.amp[..., 0]) & (b.amp[..., 0] > 0)
    rel = np.abs(a.amp[..., 0][both] / b.amp[..., 0][both] - 1.0)
    amp = {"cells_both_bounded": int(both.sum()),
           "median_rel_diff_q1": float(np.median(rel)) if rel.size else None,
           "max_rel_diff_q1": float(np.max(rel)) if rel.size else None,
           "fraction_rel_diff_q1_above_5pct": float(np.mean(rel > 0.05)) if rel.size else None}
    # per class of the reference map b (usually exact) and per linear region: how many of
    # its cells there are, and in how many the two maps differ
    per_class = {CLASS_NAMES[c]: {"cells": int(np.sum(b.klass == c)),
                                  "disagree": int(np.sum(differ & (b.klass == c)))}
                 for c in CLASS_NAMES if np.any(b.klass == c)}
    per_region = None
    if b.regions is not None:
        per_region = {name: {"cells": int(np.sum(b.regions == k)),
                             "disagree": int(np.sum(differ & (b.regions == k)))}
                      for k, name in enumerate(REGIONS) if np.any(b.regions == k)}
    return {"cells": int(differ.sum()), "fraction": frac,
            "area": frac * (xr[1] - xr[0]) * height, "amplitude": amp,
            "by_reference_class": per_class, "by_region": per_region,
            "area_units": "F/F_fl x decades of a0" if a.spec.plane == PLANES[0] else "f x gamma",
            "by_class": {k: v for k, v in pairs.items() if v}}


TABLE_COLUMNS = ("model", "plane", "i", "j", "x", "y", "F", "g", "f", "gamma", "a0", "status",
                 "t_fail", "amp_q1", "amp_q2", "low_q1", "high_q1", "min_q1", "max_q1",
                 "region", "class", "class_name")


def write_table(result: MapResult, path: str | Path, root=None) -> Path:
    """The map as a tidy CSV table, one row per cell (columns TABLE_COLUMNS), atomically."""
    import csv

    def writer(fh):
        w = csv.DictWriter(fh, fieldnames=list(TABLE_COLUMNS), lineterminator="\n",
                           extrasaction="ignore")
        w.writeheader()
        for r in result.rows:
            w.writerow({k: ("" if r.get(k) is None else
                            repr(r[k]) if isinstance(r[k], float) else r[k])
                        for k in TABLE_COLUMNS})
    atomic_write(Path(path), writer, root=root)
    return Path(path)


def load_average() -> list[float] | None:
    """1-, 5-, 15-minute load averages (the machine is shared: timings need them)."""
    import os
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def executor_provenance(scheduler) -> dict:
    """What computes the cells (never part of a record or a key): this process and its batch
    threads, or the Dask cluster (``crossval.distributed.describe``)."""
    if scheduler is not None:
        from crossval.distributed import TASK_THREADS, describe
        return {**describe(scheduler), "batch_threads_per_task": TASK_THREADS}
    from reference.batch import available_workers
    return {"backend": "local", "processes": 1, "batch_threads_per_process": available_workers()}


class CellProgress:
    """``progress(done, total)`` of one map's cells through ``crossval.progress.steps``."""

    def __init__(self, label: str):
        self.label, self.steps = label, None

    def __call__(self, done: int, total: int) -> None:
        from crossval import progress
        if self.steps is None:
            self.steps = progress.steps(total, "cell", label=self.label)
        self.steps(done - self.steps.n)

    def close(self) -> None:
        if self.steps is not None:
            self.steps.close()


def map_study(specs: list[MapSpec], out_dir: str | Path, *, force: bool = False,
              scheduler=None, max_steps: int = DEFAULT_MAX_STEPS,
              max_wall_time: float | None = None, progress: bool = False) -> dict:
    """Run the maps ``specs`` (one plane) into ``out_dir``: per model the cell cache
    (``<model>/cells``) and the tidy table ``<model>.csv``; ``map.json`` with the summary
    (classes, thresholds, timings with the load average, what computed the cells --
    ``executor`` --, disagreement of every model with exact when exact is among them).
    scheduler: a Dask cluster for the cells (``run_map``), None for this process;
    max_steps: step budget per cell; max_wall_time: s for the whole study (None: none; the
    deadline is checked before every chunk of cells), status "budget" in the summary when it
    ran out; progress: a ``crossval.progress.steps`` bar per map (rate, ETA). Returns that
    summary."""
    from crossval.paths import refuse_unsafe
    out = Path(out_dir)
    refuse_unsafe(out)          # no link or device in the folder: nothing written through one
    planes = {s.plane for s in specs}
    if len(planes) != 1:
        raise ParameterError("plane", sorted(planes), "one plane per map study")
    results = {}
    summary = {"plane": specs[0].plane, "out": str(out), "classes": CLASS_NAMES,
               "near_ratio": NEAR_RATIO, "swing_over": SWING_OVER, "maps": {},
               "disagreement": {}, "load_average_start": load_average()}
    summary["executor"] = executor_provenance(scheduler)
    summary["regions"] = list(REGIONS)
    summary["linear_boundaries"] = linear_boundaries(specs[0])
    check_map_budgets(max_steps, max_wall_time)
    deadline = None if max_wall_time is None else time.perf_counter() + max_wall_time
    summary["status"] = OK
    for spec in specs:
        bar = CellProgress(f"map {spec.plane} {spec.model}") if progress else None
        try:
            r = run_map(spec, out, force=force, scheduler=scheduler, progress=bar,
                        deadline=deadline, max_steps=max_steps)
        finally:
            if bar is not None:
                bar.close()
        results[spec.model] = r
        write_table(r, out / f"{spec.model}.csv", root=out)
        summary["maps"][spec.model] = {
            "spec": spec.content(), "n": spec.n, "computed": r.n_computed, "cached": r.n_cached,
            "wall_time": r.wall_time, "compute_time": r.compute_time,
            "time_per_computed_cell": r.compute_time / r.n_computed if r.n_computed else None,
            "fractions": r.fractions(), "load_average": load_average(),
            "status": r.status, "message": r.message}
        if r.status != OK:
            summary["status"] = r.status
    if "exact" in results:
        for name, r in results.items():
            if name != "exact":
                summary["disagreement"][f"{name} vs exact"] = disagreement(r, results["exact"])
    text = json.dumps(summary, indent=1, default=float)
    atomic_write(out / "map.json", lambda fh: fh.write(text + "\n"), root=out)
    return summary
