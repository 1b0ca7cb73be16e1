"""Benchmark of the dynamic stability maps: wall time per cell at 25^2, 50^2 and 100^2 cells.

A benchmark, not a test: it prints each size's time per cell and its ratio to the smallest
size measured in the same run (flat = the batch path scales with the number of cells), the
100^2 total against the issue's target (< 45 s of 200-s runs on this 2-core machine with all
cores), and the load average before and after (the machine is shared).

    python -m crossval.postflutter.bench [--sizes 25,50,100] [--model exact] [--t-end 200]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

TARGET_100_S = 45.0
TARGET_CACHE_RATIO = 20.0   # a cached rerun of a map at least 20x faster than its first run


def _warm_up(model: str, plane: str) -> None:
    """Compile before timing: the map path on a tiny map, and the kernel specialized on the
    model's terms that every chunk of 500 cells x 200 s uses (3-4 s, once per process)."""
    from crossval.postflutter.maps import MapSpec, run_map
    from reference.batch import integrate_batch

    run_map(MapSpec(plane, model, n=2, t_end=1.0), tempfile.mkdtemp())
    spec = MapSpec(plane, model)
    params, y0 = spec.cell_inputs(float(spec.x[0]), float(spec.y[0]))
    integrate_batch(model, params, [y0], [0.0, 1.0], specialize=True)


def map_timings(sizes=(25, 50, 100), model: str = "exact", plane: str = "load-amplitude",
                t_end: float = 200.0) -> dict:
    from crossval.postflutter.maps import MapSpec, load_average, run_map
    from reference.batch import available_workers

    rows = []
    _warm_up(model, plane)
    for n in sizes:
        load0 = load_average()
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            r = run_map(MapSpec(plane, model, n=n, t_end=t_end), d, force=True)
            wall = time.perf_counter() - t0
        rows.append({"n": n, "cells": n * n, "wall_s": wall, "compute_s": r.compute_time,
                     "per_cell_ms": 1e3 * wall / (n * n), "load_average_before": load0,
                     "load_average_after": load_average()})
    base = rows[0]["per_cell_ms"]
    for row in rows:
        row["per_cell_ratio"] = row["per_cell_ms"] / base
    out = {"model": model, "plane": plane, "t_end": t_end, "workers": available_workers(),
           "rows": rows, "target_100_s": TARGET_100_S}
    big = [r for r in rows if r["n"] == 100]
    if big:
        out["meets_target"] = big[0]["wall_s"] < TARGET_100_S
    return out


def cache_timing(n: int = 25, model: str = "exact", plane: str = "load-amplitude",
                 t_end: float = 200.0) -> dict:
    """A first map run against its cached rerun, in the same process: the ratio of the two."""
    from crossval.postflutter.maps import MapSpec, run_map

    _warm_up(model, plane)
    with tempfile.TemporaryDirectory() as d:
        spec = MapSpec(plane, model, n=n, t_end=t_end)
        t0 = time.perf_counter()
        run_map(spec, d)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        again = run_map(spec, d)
        cached = time.perf_counter() - t0
    return {"cells": n * n, "t_end": t_end, "first_s": first, "cached_s": cached,
            "ratio": first / cached, "n_cached": again.n_cached}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m crossval.postflutter.bench")
    ap.add_argument("--sizes", default="25,50,100")
    ap.add_argument("--model", default="exact")
    ap.add_argument("--plane", default="load-amplitude")
    ap.add_argument("--t-end", type=float, default=200.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    res = map_timings(tuple(int(s) for s in a.sizes.split(",")), a.model, a.plane, a.t_end)
    res["cache"] = cache_timing(model=a.model, plane=a.plane)
    if a.json:
        print(json.dumps(res, indent=1))
    else:
        print(f"maps of {a.model}, {a.plane}, {a.t_end:g}-s cells, {res['workers']} threads")
        for r in res["rows"]:
            print(f"  {r['n']:>4}^2 = {r['cells']:>6} cells: {r['wall_s']:8.2f} s, "
                  f"{r['per_cell_ms']:7.2f} ms/cell (x{r['per_cell_ratio']:.2f} of the smallest), "
                  f"load {r['load_average_before']} -> {r['load_average_after']}")
        if "meets_target" in res:
            print(f"  100^2 target < {TARGET_100_S:g} s: {'met' if res['meets_target'] else 'NOT met'}")
        c = res["cache"]
        verdict = "met" if c["ratio"] >= TARGET_CACHE_RATIO else "NOT met"
        print(f"  cached rerun of {c['cells']} cells of {c['t_end']:g} s: {c['first_s']:.3f} s "
              f"first, {c['cached_s']:.4f} s cached ({c['n_cached']} read): x{c['ratio']:.0f}; "
              f"target >= {TARGET_CACHE_RATIO:g}x: {verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
