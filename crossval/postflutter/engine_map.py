"""A full-resolution post-flutter map computed by an engine: MuJoCo, many cells per
``mujoco.rollout`` call on all cores, classified exactly like the analytic maps.

The cells themselves (one MuJoCo RK4 run each, its record and its key) are
``crossval.postflutter.engine_rollout``; this module assembles a map from them: the cell
cache, the step and wall-time budgets, progress, and the step ladder that chose the step.

The step: the map's 10^4 cells x 200 s are 2e9 steps at the engine's default 1e-3 s. RK4's
local error is O((omega dt)^5); the column's fastest linear frequency is 1.83 / sqrt(m L^2/k)
= 18.3 rad/s, omega dt = 0.18 at dt = 1e-2 s. ``step_ladder`` measures what a coarser step
moves (classes and late-window amplitudes of a few cells against dt = 1e-3 s and against
exact), and the map's step is chosen from it (see ``DEFAULT_DT``).

Cache: as the analytic maps (``CellCache``), each cell keyed by engine, step, integrator,
cell inputs, grid, bound, package versions and the fingerprint of the files its record
depends on (``engine_rollout.ENGINE_FILES``).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from crossval.postflutter.engine_rollout import (WallBudgetReached, cell_key, engine_identity,
                                                 rollout_cells, steps_of)
from crossval.postflutter.maps import (CLASS_NAMES, PLANES, CellCache, MapResult, MapSpec,
                                       classify, load_average)
from models.trajectory import BUDGET, OK

#: cells per chunk (one chunk of rollouts, stored as one cache file)
CHUNK = 200
#: the map's RK4 step (s), from the step ladder (``step_ladder``, 8 cells x 200 s at 1e-3 ..
#: 2.5e-2 s, measured): no cell changed class at any step; at 1e-2 s the late-window amplitude
#: of q1 of the regular cells (near equilibrium, or on a torus) moved by at most 2.0e-3
#: relative against 1e-3 s -- inside the map's own sampling resolution ``AMPLITUDE_BAR``
#: (3e-3) -- and by 6e-5 .. 2e-3 against exact; at 2.5e-2 s by up to 1.2e-2 (beyond it). The
#: chaotic cells (1.2 and 1.45 F_fl) differ by ~1e-2 at every step, at 1e-3 s as well, and
#: from exact by as much: their amplitude is not reproducible by any step, only their class
DEFAULT_DT = 1e-2
#: relative late-window amplitude resolution of a map cell (cells.MAP_DT_OUT: ~3e-3)
AMPLITUDE_BAR = 3e-3
#: the record of a cell not run because the map's wall-time budget ran out (never cached)
NOT_RUN = {"status": BUDGET, "t_fail": None, "amp_q1": None, "amp_q2": None,
           "low_q1": None, "high_q1": None}


def spread_order(n: int) -> list[int]:
    """0 .. n-1 in van der Corput (bit-reversed) order: every prefix spreads over the range."""
    bits = max(1, (n - 1).bit_length())
    return sorted(range(n), key=lambda i: (int(f"{i:0{bits}b}"[::-1], 2), i))


def run_engine_map(spec: MapSpec, cache_dir, dt: float = DEFAULT_DT, *, force: bool = False,
                   chunk: int = CHUNK, progress=None, max_steps: int | None = None,
                   deadline: float | None = None, top=None) -> MapResult:
    """The MuJoCo map of ``spec``'s grid as a ``MapResult`` (cached cells reused).

    cache_dir: the folder of its cell cache (``<cache_dir>/cells``; ``top``: the folder no
    link below which is followed); progress: None or ``progress(done, total)`` after every
    chunk; max_steps: step budget per cell (``engine_rollout.rollout_cells``); deadline: a
    ``time.perf_counter()`` value: the chunk running when it passes is dropped and the cells
    not computed by then are "not finished" (status "budget", never cached); the result's
    ``status`` is then "budget"."""
    start = time.perf_counter()
    steps_of(spec, dt)                              # refuse a step that does not fit first
    cache = CellCache(Path(cache_dir), Path(top) if top is not None else Path(cache_dir))
    identity = engine_identity()
    stored = {} if force else cache.load()
    cells = [(i, j, float(x), float(y),
              cell_key(spec, float(x), float(y), dt, identity, max_steps))
             for i, x in enumerate(spec.x) for j, y in enumerate(spec.y)]
    # columns of the grid in van der Corput order (0, n/2, n/4, 3n/4, ...): a map cut short by
    # its budget covers the whole plane at a coarser resolution, not its left part only (a
    # cell's record does not depend on the chunk it is computed in)
    rank = {i: k for k, i in enumerate(spread_order(n))} if (n := spec.n) else {}
    todo = sorted((c for c in cells if c[4] not in stored), key=lambda c: (rank[c[0]], c[1]))
    t0, status, message, computed = time.perf_counter(), OK, "", 0
    for k in range(0, len(todo), chunk):
        part = todo[k:k + chunk]
        try:
            if deadline is not None and time.perf_counter() > deadline:
                raise WallBudgetReached("wall-time budget reached")
            recs = rollout_cells(spec, [(c[2], c[3]) for c in part], dt,
                                 max_steps=max_steps, deadline=deadline)
        except WallBudgetReached:
            status = BUDGET
            message = (f"wall-time budget reached: {computed} of {len(todo)} cells computed, "
                       f"{len(todo) - computed} not finished")
            break
        pairs = [(c[4], r) for c, r in zip(part, recs)]
        stored.update(pairs)
        computed += len(part)
        cache.store(f"chunk-{time.time_ns()}", pairs)
        if progress:
            progress(computed, len(todo))
    compute = time.perf_counter() - t0
    stepped = sum(1 for c in cells if c[4] in stored and stored[c[4]]["status"] == BUDGET)
    if stepped:
        status = BUDGET
        message = "; ".join(m for m in (message, f"{stepped} cell(s) stopped by the step "
                                        f"budget of {max_steps:,} steps") if m)
    if computed:
        cache.compact("cells", stored)
    n = spec.n
    klass = np.zeros((n, n), dtype=int)
    amp = np.full((n, n, 2), np.nan)
    tf = np.full((n, n), np.nan)
    a0 = np.zeros((n, n))
    rows = []
    for i, j, x, y, key in cells:
        rec = stored.get(key, NOT_RUN)
        klass[i, j] = classify(rec, y)
        a0[i, j] = y
        if rec["status"] == OK:
            amp[i, j] = rec["amp_q1"], rec["amp_q2"]
        elif rec["t_fail"] is not None:
            tf[i, j] = rec["t_fail"]
        rows.append({"model": "mujoco", "plane": spec.plane, "i": i, "j": j, "x": x, "y": y,
                     "a0": y, **rec, "class": int(klass[i, j]),
                     "class_name": CLASS_NAMES[int(klass[i, j])]})
    return MapResult(spec, spec.x, spec.y, klass, amp, tf, a0, rows, n_computed=computed,
                     n_cached=len(cells) - len(todo), wall_time=time.perf_counter() - start,
                     compute_time=compute, status=status, message=message)


#: the ladder's cells (F / F_fl, a0): below flutter, just above it (growth to a torus),
#: well above it (a bounded chaotic motion or a swing-over), and large amplitudes
LADDER_CELLS = ((0.8, 0.05), (0.98, 0.3), (1.05, 0.02), (1.1, 0.1), (1.2, 0.05), (1.3, 0.5),
                (1.45, 0.01), (0.6, 0.9))
LADDER_DTS = (1e-3, 2.5e-3, 5e-3, 1e-2, 2.5e-2)


def step_ladder(t_end: float = 200.0, dts=LADDER_DTS, cells=LADDER_CELLS) -> dict:
    """Class and late-window amplitude of each ladder cell at every dt, against dt = dts[0]
    and against exact (the analytic map's own cell); time per step of each dt."""
    from crossval.postflutter.cells import MAP_ATOL, MAP_RTOL, late_grid, measure_chunk
    spec = MapSpec(PLANES[0], "exact", n=2, t_end=t_end)
    exact = measure_chunk(("exact", [spec.cell_inputs(x, y)[0] for x, y in cells],
                           np.array([spec.cell_inputs(x, y)[1] for x, y in cells]),
                           late_grid(t_end, spec.dt_out), MAP_RTOL, MAP_ATOL, None))
    out = {"t_end": t_end, "cells": [list(c) for c in cells], "dts": list(dts), "rows": [],
           "exact": exact, "load_average": load_average()}
    base = None
    for dt in dts:
        t0 = time.perf_counter()
        recs = rollout_cells(spec, cells, dt)
        wall = time.perf_counter() - t0
        if base is None:
            base = recs
        for (x, y), r, b, e in zip(cells, recs, base, exact):
            rel = (None if r["amp_q1"] is None or b["amp_q1"] is None
                   else abs(r["amp_q1"] / b["amp_q1"] - 1.0))
            rel_e = (None if r["amp_q1"] is None or e["amp_q1"] is None
                     else abs(r["amp_q1"] / e["amp_q1"] - 1.0))
            out["rows"].append({"dt": dt, "x": x, "a0": y, "status": r["status"],
                                "t_fail": r["t_fail"], "class": classify(r, y),
                                "class_dt0": classify(b, y), "class_exact": classify(e, y),
                                "amp_q1": r["amp_q1"], "rel_vs_dt0": rel, "rel_vs_exact": rel_e})
        out.setdefault("us_per_step", {})[f"{dt:g}"] = 1e6 * wall / (len(cells) * t_end / dt)
    return out


def format_ladder(res: dict) -> str:
    lines = [f"MuJoCo RK4 step ladder, {len(res['cells'])} cells x {res['t_end']:g} s "
             f"(load {res['load_average']}); class 0 near, 1 post-flutter, 2 escaped",
             f"  {'dt':>8}{'F/F_fl':>8}{'a0':>7}{'class':>6}{'@dt0':>5}{'exact':>6}{'amp q1':>10}"
             f"{'rel vs dt0':>12}{'rel vs exact':>13}"]
    f = lambda v: "-" if v is None else f"{v:.2e}"  # noqa: E731
    for r in res["rows"]:
        lines.append(f"  {r['dt']:>8g}{r['x']:>8g}{r['a0']:>7g}{r['class']:>6}{r['class_dt0']:>5}"
                     f"{r['class_exact']:>6}{f(r['amp_q1']):>10}{f(r['rel_vs_dt0']):>12}"
                     f"{f(r['rel_vs_exact']):>13}")
    lines.append("  us per step: " + ", ".join(f"dt {k}: {v:.2f}"
                                               for k, v in res["us_per_step"].items()))
    return "\n".join(lines)
