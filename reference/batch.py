"""Batch integration of the analytic models: many initial states and parameter sets at once.

Every member of a batch is integrated with its own DOP853 step sequence (per-member
error control, as if it were a single ``solve_ivp(method="DOP853")`` run): the
12-stage 8(5,3) pair of Hairer, Norsett & Wanner (Sec. II.10) with scipy's tableau
(``reference.dop853``), scipy's initial-step choice, error
norm and step-size controller, its 7th-order dense output (used to sample a common
``t_eval`` grid), and the same terminal bound event as ``reference.integrate``:
``g_j(t) = max_angle - |q_j(t)|`` crossing zero downwards stops that member as
"diverged" at the root ``t_fail`` (located on the dense output to 4 eps) without
touching the other members.

Two interchangeable backends compute it:

- ``"numba"`` (numba is a dependency of the project): a compiled scalar loop per member,
  ``reference/_batch_numba.py``, whose right-hand side is compiled from the model's
  own four term functions;
- ``"numpy"`` (``reference/_batch_numpy.py``): the members advance in lock step, one
  step attempt per member per pass with its own step size (stages vectorized over the
  batch through the model's ``rhs``); finished, diverged and failed members leave the
  active set. What it is for (numba being a dependency, not a missing numba): the
  fallback of "auto" for a model class whose term functions numba cannot compile (a
  user's model may use anything numpy accepts), and runs of a model's own Python
  methods as written (the mutation tests change ``residual``, which the compiled closed
  form does not call). It agrees with the compiled loop within the local error budget,
  with the same step counts, not bit for bit (the closed form and the model's ``rhs``
  round differently: ~1e-12 rad over 10 s at rtol 1e-10, measured).

``"auto"`` takes numba (and numpy for a model whose terms numba cannot compile).
The right-hand side of both is Eq. (31) / m L^2 in closed form (``TwoBarColumnModel.rhs``).

Public API (for sweeps, studies and the CLI):

- ``integrate_batch(models, params, states, t_eval, *, rtol, atol, max_angle, backend,
  workers=None, specialize=None) -> BatchResult``: all members, trajectories (n, m, 4).
  ``workers``: threads of the numba kernel (default: all this process may use,
  ``available_workers()``); the members are spread over the threads a few at a time
  (dynamic schedule). ``specialize``: compile the model's terms into the kernel (~1.5x
  faster per member; a few seconds of compiling once per machine: the kernel is a
  generated file in numba's on-disk cache, ``reference.kernel_cache``); None decides by
  batch size (``SPECIALIZE_MEMBER_SECONDS``), or takes it whenever it is already compiled
  (in this process or on disk). The result does not depend on
  either, bit for bit (``tests/test_batch_parallel.py``); ``settings`` records
  ``threads`` and ``specialized``.
- ``integrate_batch_summary(..., window=(t0, t1), chunk=None) -> BatchSummary``
  (``reference/batch_summary.py``, also importable from here): the same
  members in chunks, kept as per-member summaries (max |y_j| over the window, last sample,
  status, t_fail, step counts): memory O(n) instead of O(n m), the same bits as
  ``summarize(integrate_batch(...), window)``.
- ``integrate_jobs(jobs)``: the drop-in batch version of a loop over ``integrate``.
- ``available_workers()``, ``batch_members(...)``, ``member_tolerances(...)``,
  ``numba_kernel(...)`` (the kernel alone, for profiling).
- ``default_workers(n)``: a context manager; inside it (this thread only) ``workers=None``
  means at most n threads -- for a runner that executes several tasks at once in one
  process (a Dask worker), whose tasks would otherwise each take every core.
- On a Dask cluster: ``crossval.distributed.batch_summary_on`` / ``batch_on`` (chunks of
  members as tasks, the same bits).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import time
from dataclasses import dataclass, field

import numpy as np
from models.column import ColumnParams, ColumnState, ParameterError, check_real
from models.settings import DEFAULT_MAX_STEPS, check_output_size
from models.trajectory import BUDGET, DIVERGED, FAILED, OK, Trajectory, first_bad_sample
from reference.dop853 import CODE_BUDGET, CODE_DIVERGED, CODE_FAILED, CODE_OK
from reference.integrate import DEFAULT_ATOL, DEFAULT_RTOL, ORDER
from reference.models import MODELS, TwoBarColumnModel, get_model
from reference.models.base import COEFFICIENTS

BACKENDS = ("auto", "numba", "numpy")
_STATUS = {CODE_OK: OK, CODE_DIVERGED: DIVERGED, CODE_FAILED: FAILED, CODE_BUDGET: BUDGET}
#: batch size (members x t_end) from which ``specialize=None`` compiles the model's terms
#: into the kernel: ~1.5x less time per member against ~3 s of compiling per model and
#: process on this machine, which 1e5 member-seconds (~2 s of one core) about pay back
SPECIALIZE_MEMBER_SECONDS = 1e5


def numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


# -- the result -------------------------------------------------------------------
@dataclass(frozen=True)
class BatchResult:
    """Samples of n members on one grid.

    t        : (m,) s, the common output grid
    y        : (n, m, 4) [q1, q2, q1dot, q2dot] as a masked array: the samples after a
               member stopped (diverged / failed) are masked, never NaN in the output --
               use ``n_samples`` or ``trajectory(i)``
    n_samples: (n,) number of valid leading samples of each member
    status   : per member "ok" | "diverged" | "failed"; t_fail (n,) s, NaN when ok
    models, params, states0: what each member integrated
    nfev, n_steps: (n,) right-hand-side evaluations and accepted steps per member
    settings : method, order, rtol, atol, max_angle, t_end, backend
    wall_time: s for the whole batch
    """

    t: np.ndarray
    y: np.ndarray
    n_samples: np.ndarray
    status: tuple[str, ...]
    t_fail: np.ndarray
    message: tuple[str, ...]
    models: tuple[str, ...]
    params: tuple[ColumnParams, ...]
    states0: np.ndarray
    nfev: np.ndarray
    n_steps: np.ndarray
    settings: dict = field(default_factory=dict)
    wall_time: float = 0.0

    def __post_init__(self):
        y = np.asarray(self.y, dtype=float)
        valid = np.arange(y.shape[1])[None, :] < np.asarray(self.n_samples)[:, None]
        mask = np.broadcast_to(~valid[:, :, None], y.shape)
        if np.any(y[mask] != 0.0):       # integrate_batch zeroes it already: no second copy
            y = np.where(mask, 0.0, y)
        object.__setattr__(self, "y", np.ma.array(y, mask=mask))

    def __len__(self) -> int:
        return len(self.status)

    @property
    def ok(self) -> np.ndarray:
        """(n,) bool: member reached t_end."""
        return np.array([s == OK for s in self.status])

    def trajectory(self, i: int) -> Trajectory:
        """Member ``i`` as a ``Trajectory`` (valid samples only; wall time = batch share)."""
        k = int(self.n_samples[i])
        y = np.ma.getdata(self.y[i, :k])
        t_fail = None if math.isnan(self.t_fail[i]) else float(self.t_fail[i])
        settings = {**self.settings, "n_steps": int(self.n_steps[i]), "nfev": int(self.nfev[i])}
        return Trajectory(t=self.t[:k], q=y[:, :2], qdot=y[:, 2:], source=self.models[i],
                          settings=settings, status=self.status[i],
                          message=self.message[i], t_fail=t_fail,
                          wall_time=self.wall_time / len(self))


# -- input handling ---------------------------------------------------------------
def _as_list(value, n_field: str, kinds) -> list:
    if isinstance(value, kinds):
        return [value]
    if isinstance(value, np.ndarray) and value.ndim == 2:
        return list(value)
    try:
        return list(value)
    except TypeError:
        raise ParameterError(n_field, value, "must be one item or a sequence of them") from None


def _model_class(item) -> type[TwoBarColumnModel]:
    if isinstance(item, str):
        if item not in MODELS:
            raise ParameterError("model", item, f"must be one of {', '.join(MODELS)} "
                                 "or a TwoBarColumnModel subclass")
        return get_model(item)
    if isinstance(item, type) and issubclass(item, TwoBarColumnModel):
        return item
    raise ParameterError("model", item, f"must be one of {', '.join(MODELS)} "
                         "or a TwoBarColumnModel subclass")


def _state_row(item) -> np.ndarray:
    if isinstance(item, ColumnState):
        return item.y
    row = np.asarray(item, dtype=float).ravel()
    if row.shape != (4,):
        raise ParameterError("states", item, "each state must be a ColumnState or "
                             "[q1, q2, q1dot, q2dot]")
    return ColumnState(q=(row[0], row[1]), qdot=(row[2], row[3])).y  # validates ranges


def _check_t_eval(t_eval) -> np.ndarray:
    try:
        t = np.asarray(t_eval, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("t_eval", t_eval, "must be a 1-D array of times (s)") from None
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
        raise ParameterError("t_eval", t_eval, "must be a 1-D array of >= 2 finite times (s)")
    if t[0] != 0.0 or not np.all(np.diff(t) > 0.0):
        raise ParameterError("t_eval", f"[{t[0]:g} .. {t[-1]:g}]",
                             "must start at 0 and increase strictly (s)")
    return t


def member_tolerances(name: str, value, n: int) -> np.ndarray:
    """rtol / atol: one value or one per member, each in (0, 0.1] as in RunSettings."""
    values = np.atleast_1d(np.asarray(value, dtype=object))
    if values.ndim != 1:
        raise ParameterError(name, value, "must be a number or one number per member")
    checked = [check_real(name, v, lower=0.0, upper=0.1) for v in values]
    return np.array(_broadcast(name, checked, n), dtype=float)


def _scalar_or_list(values: np.ndarray):
    return float(values[0]) if np.all(values == values[0]) else values.tolist()


def _broadcast(name: str, items: list, n: int) -> list:
    if len(items) == n:
        return items
    if len(items) == 1:
        return items * n
    raise ParameterError(name, f"{len(items)} items", f"must have 1 or {n} items (the batch size)")


from reference._batch_numpy import _SubsetRHS, _integrate_numpy  # noqa: E402


# -- the entry point --------------------------------------------------------------
def _resolve_backend(backend: str) -> str:
    if backend not in BACKENDS:
        raise ParameterError("backend", backend, f"must be one of {', '.join(BACKENDS)}")
    if backend == "numba" and not numba_available():
        raise ParameterError("backend", backend, "needs numba (a dependency of the project: "
                             "pip install numba); use 'numpy' or 'auto'")
    if backend == "auto":
        return "numba" if numba_available() else "numpy"
    return backend


def _coefficients(model_cls, params_list) -> np.ndarray:
    """(n, len(COEFFICIENTS)) the numba kernel's per-member coefficients."""
    return np.array([[getattr(mdl, w) for w in COEFFICIENTS]
                     for mdl in (model_cls(p) for p in params_list)])


def _run_group(backend, strict, model_cls, params_list, Y0, t_eval, rtol, atol, max_angle,
               threads=1, specialize=False, max_steps=DEFAULT_MAX_STEPS, max_wall_time=None):
    """Integrate one model's members with ``backend``; returns (arrays, backend used).

    With ``strict`` False (backend "auto") a model whose terms numba cannot compile
    falls back to the numpy backend with a warning. ``threads`` and ``specialize`` are the
    numba kernel's (``_batch_numba.run``); the numpy backend runs on one thread.
    """
    if backend == "numba":
        from numba.core.errors import NumbaError

        from reference import _batch_numba
        W = _coefficients(model_cls, params_list)
        try:
            return _batch_numba.run(model_cls, Y0, W, t_eval, rtol, atol, max_angle,
                                    threads=threads, specialize=specialize,
                                    max_steps=max_steps, max_wall_time=max_wall_time), "numba"
        except NumbaError as exc:  # a term numba cannot compile: numpy computes the same
            if strict:
                raise
            import warnings
            warnings.warn(f"numba could not compile model {model_cls.name!r} "
                          f"({type(exc).__name__}); using the numpy backend", RuntimeWarning)
    return _integrate_numpy(_SubsetRHS(model_cls, params_list), Y0, t_eval, rtol, atol,
                            max_angle, max_steps, max_wall_time), "numpy"


def numba_kernel(model, params, states, t_eval, rtol, atol, max_angle=math.pi, threads=1,
                 specialize=False):
    """The numba kernel alone on one model's members, without the checks and the result
    object around it (for profiling): model class, ColumnParams list, states (n, 4), grid,
    rtol and atol (n,). Returns its raw arrays (y, n_samples, codes, t_fail, nfev, n_steps)."""
    from reference import _batch_numba
    W = _coefficients(model, params)
    return _batch_numba.run(model, np.asarray(states, dtype=float), W, t_eval, rtol, atol,
                            max_angle, threads=threads, specialize=specialize)


def available_workers() -> int:
    """Threads the numba kernel may use in this process: the cores, or what a parent pool
    allotted (joblib/loky sets ``NUMBA_NUM_THREADS`` in its workers); 1 without numba."""
    if not numba_available():
        return 1
    from reference._batch_numba import max_threads
    return max_threads()


#: what ``workers=None`` means in the current context: None = every available thread
_DEFAULT_WORKERS: contextvars.ContextVar[int | None] = contextvars.ContextVar(
    "reference_batch_default_workers", default=None)


@contextlib.contextmanager
def default_workers(n: int):
    """Within the block (this thread / context only), ``workers=None`` of the batch calls
    means ``min(n, available_workers())`` threads. Results do not depend on it."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError("default_workers", n, "must be an integer >= 1 (threads)")
    token = _DEFAULT_WORKERS.set(int(n))
    try:
        yield
    finally:
        _DEFAULT_WORKERS.reset(token)


def _check_workers(workers) -> int:
    limit = available_workers()
    if workers is None:
        default = _DEFAULT_WORKERS.get()
        return limit if default is None else min(default, limit)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ParameterError("workers", workers, f"must be an integer in 1 .. {limit} "
                             "(threads of the numba kernel) or None (all)")
    return min(int(workers), limit)


def specialize_pays(n: int, t_end: float) -> bool:
    """Whether a batch of n members over t_end s is big enough to pay for compiling the
    specialized kernel (``SPECIALIZE_MEMBER_SECONDS``)."""
    return n * t_end >= SPECIALIZE_MEMBER_SECONDS


def _check_specialize(specialize, n: int, t_end: float, models) -> bool:
    if specialize is None:   # "auto": when the compile pays, or is already paid here
        from reference import _batch_numba
        return (specialize_pays(n, t_end)
                or all(_batch_numba.is_specialized(cls) for cls in models))
    if not isinstance(specialize, bool):
        raise ParameterError("specialize", specialize, "must be True, False or None (auto)")
    return specialize


def _suspect_members(y, n_samples, max_angle: float, block: int = 256) -> np.ndarray:
    """Members with a kept sample that is non-finite or beyond the bound (the only ones
    ``first_bad_sample`` can cut): one compiled pass on all cores with numba
    (``_batch_numba.first_bad_samples``), else one vectorized pass, ``block`` members at a
    time so the temporaries stay small."""
    n, m = y.shape[0], y.shape[1]
    if numba_available() and y.dtype == np.float64 and y.flags.c_contiguous:
        from reference import _batch_numba
        first = np.empty(n, dtype=np.int64)
        _batch_numba.first_bad_samples(y, np.ascontiguousarray(n_samples, dtype=np.int64),
                                       float(max_angle), first)
        return np.flatnonzero(first < n_samples)
    nq = y.shape[2] // 2
    out = []
    for lo in range(0, n, block):
        blk = y[lo:lo + block]
        with np.errstate(invalid="ignore"):
            good = np.isfinite(blk).all(axis=2) & (np.abs(blk[..., :nq]) <= max_angle).all(axis=2)
        first = np.where(good.all(axis=1), m, np.argmin(good, axis=1))
        out.append(lo + np.flatnonzero(first < n_samples[lo:lo + block]))
    return np.concatenate(out) if out else np.zeros(0, dtype=int)


def batch_members(models, params, states):
    """The batch's members, validated and broadcast: (model classes, params, Y0 (n, 4))."""
    models_l = [_model_class(mdl) for mdl in _as_list(models, "models", (str, type))]
    params_l = _as_list(params, "params", ColumnParams)
    for p in params_l:
        if not isinstance(p, ColumnParams):
            raise ParameterError("params", p, "each item must be a ColumnParams")
        if p.N != 2:  # the kernels are the two-bar closed form; chains: reference.integrate
            raise ParameterError("N", p.N, "must be 2 for the batch integrator (it integrates "
                                 "the two-bar column; an N-link chain runs through "
                                 "reference.integrate.integrate or integrate_jobs)")
        if p.general:  # the kernels carry the paper column's constants 3, 1, 2
            field = next(f for f, v in p.PAPER_COLUMN.items() if getattr(p, f) != v)
            raise ParameterError(field, getattr(p, field), f"must be {p.PAPER_COLUMN[field]:g} "
                                 "for the batch integrator (the paper's column); the general "
                                 "column runs through reference.integrate.integrate")
    states_l = _as_list(states, "states", ColumnState)
    if (len(states_l) == 4 and not isinstance(states_l[0], ColumnState)
            and np.ndim(states_l[0]) == 0):
        states_l = [states_l]                       # a single [q1, q2, q1dot, q2dot]
    n = max(len(models_l), len(params_l), len(states_l))
    if n == 0:
        raise ParameterError("states", states, "the batch must have at least one member")
    models_l = _broadcast("models", models_l, n)
    params_l = _broadcast("params", params_l, n)
    if (isinstance(states, np.ndarray) and states.ndim == 2 and states.shape == (n, 4)
            and np.issubdtype(states.dtype, np.floating)):
        # an (n, 4) float array, the sweeps' usual input: the ranges of ColumnState checked
        # at once (|q| <= pi, all finite); a bad row goes through ColumnState for its message
        Y0 = np.array(states, dtype=float)
        good = np.isfinite(Y0).all(axis=1) & (np.abs(Y0[:, :2]) <= ColumnState.MAX_ANGLE).all(axis=1)
        for i in np.flatnonzero(~good):
            Y0[i] = _state_row(states[i])
        return models_l, params_l, Y0
    Y0 = np.array([_state_row(s) for s in _broadcast("states", states_l, n)])
    return models_l, params_l, Y0


def check_budgets(max_steps, max_wall_time) -> tuple[int, float | None]:
    """(max_steps, max_wall_time) of a batch call checked: an integer >= 1 (<= 1e12) and
    None or a finite number of seconds > 0; ParameterError naming the argument otherwise."""
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) \
            or not 1 <= max_steps <= 10 ** 12:
        raise ParameterError("max_steps", max_steps, "must be an integer >= 1 and <= 1e12 "
                             "(accepted steps per member)")
    if max_wall_time is not None:
        max_wall_time = check_real("max_wall_time", max_wall_time, lower=0.0, unit="s")
    return int(max_steps), max_wall_time


def integrate_batch(models, params, states, t_eval, *, rtol: float = DEFAULT_RTOL,
                    atol: float = DEFAULT_ATOL, max_angle: float = math.pi,
                    backend: str = "auto", workers: int | None = None,
                    specialize: bool | None = None, max_steps: int = DEFAULT_MAX_STEPS,
                    max_wall_time: float | None = None) -> BatchResult:
    """Integrate n members (model, parameters, initial state) over [0, t_eval[-1]].

    models : a model name / ``TwoBarColumnModel`` subclass, or one per member
    params : a ``ColumnParams``, or one per member
    states : a ``ColumnState`` / [q1, q2, q1dot, q2dot], or one per member (array (n, 4))
    t_eval : (m,) output grid, starting at 0, strictly increasing; t_end = t_eval[-1]
    rtol, atol: as ``RunSettings`` (defaults of ``reference.integrate``), or one per member
    max_angle: rad, the bound of every member (as ``RunSettings.max_angle``)
    backend: "auto" | "numba" | "numpy"
    workers: threads of the numba kernel, 1 .. ``available_workers()`` (None: all of them);
             the numpy backend runs on one
    specialize: compile the model's terms into the numba kernel (faster per member, a few
             seconds of compiling per model and process); None: when the batch has at least
             ``SPECIALIZE_MEMBER_SECONDS`` member-seconds or the kernel is already compiled

    max_steps: step budget of each member (accepted steps); a member beyond it stops with
             status "budget"; max_wall_time: s, optional wall-clock budget of each model's
             group of members (both backends): members still running then stop "budget"
             at their current time with the samples they have

    Neither ``workers`` nor ``specialize`` changes any bit of the result.
    Singletons are broadcast to the batch size. Each member follows
    ``reference.integrate.integrate(model, state, RunSettings(method="DOP853", ...))``:
    same step control, same bound event, same statuses.
    """
    max_steps, max_wall_time = check_budgets(max_steps, max_wall_time)
    models_l, params_l, Y0 = batch_members(models, params, states)
    n = len(models_l)
    t_eval = _check_t_eval(t_eval)
    # the output (n, m, 4) is allocated by the backends: its size first
    check_output_size("t_eval", f"{t_eval.size} samples", float(n) * t_eval.size, 4,
                      what=f"samples ({n} members x {t_eval.size} times)")
    RT = member_tolerances("rtol", rtol, n)
    AT = member_tolerances("atol", atol, n)
    max_angle = check_real("max_angle", max_angle, lower=0.0, unit="rad")
    strict = backend == "numba"
    backend = _resolve_backend(backend)
    threads = _check_workers(workers) if backend == "numba" else 1
    specialize = (_check_specialize(specialize, n, float(t_eval[-1]), set(models_l))
                  if backend == "numba" else False)

    start = time.perf_counter()
    groups: dict[type, list[int]] = {}
    for i, cls in enumerate(models_l):
        groups.setdefault(cls, []).append(i)
    used, parts = set(), []
    for cls, members in groups.items():
        sel = np.array(members)
        arrays, how = _run_group(backend, strict, cls, [params_l[i] for i in members], Y0[sel],
                                 t_eval, RT[sel], AT[sel], max_angle, threads, specialize,
                                 max_steps, max_wall_time)
        parts.append((sel, arrays))
        used.add(how)
    if len(parts) == 1:
        y, n_samples, codes, t_fail, nfev, n_steps = parts[0][1]
    else:
        y, n_samples, codes, t_fail, nfev, n_steps = (
            np.empty((n,) + a.shape[1:], dtype=a.dtype) for a in parts[0][1])
        for sel, arrays in parts:
            for whole, part in zip((y, n_samples, codes, t_fail, nfev, n_steps), arrays):
                whole[sel] = part
    # as reference.integrate (truncate_at_first_bad): no kept sample may be non-finite or
    # beyond the bound; a member with such a sample is cut there and reported diverged
    reasons = {}
    for i in _suspect_members(y, n_samples, max_angle):
        j, reason = first_bad_sample(y[i, :n_samples[i]], max_angle)
        if j is None:
            continue
        y[i, j:] = np.nan
        n_samples[i] = j
        if codes[i] == CODE_OK:
            codes[i], t_fail[i] = CODE_DIVERGED, t_eval[j]
            reasons[i] = reason
    for i in np.flatnonzero(n_samples < t_eval.size):   # the masked part of BatchResult.y
        y[i, n_samples[i]:] = 0.0
    status, messages = [], []
    for i, c in enumerate(codes):
        st = _STATUS[int(c)]
        status.append(st)
        if i in reasons:
            messages.append(f"{reasons[i]} at t = {t_fail[i]:.6g} s")
        elif st == DIVERGED:
            messages.append(f"angle beyond the bound |q| <= {max_angle:g} rad at "
                            f"t = {t_fail[i]:.6g} s")
        elif st == BUDGET:
            messages.append(f"DOP853: step budget of {max_steps} steps spent at "
                            f"t = {t_fail[i]:.6g} s" if n_steps[i] >= max_steps else
                            f"DOP853: wall-clock budget of {max_wall_time:g} s spent at "
                            f"t = {t_fail[i]:.6g} s")
        elif st == FAILED:
            messages.append(f"DOP853 gave up at t = {t_fail[i]:.6g} s: required step size "
                            "is less than spacing between numbers")
        else:
            messages.append("")
    settings = {"method": "DOP853", "order": ORDER["DOP853"], "t_end": float(t_eval[-1]),
                "rtol": _scalar_or_list(RT), "atol": _scalar_or_list(AT), "max_angle": max_angle,
                "backend": "+".join(sorted(used)), "batch_size": n,
                "threads": threads if "numba" in used else 1,
                "specialized": bool(specialize and "numba" in used)}
    return BatchResult(t=t_eval, y=y, n_samples=n_samples, status=tuple(status),
                       t_fail=t_fail, message=tuple(messages),
                       models=tuple(cls.name for cls in models_l), params=tuple(params_l),
                       states0=Y0, nfev=nfev, n_steps=n_steps, settings=settings,
                       wall_time=time.perf_counter() - start)


def integrate_jobs(jobs) -> list[Trajectory]:
    """Drop-in batch version of ``[integrate(model, state0, settings) for ... in jobs]``.

    ``jobs``: (model instance, ``ColumnState``, ``RunSettings``) triples, as
    ``crossval.truncation.integrate_jobs`` takes them. Jobs with method DOP853 and an
    output grid (``settings.dt``) are integrated in batches, one per (grid, max_angle),
    each member with its own parameters, model, rtol and atol; any other job (another
    method, or no dt: the solver's own output grid) goes through
    ``reference.integrate.integrate`` unchanged. Results keep the order of ``jobs``; each
    Trajectory's settings are those ``integrate`` records, plus ``batch_backend``,
    ``n_steps`` and ``nfev``.
    """
    from dataclasses import replace

    from reference.integrate import integrate

    jobs = list(jobs)
    out: list[Trajectory | None] = [None] * len(jobs)
    groups: dict[tuple, list[int]] = {}
    for i, (model, state0, settings) in enumerate(jobs):
        grid = settings.output_grid()
        if (settings.method != "DOP853" or grid is None
                or not isinstance(model, TwoBarColumnModel) or model.params.N != 2):
            out[i] = integrate(model, state0, settings)
            continue
        groups.setdefault((settings.t_end, settings.dt, settings.max_angle, settings.step_budget,
                           settings.max_wall_time), []).append(i)
    for (_, _, max_angle, max_steps, max_wall_time), members in groups.items():
        first = jobs[members[0]][2]
        rtols = [DEFAULT_RTOL if jobs[i][2].rtol is None else jobs[i][2].rtol for i in members]
        atols = [DEFAULT_ATOL if jobs[i][2].atol is None else jobs[i][2].atol for i in members]
        res = integrate_batch([type(jobs[i][0]) for i in members],
                              [jobs[i][0].params for i in members],
                              [jobs[i][1] for i in members], first.output_grid(),
                              rtol=rtols, atol=atols, max_angle=max_angle,
                              max_steps=max_steps, max_wall_time=max_wall_time)
        for k, i in enumerate(members):
            settings = jobs[i][2]
            traj = res.trajectory(k)
            info = {"method": "DOP853", "order": ORDER["DOP853"], **settings.as_dict(),
                    "rtol": rtols[k], "atol": atols[k], "batch_backend": res.settings["backend"],
                    "n_steps": traj.settings["n_steps"], "nfev": traj.settings["nfev"]}
            out[i] = replace(traj, settings=info)
    return out


#: names served from ``reference.batch_summary`` (which imports this module)
_SUMMARY_NAMES = ("SUMMARY_CHUNK_SAMPLES", "BatchSummary", "integrate_batch_summary", "summarize")


def __getattr__(name):
    if name in _SUMMARY_NAMES:
        from reference import batch_summary
        return getattr(batch_summary, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
