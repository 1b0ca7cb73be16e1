"""One map cell: its cache key and the record its run leaves (the computing part of a map).

The key of a cell is the sha256 of everything that determines its record: model, column
parameters, initial state, run length, output grid, tolerances, bound, the package versions
and ``code_fingerprint()`` -- the source files that compute the record (the analytic models
and integrators in ``reference/``, the column and trajectory in ``models/``, the signal
measures and this module). Classification thresholds are not in the key: classes are
derived from the stored record when a map is assembled (``crossval.postflutter.maps``).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from models.column import ColumnParams
from models.trajectory import OK

MAP_RTOL, MAP_ATOL = 1e-9, 1e-11
#: s, the late-window sampling step of a map cell: the parabola-refined window maximum is
#: then good to (omega h)^3 / (9 sqrt 3) ~ 3e-3 relative at omega ~ 7.4 rad/s
MAP_DT_OUT = 0.05
#: rad, the bound of every cell: a bar swung to the hanging position
SWING_OVER = math.pi

_ROOT = Path(__file__).resolve().parents[2]
_FILES = ("models/column.py", "models/trajectory.py", "models/settings.py",
          "crossval/metrics.py", "crossval/postflutter/measures.py",
          "crossval/postflutter/cells.py")


def sha256_json(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def code_fingerprint() -> str:
    """sha256 over reference/**.py and the files in _FILES (the code a cell record depends on)."""
    files = sorted((_ROOT / "reference").rglob("*.py")) + [_ROOT / f for f in _FILES]
    h = hashlib.sha256()
    for p in files:
        if p.exists():
            h.update(str(p.relative_to(_ROOT)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def code_identity() -> dict:
    """Package versions and the code fingerprint, once per map run."""
    from crossval.runner import package_versions
    return {"versions": package_versions(), "code": code_fingerprint()}


def cell_key(model: str, params: ColumnParams, y0, t_end: float, dt_out: float, rtol: float,
             atol: float, identity: dict) -> str:
    return sha256_json({"model": model, "params": params.as_dict(),
                        "y0": [float(v) for v in y0], "t_end": t_end, "dt_out": dt_out,
                        "rtol": rtol, "atol": atol, "max_angle": SWING_OVER, **identity})


def late_grid(t_end: float, dt_out: float) -> np.ndarray:
    """t = 0, then the late window [t_end / 2, t_end] every dt_out (the batch path needs a
    grid that starts at 0; the bound is checked on every step, sampled or not)."""
    k = int(round(0.5 * t_end / dt_out))
    return np.concatenate([[0.0], t_end - dt_out * np.arange(k, -1, -1)])


def measure_cell(t, y: np.ndarray, n_samples: int, status: str, t_fail) -> dict:
    """The stored record of one cell from its samples on ``late_grid``: status, t_fail, the
    late-window amplitude of q1, q2 and band of q1 (rad), and the signed extremes of q1 over
    the late window, ``min_q1`` / ``max_q1`` (rad): of one sign when the motion never passes
    the upright there (settled about a buckled equilibrium, ``maps.classify``)."""
    from crossval.postflutter.measures import Window, amplitude_band, window_amplitude

    rec = {"status": status, "t_fail": None if t_fail is None or not math.isfinite(t_fail)
           else float(t_fail), "amp_q1": None, "amp_q2": None, "low_q1": None, "high_q1": None}
    if status != OK:
        return rec
    t, y = t[1:n_samples], y[1:n_samples]
    w = Window(float(t[0]), float(t[-1]))
    amp = window_amplitude(t, y[:, :2], w)
    band = amplitude_band(t, y[:, 0], w)
    rec.update(amp_q1=float(amp[0]), amp_q2=float(amp[1]),
               min_q1=float(np.min(y[:, 0])), max_q1=float(np.max(y[:, 0])),
               low_q1=None if band.n_peaks == 0 else band.low,
               high_q1=None if band.n_peaks == 0 else band.high)
    return rec


def measure_chunk(item) -> list[dict]:
    """The records of one chunk of cells (the task of a map, run here or on a Dask worker):
    ``item`` = (model, ColumnParams list, initial states (n, 4), grid (``late_grid``), rtol,
    atol, numba threads or None for all) -> one ``measure_cell`` record per cell, in order.
    The cells are integrated member by member (``reference.batch.integrate_batch``), so a
    record does not depend on the chunk it was computed in."""
    from reference.batch import integrate_batch
    model, params, states, t_eval, rtol, atol, workers = item
    res = integrate_batch(model, params, states, t_eval, rtol=rtol, atol=atol,
                          max_angle=SWING_OVER, workers=workers)
    y_all = np.ma.getdata(res.y)
    return [measure_cell(t_eval, y_all[m], int(res.n_samples[m]), res.status[m],
                         float(res.t_fail[m])) for m in range(len(params))]
