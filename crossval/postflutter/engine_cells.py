"""Engines on the dynamic stability maps: a spread of cells, each engine against ``exact``.

Cells (``pick_cells``): from a finished ``exact`` map, at least ``n_cells`` cells, half on
boundaries (a 4-neighbour of another class) and half inside a region (all 4-neighbours of
the same class), spread over every class present, deterministic (seeded).

At each cell every engine of ``models.engines.ENGINES`` runs twice, at its map step and at
the coarse step of the refinement (fixed step: ``max(default_dt, MAP_ENGINE_DT)`` and 2x that;
adaptive: ``max(default_rtol, MAP_ENGINE_RTOL)`` and 100x), over the map's run length with
the map's bound. The fine run's class and late-window amplitude are compared with ``exact``
(DOP853 at rtol 1e-11 at the same cell); the engine's error bar there is |A_fine - A_coarse|.
The map steps are coarser than the engines' suite defaults (a 200-s run at dt = 1e-4 costs
about a minute per engine and cell); the error bar says what that costs in accuracy.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from crossval.postflutter.maps import CLASS_NAMES, MapResult, MapSpec, classify
from crossval.postflutter.runs import run_long
from models.column import ColumnState
from models.trajectory import atomic_write

MAP_ENGINE_DT = 1e-3
MAP_ENGINE_RTOL = 1e-8
EXACT_RTOL = 1e-11


def pick_cells(result: MapResult, n_cells: int = 30, seed: int = 0) -> list[tuple[int, int]]:
    """(i, j) indices of ``n_cells`` cells: half on class boundaries, half inside regions,
    each half split evenly over the classes present (as far as the cells exist)."""
    k = result.klass
    n = k.shape[0]
    pad = np.pad(k, 1, mode="edge")
    same = ((pad[:-2, 1:-1] == k) & (pad[2:, 1:-1] == k) & (pad[1:-1, :-2] == k)
            & (pad[1:-1, 2:] == k))
    rng = np.random.default_rng(seed)
    picked: list[tuple[int, int]] = []
    classes = sorted(set(k.ravel().tolist()))
    for inside, share in ((False, n_cells // 2), (True, n_cells - n_cells // 2)):
        per = max(1, -(-share // len(classes)))
        for c in classes:
            idx = np.argwhere((k == c) & (same == inside))
            if len(idx):
                take = rng.choice(len(idx), size=min(per, len(idx)), replace=False)
                picked += [tuple(map(int, idx[t])) for t in take]
    # top up from anywhere (a map with few boundary cells) to reach n_cells
    rest = [tuple(map(int, ij)) for ij in np.argwhere(np.ones_like(k, dtype=bool))
            if tuple(map(int, ij)) not in picked]
    rng.shuffle(rest)
    picked += rest[:max(0, n_cells - len(picked))]
    return sorted(set(picked))[: max(n_cells, len(set(picked)))] if n else []


def map_settings(name: str) -> tuple[dict, dict]:
    """(fine, coarse) ``run_long`` settings of engine ``name`` on the maps."""
    from models.engines import get_engine

    cls = get_engine(name)
    if cls.step_kind == "fixed":
        dt = max(cls.default_dt, MAP_ENGINE_DT)
        return {"dt": dt}, {"dt": 2.0 * dt}
    rtol = max(cls.default_rtol, MAP_ENGINE_RTOL)
    return {"rtol": rtol}, {"rtol": 100.0 * rtol}


def _record(m) -> dict:
    amp = m.amplitude if m.ok else None
    return {"status": m.status, "t_fail": m.t_fail,
            "amp_q1": None if amp is None else float(amp[0]),
            "amp_q2": None if amp is None else float(amp[1])}


def _one(args):
    name, spec_content, x, y, i, j = args
    spec = MapSpec(**{k: (tuple(v) if isinstance(v, list) else v)
                      for k, v in spec_content.items() if k != "base"})
    params, y0 = spec.cell_inputs(x, y)
    state0 = ColumnState(q=(y0[0], y0[1]), qdot=(y0[2], y0[3]))
    a0 = float(np.max(np.abs(y0[:2])))
    t0 = time.perf_counter()
    if name == "exact":
        _, m = run_long("exact", params, state0, spec.t_end, rtol=EXACT_RTOL, atol=EXACT_RTOL * 1e-2)
        rec = _record(m)
        return {"engine": name, "i": i, "j": j, "x": x, "y": y, "a0": a0, **rec,
                "class": classify(rec, a0), "wall": time.perf_counter() - t0}
    fine_kw, coarse_kw = map_settings(name)
    _, fine = run_long(name, params, state0, spec.t_end, **fine_kw)
    _, coarse = run_long(name, params, state0, spec.t_end, **coarse_kw)
    rec, rc = _record(fine), _record(coarse)
    err = None
    if fine.ok and coarse.ok:
        err = [abs(rc["amp_q1"] - rec["amp_q1"]), abs(rc["amp_q2"] - rec["amp_q2"])]
    return {"engine": name, "i": i, "j": j, "x": x, "y": y, "a0": a0, **rec,
            "class": classify(rec, a0), "coarse_status": rc["status"],
            "coarse_class": classify(rc, a0), "err_bar_q1": None if err is None else err[0],
            "err_bar_q2": None if err is None else err[1], "settings": {"fine": fine_kw,
                                                                        "coarse": coarse_kw},
            "wall": time.perf_counter() - t0}


def compare(rows: list[dict]) -> dict:
    """Per engine: cells, class agreements with exact, amplitude agreements within the bar."""
    exact = {(r["i"], r["j"]): r for r in rows if r["engine"] == "exact"}
    out = {}
    for name in sorted({r["engine"] for r in rows} - {"exact"}):
        sel = [r for r in rows if r["engine"] == name]
        same_class = amp_ok = both_ok = 0
        bars = []
        for r in sel:
            e = exact[(r["i"], r["j"])]
            r["exact_class"] = e["class"]
            r["class_agrees"] = r["class"] == e["class"]
            same_class += r["class_agrees"]
            if r["amp_q1"] is not None and e["amp_q1"] is not None and r["err_bar_q1"] is not None:
                both_ok += 1
                d = [abs(r["amp_q1"] - e["amp_q1"]), abs(r["amp_q2"] - e["amp_q2"])]
                r["amp_err_q1"], r["amp_err_q2"] = d
                r["amp_within_bar"] = d[0] <= r["err_bar_q1"] and d[1] <= r["err_bar_q2"]
                amp_ok += r["amp_within_bar"]
                bars.append(r["err_bar_q1"] / max(e["amp_q1"], 1e-300))
        out[name] = {"cells": len(sel), "class_agrees": same_class, "both_bounded": both_ok,
                     "amplitude_within_error_bar": amp_ok,
                     "median_rel_error_bar_q1": float(np.median(bars)) if bars else None,
                     "settings": sel[0].get("settings") if sel else None}
    return out


def run_engine_cells(exact_map: MapResult, out_dir: str | Path, *, n_cells: int = 30,
                     engines=None, jobs: int = 1) -> dict:
    """Every engine (default: the registry) on ``pick_cells(exact_map)``; writes
    ``engine_cells.json`` (rows + per-engine comparison) into ``out_dir``."""
    from joblib import Parallel, delayed

    from crossval.postflutter.maps import load_average
    from models.engines import ENGINES

    names = ["exact"] + list(engines or ENGINES)
    cells = pick_cells(exact_map, n_cells)
    content = {k: v for k, v in exact_map.spec.content().items() if k != "base"}
    tasks = [(name, content, float(exact_map.x[i]), float(exact_map.y[j]), i, j)
             for name in names for i, j in cells]
    start, load0 = time.perf_counter(), load_average()
    rows = Parallel(n_jobs=jobs)(delayed(_one)(t) for t in tasks)
    summary = {"plane": exact_map.spec.plane, "map": content, "cells": cells,
               "classes": CLASS_NAMES, "comparison": compare(rows), "rows": rows,
               "wall_time": time.perf_counter() - start, "load_average_start": load0,
               "load_average_end": load_average()}
    text = json.dumps(summary, indent=1, default=float)
    atomic_write(Path(out_dir) / "engine_cells.json", lambda fh: fh.write(text + "\n"))
    return summary
