"""The model drawn: the column undeformed and in snapshots of one period."""

from __future__ import annotations

import math

import numpy as np

from crossval import plots
from crossval.report.data import case_params
from crossval.report.markup import figure, fmt
from crossval.results import Results, to_float


def render(res: Results) -> str:
    """The model drawn undeformed and in deformed snapshots over one period of the lower
    linear mode of the largest-amplitude loaded case (F > 0) that finished."""
    from models.column import DEFAULT_COLUMN, follower_direction, node_positions
    from reference.stability import natural_frequencies

    def amplitude(c):
        return max(abs(to_float(c.get("q1_0"))), abs(to_float(c.get("q2_0"))))

    # the drawing is of the two-bar column: chains (N != 2) are not drawn from their motion
    finished = [c for c in res.cases if c.get("status") == "ok" and math.isfinite(amplitude(c))
                and res.n_links(c["case"]) == 2]
    loaded = [c for c in finished if to_float(c.get("F")) > 0]
    best = max(loaded or finished, key=amplitude, default=None)
    L = DEFAULT_COLUMN.L
    snaps, scale, last_q2 = [], 1.0, 0.35
    cap = "the column in an illustrative deformed configuration (no trajectory stored)"
    if best is not None:
        params = case_params(best)
        L = params.L if params else L
        trajs = res.trajectories(best["case"])
        tr = trajs.get("exact") or next(iter(trajs.values()), None)
        if tr is not None and params is not None:
            qmax = float(np.max(np.abs(tr.q)))
            scale = 1.0 if qmax >= 0.25 or qmax == 0 else float(np.ceil(0.3 / qmax))
            period = 2 * math.pi / natural_frequencies(params)[0]
            times = [k * period / 6 for k in range(6) if k * period / 6 <= tr.t[-1]]
            idx = sorted({int(np.argmin(np.abs(tr.t - t))) for t in times})
            for i in idx:
                A, B, C = node_positions(scale * tr.q[i, 0], scale * tr.q[i, 1], L)
                snaps.append((float(tr.t[i]), A, B, C))
            last_q2 = scale * tr.q[idx[-1], 1]
            cap = (f"the column undeformed (dashed) and at six instants over one period "
                   f"({fmt(period)} s) of the lower linear mode in case {best['case']} "
                   f"(exact equations, F = {fmt(to_float(best.get('F')))} N)")
    if not snaps:
        A, B, C = node_positions(0.2, last_q2, L)
        snaps = [(0.0, A, B, C)]
    fig = plots.column_drawing(L, snaps, follower_direction(last_q2), scale,
                               "two-bar Beck's column")
    return figure(fig, cap[0].upper() + cap[1:] + ". Masses 2m at B and m at C; torsional "
                   "springs k at A and B; the follower force F acts at C along C→B.")
