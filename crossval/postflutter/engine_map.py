"""A full-resolution post-flutter map computed by an engine: MuJoCo, many cells per
``mujoco.rollout`` call on all cores, classified exactly like the analytic maps.

Every cell of a ``MapSpec`` of the load-amplitude plane (F / F_fl x a0, the default column)
is one MuJoCo run of the engine's own build (``MujocoColumnBuild``: the same MJCF bodies,
hinges, springs and site motor as ``MujocoColumn``), RK4 at a fixed step ``dt``, from rest at
q = (a0, a0) over ``t_end``. The cells share one compiled model (only the motor's control, F,
differs), so a chunk of cells is one ``rollout`` call over several ``MjData`` (one per
thread) for ``SEGMENT`` steps at a time; between segments the states are checked: a cell
whose bar passes |q| = pi (``SWING_OVER``) or turns non-finite is "diverged" at the first
such step (every step is checked, sampled or not). The states at the map's late-window grid
(``late_grid``: every 0.05 s over [t_end / 2, t_end]; ``dt`` must divide 0.05 s) go to
``measure_cell``: the records, classes and comparison (``maps.disagreement``) are the
analytic maps' own.

The step: the map's 10^4 cells x 200 s are 2e9 steps at the engine's default 1e-3 s. RK4's
local error is O((omega dt)^5); the column's fastest linear frequency is 1.83 / sqrt(m L^2/k)
= 18.3 rad/s, omega dt = 0.18 at dt = 1e-2 s. ``step_ladder`` measures what a coarser step
moves (classes and late-window amplitudes of a few cells against dt = 1e-3 s and against
exact), and the map's step is chosen from it (see ``DEFAULT_DT``).

Cache: as the analytic maps (``CellCache`` in ``<out>/mujoco-dt<dt>/cells``), each cell
keyed by engine, step, integrator, cell inputs, grid, bound, package versions and the code
fingerprint (the analytic cells' plus the MuJoCo build and this module).

    python -m crossval.postflutter.engine_map ladder   # the step ladder on a few cells
    python -m crossval.postflutter.engine_map map [--n 100] [--dt 0.01] [--out DIR]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from crossval.postflutter.cells import SWING_OVER, measure_cell, sha256_json
from crossval.postflutter.maps import (CLASS_NAMES, PLANES, CellCache, MapResult, MapSpec,
                                       classify, disagreement, load_average, process_identity,
                                       run_map)
from models.trajectory import DIVERGED, OK

#: steps per rollout call between two checks of the states
SEGMENT = 2000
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
_ROOT = Path(__file__).resolve().parents[2]
_FILES = ("models/engines/mujoco_column.py", "models/engines/links.py",
          "crossval/postflutter/engine_map.py")


def engine_identity() -> dict:
    h = hashlib.sha256()
    for f in _FILES:
        h.update((_ROOT / f).read_bytes())
    return {**process_identity(), "engine_code": h.hexdigest()}


def _check_spec(spec: MapSpec, dt: float) -> int:
    if spec.plane != PLANES[0]:
        raise ValueError(f"plane {spec.plane!r}: the engine map is of the {PLANES[0]} plane")
    ratio = spec.dt_out / dt
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(f"dt {dt:g}: must divide the map's output step {spec.dt_out:g} s")
    n = spec.t_end / dt
    if abs(n - round(n)) > 1e-6:
        raise ValueError(f"dt {dt:g}: must divide t_end = {spec.t_end:g} s")
    return int(round(n))


def rollout_cells(spec: MapSpec, cells, dt: float, nthread: int | None = None) -> list[dict]:
    """Records (``measure_cell``) of the cells [(x, y), ...] of ``spec`` by MuJoCo RK4 at dt."""
    import mujoco
    from mujoco import rollout

    from models.column import ColumnState
    from models.engines.mujoco_column import MujocoColumnBuild

    n_steps = _check_spec(spec, dt)
    t_eval = spec.t_eval()
    late_idx = np.rint(t_eval[1:] / dt).astype(np.int64)       # step index of each sample
    inputs = [spec.cell_inputs(float(x), float(y)) for x, y in cells]
    p0 = inputs[0][0]
    build = MujocoColumnBuild(p0, ColumnState(q=(inputs[0][1][0], inputs[0][1][1])), dt)
    model = build.model
    model.opt.timestep = dt
    nthread = nthread or os.cpu_count() or 1
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    spec_full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    nstate = mujoco.mj_stateSize(model, spec_full)
    nb = len(cells)
    x = np.zeros((nb, nstate))
    for b, (p, y0) in enumerate(inputs):
        if p.with_(F=p0.F) != p0:
            raise ValueError("the cells of an engine map differ only in F")
        x[b, 1:3] = y0[0], y0[1] - y0[0]                     # relative joint angles
        x[b, 3:5] = y0[2], y0[3] - y0[2]
    ctrl = np.array([[[p.F]] for p, _ in inputs])
    Y = np.zeros((nb, len(t_eval), 4))
    Y[:, 0] = [y0 for _, y0 in inputs]
    t_fail = np.full(nb, np.nan)
    n_samples = np.full(nb, len(t_eval), dtype=np.int64)
    done = 0
    while done < n_steps:
        k = min(SEGMENT, n_steps - done)
        state, _ = rollout.rollout(model, datas, x, ctrl, nstep=k)
        x = state[:, -1].copy()
        q = np.cumsum(state[:, :, 1:3], axis=-1)
        qd = np.cumsum(state[:, :, 3:5], axis=-1)
        bad = ~np.isfinite(q).all(-1) | ~np.isfinite(qd).all(-1) | (np.abs(q) > SWING_OVER).any(-1)
        steps = done + 1 + np.arange(k)                       # step numbers of this segment
        for b in np.flatnonzero(bad.any(axis=1) & np.isnan(t_fail)):
            s = int(steps[np.argmax(bad[b])])
            t_fail[b] = s * dt
            n_samples[b] = 1 + int(np.sum(late_idx < s))
        sel = (late_idx >= steps[0]) & (late_idx <= steps[-1])
        if sel.any():
            cols = late_idx[sel] - steps[0]
            Y[:, 1:][:, sel, :2] = q[:, cols]
            Y[:, 1:][:, sel, 2:] = qd[:, cols]
        done += k
    records = []
    for b in range(nb):
        status = OK if np.isnan(t_fail[b]) else DIVERGED
        records.append(measure_cell(t_eval, Y[b], int(n_samples[b]), status,
                                    None if status == OK else float(t_fail[b])))
    return records


def cell_key(spec: MapSpec, x: float, y: float, dt: float, identity: dict) -> str:
    params, y0 = spec.cell_inputs(x, y)
    return sha256_json({"engine": "mujoco", "integrator": "RK4", "dt": dt,
                        "params": params.as_dict(), "y0": [float(v) for v in y0],
                        "t_end": spec.t_end, "dt_out": spec.dt_out, "max_angle": SWING_OVER,
                        **identity})


def run_engine_map(spec: MapSpec, out_dir, dt: float = DEFAULT_DT, *, force: bool = False,
                   chunk: int = CHUNK, progress=None) -> MapResult:
    """The MuJoCo map of ``spec``'s grid (cached cells reused) as a ``MapResult``."""
    start = time.perf_counter()
    cache = CellCache(Path(out_dir) / f"mujoco-dt{dt:g}")
    identity = engine_identity()
    stored = {} if force else cache.load()
    cells = [(i, j, float(x), float(y), cell_key(spec, float(x), float(y), dt, identity))
             for i, x in enumerate(spec.x) for j, y in enumerate(spec.y)]
    todo = [c for c in cells if c[4] not in stored]
    t0 = time.perf_counter()
    for k in range(0, len(todo), chunk):
        part = todo[k:k + chunk]
        recs = rollout_cells(spec, [(c[2], c[3]) for c in part], dt)
        pairs = [(c[4], r) for c, r in zip(part, recs)]
        stored.update(pairs)
        cache.store(f"chunk-{time.time_ns()}", pairs)
        if progress:
            progress(k + len(part), len(todo), time.perf_counter() - t0)
    compute = time.perf_counter() - t0
    if todo:
        cache.compact("cells", stored)
    n = spec.n
    klass = np.zeros((n, n), dtype=int)
    amp = np.full((n, n, 2), np.nan)
    tf = np.full((n, n), np.nan)
    a0 = np.zeros((n, n))
    rows = []
    for i, j, x, y, key in cells:
        rec = stored[key]
        klass[i, j] = classify(rec, y)
        a0[i, j] = y
        if rec["status"] == OK:
            amp[i, j] = rec["amp_q1"], rec["amp_q2"]
        elif rec["t_fail"] is not None:
            tf[i, j] = rec["t_fail"]
        rows.append({"model": "mujoco", "plane": spec.plane, "i": i, "j": j, "x": x, "y": y,
                     "a0": y, **rec, "class": int(klass[i, j]),
                     "class_name": CLASS_NAMES[int(klass[i, j])]})
    return MapResult(spec, spec.x, spec.y, klass, amp, tf, a0, rows, n_computed=len(todo),
                     n_cached=len(cells) - len(todo), wall_time=time.perf_counter() - start,
                     compute_time=compute)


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
    lines.append("  us per step: " + ", ".join(f"dt {k}: {v:.2f}" for k, v in res["us_per_step"].items()))
    return "\n".join(lines)


def map_vs_exact(n: int, dt: float, out_dir, t_end: float = 200.0) -> dict:
    """The MuJoCo map and exact's on the same n x n grid; their disagreement and timings."""
    spec_m = MapSpec(PLANES[0], "exact", n=n, t_end=t_end)
    load0 = load_average()
    cpu0 = os.times()
    t0 = time.perf_counter()
    mj = run_engine_map(spec_m, out_dir, dt, progress=lambda d, t, s: print(
        f"  mujoco cells {d}/{t} in {s:.0f} s", file=sys.stderr, flush=True))
    t_mj = time.perf_counter() - t0
    cpu1 = os.times()
    ex = run_map(spec_m, out_dir)
    t_ex = time.perf_counter() - t0 - t_mj
    dis = disagreement(mj, ex)
    return {"n": n, "t_end": t_end, "dt": dt, "cells": n * n,
            "mujoco": {"wall_s": t_mj, "cpu_s": (cpu1.user - cpu0.user) + (cpu1.system - cpu0.system),
                       "computed": mj.n_computed, "cached": mj.n_cached,
                       "compute_s": mj.compute_time,
                       "us_per_step": (1e6 * mj.compute_time / (mj.n_computed * t_end / dt)
                                       if mj.n_computed else None),
                       "fractions": mj.fractions()},
            "exact": {"wall_s": t_ex, "computed": ex.n_computed, "fractions": ex.fractions()},
            "disagreement": dis, "load_average_start": load0, "load_average_end": load_average()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m crossval.postflutter.engine_map")
    ap.add_argument("what", choices=("ladder", "map"))
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--dt", type=float, default=DEFAULT_DT)
    ap.add_argument("--t-end", type=float, default=200.0)
    ap.add_argument("--out", default="reports/maps-engines")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.what == "ladder":
        res = step_ladder(a.t_end)
        print(json.dumps(res, indent=1) if a.json else format_ladder(res))
        return 0
    res = map_vs_exact(a.n, a.dt, a.out, a.t_end)
    print(json.dumps(res, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
