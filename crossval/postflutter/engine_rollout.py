"""The cells of MuJoCo's map: many cells per ``mujoco.rollout`` call, each cell's record and key.

This module is the code a MuJoCo map cell's record depends on (with the MuJoCo build, the
column, the trajectory statuses and the late-window measures: ``ENGINE_FILES``); the cell
keys fingerprint exactly these files, so the map's bookkeeping (``engine_map``: cache,
progress, budgets, comparison) can change without invalidating stored cells.

Every cell of a ``MapSpec`` of the load-amplitude plane is one MuJoCo run of the engine's own
build (``MujocoColumnBuild``: the same MJCF bodies, hinges, springs and site motor as
``MujocoColumn``), RK4 at a fixed step ``dt``, from rest at q = (a0, a0) over ``t_end``. The
cells share one compiled model (only the motor's control, F, differs), so a chunk of cells
is one ``rollout`` call over several ``MjData`` (one per thread) for ``SEGMENT`` steps at a
time; between segments the states are checked: a cell whose bar passes |q| = pi
(``SWING_OVER``) or turns non-finite is "diverged" at the first such step (every step is
checked, sampled or not). The states at the map's late-window grid (``late_grid``: every
0.05 s over [t_end / 2, t_end]; ``dt`` must divide 0.05 s) go to ``measure_cell``: the
records are the analytic maps' own.
"""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import numpy as np

from crossval.postflutter.cells import SWING_OVER, measure_cell, sha256_json
from models.trajectory import BUDGET, DIVERGED, OK

#: steps per rollout call between two checks of the states (and of the wall-time deadline)
SEGMENT = 2000
_ROOT = Path(__file__).resolve().parents[2]
#: the source files a MuJoCo cell record depends on (the key's code fingerprint)
ENGINE_FILES = ("models/engines/mujoco_column.py", "models/engines/links.py",
                "models/engines/base.py", "models/column.py", "models/settings.py",
                "models/trajectory.py", "crossval/metrics.py",
                "crossval/postflutter/measures.py", "crossval/postflutter/cells.py",
                "crossval/postflutter/engine_rollout.py")
#: the packages a record depends on (their versions are in the key)
ENGINE_PACKAGES = ("mujoco", "numpy", "scipy")


class WallBudgetReached(RuntimeError):
    """The deadline passed while a chunk of cells was stepped (its records are not kept)."""


def engine_identity() -> dict:
    """Versions of ``ENGINE_PACKAGES`` and the sha256 of ``ENGINE_FILES``."""
    from importlib.metadata import PackageNotFoundError, version
    h = hashlib.sha256()
    for f in ENGINE_FILES:
        h.update(f.encode())
        h.update((_ROOT / f).read_bytes())
    versions = {}
    for p in ENGINE_PACKAGES:
        try:
            versions[p] = version(p)
        except PackageNotFoundError:
            versions[p] = None
    return {"engine_versions": versions, "engine_code": h.hexdigest()}


def steps_of(spec, dt: float) -> int:
    """RK4 steps of one cell of ``spec`` at ``dt``; ValueError unless dt divides the map's
    output step and t_end (the late-window samples must fall on steps)."""
    from crossval.postflutter.maps import PLANES
    if spec.plane != PLANES[0]:
        raise ValueError(f"plane {spec.plane!r}: the engine map is of the {PLANES[0]} plane")
    ratio = spec.dt_out / dt
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(f"dt {dt:g}: must divide the map's output step {spec.dt_out:g} s")
    n = spec.t_end / dt
    if abs(n - round(n)) > 1e-6:
        raise ValueError(f"dt {dt:g}: must divide t_end = {spec.t_end:g} s")
    return int(round(n))


def cell_key(spec, x: float, y: float, dt: float, identity: dict,
             max_steps: int | None = None) -> str:
    """The cell's key: engine, integrator, step, inputs, grid, bound, the identity; the step
    budget only when it cuts the run short (``max_steps`` < the cell's steps)."""
    params, y0 = spec.cell_inputs(x, y)
    content = {"engine": "mujoco", "integrator": "RK4", "dt": dt,
               "params": params.as_dict(), "y0": [float(v) for v in y0],
               "t_end": spec.t_end, "dt_out": spec.dt_out, "max_angle": SWING_OVER,
               **identity}
    if max_steps is not None and max_steps < steps_of(spec, dt):
        content["max_steps"] = int(max_steps)
    return sha256_json(content)


def rollout_cells(spec, cells, dt: float, nthread: int | None = None, *,
                  max_steps: int | None = None, deadline: float | None = None) -> list[dict]:
    """Records (``measure_cell``) of the cells [(x, y), ...] of ``spec`` by MuJoCo RK4 at dt.

    max_steps: step budget per cell (None: no cut; the run's steps t_end / dt are known):
    a cell still running at that step ends with status "budget" at t = max_steps dt.
    deadline: a ``time.perf_counter()`` value; checked after every segment of SEGMENT
    steps: past it, ``WallBudgetReached`` (no record of the chunk is returned)."""
    import mujoco
    from mujoco import rollout

    from models.column import ColumnState
    from models.engines.mujoco_column import MujocoColumnBuild

    n_steps = steps_of(spec, dt)
    n_run = n_steps if max_steps is None else min(n_steps, int(max_steps))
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
    while done < n_run:
        k = min(SEGMENT, n_run - done)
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
        if deadline is not None and done < n_run and time.perf_counter() > deadline:
            raise WallBudgetReached(f"wall-time budget reached after {done} of {n_run} steps")
    records = []
    for b in range(nb):
        if not np.isnan(t_fail[b]):
            records.append(measure_cell(t_eval, Y[b], int(n_samples[b]), DIVERGED,
                                        float(t_fail[b])))
        elif n_run < n_steps:                       # stopped by the step budget, finite
            records.append(measure_cell(t_eval, Y[b], 1 + int(np.sum(late_idx <= n_run)),
                                        BUDGET, n_run * dt))
        else:
            records.append(measure_cell(t_eval, Y[b], len(t_eval), OK, None))
    return records
