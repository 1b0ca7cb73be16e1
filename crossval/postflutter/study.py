"""The post-flutter study: long runs of every model and engine beyond flutter.

Grid: F = LOAD_RATIOS x F_fl (of each column), self-weight on and off, initial state at
rest at (a0, a0) with a0 in AMPLITUDES, T_END = 200 s, late window [100, 200] s
(``measures.late_window``), bound |q| <= pi (``runs.SWING_OVER``).

* analytic models (every entry of ``reference.models.MODELS``): the whole grid, through
  the batch path;
* engines (every entry of ``models.engines.ENGINES``): a0 = ENGINE_A0 at every load, self-
  weight on and off, each at its map step and at that refinement's coarse step
  (``engine_cells.map_settings``: fixed step max(default, 1e-3 s) and 2x; adaptive rtol
  max(default, 1e-8) and 100x), so that every engine amplitude carries its error bar. The
  suite-default steps (dt 1e-4) cost ~1 min per 200-s run and engine, 20x the map steps; the
  map steps' measured bars (in study.json, ``engine_error_bars``) say what that saves costs.
  Each engine amplitude is compared with exact (DOP853 rtol 1e-11) sampled on the engine's own
  output grid (``engine_cells.subsample``): the window maximum depends on the grid by ~1e-7
  rad, more than the finest bars.

Outputs (``run_study(out_dir)``, each file written atomically): ``runs.csv`` (one tidy row
per run), ``study.json`` (exponent fits, attracting tests, amplitude errors against exact,
timings with the load average) and ``portraits.npz`` (late-window samples of representative
runs for the phase portraits and Poincare sections of the report).

    python -m crossval.postflutter.study [--out reports/postflutter] [--jobs N] [--no-engines]
    python -m crossval.postflutter.study --ladder ENGINE [--load-ratio 1.05] [--g 9.81]
        [--dt 1e-3,5e-4,...]     # one engine's step ladder at one load -> ladder_<ENGINE>.json
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from pathlib import Path

import numpy as np

from crossval.postflutter.measures import attracting_test, fit_amplitude_exponent
from crossval.postflutter.runs import measure, refined_amplitude, run_long_batch
from models.column import DEFAULT_COLUMN, ColumnParams, ColumnState
from models.trajectory import atomic_write

LOAD_RATIOS = (1.01, 1.02, 1.05, 1.1, 1.2)
GRAVITY = (9.81, 0.0)
AMPLITUDES = (1e-3, 1e-2, 0.05, 0.2)
ENGINE_A0 = 1e-2
T_END = 200.0
#: tolerance of the attracting test: an attracting cycle's band is a line after the
#: transient (its edges agree to the peak sampling, ~1e-4); 5 % is far above that
ATTRACT_TOL = 0.05
#: representative runs for phase portraits and Poincare sections: (load ratio, a0), g on
PORTRAITS = ((1.05, 1e-2), (1.2, 1e-2))

COLUMNS = ("simulator", "kind", "g", "load_ratio", "dF", "a0", "status", "t_fail", "amp_q1",
           "amp_q2", "err_bar_q1", "err_bar_q2", "low_q1", "high_q1", "depth_q1",
           "freq1", "spectrum", "modulation", "stationarity", "window_t0", "window_t1",
           "settings", "exact_amp_q1", "exact_amp_q2", "exact_err_bar_q1",
           "exact_err_bar_q2", "within_bar", "within_combined_bar")


def column(g: float, ratio: float) -> ColumnParams:
    from reference.stability import flutter_load
    base = DEFAULT_COLUMN.with_(g=g)
    return base.with_(F=ratio * flutter_load(base))


def _row(sim, kind, g, ratio, a0, m, err=None, settings=None) -> dict:
    d = m.as_dict()
    row = {"simulator": sim, "kind": kind, "g": g, "load_ratio": ratio, "dF": ratio - 1.0,
           "a0": a0, "status": m.status, "t_fail": m.t_fail, "window_t0": m.window.t0,
           "window_t1": m.window.t1, "settings": json.dumps(settings or {})}
    if m.ok:
        row.update(amp_q1=float(m.amplitude[0]), amp_q2=float(m.amplitude[1]),
                   low_q1=m.band_q1.low, high_q1=m.band_q1.high, depth_q1=m.band_q1.depth,
                   freq1=float(m.frequencies[0]) if len(m.frequencies) else None,
                   spectrum=m.spectrum, modulation=d["modulation"],
                   stationarity=d["stationarity"])
        if err is not None:
            row.update(err_bar_q1=float(err[0]), err_bar_q2=float(err[1]))
    return row


def analytic_rows(t_end: float = T_END) -> tuple[list[dict], dict]:
    """Every analytic model over the whole grid; also the portrait samples."""
    from reference.models import MODELS

    rows, portraits = [], {}
    cells = [(g, r, a) for g in GRAVITY for r in LOAD_RATIOS for a in AMPLITUDES]
    for name in MODELS:
        trs = run_long_batch(name, [column(g, r) for g, r, _ in cells],
                             [[a, a, 0.0, 0.0] for _, _, a in cells], t_end)
        for (g, r, a), tr in zip(cells, trs):
            m = measure(tr)
            rows.append(_row(name, "model", g, r, a, m, settings={"rtol": tr.settings.get("rtol")}))
            if g > 0 and (r, a) in PORTRAITS and m.ok:
                w = m.window.mask(tr.t)
                portraits[f"{name}_{r:g}_{a:g}"] = tr.y[w]
                portraits[f"{name}_{r:g}_{a:g}_t"] = tr.t[w]
    return rows, portraits


def _engine_job(args):
    from crossval.postflutter.engine_cells import map_settings

    name, g, ratio, t_end = args
    t0 = time.perf_counter()
    r = refined_amplitude(name, column(g, ratio), ColumnState(q=(ENGINE_A0, ENGINE_A0)), t_end,
                          settings=map_settings(name))
    return name, g, ratio, r, time.perf_counter() - t0


def exact_on_engine_grids(t_end: float, names) -> dict:
    """(g, load ratio) -> ``engine_cells.exact_on_grids`` of exact at a0 = ENGINE_A0 (its
    amplitude and its own error bar on each engine grid)."""
    from crossval.postflutter import engine_cells as ec

    keys = [(g, r) for g in GRAVITY for r in LOAD_RATIOS]
    res = ec.exact_on_grids([column(g, r) for g, r in keys],
                            [[ENGINE_A0, ENGINE_A0, 0.0, 0.0]] * len(keys), t_end,
                            ec.engine_grids(names))
    return dict(zip(keys, res))


def engine_rows(t_end: float = T_END, jobs: int = 1, scheduler=None) -> tuple[list[dict], dict]:
    """Every engine at every load, g on and off: tasks over ``jobs`` local processes or on
    the Dask cluster ``scheduler`` (``crossval.executor.map_tasks``)."""
    from crossval.executor import map_tasks
    from crossval.postflutter.engine_cells import output_dt, task_identity
    from models.engines import ENGINES

    exact = exact_on_engine_grids(t_end, ENGINES)
    tasks = [(name, g, r, t_end) for name in ENGINES for g in GRAVITY for r in LOAD_RATIOS]
    out = map_tasks(_engine_job, tasks, jobs=jobs, scheduler=scheduler, name="study-engine",
                    identity=task_identity, verbose=10)
    rows, walls = [], {}
    for name, g, ratio, r, wall in out:
        err = r.error_bar if r.ok else None
        row = _row(name, "engine", g, ratio, ENGINE_A0, r.fine, err, r.settings)
        grid = f"{output_dt(r.settings['fine']):g}"
        ea = exact[(g, ratio)]["amp_by_grid"].get(grid)
        eb = exact[(g, ratio)]["bar_by_grid"].get(grid)
        if ea is not None:
            row.update(exact_amp_q1=ea[0], exact_amp_q2=ea[1])
            if eb is not None:
                row.update(exact_err_bar_q1=eb[0], exact_err_bar_q2=eb[1])
            if err is not None:
                d = (abs(row["amp_q1"] - ea[0]), abs(row["amp_q2"] - ea[1]))
                row["within_bar"] = bool(d[0] <= err[0] and d[1] <= err[1])
                if eb is not None:
                    row["within_combined_bar"] = bool(d[0] <= err[0] + eb[0]
                                                      and d[1] <= err[1] + eb[1])
        rows.append(row)
        walls[f"{name} g={g:g} F/F_fl={ratio:g}"] = wall
    return rows, walls


def step_ladder(name: str, ratio: float, g: float, steps, t_end: float = T_END,
                cell: tuple[str, float, float] | None = None) -> dict:
    """Engine ``name`` at F = ratio F_fl (self-weight g), a0 = ENGINE_A0 -- or at the map
    cell ``cell`` = (plane, x, y) -- at each fixed step (or tolerance, adaptive engines) of
    ``steps``, against exact on the same output grid: amplitude, lower band edge, spectrum
    and error per step, and the observed order of the amplitude error between steps."""
    from crossval.postflutter import engine_cells as ec
    from crossval.postflutter.maps import load_average
    from crossval.postflutter.runs import run_long
    from models.engines import get_engine

    kind = get_engine(name).step_kind
    if cell is None:
        p, y = column(g, ratio), np.array([ENGINE_A0, ENGINE_A0, 0.0, 0.0])
    else:
        from crossval.postflutter.maps import MapSpec
        p, y = MapSpec(cell[0], "exact").cell_inputs(float(cell[1]), float(cell[2]))
    state0 = ColumnState(q=(y[0], y[1]), qdot=(y[2], y[3]))
    y0 = [list(map(float, y))]
    rows = []
    load0 = load_average()
    for h in steps:
        kw = {"dt": h} if kind == "fixed" else {"rtol": h}
        t0 = time.perf_counter()
        _, m = run_long(name, p, state0, t_end, **kw)
        wall = time.perf_counter() - t0
        grid = ec.output_dt(kw)
        ex = ec.exact_on_grids(p, y0, t_end, [max(grid, ec.EXACT_DT)])[0]
        ea = ex["amp_by_grid"][f"{max(grid, ec.EXACT_DT):g}"]
        row = {"step": h, "status": m.status, "t_fail": m.t_fail, "wall_s": wall,
               "exact_amp_q1": ea[0], "exact_low_q1": ex["record"]["low_q1"]}
        if m.ok:
            row.update(amp_q1=float(m.amplitude[0]), amp_q2=float(m.amplitude[1]),
                       low_q1=m.band_q1.low, spectrum=m.spectrum,
                       rel_err_q1=float(m.amplitude[0]) / ea[0] - 1.0)
        rows.append(row)
    for a, b in zip(rows, rows[1:]):
        if a.get("rel_err_q1") and b.get("rel_err_q1"):
            b["observed_order"] = math.log(abs(a["rel_err_q1"] / b["rel_err_q1"])) / math.log(
                a["step"] / b["step"])
    from crossval.postflutter.engine_cells import provenance
    where = ({"load_ratio": ratio, "g": g} if cell is None else
             {"cell": {"plane": cell[0], "x": cell[1], "y": cell[2]}})
    return {"engine": name, **where, "params": p.as_dict(), "y0": y0[0], "t_end": t_end,
            "step_kind": kind, "rows": rows, "provenance": provenance(),
            "load_average_start": load0, "load_average_end": load_average()}


def summarize(rows: list[dict]) -> dict:
    """Exponent fits, attracting tests, amplitude errors against exact."""
    ok = [r for r in rows if r["status"] == "ok"]
    fits = {}
    for sim in sorted({r["simulator"] for r in rows}):
        for g in GRAVITY:
            a0 = AMPLITUDES[0] if any(r["kind"] == "model" and r["simulator"] == sim
                                      for r in rows) else ENGINE_A0
            pts = sorted((r["dF"], r["amp_q1"]) for r in ok
                         if r["simulator"] == sim and r["g"] == g and r["a0"] == a0)
            if len(pts) >= 2:
                f = fit_amplitude_exponent([p[0] for p in pts], [p[1] for p in pts])
                fits[f"{sim} g={g:g}"] = {**f.as_dict(), "a0": a0, "points": len(pts)}
    attract = {}
    from crossval.postflutter.measures import Band
    for sim in sorted({r["simulator"] for r in rows if r["kind"] == "model"}):
        for g in GRAVITY:
            for ratio in LOAD_RATIOS:
                sel = [r for r in ok if r["simulator"] == sim and r["g"] == g
                       and r["load_ratio"] == ratio and r["low_q1"] is not None]
                if len(sel) >= 2:
                    t = attracting_test([Band(r["low_q1"], r["high_q1"], 1) for r in sel],
                                        ATTRACT_TOL)
                    attract[f"{sim} g={g:g} F/F_fl={ratio:g}"] = t.as_dict()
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
        key = f"{r['simulator']} g={r['g']:g} F/F_fl={r['load_ratio']:g} a0={r['a0']:g}"
        errors[key] = {"rel_err_q1": (r["amp_q1"] - ref["amp_q1"]) / ref["amp_q1"],
                       "rel_err_q2": (r["amp_q2"] - ref["amp_q2"]) / ref["amp_q2"],
                       "err_bar_q1": r.get("err_bar_q1"), "err_bar_q2": r.get("err_bar_q2")}
        if r["kind"] == "engine":
            errors[key].update(within_bar=r.get("within_bar"),
                               within_combined_bar=r.get("within_combined_bar"),
                               exact_err_bar_q1=r.get("exact_err_bar_q1"))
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
                        "settings": json.loads(sel[0]["settings"]) if sel else None}
    failed = {f"{r['simulator']} g={r['g']:g} F/F_fl={r['load_ratio']:g} a0={r['a0']:g}":
              {"status": r["status"], "t_fail": r["t_fail"]} for r in rows if r["status"] != "ok"}
    return {"exponents": fits, "attracting": attract, "amplitude_errors": errors,
            "engine_error_bars": engines, "not_finished": failed}


def write_rows(path: Path, rows: list[dict]) -> None:
    def writer(fh):
        w = csv.DictWriter(fh, fieldnames=list(COLUMNS), lineterminator="\n", extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if r.get(k) is None else
                        (repr(r[k]) if isinstance(r[k], float) and math.isfinite(r[k])
                         else ("" if isinstance(r[k], float) else r[k])) for k in COLUMNS})
    atomic_write(path, writer)


def run_study(out_dir: str | Path = "reports/postflutter", *, engines: bool = True,
              jobs: int = 1, t_end: float = T_END, scheduler=None) -> dict:
    from crossval.postflutter.engine_cells import provenance
    from crossval.postflutter.maps import load_average

    out = Path(out_dir)
    start = time.perf_counter()
    load0 = load_average()
    rows, portraits = analytic_rows(t_end)
    t_models = time.perf_counter() - start
    walls = {}
    if engines:
        erows, walls = engine_rows(t_end, jobs, scheduler)
        rows += erows
    summary = {"grid": {"load_ratios": LOAD_RATIOS, "g": GRAVITY, "amplitudes": AMPLITUDES,
                        "engine_a0": ENGINE_A0, "t_end": t_end,
                        "window": [t_end / 2, t_end]},
               **summarize(rows),
               "provenance": provenance(),
               "timing": {"models_s": t_models, "engines_s": walls,
                          "total_s": time.perf_counter() - start,
                          "load_average_start": load0, "load_average_end": load_average()}}
    write_rows(out / "runs.csv", rows)
    text = json.dumps(summary, indent=1, default=float)
    atomic_write(out / "study.json", lambda fh: fh.write(text + "\n"))
    atomic_write(out / "portraits.npz", lambda fh: np.savez_compressed(fh, **portraits), mode="wb")
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m crossval.postflutter.study",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="reports/postflutter")
    from crossval.cli import add_scheduler_argument, scheduler_for
    add_scheduler_argument(ap, "engine runs")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--no-engines", action="store_true")
    ap.add_argument("--t-end", type=float, default=T_END)
    ap.add_argument("--ladder", metavar="ENGINE", help="one engine's step ladder instead")
    ap.add_argument("--load-ratio", type=float, default=1.05)
    ap.add_argument("--g", type=float, default=9.81)
    ap.add_argument("--cell", metavar="PLANE,X,Y", help="the ladder at a map cell instead")
    ap.add_argument("--dt", default="1e-3,5e-4,2.5e-4,1e-4,5e-5",
                    help="steps (s) or tolerances of the ladder, comma-separated")
    a = ap.parse_args(argv)
    if a.ladder:
        from crossval.simulators import check_simulator
        check_simulator(a.ladder)
        try:
            steps = [float(v) for v in a.dt.split(",")]
        except ValueError:
            ap.error(f"--dt: {a.dt!r} must be comma-separated numbers")
        if not steps or min(steps) <= 0:
            ap.error(f"--dt: {a.dt!r} must be positive steps")
        cell = None
        if a.cell:
            from crossval.postflutter.maps import PLANES
            try:
                plane, x, y = a.cell.split(",")
                cell = (plane, float(x), float(y))
            except ValueError:
                ap.error(f"--cell: {a.cell!r} must be PLANE,X,Y")
            if plane not in PLANES:
                ap.error(f"--cell: plane {plane!r} must be one of {', '.join(PLANES)}")
        doc = step_ladder(a.ladder, a.load_ratio, a.g, steps, a.t_end, cell)
        text = json.dumps(doc, indent=1, default=float)
        tag = "" if cell is None else f"_{cell[0]}_{cell[1]:g}_{cell[2]:g}"
        path = Path(a.out) / f"ladder_{a.ladder}{tag}.json"
        atomic_write(path, lambda fh: fh.write(text + "\n"))
        print(text)
        return 0
    s = run_study(a.out, engines=not a.no_engines, jobs=a.jobs, t_end=a.t_end,
                  scheduler=scheduler_for(ap, a.scheduler))
    print(json.dumps({"exponents": s["exponents"], "not_finished": s["not_finished"],
                      "timing": s["timing"]}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
