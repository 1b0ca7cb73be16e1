"""The post-flutter study's computations: long runs of the models and engines beyond flutter.

The suite study ``[postflutter]`` (``crossval.studies.postflutter``: its config, typed
result and run function) calls these with its grid ``cfg`` (a ``PostflutterConfig``) and
the suite's column ``base``:

* analytic models (``cfg.models``): the whole grid -- F = load ratio x F_fl of each column,
  self-weight g on and off, at rest at (a0, a0) for each a0 of ``cfg.amplitudes`` -- through
  the batch path (``analytic_rows``);
* engines (``cfg.engines``): a0 = ``cfg.engine_a0`` at every load and g, each at its map step
  and at that refinement's coarse step (``engine_cells.map_settings``: fixed step
  max(default, 1e-3 s) and 2x; adaptive rtol max(default, 1e-8) and 100x), so that every
  engine amplitude carries its error bar; each compared with exact (DOP853 rtol 1e-11)
  sampled on the engine's own output grid (``engine_cells.subsample``: the window maximum
  depends on the grid by ~1e-7 rad, more than the finest bars) (``engine_items``,
  ``engine_rows``);
* the engines at their suite-default steps (``runs.refinement_settings``: ~1 min per 200-s
  run for the dt = 1e-4 engines, 20x the map steps) at a few loads (``default_step_items``);
* one engine's step ladder at one load (``ladder_items``, ``ladder_doc``);

the engine runs of all three as one pool of independent tasks (``run_pool``);
* ``summarize``: exponent fits, attracting tests, amplitude errors, engine error bars.

Every run is bounded by |q| <= pi (``runs.SWING_OVER``) and measured over the late window.
"""

from __future__ import annotations

import math
import time

import numpy as np

from crossval.postflutter.measures import Band, Window, attracting_test, fit_amplitude_exponent
from crossval.postflutter.runs import measure, refined_amplitude, run_long_batch
from models.column import DEFAULT_COLUMN, ColumnParams, ColumnState

#: tolerance of the attracting test: an attracting cycle's band is a line after the
#: transient (its edges agree to the peak sampling, ~1e-4); 5 % is far above that
ATTRACT_TOL = 0.05


def column(g: float, ratio: float, base: ColumnParams = DEFAULT_COLUMN) -> ColumnParams:
    """``base`` with self-weight ``g`` at F = ``ratio`` x its flutter load."""
    from reference.stability import flutter_load
    p = base.with_(g=g)
    return p.with_(F=ratio * flutter_load(p))


def _key(sim, g, ratio, a0=None) -> str:
    return f"{sim} g={g:g} F/F_fl={ratio:g}" + ("" if a0 is None else f" a0={a0:g}")


def run_row(sim, kind, g, ratio, a0, m, err=None, settings=None) -> dict:
    """One run's row (the fields of ``crossval.studies.postflutter.RunRecord``)."""
    d = m.as_dict()
    row = {"simulator": sim, "kind": kind, "g": g, "load_ratio": ratio, "dF": ratio - 1.0,
           "a0": a0, "status": m.status, "t_fail": m.t_fail, "window_t0": m.window.t0,
           "window_t1": m.window.t1, "settings": settings or {}}
    if m.ok:
        row.update(amp_q1=float(m.amplitude[0]), amp_q2=float(m.amplitude[1]),
                   low_q1=m.band_q1.low, high_q1=m.band_q1.high, depth_q1=m.band_q1.depth,
                   freq1=float(m.frequencies[0]) if len(m.frequencies) else None,
                   spectrum=m.spectrum, modulation=d["modulation"],
                   stationarity=d["stationarity"])
        if err is not None:
            row.update(err_bar_q1=float(err[0]), err_bar_q2=float(err[1]))
    return row


def analytic_rows(cfg, base: ColumnParams = DEFAULT_COLUMN) -> tuple[list[dict], dict]:
    """Every analytic model of ``cfg.models`` over the whole grid, and the portrait samples:
    name -> (t (n,), y (n, 4)) of the late window of each run of ``cfg.portraits`` at g =
    ``cfg.portrait_g``, keyed ``<model>_<load ratio>_<a0>``."""
    rows, portraits = [], {}
    window = Window(*cfg.window)
    cells = [(g, r, a) for g in cfg.g for r in cfg.load_ratios for a in cfg.amplitudes]
    wanted = {tuple(p) for p in cfg.portraits}
    for name in cfg.models:
        trs = run_long_batch(name, [column(g, r, base) for g, r, _ in cells],
                             [[a, a, 0.0, 0.0] for _, _, a in cells], cfg.t_end)
        for (g, r, a), tr in zip(cells, trs):
            m = measure(tr, window)
            rows.append(run_row(name, "model", g, r, a, m,
                                settings={"rtol": tr.settings.get("rtol")}))
            if g == cfg.portrait_g and (r, a) in wanted and m.ok:
                w = window.mask(tr.t)
                portraits[f"{name}_{r:g}_{a:g}"] = (tr.t[w], tr.y[w])
    return rows, portraits


def _engine_job(args):
    """One engine at one column at its (fine, coarse) settings: (RefinedAmplitude, wall s)."""
    name, p, a0, t_end, window, settings = args
    t0 = time.perf_counter()
    r = refined_amplitude(name, p, ColumnState(q=(a0, a0)), t_end, window=Window(*window),
                          settings=settings)
    return r, time.perf_counter() - t0


def _ladder_job(args):
    """One step of a ladder: (run measures, wall s)."""
    from crossval.postflutter.runs import run_long
    name, p, y0, t_end, window, kw = args
    t0 = time.perf_counter()
    _, m = run_long(name, p, ColumnState(q=(y0[0], y0[1]), qdot=(y0[2], y0[3])), t_end,
                    window=None if window is None else Window(*window), **kw)
    return m, time.perf_counter() - t0


def _task(item):
    kind, args = item
    return (_engine_job if kind == "pair" else _ladder_job)(args)


def run_pool(items, jobs: int = 1) -> list:
    """``[_task(item) for item in items]`` in item order, over ``jobs`` loky processes (its own
    pool, also when called inside a worker of the suite's executor; serial for one job).
    Every run is independent of where it runs: the results do not depend on ``jobs``."""
    items = list(items)
    if jobs <= 1 or len(items) <= 1:
        return [_task(item) for item in items]
    from joblib import Parallel, delayed, parallel_config
    with parallel_config(backend="loky", n_jobs=min(jobs, len(items))):
        return Parallel()(delayed(_task)(item) for item in items)


def exact_on_engine_grids(cfg, base: ColumnParams, keys, grids) -> dict:
    """(g, load ratio) -> ``engine_cells.exact_on_grids`` of exact at a0 = cfg.engine_a0 (its
    amplitude and its own error bar on each output grid of ``grids``, s), computed on the
    EXACT_DT grid, or on the finest of ``grids`` when that is finer."""
    from crossval.postflutter import engine_cells as ec

    a0 = cfg.engine_a0
    res = ec.exact_on_grids([column(g, r, base) for g, r in keys],
                            [[a0, a0, 0.0, 0.0]] * len(keys), cfg.t_end, grids,
                            window=Window(*cfg.window), base=min([ec.EXACT_DT, *grids]))
    return dict(zip(keys, res))


def _compare_with_exact(row: dict, err, exact: dict) -> None:
    """Add exact's amplitude on the row's output grid, its own bar, the relative error and
    bar of the row, and whether the row is within its bar (and within both bars)."""
    from crossval.postflutter.engine_cells import output_dt
    grid = f"{output_dt(row['settings']['fine']):g}"
    ea = exact["amp_by_grid"].get(grid)
    eb = exact["bar_by_grid"].get(grid)
    if ea is None:
        return
    row.update(exact_amp_q1=ea[0], exact_amp_q2=ea[1])
    if eb is not None:
        row.update(exact_err_bar_q1=eb[0], exact_err_bar_q2=eb[1])
    if row["status"] != "ok":
        return
    row["rel_err_q1"] = (row["amp_q1"] - ea[0]) / ea[0]
    if err is not None:
        row["rel_err_bar_q1"] = row["err_bar_q1"] / ea[0]
        d = (abs(row["amp_q1"] - ea[0]), abs(row["amp_q2"] - ea[1]))
        row["within_bar"] = bool(d[0] <= err[0] and d[1] <= err[1])
        if eb is not None:
            row["within_combined_bar"] = bool(d[0] <= err[0] + eb[0] and d[1] <= err[1] + eb[1])


def engine_items(cfg, base: ColumnParams = DEFAULT_COLUMN, *, loads=None, gs=None,
                 settings=None) -> tuple[list[tuple], list]:
    """(keys (engine, g, load ratio), pool items) of every engine of ``cfg.engines`` at every
    load of ``loads`` (default cfg.load_ratios) and g of ``gs`` (default cfg.g), a0 =
    cfg.engine_a0, at the (fine, coarse) settings ``settings(name)`` (default: the map steps,
    ``engine_cells.map_settings``)."""
    from crossval.postflutter.engine_cells import map_settings
    loads = cfg.load_ratios if loads is None else loads
    gs = cfg.g if gs is None else gs
    pick = settings or map_settings
    keys = [(name, g, r) for name in cfg.engines for g in gs for r in loads]
    return keys, [("pair", (n, column(g, r, base), cfg.engine_a0, cfg.t_end, cfg.window,
                            pick(n))) for n, g, r in keys]


def engine_rows(cfg, base: ColumnParams, keys, results) -> tuple[list[dict], dict]:
    """The rows of the engine run pairs ``results`` (``_engine_job``) at ``keys`` (engine, g,
    load ratio), each against exact on its own output grid; and the wall time (s) of each
    run pair."""
    from crossval.postflutter.engine_cells import output_dt
    grids = sorted({output_dt(r.settings["fine"]) for r, _ in results})
    exact = exact_on_engine_grids(cfg, base, list(dict.fromkeys((g, r) for _, g, r in keys)),
                                  grids)
    rows, walls = [], {}
    for (name, g, ratio), (r, wall) in zip(keys, results):
        err = r.error_bar if r.ok else None
        row = run_row(name, "engine", g, ratio, cfg.engine_a0, r.fine, err, r.settings)
        _compare_with_exact(row, err, exact[(g, ratio)])
        rows.append(row)
        walls[_key(name, g, ratio)] = wall
    return rows, walls


def default_step_items(cfg, base: ColumnParams = DEFAULT_COLUMN) -> tuple[list[tuple], list]:
    """``engine_items`` of the engines at their suite-default steps and that refinement's
    coarse step (``runs.refinement_settings``) at the loads ``cfg.default_step_loads``, g =
    ``cfg.default_step_g``: what the map steps' bars save costs."""
    from crossval.postflutter.runs import refinement_settings
    return engine_items(cfg, base, loads=cfg.default_step_loads, gs=(cfg.default_step_g,),
                        settings=refinement_settings)


def ladder_items(name: str, ratio: float, g: float, steps, t_end: float, a0: float = 0.01,
                 base: ColumnParams = DEFAULT_COLUMN, window=None,
                 cell: tuple[str, float, float] | None = None) -> tuple[dict, list]:
    """(the ladder's head, pool items of its steps): engine ``name`` at F = ratio F_fl
    (self-weight g), at rest at (a0, a0) -- or at the map cell ``cell`` = (plane, x, y) -- at
    each fixed step (or tolerance, adaptive engines) of ``steps``; ``window`` (t0, t1) s."""
    from models.engines import get_engine
    kind = get_engine(name).step_kind
    if cell is None:
        p, y = column(g, ratio, base), np.array([a0, a0, 0.0, 0.0])
    else:
        from crossval.postflutter.maps import MapSpec
        p, y = MapSpec(cell[0], "exact").cell_inputs(float(cell[1]), float(cell[2]))
    y0 = list(map(float, y))
    where = ({"load_ratio": ratio, "g": g, "a0": a0} if cell is None else
             {"cell": {"plane": cell[0], "x": cell[1], "y": cell[2]}})
    head = {"engine": name, **where, "params": p.as_dict(), "y0": y0, "t_end": t_end,
            "step_kind": kind, "_p": p, "_window": window}
    items = [("ladder", (name, p, y0, t_end, window,
                         {"dt": h} if kind == "fixed" else {"rtol": h})) for h in steps]
    return head, items


def ladder_doc(head: dict, steps, results, load_average_start=None,
               load_average_end=None) -> dict:
    """The ladder (the fields of ``crossval.studies.postflutter.Ladder``) from its head, its
    steps and their run results (``_ladder_job``): per step amplitude, lower band edge,
    spectrum, wall time and error against exact on the same output grid, and the observed
    order of the amplitude error between steps."""
    from crossval.postflutter import engine_cells as ec
    head = dict(head)
    p, window = head.pop("_p"), head.pop("_window")
    rows = []
    for h, (m, wall) in zip(steps, results):
        kw = {"dt": h} if head["step_kind"] == "fixed" else {"rtol": h}
        grid = ec.output_dt(kw)          # exact on the engine's own output grid
        ex = ec.exact_on_grids(p, [head["y0"]], head["t_end"], [grid],
                               window=None if window is None else Window(*window),
                               base=min(grid, ec.EXACT_DT))[0]
        ea = ex["amp_by_grid"][f"{grid:g}"]
        # exact escaped at this cell (ea None): no amplitude to compare with
        row = {"step": h, "status": m.status, "t_fail": m.t_fail, "wall_s": wall,
               "exact_amp_q1": ea[0] if ea else None, "exact_low_q1": ex["record"]["low_q1"]}
        if m.ok:
            row.update(amp_q1=float(m.amplitude[0]), amp_q2=float(m.amplitude[1]),
                       low_q1=m.band_q1.low, spectrum=m.spectrum,
                       rel_err_q1=float(m.amplitude[0]) / ea[0] - 1.0 if ea else None)
        rows.append(row)
    for a, b in zip(rows, rows[1:]):
        if a.get("rel_err_q1") and b.get("rel_err_q1"):
            b["observed_order"] = math.log(abs(a["rel_err_q1"] / b["rel_err_q1"])) / math.log(
                a["step"] / b["step"])
    return {**head, "rows": rows, "load_average_start": load_average_start,
            "load_average_end": load_average_end}


def step_ladder(name: str, ratio: float, g: float, steps, t_end: float,
                cell: tuple[str, float, float] | None = None, *, a0: float = 0.01,
                base: ColumnParams = DEFAULT_COLUMN, window=None, jobs: int = 1) -> dict:
    """One engine's step ladder (``ladder_items``, ``ladder_doc``) at a load or at the map
    cell ``cell``, its runs over ``jobs`` processes, with the load average before and after
    and the run's provenance (``engine_cells.provenance``)."""
    from crossval.postflutter.engine_cells import provenance
    from crossval.postflutter.maps import load_average
    load0 = load_average()
    head, items = ladder_items(name, ratio, g, steps, t_end, a0, base, window, cell)
    doc = ladder_doc(head, steps, run_pool(items, jobs), load0, load_average())
    return {**doc, "provenance": provenance()}


def summarize(rows: list[dict], cfg) -> dict:
    """Exponent fits, attracting tests, amplitude errors against exact, the engines' error
    bars and the runs that did not finish (the fields of ``PostflutterStudy``)."""
    ok = [r for r in rows if r["status"] == "ok"]
    fits = {}
    for sim in sorted({r["simulator"] for r in rows}):
        for g in cfg.g:
            a0 = cfg.amplitudes[0] if any(r["kind"] == "model" and r["simulator"] == sim
                                          for r in rows) else cfg.engine_a0
            pts = sorted((r["dF"], r["amp_q1"]) for r in ok
                         if r["simulator"] == sim and r["g"] == g and r["a0"] == a0)
            if len(pts) >= 2:
                f = fit_amplitude_exponent([p[0] for p in pts], [p[1] for p in pts])
                fits[f"{sim} g={g:g}"] = {**f.as_dict(), "a0": a0, "points": len(pts)}
    attract = {}
    for sim in sorted({r["simulator"] for r in rows if r["kind"] == "model"}):
        for g in cfg.g:
            for ratio in cfg.load_ratios:
                sel = [r for r in ok if r["simulator"] == sim and r["g"] == g
                       and r["load_ratio"] == ratio and r.get("low_q1") is not None]
                if len(sel) >= 2:
                    t = attracting_test([Band(r["low_q1"], r["high_q1"], 1) for r in sel],
                                        ATTRACT_TOL)
                    attract[_key(sim, g, ratio)] = t.as_dict()
    errors = {}
    exact = {(r["g"], r["load_ratio"], r["a0"]): r for r in ok if r["simulator"] == "exact"}
    for r in ok:
        if r["simulator"] == "exact":
            continue
        ref = exact.get((r["g"], r["load_ratio"], r["a0"]))
        if r.get("exact_amp_q1") is not None:          # exact on the engine's own grid
            ref = {"amp_q1": r["exact_amp_q1"], "amp_q2": r["exact_amp_q2"]}
        if ref is None:
            continue
        e = {"rel_err_q1": (r["amp_q1"] - ref["amp_q1"]) / ref["amp_q1"],
             "rel_err_q2": (r["amp_q2"] - ref["amp_q2"]) / ref["amp_q2"],
             "err_bar_q1": r.get("err_bar_q1"), "err_bar_q2": r.get("err_bar_q2")}
        if r["kind"] == "engine":
            e.update(within_bar=r.get("within_bar"),
                     within_combined_bar=r.get("within_combined_bar"),
                     exact_err_bar_q1=r.get("exact_err_bar_q1"))
        errors[_key(r["simulator"], r["g"], r["load_ratio"], r["a0"])] = e
    engines = {}
    for sim in sorted({r["simulator"] for r in rows if r["kind"] == "engine"}):
        sel = [r for r in rows if r["simulator"] == sim]
        good = [r for r in sel if r.get("within_bar") is not None]
        bars = [r["err_bar_q1"] / r["amp_q1"] for r in good]
        errs = [abs(r["amp_q1"] - r["exact_amp_q1"]) / r["exact_amp_q1"] for r in good]
        engines[sim] = {"runs": len(sel), "compared": len(good),
                        "within_bar": sum(bool(r["within_bar"]) for r in good),
                        "within_combined_bar": sum(bool(r.get("within_combined_bar"))
                                                   for r in good),
                        "rel_error_bar_q1": {"median": float(np.median(bars)) if bars else None,
                                             "max": float(np.max(bars)) if bars else None},
                        "rel_error_q1": {"median": float(np.median(errs)) if errs else None,
                                         "max": float(np.max(errs)) if errs else None},
                        "settings": sel[0]["settings"] if sel else None}
    failed = {_key(r["simulator"], r["g"], r["load_ratio"], r["a0"]):
              {"status": r["status"], "t_fail": r["t_fail"]} for r in rows if r["status"] != "ok"}
    return {"exponents": fits, "attracting": attract, "amplitude_errors": errors,
            "engine_error_bars": engines, "not_finished": failed}
