"""Numba-compiled per-member DOP853 loop for ``reference.batch`` (numba: a project dependency).

The same algorithm as ``scipy.integrate.solve_ivp(method="DOP853")`` with a terminal
bound event (``reference.integrate._bound_events``), written as a scalar loop so that
numba compiles it: the 12-stage 8(5,3) pair with scipy's tableau
(``scipy.integrate._ivp.dop853_coefficients``), scipy's initial-step choice, error norm
and step-size controller (safety 0.9, factors 0.2..10, exponent -1/8), the 7th-order
dense output on three extra stages, and the bound event
``g_j(t) = max_angle - |q_j(t)|`` (direction -1) located on the dense output to
4 eps, as ``brentq`` does in ``solve_ivp``. scipy's solver is Python per step; this
loop exists only because that per-step cost is what the batch path removes.

The right-hand side is compiled from the model's own four term functions
(``coupling``, ``gyroscopic``, ``gravity``, ``follower``) and the closed form of
``TwoBarColumnModel.rhs``, Eq. (31) / m L^2:

    q1'' = (R1 - c R2) / (3 - c^2),  q2'' = (3 R2 - c R1) / (3 - c^2),
    R1 = -s q2'^2 - w_k (2 q1 - q2) + w_g G1 + w_F P - w_c1 q1' + w_c2 (q2' - q1'),
    R2 = s q1'^2 - w_k (q2 - q1) + w_g G2 - w_c2 (q2' - q1').

The integrator is compiled once (and cached on disk by numba); the four term
functions reach it as first-class function values (``numba.cfunc``), held per function
and keyed by the identity of that function *and* the current values of the module-level
numbers it reads (e.g. ``paper.FOLLOWER_CUBE``), so that a monkeypatched coefficient is
compiled in, never silently ignored; each is a generated file cached on disk by numba
whose name holds a hash of the source and those numbers (``reference.kernel_cache.
term_cfunc``), so a process loads the cfuncs instead of compiling them. The kernel specialized
on a model's terms is written out as a file and cached on disk too
(``reference.kernel_cache``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

# the tableau, controller constants and status codes: written once for both backends
from reference.dop853 import (CODE_BUDGET, CODE_DIVERGED, CODE_FAILED, CODE_OK, ERROR_EXPONENT,
                              INTERPOLATOR_POWER, MAX_FACTOR, MIN_FACTOR, N_STAGES,
                              N_STAGES_EXTENDED, ROOT_XTOL, SAFETY)
from reference.dop853 import A as _A
from reference.dop853 import B as _B
from reference.dop853 import D as _D
from reference.dop853 import E3 as _E3
from reference.dop853 import E5 as _E5

_NS, _NSE, _IP = N_STAGES, N_STAGES_EXTENDED, INTERPOLATOR_POWER

TERM_NAMES = ("coupling", "gyroscopic", "gravity", "follower")
#: the term functions' signatures as numba's text (also written into the generated files of
#: reference.kernel_cache.term_cfunc)
_SIG_SCALAR = "float64(float64, float64)"
_SIG_PAIR = "UniTuple(float64, 2)(float64, float64)"
_TERM_SIGNATURES = {"coupling": _SIG_SCALAR, "gyroscopic": _SIG_SCALAR,
                    "gravity": _SIG_PAIR, "follower": _SIG_SCALAR}
_TERMS: dict = {}
_JIT_TERMS: dict = {}
#: members handed to a thread at a time (dynamic scheduling of the parallel loop)
CHUNK_MEMBERS = 4


def term_key(model_cls) -> tuple:
    """Cache key of a model class: its four term functions and the numbers they read."""
    key = []
    for name in TERM_NAMES:
        fn = getattr(model_cls, name)
        consts = tuple((g, fn.__globals__[g]) for g in fn.__code__.co_names
                       if isinstance(fn.__globals__.get(g), (int, float)))
        key.append((fn, consts))
    return tuple(key)


def get_terms(model_cls) -> tuple:
    """The model's four term functions as cfuncs, one per term function and the numbers it
    reads (``term_key``): held once per process for every model class that shares them (the
    error budget's hybrids share the paper's and the exact model's), loaded from the
    generated files of ``reference.kernel_cache.term_cfunc`` (compiled once per machine),
    else -- a term that cannot be written to a file, a cache folder that cannot be
    written -- compiled here."""
    from reference import kernel_cache
    terms = []
    for name, term in zip(TERM_NAMES, term_key(model_cls)):
        cfunc = _TERMS.get(term)
        if cfunc is None:
            try:
                cfunc = kernel_cache.term_cfunc(model_cls, name, _TERM_SIGNATURES[name])
            except (kernel_cache.Unsupported, OSError):
                cfunc = numba.cfunc(_TERM_SIGNATURES[name])(getattr(model_cls, name))
            _TERMS[term] = cfunc
        terms.append(cfunc)
    return tuple(terms)


def is_specialized(model_cls) -> bool:
    """Whether the kernel specialized on the model's terms costs no compile here: this
    process holds it, or its generated file and numba's compiled code are in the on-disk
    cache (``reference.kernel_cache``)."""
    from reference import kernel_cache
    return (term_key(model_cls) in _JIT_TERMS and bool(_SPECIALIZED)) or kernel_cache.is_cached(model_cls)


def get_jit_terms(model_cls) -> tuple:
    """The model's four term functions as numba dispatchers (compiled once per key): the
    kernel called with them is compiled for this model with the terms inlined -- about 1.5x
    faster per member than through the cfuncs of ``get_terms``, but compiled in every
    process (a few seconds; numba cannot cache a kernel specialized on a function)."""
    key = term_key(model_cls)
    terms = _JIT_TERMS.get(key)
    if terms is None:
        terms = tuple(numba.njit(getattr(model_cls, name)) for name in TERM_NAMES)
        _JIT_TERMS[key] = terms
    return terms


@numba.njit(cache=True)
def _rhs(cpl, gyr, grv, fol, y, w, out):
    """Closed form of TwoBarColumnModel.rhs for one state (see the module docstring);
    w = (w_k, w_g, w_F, w_c1, w_c2)."""
    wk, wg, wf, wc1, wc2 = w[0], w[1], w[2], w[3], w[4]
    q1, q2, w1, w2 = y[0], y[1], y[2], y[3]
    c = cpl(q1, q2)
    s = gyr(q1, q2)
    g1, g2 = grv(q1, q2)
    p = fol(q1, q2)
    d2 = wc2 * (w2 - w1)
    r1 = -s * w2 * w2 - wk * (2.0 * q1 - q2) + wg * g1 + wf * p - wc1 * w1 + d2
    r2 = s * w1 * w1 - wk * (q2 - q1) + wg * g2 - d2
    inv_det = 1.0 / (3.0 - c * c)
    out[0] = w1
    out[1] = w2
    out[2] = (r1 - c * r2) * inv_det
    out[3] = (3.0 * r2 - c * r1) * inv_det


@numba.njit(cache=True)
def _rms(v):
    acc = 0.0
    for j in range(4):
        acc += v[j] * v[j]
    return math.sqrt(acc / 4.0)


@numba.njit(cache=True)
def _dense_eval(F, y_old, x, out):
    """Dop853DenseOutput: nested Horner in x and (1 - x), then + y_old."""
    for j in range(4):
        out[j] = 0.0
    for i in range(_IP):
        for j in range(4):
            out[j] += F[_IP - 1 - i, j]
            out[j] *= x if i % 2 == 0 else (1.0 - x)
    for j in range(4):
        out[j] += y_old[j]

@numba.njit(cache=True)
def _stages(cpl, gyr, grv, fol, K, y, h, s_lo, s_hi, w, ys, tmp):
    """Runge-Kutta stages s_lo..s_hi-1 into K: K[s] = f(y + h sum_r A[s, r] K[r])."""
    for s in range(s_lo, s_hi):
        for j in range(4):
            acc = 0.0
            for r in range(s):
                acc += K[r, j] * _A[s, r]
            ys[j] = y[j] + acc * h
        _rhs(cpl, gyr, grv, fol, ys, w, tmp)
        for j in range(4):
            K[s, j] = tmp[j]


@numba.njit(cache=True)
def _integrate_one(cpl, gyr, grv, fol, y0, w, t_eval, rtol, atol, max_angle,
                   out_y, K, F, work, max_steps, stop):
    """One member. Returns (n_samples, status code, t_fail, nfev, n_steps)."""
    t_end = t_eval[-1]
    m = t_eval.shape[0]
    y, y_new, y_old, tmp, f, f_new, ys = (work[0], work[1], work[2], work[3], work[4],
                                          work[5], work[6])
    for j in range(4):
        y[j] = y0[j]
    _rhs(cpl, gyr, grv, fol, y, w, f)
    nfev = 1
    # -- select_initial_step (scipy.integrate._ivp.common), error estimator order 7
    for j in range(4):
        tmp[j] = y[j] / (atol + abs(y[j]) * rtol)
    d0 = _rms(tmp)
    for j in range(4):
        tmp[j] = f[j] / (atol + abs(y[j]) * rtol)
    d1 = _rms(tmp)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t_end)
    for j in range(4):
        ys[j] = y[j] + h0 * f[j]
    _rhs(cpl, gyr, grv, fol, ys, w, f_new)
    nfev += 1
    for j in range(4):
        tmp[j] = (f_new[j] - f[j]) / (atol + abs(y[j]) * rtol)
    d2 = _rms(tmp) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    h_abs = min(100.0 * h0, h1, t_end)

    t = 0.0
    i_out = 0
    g1_old = max_angle - abs(y[0])
    g2_old = max_angle - abs(y[1])
    n_steps = 0
    while True:
        # the step budget, or the wall-clock budget (stop[0] set by run's timer thread while
        # the kernel runs without the GIL): status "budget" at t
        if n_steps >= max_steps or stop[0] != 0:
            if i_out == 0:              # stopped before its first step: keep the t = 0 sample
                for j in range(4):       # (what the dense output gives there: y itself)
                    out_y[0, j] = y[j]
                i_out = 1
            return i_out, CODE_BUDGET, t, nfev, n_steps
        # -- one accepted step (RungeKutta._step_impl)
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs < min_step:
            h_abs = min_step
        rejected = False
        while True:
            if h_abs < min_step:
                return i_out, CODE_FAILED, t, nfev, n_steps
            t_new = t + h_abs
            if t_new > t_end:
                t_new = t_end
            h = t_new - t
            h_abs = abs(h)
            for j in range(4):
                K[0, j] = f[j]
            _stages(cpl, gyr, grv, fol, K, y, h, 1, _NS, w, ys, tmp)
            for j in range(4):
                acc = 0.0
                for r in range(_NS):
                    acc += K[r, j] * _B[r]
                y_new[j] = y[j] + h * acc
            _rhs(cpl, gyr, grv, fol, y_new, w, f_new)
            nfev += _NS
            for j in range(4):
                K[_NS, j] = f_new[j]
            # -- DOP853._estimate_error_norm
            e5 = 0.0
            e3 = 0.0
            for j in range(4):
                sc = atol + max(abs(y[j]), abs(y_new[j])) * rtol
                a5 = 0.0
                a3 = 0.0
                for r in range(_NS + 1):
                    a5 += K[r, j] * _E5[r]
                    a3 += K[r, j] * _E3[r]
                a5 /= sc
                a3 /= sc
                e5 += a5 * a5
                e3 += a3 * a3
            if e5 == 0.0 and e3 == 0.0:
                err = 0.0
            else:
                err = h_abs * e5 / math.sqrt((e5 + 0.01 * e3) * 4.0)
            if err < 1.0:
                if err == 0.0:
                    factor = MAX_FACTOR
                else:
                    factor = min(MAX_FACTOR, SAFETY * err ** ERROR_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                break
            factor = SAFETY * err ** ERROR_EXPONENT
            if not factor > MIN_FACTOR:       # also catches a NaN error norm
                factor = MIN_FACTOR
            h_abs *= factor
            rejected = True
        n_steps += 1
        t_old = t
        for j in range(4):
            y_old[j] = y[j]
            y[j] = y_new[j]
            f[j] = f_new[j]
        t = t_new

        # -- bound event (solve_ivp find_active_events, direction -1) and output points
        g1_new = max_angle - abs(y[0])
        g2_new = max_angle - abs(y[1])
        hit1 = g1_old >= 0.0 and g1_new <= 0.0
        hit2 = g2_old >= 0.0 and g2_new <= 0.0
        g1_old = g1_new
        g2_old = g2_new
        t_stop = np.inf if (hit1 or hit2) else t
        i_hi = i_out
        while i_hi < m and t_eval[i_hi] <= t:
            i_hi += 1
        if i_hi > i_out or hit1 or hit2:
            # -- DOP853._dense_output_impl: three extra stages and the F coefficients
            _stages(cpl, gyr, grv, fol, K, y_old, h, _NS + 1, _NSE, w, ys, tmp)
            nfev += _NSE - _NS - 1
            for j in range(4):
                dy = y[j] - y_old[j]
                F[0, j] = dy
                F[1, j] = h * K[0, j] - dy
                F[2, j] = 2.0 * dy - h * (f[j] + K[0, j])
                for r in range(_IP - 3):
                    acc = 0.0
                    for s in range(_NSE):
                        acc += _D[r, s] * K[s, j]
                    F[3 + r, j] = h * acc
            for jq in range(2):
                if (jq == 0 and hit1) or (jq == 1 and hit2):
                    # bisection on the dense output, to 4 eps as brentq in solve_ivp
                    lo = t_old
                    hi = t
                    while hi - lo > ROOT_XTOL * (1.0 + abs(hi)):
                        mid = 0.5 * (lo + hi)
                        _dense_eval(F, y_old, (mid - t_old) / h, tmp)
                        if max_angle - abs(tmp[jq]) > 0.0:
                            lo = mid
                        else:
                            hi = mid
                    root = 0.5 * (lo + hi)
                    if root < t_stop:
                        t_stop = root
            while i_out < m and t_eval[i_out] <= t_stop:
                _dense_eval(F, y_old, (t_eval[i_out] - t_old) / h, tmp)
                for j in range(4):
                    out_y[i_out, j] = tmp[j]
                i_out += 1
            if hit1 or hit2:
                return i_out, CODE_DIVERGED, t_stop, nfev, n_steps
        if t >= t_end:
            return i_out, CODE_OK, np.nan, nfev, n_steps


@numba.njit(cache=True, parallel=True, nogil=True)
def _kernel(cpl, gyr, grv, fol, Y0, W, t_eval, rtol, atol, max_angle, out_y, out_n, out_code,
            out_tfail, out_nfev, out_nsteps, max_steps, stop):
    """All members, in parallel over members (numba ``prange``, one member per iteration:
    each member's arithmetic is the same whichever thread runs it, so the result does not
    depend on the thread count): Y0 (n, 4), W (n, 5) = (w_k, w_g, w_F, w_c1, w_c2), rtol
    and atol (n,), out_y (n, m, 4). Runs without the GIL (``nogil``), so that the timer
    thread of ``run`` can raise the wall-clock flag while it runs."""
    for i in numba.prange(Y0.shape[0]):
        K = np.empty((_NSE, 4))
        F = np.empty((_IP, 4))
        work = np.empty((7, 4))
        n_out, code, t_fail, nfev, n_steps = _integrate_one(
            cpl, gyr, grv, fol, Y0[i], W[i], t_eval, rtol[i], atol[i],
            max_angle, out_y[i], K, F, work, max_steps, stop)
        out_n[i] = n_out
        out_code[i] = code
        out_tfail[i] = t_fail
        out_nfev[i] = nfev
        out_nsteps[i] = n_steps


@numba.njit(cache=True, parallel=True, nogil=True)
def first_bad_samples(y, n_samples, max_angle, out):
    """out[i] = index of member i's first kept sample (of its n_samples[i]) that is
    non-finite or has an angle beyond max_angle, or n_samples[i] if none: y (n, m, 2 nq)
    with the nq angles first; in parallel over members."""
    nq = y.shape[2] // 2
    for i in numba.prange(y.shape[0]):
        k = n_samples[i]
        out[i] = k
        for s in range(k):
            ok = True
            for j in range(y.shape[2]):
                if not math.isfinite(y[i, s, j]):
                    ok = False
            for j in range(nq):
                if abs(y[i, s, j]) > max_angle:
                    ok = False
            if not ok:
                out[i] = s
                break


#: the kernel and the functions it calls (also written out by ``reference.kernel_cache``)
CHAIN = ("_rhs", "_rms", "_dense_eval", "_stages", "_integrate_one", "_kernel")
_SPECIALIZED: list = []


def _specialized_kernel():
    """``_kernel`` and the functions it calls, compiled from the same source without the
    disk cache: a kernel specialized on a model's term functions is never found in the
    cache again (its key holds the functions' identity), so writing it there would only
    grow the cache by one entry per process and model."""
    if not _SPECIALIZED:
        import types
        namespace = dict(globals())
        for name in CHAIN:
            fn = globals()[name].py_func
            namespace[name] = numba.njit(parallel=name == "_kernel", nogil=name == "_kernel")(
                types.FunctionType(fn.__code__, namespace, name, fn.__defaults__, fn.__closure__))
        _SPECIALIZED.append(namespace["_kernel"])
    return _SPECIALIZED[0]


def specialized(model_cls):
    """(kernel, term arguments) of the kernel specialized on the model's terms: the generated
    file's, compiled once per machine (``reference.kernel_cache``; no term arguments), else
    -- terms that cannot be written to a file, a cache folder that cannot be written -- the
    in-process one (``_specialized_kernel`` with ``get_jit_terms``)."""
    from reference import kernel_cache
    kernel, _ = kernel_cache.kernel_for(model_cls)
    if kernel is not None:
        return kernel, ()
    return _specialized_kernel(), get_jit_terms(model_cls)


def max_threads() -> int:
    """Threads the kernel may use in this process (``NUMBA_NUM_THREADS``: the cores, or what
    the parent pool allotted, e.g. joblib/loky sets it in its workers)."""
    return int(numba.config.NUMBA_NUM_THREADS)


def run(model_cls, Y0: np.ndarray, W: np.ndarray, t_eval: np.ndarray, rtol: np.ndarray,
        atol: np.ndarray, max_angle: float, threads: int = 1, specialize: bool = False,
        max_steps: int = 1_000_000, max_wall_time: float | None = None):
    """Integrate members Y0 (n, 4) with coefficients W (n, 5) (``reference.models.base.
    COEFFICIENTS``) and tolerances rtol, atol (n,).

    threads: kernel threads (1 .. ``max_threads()``); specialize: compile the model's terms
    into the kernel (``get_jit_terms``) instead of calling them through function pointers
    (``get_terms``). Neither changes a single bit of the result (same operations in the same
    order, no fast-math); both only change the speed. max_steps: step budget of each
    member (accepted steps); a member beyond it stops with CODE_BUDGET. max_wall_time: s,
    optional budget of the whole call: a timer thread raises a flag the kernel reads at
    every step (the kernel runs without the GIL), and every member still running then stops
    with CODE_BUDGET at its current time, keeping its samples.

    Returns (y (n, m, 4) NaN after a member stopped, n_samples, status code, t_fail,
    nfev, n_steps).
    """
    kernel, terms = (_kernel, get_terms(model_cls)) if not specialize else specialized(model_cls)
    n, m = Y0.shape[0], t_eval.shape[0]
    out_y = np.empty((n, m, 4))
    out_n = np.zeros(n, dtype=np.int64)
    out_code = np.zeros(n, dtype=np.int64)
    out_tfail = np.full(n, np.nan)
    out_nfev = np.zeros(n, dtype=np.int64)
    out_nsteps = np.zeros(n, dtype=np.int64)
    stop = np.zeros(1, dtype=np.int64)
    args = (np.ascontiguousarray(Y0, dtype=float), np.ascontiguousarray(W, dtype=float),
            np.ascontiguousarray(t_eval, dtype=float), np.ascontiguousarray(rtol, dtype=float),
            np.ascontiguousarray(atol, dtype=float), float(max_angle), out_y, out_n, out_code,
            out_tfail, out_nfev, out_nsteps, int(max_steps), stop)
    timer = None
    if max_wall_time is not None:
        import threading
        # compile first (a call on no member), so that the budget counts integration only
        kernel(*terms, *(a[:0] if isinstance(a, np.ndarray) and a is not stop else a
                         for a in args))
        timer = threading.Timer(float(max_wall_time), stop.__setitem__, args=(0, 1))
        timer.daemon = True
        timer.start()
    previous = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(threads), max_threads())))
    try:
        # dynamic scheduling, a few members at a time: members differ in cost (a diverged
        # member stops early), so a static split would leave one thread idle at the end
        with numba.parallel_chunksize(CHUNK_MEMBERS):
            kernel(*terms, *args)
    finally:
        numba.set_num_threads(previous)
        if timer is not None:
            timer.cancel()
    for i in np.flatnonzero(out_n < m):
        out_y[i, out_n[i]:] = np.nan
    return out_y, out_n, out_code, out_tfail, out_nfev, out_nsteps
