"""The numpy backend of the batch path: the members advance in lock step, one DOP853 step
attempt per member per pass with its own step size, the stages vectorized over the batch
through the model's own ``rhs`` on y of shape (4, n) with per-member coefficients.

What it is for: the fallback of ``backend="auto"`` for a model whose term functions numba
cannot compile (``reference.batch._run_group``: a user's model may use anything numpy
accepts), and runs of a model's own Python methods as written (mutation tests). The same
tableau, controller, dense output and bound event as ``reference._batch_numba``; the two
agree within the local error budget with the same step counts (``tests/test_batch.py``),
not bit for bit: the model's ``rhs`` and the compiled closed form round differently.
"""

from __future__ import annotations

import time

import numpy as np

from models.settings import DEFAULT_MAX_STEPS
from reference.dop853 import (CODE_BUDGET, CODE_DIVERGED, CODE_FAILED, ERROR_EXPONENT,
                              INTERPOLATOR_POWER, MAX_FACTOR, MIN_FACTOR, N_STAGES,
                              N_STAGES_EXTENDED, ROOT_XTOL, SAFETY)
from reference.dop853 import A as _A
from reference.dop853 import B as _B
from reference.dop853 import D as _D
from reference.dop853 import E3 as _E3
from reference.dop853 import E5 as _E5
from reference.models.base import COEFFICIENTS

_NS, _NSE, _IP = N_STAGES, N_STAGES_EXTENDED, INTERPOLATOR_POWER


# the stage times c_i h of the tableau are not needed: every model is autonomous


class _SubsetRHS:
    """The model's vectorized ``rhs`` restricted to some members of the batch."""

    def __init__(self, model_cls, params_list):
        singles = [model_cls(p) for p in params_list]
        self.model = model_cls(params_list[0])
        self.model.params = tuple(params_list)  # array coefficients: many parameter sets
        self.w = {name: np.array([getattr(s, name) for s in singles])
                  for name in COEFFICIENTS}

    def __call__(self, members: np.ndarray, y: np.ndarray) -> np.ndarray:
        for name, values in self.w.items():
            setattr(self.model, name, values[members])
        return self.model.rhs(0.0, y)  # autonomous: t is not used


def _rms(v):  # scipy's RMS norm of solve_ivp, per member (rows = components)
    return np.sqrt(np.sum(v * v, axis=0) / v.shape[0])


def _dense(F, y_old, x):
    """Dop853DenseOutput: nested Horner in x and (1 - x) over F (7, 4, k), then + y_old."""
    out = np.zeros_like(y_old)
    for i in range(_IP):
        out += F[_IP - 1 - i]
        out *= x if i % 2 == 0 else (1.0 - x)
    return out + y_old


def _integrate_numpy(rhs: _SubsetRHS, Y0, t_eval, RT, AT, max_angle,
                     max_steps=DEFAULT_MAX_STEPS, max_wall_time=None):
    """Lock-step DOP853 over the members Y0 (n, 4) with tolerances RT, AT (n,)."""
    n, m = Y0.shape[0], t_eval.shape[0]
    t_end = t_eval[-1]
    out_y = np.empty((n, m, 4))
    out_n = np.zeros(n, dtype=np.int64)
    code = np.zeros(n, dtype=np.int64)
    t_fail = np.full(n, np.nan)
    nfev = np.zeros(n, dtype=np.int64)
    n_steps = np.zeros(n, dtype=np.int64)

    idx = np.arange(n)                       # batch indices of the active members
    y = Y0.T.copy()                          # (4, na)
    f = rhs(idx, y)
    rtol, atol = RT, AT
    # scipy's select_initial_step (solve_ivp), error estimator order 7
    scale = atol + np.abs(y) * rtol
    d0, d1 = _rms(y / scale), _rms(f / scale)
    h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / np.where(d1 > 0, d1, 1.0))
    h0 = np.minimum(h0, t_end)
    d2 = _rms((rhs(idx, y + h0 * f) - f) / scale) / h0
    nfev += 2
    with np.errstate(divide="ignore"):
        h1 = np.where((d1 <= 1e-15) & (d2 <= 1e-15), np.maximum(1e-6, h0 * 1e-3),
                      (0.01 / np.maximum(d1, d2)) ** (1.0 / 8.0))
    h_abs = np.minimum(np.minimum(100 * h0, h1), t_end)
    t = np.zeros(n)
    i_out = np.zeros(n, dtype=np.int64)
    g_old = max_angle - np.abs(y[:2])
    rejected = np.zeros(n, dtype=bool)
    wall0 = time.perf_counter()

    with np.errstate(all="ignore"):
        while idx.size:
            na = idx.size
            done = np.zeros(na, dtype=bool)
            # RungeKutta._step_impl, one attempt per member
            # the budgets: a member with max_steps accepted steps, or every member once
            # max_wall_time has passed, stops with CODE_BUDGET
            over = n_steps[idx] >= max_steps
            if max_wall_time is not None and time.perf_counter() - wall0 > max_wall_time:
                over[:] = True
            if over.any():
                code[idx[over]] = CODE_BUDGET
                t_fail[idx[over]] = t[over]
                done |= over
            min_step = 10.0 * np.abs(np.nextafter(t, np.inf) - t)
            fresh = ~rejected
            h_abs[fresh] = np.maximum(h_abs[fresh], min_step[fresh])
            too_small = h_abs < min_step
            if too_small.any():
                code[idx[too_small]] = CODE_FAILED
                t_fail[idx[too_small]] = t[too_small]
                done |= too_small
            t_new = np.minimum(t + h_abs, t_end)
            h = t_new - t
            h_abs = np.abs(h)
            K = np.empty((_NSE, 4, na))
            K[0] = f
            for s in range(1, _NS):
                K[s] = rhs(idx, y + np.tensordot(_A[s, :s], K[:s], axes=1) * h)
            y_new = y + h * np.tensordot(_B, K[:_NS], axes=1)
            K[_NS] = rhs(idx, y_new)
            nfev[idx] += _NS
            scale = AT[idx] + np.maximum(np.abs(y), np.abs(y_new)) * RT[idx]
            e5 = np.sum((np.tensordot(_E5, K[:_NS + 1], axes=1) / scale) ** 2, axis=0)
            e3 = np.sum((np.tensordot(_E3, K[:_NS + 1], axes=1) / scale) ** 2, axis=0)
            err = np.where((e5 == 0) & (e3 == 0), 0.0, h_abs * e5 / np.sqrt((e5 + 0.01 * e3) * 4))
            accepted = (err < 1.0) & ~done
            grow = np.where(err == 0.0, MAX_FACTOR,
                            np.minimum(MAX_FACTOR, SAFETY * err ** ERROR_EXPONENT))
            grow = np.where(rejected, np.minimum(1.0, grow), grow)
            shrink = SAFETY * err ** ERROR_EXPONENT
            shrink = np.where(shrink > MIN_FACTOR, shrink, MIN_FACTOR)   # NaN norm -> 0.2
            h_abs = h_abs * np.where(accepted, grow, shrink)
            rejected = ~accepted

            a = np.flatnonzero(accepted)
            if a.size:
                t_old, y_old, h_a = t[a], y[:, a], h[a]
                t[a], y[:, a], f[:, a] = t_new[a], y_new[:, a], K[_NS][:, a]
                n_steps[idx[a]] += 1
                g_new = max_angle - np.abs(y_new[:2, a])
                hit = (g_old[:, a] >= 0.0) & (g_new <= 0.0)
                g_old[:, a] = g_new
                hit_any = hit.any(axis=0)
                i_hi = np.searchsorted(t_eval, t_new[a], side="right")
                need = np.flatnonzero((i_hi > i_out[a]) | hit_any)
                if need.size:
                    d = a[need]
                    Kd = K[:, :, d]
                    hd, yd, td = h_a[need], y_old[:, need], t_old[need]
                    for s in range(_NS + 1, _NSE):
                        Kd[s] = rhs(idx[d], yd + np.tensordot(_A[s, :s], Kd[:s], axes=1) * hd)
                    nfev[idx[d]] += _NSE - _NS - 1
                    dy = y[:, d] - yd
                    F = np.empty((_IP, 4, d.size))
                    F[0] = dy
                    F[1] = hd * Kd[0] - dy
                    F[2] = 2.0 * dy - hd * (Kd[_NS] + Kd[0])
                    F[3:] = hd * np.tensordot(_D, Kd, axes=1)
                    hit_d = hit[:, need]
                    t_stop = np.where(hit_d.any(axis=0), np.inf, t_new[d])
                    for jq in (0, 1):  # bisection on the dense output, as brentq to 4 eps
                        sel = np.flatnonzero(hit_d[jq])
                        if not sel.size:
                            continue
                        Fs, ys_, ts_, hs_ = F[:, :, sel], yd[:, sel], td[sel], hd[sel]
                        lo, hi = ts_.copy(), t_new[d][sel]
                        while True:
                            open_ = hi - lo > ROOT_XTOL * (1.0 + np.abs(hi))
                            if not open_.any():
                                break
                            mid = 0.5 * (lo + hi)
                            q = _dense(Fs, ys_, (mid - ts_) / hs_)[jq]
                            inside = max_angle - np.abs(q) > 0.0
                            lo = np.where(open_ & inside, mid, lo)
                            hi = np.where(open_ & ~inside, mid, hi)
                        t_stop[sel] = np.minimum(t_stop[sel], 0.5 * (lo + hi))
                    lo_i = i_out[d]
                    hi_i = np.searchsorted(t_eval, t_stop, side="right")
                    counts = hi_i - lo_i
                    total = int(counts.sum())
                    if total:
                        rep = np.repeat(np.arange(d.size), counts)
                        gi = (np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
                              + np.repeat(lo_i, counts))
                        x = (t_eval[gi] - td[rep]) / hd[rep]
                        vals = _dense(F[:, :, rep], yd[:, rep], x)
                        out_y[idx[d][rep], gi, :] = vals.T
                    i_out[d] = hi_i
                    div = hit_any[need]
                    if div.any():
                        code[idx[d[div]]] = CODE_DIVERGED
                        t_fail[idx[d[div]]] = t_stop[div]
                        done[d[div]] = True
                done[a[t_new[a] >= t_end]] = True
            if done.any():
                out_n[idx[done]] = i_out[done]
                keep = ~done
                idx, y, f, t = idx[keep], y[:, keep], f[:, keep], t[keep]
                h_abs, rejected = h_abs[keep], rejected[keep]
                g_old, i_out = g_old[:, keep], i_out[keep]
    for i in np.flatnonzero(out_n < m):
        out_y[i, out_n[i]:] = np.nan
    return out_y, out_n, code, t_fail, nfev, n_steps
