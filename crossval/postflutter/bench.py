"""Benchmark of the dynamic stability maps: wall time per cell at 25^2, 50^2 and 100^2 cells.

A benchmark, not a test: it prints each size's time per cell and its ratio to the smallest
size measured in the same run (flat = the batch path scales with the number of cells), the
100^2 total against the issue's target (< 45 s of 200-s runs on this 2-core machine with all
cores), and the load average before and after (the machine is shared).

    crossval bench maps [--quick] [--json] [--out FILE]     # bench_maps, format_maps
"""

from __future__ import annotations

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


#: the map sizes of ``crossval bench maps`` (``--quick``: the small ones, 50-s cells)
SIZES, SIZES_QUICK = (25, 50, 100), (10, 25)
T_END, T_END_QUICK = 200.0, 50.0


def bench_maps(quick: bool = False, model: str = "exact", plane: str = "load-amplitude") -> dict:
    """``crossval bench maps``: ``map_timings`` over the sizes and ``cache_timing``, with the
    load average (a JSON-able dict)."""
    import os
    t_end = T_END_QUICK if quick else T_END
    out = {"load_average": list(os.getloadavg()), "cpu_count": os.cpu_count(), "quick": quick}
    out.update(map_timings(SIZES_QUICK if quick else SIZES, model, plane, t_end))
    out["cache"] = cache_timing(n=SIZES_QUICK[0] if quick else 25, model=model, plane=plane,
                                t_end=t_end)
    out["load_average_end"] = list(os.getloadavg())
    return out


def format_maps(res: dict) -> str:
    """The text ``crossval bench maps`` prints."""
    lines = [f"crossval bench maps: {res['model']}, {res['plane']}, {res['t_end']:g}-s cells, "
             f"{res['workers']} threads (load average {res['load_average'][0]:.2f} -> "
             f"{res['load_average_end'][0]:.2f}; compare within this run)"]
    for r in res["rows"]:
        lines.append(f"  {r['n']:>4}^2 = {r['cells']:>6} cells: {r['wall_s']:8.2f} s, "
                     f"{r['per_cell_ms']:7.2f} ms/cell (x{r['per_cell_ratio']:.2f} of the "
                     f"smallest), load {r['load_average_before']} -> {r['load_average_after']}")
    if "meets_target" in res:
        lines.append(f"  100^2 target < {TARGET_100_S:g} s on 2 cores: "
                     f"{'met' if res['meets_target'] else 'NOT met'}")
    c = res["cache"]
    verdict = "met" if c["ratio"] >= TARGET_CACHE_RATIO else "NOT met"
    lines.append(f"  cached rerun of {c['cells']} cells of {c['t_end']:g} s: {c['first_s']:.3f} s "
                 f"first, {c['cached_s']:.4f} s cached ({c['n_cached']} read): x{c['ratio']:.0f}; "
                 f"target >= {TARGET_CACHE_RATIO:g}x: {verdict}")
    return "\n".join(lines)
