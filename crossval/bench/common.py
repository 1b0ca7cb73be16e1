"""The benchmark's shared parts: the workload, the constants, the timing helpers."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from models.column import ColumnParams

T_END = 10.0            # s, the sweep members' duration
DT_OUT = 0.01           # s, output grid of every path
RTOL, ATOL = 1e-9, 1e-12
REF_RTOL, REF_ATOL = 1e-13, 1e-15
AMPLITUDES = (0.01, 0.5)    # rad, log-uniform
LOAD_RATIOS = (0.0, 0.9)    # of the flutter load of the member's column (g on or off)
SEED = 20240607
N_DEFAULT, N_QUICK = 1000, 100
SUBSET_DEFAULT, SUBSET_QUICK = 20, 5
N_PROFILE, N_PROFILE_QUICK = 200, 100
REPEAT = 5              # every timed row is the best of REPEAT runs (``_best_of``)
SCALING, SCALING_QUICK = (1_000, 10_000, 100_000), (500, 2_000)
N_MEMORY, N_MEMORY_QUICK = 10_000, 2_000
N_DASK, N_DASK_QUICK = 10_000, 2_000
ENGINE_T_END, ENGINE_T_END_QUICK = 2.0, 0.5   # s simulated per engine
ENGINE_CASE = {"load_ratio": 0.5, "q0": (0.1, 0.1)}
TARGET_SPEEDUP = 100.0          # x the linalg.solve baseline
TARGET_SPEEDUP_SCALAR = 200.0   # x the scalar-RHS solve_ivp loop
TARGET_TRAJ_PER_S = 5000.0      # all cores
TARGET_DASK_SHARE = 0.20        # Dask LocalCluster throughput within 20 % of local all-core
TARGET_HARNESS_SHARE = 0.10
DEFAULT_RUN_JSON = Path("reports/default/run.json")


def workload(n: int, seed: int = SEED):
    """The benchmark's members: (params list, states (n, 4))."""
    from reference.stability import flutter_load

    rng = np.random.default_rng(seed)
    base = ColumnParams()
    flutter = {g: flutter_load(base.with_(g=g)) for g in (base.g, 0.0)}
    a = np.exp(rng.uniform(np.log(AMPLITUDES[0]), np.log(AMPLITUDES[1]), n))
    ratio = rng.uniform(-1.0, 1.0, n)
    load = rng.uniform(*LOAD_RATIOS, n)
    params, states = [], np.zeros((n, 4))
    for i in range(n):
        g = base.g if i % 2 == 0 else 0.0
        params.append(base.with_(g=g, F=load[i] * flutter[g]))
        states[i, :2] = a[i], a[i] * ratio[i]
    return params, states


def scalar_rhs(t, y, wk, wg, wf):
    """The exact model's RHS as a user writes it: plain Python on scalars, 2x2 inverse by hand.

    Written out here on purpose (not ``ExactModel.rhs``): it is the second baseline, what a
    careful user of scipy writes in a few lines for Eq. (31) / m L^2 with
    c = cos(q1 - q2), s = sin(q1 - q2), G = (3 sin q1, sin q2), P = sin(q1 - q2);
    its max error against the reference in the output shows it is the same model.
    """
    q1, q2, w1, w2 = y
    d = q1 - q2
    c, s = math.cos(d), math.sin(d)
    r1 = -s * w2 * w2 - wk * (2.0 * q1 - q2) + wg * 3.0 * math.sin(q1) + wf * s
    r2 = s * w1 * w1 - wk * (q2 - q1) + wg * math.sin(q2)
    det = 3.0 - c * c
    return [w1, w2, (r1 - c * r2) / det, (3.0 * r2 - c * r1) / det]


def _timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def _best_of(fn, repeat: int = REPEAT):
    """``_timed`` ``repeat`` times: (last output, least wall time, least CPU time). The
    least of a few runs is the run least disturbed by the rest of a shared machine; every
    row of a table (baselines and batch paths alike) is measured this way."""
    runs = [_timed(fn) for _ in range(repeat)]
    return runs[-1][0], min(r[1] for r in runs), min(r[2] for r in runs)


def _max_q_err(y, y_ref) -> float:
    """Max |q - q_ref| over members, samples and both angles (rad); y (..., m, 4)."""
    return float(np.max(np.abs(np.asarray(y)[..., :2] - np.asarray(y_ref)[..., :2])))


def _grid(t_end=T_END, dt=DT_OUT) -> np.ndarray:
    return np.arange(int(round(t_end / dt)) + 1) * dt


def _fmt(x, spec=".3g"):
    return "-" if x is None else format(x, spec)


def _verdict(met: bool, applies: bool = True, needs: str = "n >= 1000") -> str:
    return ("MET" if met else "NOT MET") if applies else f"n/a (needs {needs})"
