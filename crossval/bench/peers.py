"""``crossval bench peers``: the library a user would pick for batched ODE sweeps, on the
batch path's own workload -- diffrax's ``Dopri8`` under ``jax.vmap``.

Same members (``workload``: the exact model, 10 s, log-uniform amplitudes, loads up to 0.9
F_flutter, self-weight on/off), same tolerances (rtol ``RTOL``, atol ``ATOL``, diffrax's PID
controller in its plain integral form), same output grid (every ``DT_OUT`` s, diffrax's dense
output), float64 (``jax_enable_x64``), on the CPU. The right-hand side is the exact model's
closed form (``scalar_rhs``, written with ``jax.numpy``). Error: max |q - q_ref| over all
members against the batch path at ``REF_RTOL`` (the reference of the analytic rows);
throughput: trajectories per second, the least of ``REPEAT`` runs after a warm-up run that
compiles (timed apart), beside the batch path on all threads (specialized) in the same run:
the ratio batch / diffrax. Optional: ``pip install '.[peers]'``; without jax and diffrax the
row is one line saying so.
"""

from __future__ import annotations

import os
import time

import numpy as np

from crossval.bench.common import ATOL, REF_ATOL, REF_RTOL, RTOL, T_END, _grid, _max_q_err, workload

N_DEFAULT, N_QUICK = 1000, 100
REPEAT = 3


def available() -> str:
    """"" when jax and diffrax import, else the reason."""
    try:
        import diffrax  # noqa: F401
        import jax  # noqa: F401
    except ImportError as exc:
        return f"{type(exc).__name__}: {exc} (optional: pip install '.[peers]')"
    return ""


def _diffrax_solver(t_eval):
    import jax
    jax.config.update("jax_enable_x64", True)
    import diffrax
    import jax.numpy as jnp

    def rhs(t, y, w):
        q1, q2, w1, w2 = y[0], y[1], y[2], y[3]
        wk, wg, wf = w[0], w[1], w[2]
        d = q1 - q2
        c, s = jnp.cos(d), jnp.sin(d)
        r1 = -s * w2 * w2 - wk * (2.0 * q1 - q2) + wg * 3.0 * jnp.sin(q1) + wf * s
        r2 = s * w1 * w1 - wk * (q2 - q1) + wg * jnp.sin(q2)
        det = 3.0 - c * c
        return jnp.stack([w1, w2, (r1 - c * r2) / det, (3.0 * r2 - c * r1) / det])

    term = diffrax.ODETerm(rhs)
    solver = diffrax.Dopri8()
    ctrl = diffrax.PIDController(rtol=RTOL, atol=ATOL)
    ts = jnp.asarray(t_eval)

    def one(y0, w):
        sol = diffrax.diffeqsolve(term, solver, t0=0.0, t1=float(t_eval[-1]), dt0=None, y0=y0,
                                  args=w, saveat=diffrax.SaveAt(ts=ts), stepsize_controller=ctrl,
                                  max_steps=200_000)
        return sol.ys, sol.stats["num_accepted_steps"]

    return jax.jit(jax.vmap(one))


def bench_peers(quick: bool = False, n: int | None = None) -> dict:
    """The diffrax row and the batch path on the same members (module docstring)."""
    why = available()
    out = {"load_average": list(os.getloadavg()), "cpu_count": os.cpu_count()}
    if why:
        return {**out, "available": False, "reason": why}
    from reference.batch import integrate_batch
    from reference.models import ExactModel
    n = (N_QUICK if quick else N_DEFAULT) if n is None else int(n)
    params, states = workload(n)
    t_eval = _grid()
    W = np.array([[m.w_k, m.w_g, m.w_F] for m in (ExactModel(p) for p in params)])
    ref = integrate_batch("exact", params, states, t_eval, rtol=REF_RTOL, atol=REF_ATOL)
    solve = _diffrax_solver(t_eval)
    t0 = time.perf_counter()
    ys, steps = solve(states, W)
    ys.block_until_ready()
    warm = time.perf_counter() - t0
    best = float("inf")
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        ys, steps = solve(states, W)
        ys.block_until_ready()
        best = min(best, time.perf_counter() - t0)
    ys = np.asarray(ys)
    integrate_batch("exact", params[:2], states[:2], t_eval, rtol=RTOL, atol=ATOL, specialize=True)
    bbest, res = float("inf"), None
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        res = integrate_batch("exact", params, states, t_eval, rtol=RTOL, atol=ATOL, specialize=True)
        bbest = min(bbest, time.perf_counter() - t0)
    import diffrax
    import jax
    return {**out, "available": True, "members": n, "t_end": T_END, "rtol": RTOL, "atol": ATOL,
            "samples": int(t_eval.size), "versions": {"jax": jax.__version__, "diffrax": diffrax.__version__},
            "diffrax": {"wall_s": best, "warmup_s": warm, "traj_per_s": n / best,
                        "ms_per_traj": 1e3 * best / n, "mean_steps": float(np.mean(np.asarray(steps))),
                        "max_err": _max_q_err(ys, ref.y), "finite": bool(np.all(np.isfinite(ys)))},
            "batch": {"wall_s": bbest, "traj_per_s": n / bbest, "ms_per_traj": 1e3 * bbest / n,
                      "threads": res.settings["threads"], "mean_steps": float(np.mean(res.n_steps)),
                      "max_err": _max_q_err(res.y, ref.y)},
            "ratio": best / bbest, "load_average_end": list(os.getloadavg())}


def format_peers(res: dict) -> str:
    if not res["available"]:
        return f"crossval bench peers: diffrax row skipped: {res['reason']}"
    d, b, la = res["diffrax"], res["batch"], res["load_average"]
    return "\n".join([
        f"crossval bench peers: {res['cpu_count']} cores, load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}"
        " (shared machine: compare within this run)",
        f"  workload: {res['members']} members of the exact model x {res['t_end']:g} s, rtol {res['rtol']:g}"
        f" atol {res['atol']:g}, {res['samples']} output samples; least of {REPEAT} runs; error = max"
        f" |q - q_ref| against the batch path at rtol {REF_RTOL:g}",
        f"  {'path':<34}{'wall s':>9}{'traj/s':>10}{'ms/traj':>9}{'steps':>8}{'max err':>10}",
        f"  {'diffrax Dopri8, jax.vmap (CPU)':<34}{d['wall_s']:>9.3f}{d['traj_per_s']:>10.1f}"
        f"{d['ms_per_traj']:>9.3f}{d['mean_steps']:>8.0f}{d['max_err']:>10.2e}",
        f"  {'batch path, ' + str(b['threads']) + ' threads, specialized':<34}{b['wall_s']:>9.3f}"
        f"{b['traj_per_s']:>10.1f}{b['ms_per_traj']:>9.3f}{b['mean_steps']:>8.0f}{b['max_err']:>10.2e}",
        f"  diffrax / batch wall time: {res['ratio']:.2f} (diffrax's compile {d['warmup_s']:.1f} s, "
        f"excluded; jax {res['versions']['jax']}, diffrax {res['versions']['diffrax']})"])
