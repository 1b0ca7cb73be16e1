"""The MuJoCo engine map: many cells per ``mujoco.rollout`` call give each cell exactly the
record of its own ``MujocoColumn`` run.

Theory: a rollout over several ``MjData`` performs, per cell, the same ``mj_step`` sequence as
the engine's own rollout path (same model, same control, same initial state), so the samples
on the map's late-window grid -- and the first step beyond |q| = pi -- are the same floats,
and ``measure_cell`` turns them into the same record (status, t_fail, amplitudes): equality,
no tolerance. The thread that steps a cell does not matter (each cell has its own arithmetic).
"""

from __future__ import annotations

import numpy as np

from crossval.postflutter.cells import SWING_OVER, measure_cell
from crossval.postflutter.engine_map import rollout_cells
from crossval.postflutter.maps import MapSpec


def test_map_cells_are_the_engines_runs():
    from models.column import ColumnState
    from models.engines.mujoco_column import MujocoColumn
    from models.settings import RunSettings
    t_end, dt = 20.0, 1e-2
    spec = MapSpec("load-amplitude", "exact", n=2, t_end=t_end)
    # near equilibrium, post-flutter, and a swing-over (1.3 F_fl from 2.5 rad passes pi at 0.62 s)
    cells = [(0.8, 0.05), (1.2, 0.05), (1.3, 2.5)]
    recs = rollout_cells(spec, cells, dt, nthread=2)
    grid = spec.t_eval()
    for (x, y), rec in zip(cells, recs):
        params, y0 = spec.cell_inputs(x, y)
        traj = MujocoColumn().simulate(params, ColumnState(q=(y0[0], y0[1])),
                                       RunSettings(t_end=t_end, dt=dt, max_angle=SWING_OVER))
        idx = np.rint(grid / dt).astype(int)
        idx = idx[idx < len(traj.t)]
        want = measure_cell(grid, traj.y[idx], len(idx), traj.status, traj.t_fail)
        assert rec == want, (x, y, rec, want)
    assert [r["status"] for r in recs] == ["ok", "ok", "diverged"]
