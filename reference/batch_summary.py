"""Batch sweeps kept as per-member summaries instead of trajectories (memory O(n), not
O(n m)): ``integrate_batch_summary``, ``summarize``, ``BatchSummary``; the same bits as
reducing ``reference.batch.integrate_batch``'s trajectories."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from models.column import ParameterError
from models.settings import DEFAULT_MAX_STEPS
from models.trajectory import OK
from reference.batch import (BatchResult, _check_specialize, _check_t_eval, _resolve_backend,
                             _scalar_or_list, batch_members, integrate_batch, member_tolerances)
from reference.integrate import DEFAULT_ATOL, DEFAULT_RTOL


# -- summaries instead of trajectories ------------------------------------------------
#: samples (members x grid points) of one chunk of ``integrate_batch_summary``: ~32 MB of
#: trajectories held at a time, whatever the batch size
SUMMARY_CHUNK_SAMPLES = 1_000_000


@dataclass(frozen=True)
class BatchSummary:
    """What a sweep keeps of n members: O(n) memory, no trajectories.

    window   : (t0, t1) s, the span the maxima are taken over
    max_abs  : (n, 4) max |y_j| (q1, q2 rad; q1dot, q2dot rad/s) over the member's valid
               samples with t0 <= t <= t1; NaN when it has none there (stopped before t0)
    y_last   : (n, 4) the member's last valid sample; t_last (n,) s, its time (NaN if none)
    n_samples, status, t_fail, message, nfev, n_steps, models, settings, wall_time: as
               ``BatchResult`` (same values: the summary is computed from it, chunk by chunk)
    """

    window: tuple[float, float]
    max_abs: np.ndarray
    y_last: np.ndarray
    t_last: np.ndarray
    n_samples: np.ndarray
    status: tuple[str, ...]
    t_fail: np.ndarray
    message: tuple[str, ...]
    nfev: np.ndarray
    n_steps: np.ndarray
    models: tuple[str, ...]
    settings: dict = field(default_factory=dict)
    wall_time: float = 0.0

    def __len__(self) -> int:
        return len(self.status)

    @property
    def ok(self) -> np.ndarray:
        """(n,) bool: member reached t_end."""
        return np.array([s == OK for s in self.status])


def summarize(res: BatchResult, window: tuple[float, float]) -> dict:
    """The per-member arrays of ``BatchSummary`` from a ``BatchResult``."""
    # the window is a contiguous run of grid points [lo, hi); a member's valid samples in it
    # are [lo, min(hi, n_samples)) -- read in place, member by member (no batch-size copies)
    lo = int(np.searchsorted(res.t, window[0], side="left"))
    hi = int(np.searchsorted(res.t, window[1], side="right"))
    data = np.ma.getdata(res.y)
    max_abs = np.full((len(res), 4), np.nan)
    for i, k in enumerate(np.minimum(np.asarray(res.n_samples), hi)):
        if k > lo:
            max_abs[i] = np.max(np.abs(data[i, lo:k]), axis=0)
    last = np.asarray(res.n_samples) - 1
    has = last >= 0
    y_last = np.full((len(res), 4), np.nan)
    y_last[has] = np.ma.getdata(res.y)[np.flatnonzero(has), last[has]]
    t_last = np.where(has, res.t[np.maximum(last, 0)], np.nan)
    return dict(max_abs=max_abs, y_last=y_last, t_last=t_last)


def integrate_batch_summary(models, params, states, t_eval, *, window=None,
                            rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
                            max_angle: float = math.pi, backend: str = "auto",
                            workers: int | None = None, specialize: bool | None = None,
                            chunk: int | None = None, max_steps: int = DEFAULT_MAX_STEPS,
                            max_wall_time: float | None = None) -> BatchSummary:
    """``integrate_batch`` for sweeps that need summaries, not trajectories.

    The members run in chunks of ``chunk`` (default: ``SUMMARY_CHUNK_SAMPLES`` / grid
    points, at least 64); each chunk's trajectories are reduced to ``BatchSummary`` rows
    and dropped, so memory stays flat in n. window: (t0, t1) s inside [0, t_eval[-1]]
    (default: the whole run). max_wall_time is the whole call's budget (each chunk gets
    what is left). Other arguments as ``integrate_batch``; the statuses, step
    counts and samples the summary is computed from are the same bits as one
    ``integrate_batch`` call on all members.
    """
    from reference.batch import check_budgets
    max_steps, max_wall_time = check_budgets(max_steps, max_wall_time)
    models_l, params_l, Y0 = batch_members(models, params, states)
    n = len(models_l)
    t_eval = _check_t_eval(t_eval)
    RT = member_tolerances("rtol", rtol, n)
    AT = member_tolerances("atol", atol, n)
    if window is None:
        window = (0.0, float(t_eval[-1]))
    try:
        w0, w1 = (float(v) for v in window)
    except (TypeError, ValueError):
        raise ParameterError("window", window, "must be two times (t0, t1) in s") from None
    if not (0.0 <= w0 < w1 <= t_eval[-1]):
        raise ParameterError("window", window, f"must satisfy 0 <= t0 < t1 <= t_end = "
                             f"{t_eval[-1]:g} s")
    if chunk is None:
        chunk = max(64, SUMMARY_CHUNK_SAMPLES // t_eval.size)
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ParameterError("chunk", chunk, "must be an integer >= 1 (members per chunk)")
    if specialize is None and _resolve_backend(backend) == "numba":  # decided on the whole batch
        specialize = _check_specialize(None, n, float(t_eval[-1]), set(models_l))
    start = time.perf_counter()
    parts, settings, used = [], {}, set()
    for lo in range(0, n, chunk):
        sl = slice(lo, min(n, lo + chunk))
        left = (None if max_wall_time is None
                else max(max_wall_time - (time.perf_counter() - start), 0.0))
        res = integrate_batch(models_l[sl], params_l[sl], Y0[sl], t_eval, rtol=RT[sl],
                              atol=AT[sl], max_angle=max_angle, backend=backend,
                              workers=workers, specialize=specialize, max_steps=max_steps,
                              max_wall_time=left)
        parts.append({**summarize(res, (w0, w1)), "n_samples": res.n_samples,
                      "status": res.status, "t_fail": res.t_fail, "message": res.message,
                      "nfev": res.nfev, "n_steps": res.n_steps})
        settings = res.settings
        used.update(res.settings["backend"].split("+"))
        del res      # the chunk's trajectories go before the next chunk is allocated
    cat = {k: (tuple(x for p in parts for x in p[k]) if k in ("status", "message")
               else np.concatenate([p[k] for p in parts])) for k in parts[0]}
    settings = {**settings, "rtol": _scalar_or_list(RT), "atol": _scalar_or_list(AT),
                "backend": "+".join(sorted(used)), "batch_size": n, "chunk": int(chunk)}
    return BatchSummary(window=(w0, w1), models=tuple(cls.name for cls in models_l),
                        settings=settings, wall_time=time.perf_counter() - start, **cat)
