"""The ``[map]`` study: dynamic stability maps of the analytic models (and of MuJoCo), the
engines on a spread of their cells, and step ladders, as one typed, sealed result.

Suite table (every key optional)::

    [map]
    planes = ["load-amplitude", "load-gamma"]   # crossval.postflutter.maps.PLANES
    n = 100                 # cells per axis (2 .. 1000)
    t_end = 200.0           # s per cell (> 0.1 s, the late window needs two samples)
    models = ["exact", "paper", "consistent"]   # analytic models mapped in every plane
    engine_cells = 30       # engines on at least this many cells of exact's map per plane
                            # (0: none; needs "exact" in models)
    engines = []            # the engines on those cells (empty: every installed engine)
    sensitivity = true      # exact rerun at 5 tolerances on the engine cells
    mujoco = false          # MuJoCo's own n x n map of the load-amplitude plane, against
                            # exact's (needs "exact" and the load-amplitude plane)
    mujoco_dt = 0.01        # its RK4 step (s; must divide the map's 0.05-s output step)
    max_steps = 1000000     # step budget per cell (accepted steps; MuJoCo: RK4 steps)
    max_wall_time = 0       # s for the whole study; 0: none. When it runs out, the cells not
                            # computed are "not finished" and the study ends in status "budget"
    jobs = 0                # processes for the engine cells (0: every core)
    ladders = [{ engine = "pybullet", plane = "load-amplitude", i = 76, j = 64,
                 steps = [1e-3, 5e-4] }]   # an engine's step ladder at map cell (i, j)

Stored (``crossval.results.ResultsDir.store_study``): ``map.json`` (``MapStudy``: per plane
the classes, fractions, timings, disagreements, engine cells and ladders) and one tidy table
per map, ``map/<plane>/<model>.csv`` (``crossval.postflutter.maps.TABLE_COLUMNS``, one row
per cell), read back as ``MapGrid`` (arrays, each with its shape) by ``MapStudy.grid``. The
cells' own cache is ``cache/map/`` (keyed by content, ``crossval.postflutter.maps``).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

from crossval.postflutter.maps import (CLASS_NAMES, DEFAULT_MODELS, MAX_WALL_TIME, PLANES,
                                       REGIONS)
from models.column import ColumnParams, ParameterError
from models.settings import DEFAULT_MAX_STEPS
from models.trajectory import BUDGET, OK



def _names(field: str, values, allowed, empty_ok: bool = False) -> tuple[str, ...]:
    if (not isinstance(values, (list, tuple)) or (not values and not empty_ok)
            or not all(isinstance(v, str) and v in allowed for v in values)
            or len(set(values)) != len(values)):
        raise ParameterError(field, values, f"must be a list of distinct names among "
                             f"{', '.join(allowed)}" + ("" if empty_ok else " (at least one)"))
    return tuple(values)


def _int(field: str, v, lo: int, hi: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
        raise ParameterError(field, v, f"must be an integer in {lo} .. {hi}")
    return v


def _real(field: str, v, lo: float, hi: float, lo_open: bool = True) -> float:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if not ok or not ((lo < v) if lo_open else (lo <= v)) or v > hi:
        raise ParameterError(field, v, f"must be a number in {'(' if lo_open else '['}{lo:g}, "
                             f"{hi:g}]")
    return float(v)


@dataclass(frozen=True)
class LadderSpec:
    """One step ladder: ``engine`` at cell (i, j) of the n x n map of ``plane``, each step
    (fixed-step engines: dt in s; adaptive: rtol) of ``steps``."""

    engine: str
    plane: str
    i: int
    j: int
    steps: tuple


@dataclass(frozen=True)
class MapConfig:
    """The ``[map]`` table (see the module docstring)."""

    planes: tuple = PLANES
    n: int = 100
    t_end: float = 200.0
    models: tuple = DEFAULT_MODELS
    engine_cells: int = 30
    engines: tuple = ()
    sensitivity: bool = True
    mujoco: bool = False
    mujoco_dt: float = 1e-2
    max_steps: int = DEFAULT_MAX_STEPS
    max_wall_time: float = 0.0
    jobs: int = 0
    ladders: tuple = ()

    def __post_init__(self):
        from models.engines import engine_classes
        from reference.models import MODELS
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("planes", _names("planes", self.planes, PLANES))
        set_("models", _names("models", self.models, tuple(MODELS)))
        _int("n", self.n, 2, 1000)
        set_("t_end", _real("t_end", self.t_end, 0.1, 1e5))
        _int("engine_cells", self.engine_cells, 0, 1000)
        installed = tuple(engine_classes())
        set_("engines", _names("engines", self.engines, installed, empty_ok=True))
        for k in ("sensitivity", "mujoco"):
            if not isinstance(getattr(self, k), bool):
                raise ParameterError(k, getattr(self, k), "must be true or false")
        set_("mujoco_dt", _real("mujoco_dt", self.mujoco_dt, 0.0, 0.05))
        _int("max_steps", self.max_steps, 1, 10**12)
        set_("max_wall_time", _real("max_wall_time", self.max_wall_time, 0.0, MAX_WALL_TIME,
                                    lo_open=False))
        _int("jobs", self.jobs, 0, 1024)
        if (self.engine_cells or self.mujoco) and "exact" not in self.models:
            raise ParameterError("models", list(self.models), "must hold exact when "
                                 "engine_cells > 0 or mujoco = true (the engines are compared "
                                 "with exact's map)")
        if self.mujoco:
            if PLANES[0] not in self.planes:
                raise ParameterError("planes", list(self.planes), f"must hold {PLANES[0]} when "
                                     "mujoco = true (MuJoCo's map is of that plane)")
            ratio = 0.05 / self.mujoco_dt
            if abs(ratio - round(ratio)) > 1e-9 or abs(self.t_end / self.mujoco_dt
                                                       - round(self.t_end / self.mujoco_dt)) > 1e-6:
                raise ParameterError("mujoco_dt", self.mujoco_dt, "must divide the map's output "
                                     f"step 0.05 s and t_end = {self.t_end:g} s")
        from crossval.postflutter.maps import MapSpec
        for plane in self.planes:     # the late window's size is checked here, before any run
            MapSpec(plane, self.models[0], n=self.n, t_end=self.t_end)
        if not isinstance(self.ladders, (list, tuple)):
            raise ParameterError("ladders", self.ladders, "must be a list of tables")
        set_("ladders", tuple(self._ladder(k, d, installed) for k, d in enumerate(self.ladders)))

    def _ladder(self, k: int, d, installed) -> LadderSpec:
        where = f"ladders[{k}]"
        if isinstance(d, LadderSpec):
            return d
        keys = {"engine", "plane", "i", "j", "steps"}
        if not isinstance(d, dict) or set(d) != keys:
            raise ParameterError(where, d, "must be a table with exactly the keys "
                                 f"{', '.join(sorted(keys))}")
        if d["engine"] not in installed:
            raise ParameterError(f"{where}.engine", d["engine"],
                                 f"must be one of {', '.join(installed)}")
        if d["plane"] not in self.planes:
            raise ParameterError(f"{where}.plane", d["plane"],
                                 f"must be one of the study's planes {', '.join(self.planes)}")
        _int(f"{where}.i", d["i"], 0, self.n - 1)
        _int(f"{where}.j", d["j"], 0, self.n - 1)
        steps = d["steps"]
        if not isinstance(steps, (list, tuple)) or not 1 <= len(steps) <= 10:
            raise ParameterError(f"{where}.steps", steps, "must be a list of 1 .. 10 steps")
        steps = tuple(_real(f"{where}.steps", s, 0.0, 1.0) for s in steps)
        return LadderSpec(d["engine"], d["plane"], d["i"], d["j"], steps)

    def as_dict(self) -> dict:
        from dataclasses import asdict
        return asdict(self)


from crossval.studies.map_result import (Disagreement, EngineCellRow,  # noqa: E402,F401
                                         EngineCells, Ladder, MapGrid, MapStudy, MapSummary,
                                         PlaneMaps, read_grid, table_bytes)

RESULT_CLASS = MapStudy


# -- the study ------------------------------------------------------------------------------
def run(params: ColumnParams, config: MapConfig, workdir=None) -> MapStudy:
    """The maps of ``config`` (``params`` unused: the maps are of the default column, as
    ``crossval map``'s); ``workdir``: the folder of the cells' cache (None: a temporary one)."""
    import tempfile
    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="crossval-map-") as tmp:
            return run(params, config, tmp)
    start = time.perf_counter()
    work = Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    deadline = start + config.max_wall_time if config.max_wall_time else None
    planes, files, notes = {}, {}, []
    for plane in config.planes:
        pm, pfiles, pnotes = _plane(plane, config, work, deadline)
        planes[plane] = pm
        files.update(pfiles)
        notes += [f"{plane} {m}: {s.message}" for m, s in pm.maps.items() if s.status != OK]
        notes += [f"{plane}: {t}" for t in pnotes]
    status = BUDGET if notes else OK
    out = MapStudy(planes=planes, status=status, message="; ".join(notes),
                   wall_time=time.perf_counter() - start, max_steps=config.max_steps,
                   max_wall_time=config.max_wall_time)
    object.__setattr__(out, "_files", files)
    return out


def _summary(model: str, plane: str, r, extra: dict | None = None) -> MapSummary:
    return MapSummary.from_dict({
        "model": model, "file": f"{plane}/{model}.csv", "spec": r.spec.content(), "n": r.spec.n,
        "computed": r.n_computed, "cached": r.n_cached, "wall_time": r.wall_time,
        "compute_time": r.compute_time,
        "time_per_computed_cell": r.compute_time / r.n_computed if r.n_computed else None,
        "fractions": r.fractions(), "load_average": _load(), "status": r.status,
        "message": r.message, **(extra or {})}, f"map.json: planes.{plane}.maps.{model}")


def _load():
    from crossval.postflutter.maps import load_average
    return load_average()


def _plane(plane: str, config: MapConfig, work: Path, deadline
           ) -> tuple[PlaneMaps, dict, list[str]]:
    """The maps of one plane, their tables, and what the wall-time budget left out."""
    from crossval.postflutter.maps import (NEAR_RATIO, CellProgress, MapSpec, disagreement,
                                           executor_provenance, linear_boundaries, run_map)
    from crossval.postflutter.cells import SWING_OVER
    from crossval.serialize import jsonable
    load0 = _load()
    results, summaries, files = {}, {}, {}
    for model in config.models:
        spec = MapSpec(plane, model, n=config.n, t_end=config.t_end)
        bar = CellProgress(f"map {plane} {model}")
        r = run_map(spec, work / plane, cache_top=work, progress=bar, deadline=deadline,
                    max_steps=config.max_steps)
        bar.close()
        results[model] = r
        summaries[model] = _summary(model, plane, r)
        files[f"{plane}/{model}.csv"] = table_bytes(r)
    if config.mujoco and plane == PLANES[0]:
        from crossval.postflutter.engine_map import run_engine_map
        spec = MapSpec(plane, "exact", n=config.n, t_end=config.t_end)
        bar = CellProgress(f"map {plane} mujoco")
        r = run_engine_map(spec, work / f"mujoco-dt{config.mujoco_dt:g}", config.mujoco_dt,
                           top=work, progress=bar, max_steps=config.max_steps,
                           deadline=deadline)
        bar.close()
        r.regions = results["exact"].regions       # the same cells: the same linear regions
        for row, ex in zip(r.rows, results["exact"].rows):
            row["region"] = ex["region"]
        results["mujoco"] = r
        summaries["mujoco"] = _summary("mujoco", plane, r, {"dt": config.mujoco_dt,
                                                            "integrator": "RK4"})
        files[f"{plane}/mujoco.csv"] = table_bytes(r)
    dis = {}
    if "exact" in results:
        dis = {f"{m} vs exact": Disagreement.from_dict(
            jsonable(disagreement(r, results["exact"])), f"map.json: {plane} {m} vs exact")
            for m, r in results.items() if m != "exact"}
    first = MapSpec(plane, config.models[0], n=config.n, t_end=config.t_end)
    late = lambda: deadline is not None and time.perf_counter() > deadline  # noqa: E731
    cells, notes = None, []
    if config.engine_cells and "exact" in results:
        if results["exact"].status != OK or late():
            notes.append("engine cells not run (wall-time budget)")
        else:
            cells = _engine_cells(results["exact"], config, work / plane / "engine-cells")
    ladders = []
    for lad in (lad for lad in config.ladders if lad.plane == plane):
        if late():
            notes.append(f"ladder {lad.engine} ({lad.i}, {lad.j}) not run (wall-time budget)")
        else:
            ladders.append(_ladder(lad, first, config))
    data = {"plane": plane, "labels": list(first.labels), "classes": {str(k): v for k, v in
                                                                      CLASS_NAMES.items()},
            "near_ratio": NEAR_RATIO, "swing_over": SWING_OVER, "regions": list(REGIONS),
            "linear_boundaries": jsonable(linear_boundaries(first)),
            "maps": {k: v.as_dict() for k, v in summaries.items()},
            "disagreement": {k: v.as_dict() for k, v in dis.items()},
            "ladders": [lad.as_dict() for lad in ladders],
            "executor": executor_provenance(None), "load_average_start": load0}
    if cells is not None:
        data["engine_cells"] = cells.as_dict()
    return PlaneMaps.from_dict(data, f"map.json: planes.{plane}"), files, notes


def _row_record(r: dict) -> EngineCellRow:
    d = {("map_class" if k == "class" else k): v for k, v in r.items()}
    return EngineCellRow.from_dict(d, f"engine cell {r.get('engine')} ({r.get('i')}, {r.get('j')})")


def _engine_cells(exact_map, config: MapConfig, cache_dir: Path) -> EngineCells:
    """Every engine of the config on ``pick_cells(exact_map)`` against exact (rows reused
    from the study's cache when their key -- task content + code identity -- matches)."""
    from crossval.executor import map_tasks
    from crossval.postflutter import engine_cells as ec
    from crossval.postflutter.cells import sha256_json
    from crossval.postflutter.maps import CellCache
    from crossval.serialize import jsonable
    from models.engines import engine_classes

    names = ["exact"] + list(config.engines or engine_classes())
    picked = ec.pick_cells(exact_map, config.engine_cells)
    content = {k: v for k, v in exact_map.spec.content().items() if k != "base"}
    grids = ec.engine_grids(names)
    tasks = [(name, content, float(exact_map.x[i]), float(exact_map.y[j]), i, j, grids)
             for name in names for i, j in picked]
    identity = ec.task_identity()
    keys = [sha256_json({"task": jsonable(list(t)), "identity": jsonable(identity)}) for t in tasks]
    cache = CellCache(cache_dir, cache_dir.parents[1])
    stored = cache.load()
    todo = [k for k, key in enumerate(keys) if key not in stored]
    start, load0 = time.perf_counter(), _load()
    jobs = config.jobs or os.cpu_count() or 1
    new = map_tasks(ec._one, [tasks[k] for k in todo], jobs=jobs, name="engine-cell",
                    identity=ec.task_identity) if todo else []
    if new:
        pairs = [(keys[k], jsonable(r)) for k, r in zip(todo, new)]
        stored.update(pairs)
        cache.compact("cells", stored)
    rows = [dict(stored[key]) for key in keys]
    doc = {"map": content, "cells": [list(c) for c in picked], "rows": rows,
           "comparison": ec.compare(rows)}
    if config.sensitivity:
        ec.exact_sensitivity(doc)
    data = {"cells": doc["cells"], "comparison": doc["comparison"],
            "rows": [_row_record(r).as_dict() for r in rows],
            "exact": {"rtol": ec.EXACT_RTOL, "atol": ec.EXACT_RTOL * 1e-2, "dt_out": ec.EXACT_DT,
                      "bar_rtol": ec.EXACT_REFINE * ec.EXACT_RTOL, "sampled_on": grids},
            "provenance": ec.provenance(),
            "executor": {"backend": "joblib" if jobs != 1 else "serial", "jobs": jobs},
            "reused": len(keys) - len(todo), "wall_time": time.perf_counter() - start,
            "load_average_start": load0, "load_average_end": _load()}
    if "sensitivity" in doc:
        data["sensitivity"] = doc["sensitivity"]
    return EngineCells.from_dict(jsonable(data), "map.json: engine_cells")


def _ladder(lad: LadderSpec, spec, config: MapConfig) -> Ladder:
    from crossval.postflutter.study import step_ladder
    from crossval.serialize import jsonable
    cell = (lad.plane, float(spec.x[lad.i]), float(spec.y[lad.j]))
    doc = step_ladder(lad.engine, 0.0, 0.0, list(lad.steps), config.t_end, cell)
    return Ladder.from_dict(jsonable(doc), f"map.json: ladder {lad.engine}")
