"""Engines on the dynamic stability maps: a spread of cells, each engine against ``exact``.

Cells (``pick_cells``): from a finished ``exact`` map, at least ``n_cells`` cells, half on
boundaries (a 4-neighbour of another class) and half inside a region (all 4-neighbours of
the same class), spread over every class present, deterministic (seeded).

At each cell every engine of ``models.engines.ENGINES`` runs twice, at its map step and at
the coarse step of the refinement (fixed step: ``max(default_dt, MAP_ENGINE_DT)`` and 2x that;
adaptive: ``max(default_rtol, MAP_ENGINE_RTOL)`` and 100x), over the map's run length with
the map's bound. The fine run's class and late-window amplitude are compared with ``exact``
(DOP853 at rtol 1e-11 at the same cell, sampled on the engine's own output grid: the
parabola-refined window maximum moves by ~1e-7 rad between a 0.01-s and a 1e-3-s grid, more
than the finest engines' bars, so both sides are sampled alike); the engine's error bar
there is |A_fine - A_coarse|.
The map steps are coarser than the engines' suite defaults (a 200-s run at dt = 1e-4 costs
about a minute per engine and cell); the error bar says what that costs in accuracy.

The cells run as part of the ``[map]`` suite study (its ``engine_cells = N``; ``crossval run
SUITE``), which stores their rows in its result.
"""

from __future__ import annotations

import functools
import json
import time
from pathlib import Path

import numpy as np

from crossval.postflutter.maps import CLASS_NAMES, MapResult, MapSpec, classify
from crossval.postflutter.runs import DT_OUT, measure, run_long, run_long_batch
from models.column import ColumnState
from models.trajectory import atomic_write

MAP_ENGINE_DT = 1e-3
MAP_ENGINE_RTOL = 1e-8
EXACT_RTOL = 1e-11
#: exact's own error bar: |A(EXACT_RTOL) - A(EXACT_REFINE x EXACT_RTOL)|. Below ~1.1 F_fl
#: it is ~1e-8 relative (a converged torus); at 1.2 F_fl the motion is chaotic and the
#: late-window maximum moves by ~1 % between any two tolerances (rtol 1e-9 ... 1e-13), so a
#: reference at one rtol is one sample of a spread, and that spread is part of the comparison
EXACT_REFINE = 100.0
#: s, the grid exact is computed on: every engine's output grid is a multiple of it
EXACT_DT = 1e-3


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


def output_dt(settings: dict) -> float:
    """s, the output grid of an engine run with ``run_long`` settings ``settings``."""
    return float(settings.get("dt", DT_OUT))


def subsample(traj, dt: float, base: float = EXACT_DT):
    """``traj`` (on the grid of step ``base``, default EXACT_DT) on the coarser grid of step
    ``dt`` (a multiple)."""
    from dataclasses import replace
    k = int(round(dt / base))
    if k < 1 or abs(k * base - dt) > 1e-9 * dt:
        raise ValueError(f"output dt {dt:g} s is not a multiple of the base grid {base:g} s")
    return replace(traj, t=traj.t[::k], q=traj.q[::k], qdot=traj.qdot[::k])


def engine_grids(names) -> list[float]:
    """The distinct output steps (s) of the fine runs of engines ``names``."""
    return sorted({output_dt(map_settings(n)[0]) for n in names if n != "exact"})


def exact_on_grids(params, y0s, t_end: float, grids, window=None,
                   base: float = EXACT_DT) -> list[dict]:
    """exact at each (params, y0) (DOP853 at EXACT_RTOL on the grid of step ``base``, default
    EXACT_DT, and at EXACT_REFINE x EXACT_RTOL for its error bar), measured over ``window``
    (default the late window of [0, t_end]) on each output step of ``grids`` (multiples of
    ``base``): per member {"record": measures on the base grid, "amp_by_grid": {dt: [A1, A2]
    | None}, "bar_by_grid": {dt: [|dA1|, |dA2|] | None}} (dt keys formatted with :g)."""
    runs = [run_long_batch("exact", params, y0s, t_end, dt=base, rtol=rt, atol=rt * 1e-2)
            for rt in (EXACT_RTOL, EXACT_REFINE * EXACT_RTOL)]
    out = []
    for tr, tc in zip(*runs):
        rec = _record(measure(tr, window, t_end=t_end))
        amp, bar = {}, {}
        for dt in grids:
            a = _record(measure(subsample(tr, dt, base), window, t_end=t_end))
            b = _record(measure(subsample(tc, dt, base), window, t_end=t_end))
            ok = a["amp_q1"] is not None
            amp[f"{dt:g}"] = [a["amp_q1"], a["amp_q2"]] if ok else None
            bar[f"{dt:g}"] = ([abs(b["amp_q1"] - a["amp_q1"]), abs(b["amp_q2"] - a["amp_q2"])]
                              if ok and b["amp_q1"] is not None else None)
        out.append({"record": rec, "amp_by_grid": amp, "bar_by_grid": bar})
    return out


def _record(m) -> dict:
    amp = m.amplitude if m.ok else None
    return {"status": m.status, "t_fail": m.t_fail,
            "amp_q1": None if amp is None else float(amp[0]),
            "amp_q2": None if amp is None else float(amp[1]),
            "low_q1": m.band_q1.low if m.ok else None, "spectrum": m.spectrum}


def _one(args):
    name, spec_content, x, y, i, j, grids = args
    spec = MapSpec(**{k: (tuple(v) if isinstance(v, list) else v)
                      for k, v in spec_content.items() if k != "base"})
    params, y0 = spec.cell_inputs(x, y)
    state0 = ColumnState(q=(y0[0], y0[1]), qdot=(y0[2], y0[3]))
    a0 = float(np.max(np.abs(y0[:2])))
    t0 = time.perf_counter()
    if name == "exact":
        ex = exact_on_grids(params, [y0], spec.t_end, grids)[0]
        rec = ex["record"]
        return {"engine": name, "i": i, "j": j, "x": x, "y": y, "a0": a0, **rec,
                "class": classify(rec, a0), "amp_by_grid": ex["amp_by_grid"],
                "bar_by_grid": ex["bar_by_grid"], "dt_out": EXACT_DT,
                "wall": time.perf_counter() - t0}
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
            "err_bar_q2": None if err is None else err[1], "dt_out": output_dt(fine_kw),
            "settings": {"fine": fine_kw, "coarse": coarse_kw},
            "wall": time.perf_counter() - t0}


def compare(rows: list[dict]) -> dict:
    """Per engine: cells, class agreements with exact, amplitude agreements within the
    engine's bar (strict) and within the engine's bar plus exact's own (``EXACT_REFINE``)."""
    exact = {(r["i"], r["j"]): r for r in rows if r["engine"] == "exact"}
    out = {}
    for name in sorted({r["engine"] for r in rows} - {"exact"}):
        sel = [r for r in rows if r["engine"] == name]
        same_class = amp_ok = both_ok = comb_ok = 0
        bars = []
        for r in sel:
            e = exact[(r["i"], r["j"])]
            r["exact_class"] = e["class"]
            r["class_agrees"] = r["class"] == e["class"]
            same_class += r["class_agrees"]
            grid = f"{r.get('dt_out', DT_OUT):g}"
            ea = (e.get("amp_by_grid") or {}).get(grid)
            eb = (e.get("bar_by_grid") or {}).get(grid) or [0.0, 0.0]
            if ea is None and e["amp_q1"] is not None:     # rows without per-grid amplitudes
                ea = [e["amp_q1"], e["amp_q2"]]
            if r["amp_q1"] is not None and ea is not None and r["err_bar_q1"] is not None:
                both_ok += 1
                d = [abs(r["amp_q1"] - ea[0]), abs(r["amp_q2"] - ea[1])]
                r["amp_err_q1"], r["amp_err_q2"] = d
                r["amp_within_bar"] = d[0] <= r["err_bar_q1"] and d[1] <= r["err_bar_q2"]
                amp_ok += r["amp_within_bar"]
                r["exact_bar_q1"], r["exact_bar_q2"] = eb
                r["amp_within_combined_bar"] = (d[0] <= r["err_bar_q1"] + eb[0]
                                                and d[1] <= r["err_bar_q2"] + eb[1])
                comb_ok += r["amp_within_combined_bar"]
                bars.append(r["err_bar_q1"] / max(e["amp_q1"], 1e-300))
        out[name] = {"cells": len(sel), "class_agrees": same_class, "both_bounded": both_ok,
                     "amplitude_within_error_bar": amp_ok,
                     "amplitude_within_combined_bar": comb_ok,
                     "median_rel_error_bar_q1": float(np.median(bars)) if bars else None,
                     "settings": sel[0].get("settings") if sel else None}
    return out


@functools.lru_cache(maxsize=1)
def task_identity() -> tuple:
    """The code an engine cell depends on: the engines and models (``crossval.distributed.
    code_identity``) and the map cells' measures (``maps.process_identity``)."""
    from crossval.distributed import code_identity
    from crossval.postflutter.maps import process_identity
    return code_identity(), process_identity()


def run_engine_cells(exact_map: MapResult, out_dir: str | Path, *, n_cells: int = 30,
                     engines=None, jobs: int = 1, verbose: int = 0, scheduler=None) -> dict:
    """Every engine (default: the registry) on ``pick_cells(exact_map)``; writes
    ``engine_cells.json`` (rows + per-engine comparison) into ``out_dir``. The runs are
    tasks over ``jobs`` local processes, or on the Dask cluster ``scheduler``
    (``crossval.executor.map_tasks``)."""
    from crossval.executor import map_tasks
    from crossval.postflutter.maps import executor_provenance, load_average
    from models.engines import ENGINES

    names = ["exact"] + list(engines or ENGINES)
    cells = pick_cells(exact_map, n_cells)
    content = {k: v for k, v in exact_map.spec.content().items() if k != "base"}
    grids = engine_grids(names)
    tasks = [(name, content, float(exact_map.x[i]), float(exact_map.y[j]), i, j, grids)
             for name in names for i, j in cells]
    start, load0 = time.perf_counter(), load_average()
    rows = map_tasks(_one, tasks, jobs=jobs, scheduler=scheduler, name="engine-cell",
                     identity=task_identity, verbose=verbose)
    summary = {"plane": exact_map.spec.plane, "map": content, "cells": cells,
               "classes": CLASS_NAMES, "comparison": compare(rows), "rows": rows,
               "exact": {"rtol": EXACT_RTOL, "atol": EXACT_RTOL * 1e-2, "dt_out": EXACT_DT,
                         "bar_rtol": EXACT_REFINE * EXACT_RTOL, "sampled_on": grids},
               "provenance": provenance(),
               "executor": (executor_provenance(scheduler) if scheduler is not None
                            else {"backend": "joblib" if jobs != 1 else "serial", "jobs": jobs}),
               "wall_time": time.perf_counter() - start, "load_average_start": load0,
               "load_average_end": load_average()}
    exact_sensitivity(summary)
    write_cells(summary, out_dir)
    return summary


#: tolerances of exact's sensitivity check at every cell (``exact_sensitivity``)
SENSITIVITY_RTOLS = (1e-9, 1e-10, 1e-11, 1e-12, 1e-13)


def exact_sensitivity(doc: dict) -> dict:
    """exact at every cell of an engine_cells document at each of SENSITIVITY_RTOLS: its
    class, t_fail and amplitude per tolerance (the amplitude on every engine output grid,
    sampled alike), and per engine how many cells agree with exact at SOME tolerance (class
    among exact's classes; amplitude of q1 within exact's range on the engine's grid widened
    by the engine's own bar). Where exact's class or amplitude moves with its own
    tolerance the motion is chaotic (or a chaotic transient that escapes late), and an
    engine can only be asked to land inside that spread. Adds ``sensitivity`` to ``doc``."""
    spec = MapSpec(**{k: (tuple(v) if isinstance(v, list) else v)
                      for k, v in doc["map"].items() if k != "base"})
    cells = [tuple(c) for c in doc["cells"]]
    rows = {(r["i"], r["j"]): r for r in doc["rows"] if r["engine"] == "exact"}
    inputs = [spec.cell_inputs(rows[c]["x"], rows[c]["y"]) for c in cells]
    grids = sorted({float(r.get("dt_out", DT_OUT)) for r in doc["rows"] if r["engine"] != "exact"})
    per_cell = {f"{i},{j}": {"classes": [], "t_fail": [], "amp_q1": [],
                             "amp_q1_by_grid": {f"{g:g}": [] for g in grids}} for i, j in cells}
    for rt in SENSITIVITY_RTOLS:
        trs = run_long_batch("exact", [p for p, _ in inputs], [y for _, y in inputs],
                             spec.t_end, dt=EXACT_DT, rtol=rt, atol=rt * 1e-2)
        for (i, j), (_, y0), tr in zip(cells, inputs, trs):
            rec = _record(measure(tr, t_end=spec.t_end))
            c = per_cell[f"{i},{j}"]
            c["classes"].append(classify(rec, float(np.max(np.abs(y0[:2])))))
            c["t_fail"].append(rec["t_fail"])
            c["amp_q1"].append(rec["amp_q1"])
            for g in grids:
                c["amp_q1_by_grid"][f"{g:g}"].append(
                    _record(measure(subsample(tr, g), t_end=spec.t_end))["amp_q1"])
    for c in per_cell.values():
        c["class_moves"] = len(set(c["classes"])) > 1
        a = [v for v in c["amp_q1"] if v is not None]
        c["amp_q1_range"] = [min(a), max(a)] if a else None
        c["amp_q1_range_by_grid"] = {}
        for g, vals in c.pop("amp_q1_by_grid").items():
            a = [v for v in vals if v is not None]
            c["amp_q1_range_by_grid"][g] = [min(a), max(a)] if a else None
    agree = {}
    for name in doc["comparison"]:
        n_cls = n_amp = n_both = 0
        for r in doc["rows"]:
            if r["engine"] != name:
                continue
            c = per_cell[f"{r['i']},{r['j']}"]
            r["class_within_exact_spread"] = r["class"] in c["classes"]
            n_cls += r["class_within_exact_spread"]
            rng = c["amp_q1_range_by_grid"].get(f"{r.get('dt_out', DT_OUT):g}")
            bar = r.get("err_bar_q1")
            if r["amp_q1"] is not None and rng is not None and bar is not None:
                n_both += 1
                r["amp_within_exact_spread"] = rng[0] - bar <= r["amp_q1"] <= rng[1] + bar
                n_amp += r["amp_within_exact_spread"]
        agree[name] = {"class_within_exact_spread": n_cls, "compared_amplitudes": n_both,
                       "amp_q1_within_exact_spread": n_amp}
    doc["sensitivity"] = {"rtols": list(SENSITIVITY_RTOLS), "provenance": provenance(),
                          "cells": per_cell,
                          "cells_where_exact_class_moves": sum(c["class_moves"]
                                                               for c in per_cell.values()),
                          "engines": agree}
    return doc


def write_cells(doc: dict, out_dir: str | Path) -> Path:
    text = json.dumps(doc, indent=1, default=float)
    path = Path(out_dir) / "engine_cells.json"
    atomic_write(path, lambda fh: fh.write(text + "\n"))
    return path


def provenance() -> dict:
    """When, at which commit and with which code and packages the cells were run."""
    from datetime import datetime, timezone

    from crossval.postflutter.cells import code_identity
    from crossval.provenance import git_commit
    ident = code_identity()
    return {"created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "git_commit": git_commit(), "code_fingerprint": ident["code"],
            "versions": ident["versions"]}
