"""The stored cells of a map: their cache (``CellCache``, content-checked), the fingerprint
of the code a cell's record depends on (``cells_fingerprint``, ``process_identity``), the
budgets of a map (``check_map_budgets``) and the task that computes a chunk of cells with a
step budget (``measure_chunk_budget``). Re-exported by ``crossval.postflutter.maps``."""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import numpy as np

from crossval.postflutter.cells import SWING_OVER, sha256_json
from models.column import ParameterError
from models.trajectory import BUDGET, OK, atomic_write


def cell_record_problem(rec) -> str:
    """'' if a stored cell record has what the map reads (``status`` one of the statuses;
    ``amp_q1``, ``amp_q2`` finite numbers when ok; ``t_fail`` a number or null), else what is
    wrong (a record whose hash was recomputed after an edit is caught here)."""
    from models.trajectory import STATUSES

    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if not isinstance(rec, dict):
        return f"record is {type(rec).__name__}, not an object"
    if rec.get("status") not in STATUSES:
        return f"'status' = {rec.get('status')!r} is not one of {', '.join(STATUSES)}"
    if rec["status"] == OK:
        for k in ("amp_q1", "amp_q2"):
            if not number(rec.get(k)):
                return f"'{k}' = {rec.get(k)!r} is not a finite number"
    elif "t_fail" not in rec or not (rec["t_fail"] is None or number(rec["t_fail"])):
        return f"'t_fail' = {rec.get('t_fail')!r} is not a finite number or null"
    return ""


class CellCache:
    """Content-checked cell records of one map folder (``DIR/cells/*.json``); ``top`` is the
    map study's folder: no link below it is followed for writing or removing."""

    def __init__(self, root: Path, top: Path | None = None):
        self.dir = Path(root) / "cells"
        self.top = Path(top) if top is not None else Path(root)
        self.dropped: list[str] = []

    def load(self) -> dict[str, dict]:
        """key -> record of every cell that hashes to its stored sha256 and has the fields
        the map reads; the rest is dropped (said in ``dropped``) and computed again."""
        out: dict[str, dict] = {}
        if not self.dir.is_dir():
            return out
        for path in sorted(self.dir.glob("*.json")):
            try:
                data = json.loads(path.read_text())
                cells = data["cells"]
            except (OSError, ValueError, KeyError, TypeError):
                continue                                  # truncated / corrupt file
            for entry in cells if isinstance(cells, list) else []:
                try:
                    key, rec, sha = entry["key"], entry["record"], entry["sha256"]
                except (KeyError, TypeError):
                    continue
                if isinstance(rec, dict) and sha256_json({"key": key, "record": rec}) == sha:
                    why = cell_record_problem(rec)
                    if why:
                        self.dropped.append(f"{path.name}: {why}")
                    else:
                        out[key] = rec
        return out

    def store(self, name: str, items: list[tuple[str, dict]]) -> Path:
        cells = [{"key": k, "record": r, "sha256": sha256_json({"key": k, "record": r})}
                 for k, r in items]
        text = json.dumps({"cells": cells}, sort_keys=True)
        path = self.dir / f"{name}.json"
        atomic_write(path, lambda fh: fh.write(text), root=self.top)
        return path

    def compact(self, name: str, keep: dict[str, dict]) -> None:
        """Rewrite the folder as one file ``name`` holding the records ``keep``."""
        old = sorted(self.dir.glob("*.json"))
        new = self.store(name, sorted(keep.items()))
        from crossval.paths import safe_remove
        for p in old:
            if p != new:
                safe_remove(self.top, p)


#: the files of reference/ a two-bar map cell never runs -- the linear analysis, the
#: continuum and the chain model: left out of the cells' code fingerprint (the cell inputs
#: the linear analysis gives, F from F_fl, are in each key as numbers), so that work on them
#: does not invalidate stored cells (tests/test_map_study.py runs a cell of every mapped
#: model under a profiler: no function of these files is called)
NOT_IN_CELLS = ("reference/stability.py", "reference/damped_stability.py",
                "reference/linear_stability.py", "reference/hopf.py", "reference/lyapunov.py",
                "reference/errata.py", "reference/continuum/", "reference/models/chain.py")


def cells_fingerprint() -> str:
    """sha256 over the files a map cell's record depends on: ``cells.code_fingerprint``'s
    files (reference/**.py and the column, trajectory, settings, metrics, measures and cells
    modules) without ``NOT_IN_CELLS``."""
    import hashlib

    from crossval.postflutter.cells import _FILES, _ROOT
    files = [p for p in sorted((_ROOT / "reference").rglob("*.py"))
             if not str(p.relative_to(_ROOT)).startswith(NOT_IN_CELLS)]
    h = hashlib.sha256()
    for p in files + [_ROOT / f for f in _FILES]:
        if p.exists():
            h.update(str(p.relative_to(_ROOT)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def process_identity() -> dict:
    """Package versions and ``cells_fingerprint()``, once per process: reading the package
    metadata costs ~0.3 s, more than reusing a small map, and neither the loaded code nor
    the installed packages change while a process runs."""
    from crossval.runner import package_versions
    return {"versions": package_versions(), "code": cells_fingerprint()}


#: the record of a cell not run because the map's wall-time budget ran out (never cached)
NOT_RUN = {"status": BUDGET, "t_fail": None, "amp_q1": None, "amp_q2": None,
           "low_q1": None, "high_q1": None}


#: s, the largest wall-time budget of a map (a week: anything larger is a typo)
MAX_WALL_TIME = 7 * 24 * 3600.0


def check_map_budgets(max_steps, max_wall_time) -> None:
    """``ParameterError`` naming the budget unless max_steps is an integer in 1 .. 1e12 and
    max_wall_time None or a number of seconds in (0, MAX_WALL_TIME]."""
    if not isinstance(max_steps, int) or isinstance(max_steps, bool) or not (
            1 <= max_steps <= 10**12):
        raise ParameterError("max_steps", max_steps, "must be an integer in 1 .. 1e12")
    if max_wall_time is not None and not (
            isinstance(max_wall_time, (int, float)) and not isinstance(max_wall_time, bool)
            and math.isfinite(max_wall_time) and 0 < max_wall_time <= MAX_WALL_TIME):
        raise ParameterError("max_wall_time", max_wall_time,
                             f"must be a number of seconds in (0, {MAX_WALL_TIME:g}]")


def measure_chunk_budget(item) -> list[dict]:
    """``cells.measure_chunk`` with a step budget per cell: ``item`` = (model, params,
    states, grid, rtol, atol, workers, max_steps); a cell still running after ``max_steps``
    accepted steps ends with status "budget" (``reference.batch.integrate_batch``)."""
    from crossval.postflutter.cells import measure_cell
    from reference.batch import integrate_batch
    model, params, states, t_eval, rtol, atol, workers, max_steps = item
    res = integrate_batch(model, params, states, t_eval, rtol=rtol, atol=atol,
                          max_angle=SWING_OVER, workers=workers, max_steps=max_steps)
    y_all = np.ma.getdata(res.y)
    return [measure_cell(t_eval, y_all[m], int(res.n_samples[m]), res.status[m],
                         float(res.t_fail[m])) for m in range(len(params))]
