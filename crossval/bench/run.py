"""``run_benchmark`` (every section, timed) and ``format_benchmark`` (the printed text)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from models.column import ParameterError
from crossval.bench.analytic import _analytic, _dask, _memory, _profile, _scaling
from crossval.bench.common import (DEFAULT_RUN_JSON, ENGINE_T_END, ENGINE_T_END_QUICK, N_DASK, N_DASK_QUICK,
                                   N_DEFAULT, N_MEMORY, N_MEMORY_QUICK, N_PROFILE, N_PROFILE_QUICK, N_QUICK,
                                   REPEAT, SCALING, SCALING_QUICK, SUBSET_DEFAULT, SUBSET_QUICK,
                                   TARGET_DASK_SHARE, _fmt, _verdict)
from crossval.bench.engine_cost import _engines
from crossval.bench.suite import suite_timing


def run_benchmark(n: int | None = None, quick: bool = False,
                  run_json: str | os.PathLike = DEFAULT_RUN_JSON, dask: bool = True,
                  workers: int | None = None) -> dict:
    """Measure everything of the module docstring; returns a JSON-able dict.

    workers: threads of the all-core rows (default: all, ``available_workers()``)."""
    n = (N_QUICK if quick else N_DEFAULT) if n is None else n
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError("n", n, "must be an integer >= 1 (members of the batch)")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer))
                                or workers < 1):
        raise ParameterError("workers", workers, "must be an integer >= 1 (threads)")
    start = time.perf_counter()
    out = {"load_average_1min": os.getloadavg()[0], "load_average": list(os.getloadavg()),
           "cpu_count": os.cpu_count(), "quick": quick}
    sections = (("analytic", lambda: _analytic(int(n), SUBSET_QUICK if quick else SUBSET_DEFAULT,
                                               workers)),
                ("profile", lambda: _profile(N_PROFILE_QUICK if quick else N_PROFILE)),
                ("scaling", lambda: _scaling(SCALING_QUICK if quick else SCALING, workers)),
                ("memory", lambda: _memory(N_MEMORY_QUICK if quick else N_MEMORY)),
                ("dask", (lambda: _dask(N_DASK_QUICK if quick else N_DASK)) if dask else
                 (lambda: {"available": False, "reason": "skipped (--no-dask)"})),
                ("engines", lambda: _engines(ENGINE_T_END_QUICK if quick else ENGINE_T_END)),
                ("suite", lambda: suite_timing(Path(run_json))))
    from crossval.progress import Progress
    with Progress(len(sections), "bench", unit="section") as bar:
        for name, fn in sections:
            bar.started(name)
            t0 = time.perf_counter()
            out[name] = fn()
            out.setdefault("section_wall_s", {})[name] = time.perf_counter() - t0
            bar.done(name, "done", out["section_wall_s"][name])
    out["load_average_end"] = list(os.getloadavg())
    d = out["dask"]
    if d.get("available"):
        d["applies"] = d["members"] >= N_DASK
        d["met"] = d["applies"] and d["ratio"] >= 1.0 - TARGET_DASK_SHARE
        d["target_share"] = TARGET_DASK_SHARE
    out["wall_time"] = time.perf_counter() - start
    return out


def format_benchmark(res: dict) -> str:
    """The benchmark's result as the text ``crossval bench`` prints."""
    a = res["analytic"]
    la, le = res["load_average"], res["load_average_end"]
    lines = [f"crossval bench: {res['cpu_count']} cores, load average (1/5/15 min) "
             f"{la[0]:.2f} {la[1]:.2f} {la[2]:.2f} at the start, {le[0]:.2f} {le[1]:.2f} "
             f"{le[2]:.2f} at the end{' (quick)' if res['quick'] else ''}",
             "  (a load above the core count means other processes shared the cores: wall-clock "
             "figures are then pessimistic)",
             "",
             f"Analytic paths: exact model, {a['n']} members x {a['t_end']:g} s, rtol {a['rtol']:g}"
             f" atol {a['atol']:g}, output every {a['dt_out']:g} s",
             f"  max err = max |q - q_ref| (rad) on the first {a['n_subset']} members against "
             f"solve_ivp DOP853 at rtol {a['ref_rtol']:g}",
             "  x base = x the linalg.solve baseline, x scal = x the scalar-RHS solve_ivp loop",
             f"  every row: the least wall (and CPU) time of {REPEAT} runs, baselines included",
             f"  {'path':<15}{'members':>8}{'thr':>4}{'wall s':>9}{'traj/s':>10}{'x base':>8}"
             f"{'x scal':>8}{'traj/CPU s':>11}{'x scal':>8}{'s/sim s':>10}{'max err':>10}"]
    for name, r in a["paths"].items():
        cpu = (f"{'-':>11}{'-':>8}" if "processes" in r else
               f"{r['traj_per_cpu_s']:>11.1f}{r['speedup_scalar_cpu']:>8.1f}")
        lines.append(f"  {name:<15}{r['members']:>8}{r['threads']:>4}{r['wall_s']:>9.3f}"
                     f"{r['traj_per_s']:>10.1f}{r['speedup']:>8.1f}{r['speedup_scalar']:>8.1f}"
                     f"{cpu}{r['cost_per_sim_s']:>10.2e}{r['max_err']:>10.2e}")
    lines.append(f"  baseline, scalar and single measured on a subset of {a['n_subset']} members "
                 "(slow); the batch paths on all members; spec = model terms compiled into the kernel")
    for name, r in a["paths"].items():
        if "warmup_s" in r:
            extra = (f"; max err of all {a['n']} members vs the batch path at rtol "
                     f"{a['ref_rtol']:g}: {r['max_err_all_vs_batch_tight']:.2e}"
                     if "max_err_all_vs_batch_tight" in r else "")
            lines.append(f"  {name}: first-call warm-up {r['warmup_s']:.2f} s (excluded){extra}")
        if "same_bits_as_threads" in r:
            lines.append(f"  {name}: {r['label']}; result bit-identical to the threads: "
                         f"{r['same_bits_as_threads']}; {r['note']}")
    lines += [f"  note: {note}" for note in a["notes"]]
    t = a["target"]
    lines += [f"  target all-core batch >= {t['traj_target']:,.0f} traj/s: "
              f"{_verdict(t['traj_met'], t['applies'])} ({t['best']}: {t['traj_per_s']:,.0f} traj/s)",
              f"  target >= {t['speedup_scalar_target']:g}x the scalar-RHS solve_ivp loop (wall): "
              f"{_verdict(t['speedup_scalar_met'], t['applies'])} ({t['best']}: "
              f"{t['speedup_scalar']:.0f}x)",
              f"  target >= {t['speedup_target']:g}x the linalg.solve baseline (wall): "
              f"{_verdict(t['speedup_met'], t['applies'])} ({t['best']}: {t['speedup']:.0f}x)"]

    p = res["profile"]
    lines += ["", "Where a member's time goes (specialized kernel, 1 thread, "
              f"{p.get('n', 0)} members):"]
    if not p["available"]:
        lines.append(f"  {p['reason']}")
    else:
        us = 1e6
        tot = p["per_member_s"]
        lines += [f"  {'steps':<34}{p['steps_s'] * us:>9.1f} us {p['steps_s'] / tot:>6.1%}   "
                  f"({p['mean_steps']:.0f} steps, {p['per_step_s'] * 1e9:.0f} ns per step)",
                  f"  {'dense-output stages':<34}{p['dense_s'] * us:>9.1f} us "
                  f"{p['dense_s'] / tot:>6.1%}",
                  f"  {'sampling (' + str(p['samples']) + ' points)':<34}{p['sampling_s'] * us:>9.1f} us "
                  f"{p['sampling_s'] / tot:>6.1%}   ({p['per_sample_s'] * 1e9:.0f} ns per sample)",
                  f"  {'Python around the kernel':<34}{p['python_s'] * us:>9.1f} us "
                  f"{p['python_s'] / tot:>6.1%}",
                  f"  {'total per member':<34}{tot * us:>9.1f} us",
                  f"  of the steps: {p['nfev_steps']:.0f} RHS evaluations x "
                  f"{p['libm_per_eval_s'] * 1e9:.1f} ns of libm calls (4 sin/cos each) = "
                  f"{p['nfev_steps'] * p['libm_per_eval_s'] * us:.1f} us "
                  f"({p['nfev_steps'] * p['libm_per_eval_s'] / p['steps_s']:.0%} of the steps)"]

    sc = res["scaling"]
    lines += ["", f"Scaling: integrate_batch_summary (summaries, no trajectories), "
              f"{sc['threads']} threads, specialized"]
    lines.append(f"  {'members':>9}{'wall s':>9}{'traj/s':>10}{'us/member':>11}{'load':>7}"
                 f"{'runs':>6}")
    for r in sc["rows"]:
        lines.append(f"  {r['members']:>9}{r['wall_s']:>9.2f}{r['traj_per_s']:>10.0f}"
                     f"{r['per_member_s'] * 1e6:>11.1f}{r['load_average_1min']:>7.2f}"
                     f"{r.get('repeat', 1):>6}")
    lines.append(f"  time per member, largest / smallest: {sc['flatness']:.2f}")

    m = res["memory"]
    lines += ["", f"Memory: peak RSS of {m['members']} members (fresh process each; the float64 "
              f"samples alone are {m['trajectory_bytes_mb']:.0f} MB)"]
    for mode in ("trajectories", "summaries"):
        r = m[mode]
        lines.append(f"  {mode:<14}" + (f"{r['peak_mb']:>8.0f} MB = {r['peak_mb_per_1e4']:.0f} MB "
                                         f"per 10^4 members (process peak "
                                         f"{r['process_peak_mb']:.0f} MB); arrays alive at once "
                                         f"(tracemalloc peak) {r['numpy_peak_mb']:.0f} MB"
                                         if r["available"] else f"unavailable: {r['reason']}"))
    lines.append("  (peak RSS also counts what the allocator keeps after a chunk is freed; the "
                 "tracemalloc peak is what the code holds)")

    d = res["dask"]
    lines += ["", "Dask LocalCluster (2 single-thread workers, 127.0.0.1):"]
    if not d["available"]:
        lines.append(f"  {d['reason']}")
    else:
        walls = lambda k: ", ".join(f"{w:.2f}" for w in d[k])  # noqa: E731
        ts = d.get("task_stream") or {}
        lines += [f"  {d['members']} members, summaries, chunks of {d['chunk']} members as tasks;"
                  f" local and dask alternate {d['repeats']} times, the fastest of each shown",
                  f"  local all-core  {d['local_wall_s']:>8.2f} s {d['local_traj_per_s']:>9.0f} traj/s"
                  f"   ({d['local_threads']} threads; all runs {walls('local_walls_s')} s)",
                  f"  dask            {d['dask_wall_s']:>8.2f} s {d['dask_traj_per_s']:>9.0f} traj/s"
                  f"   (all runs {walls('dask_walls_s')} s)",
                  f"  excluded: cluster start {d['startup_s']:.1f} s, warm-up {d['warmup_s']:.1f} s "
                  "(imports, code identity, kernel compile in every process)"]
        if ts:
            lines.append(f"  fastest dask run: {ts['tasks']} tasks on {ts['workers']} workers, "
                         f"busy {ts['busy_share']:.0%} of wall x workers; task median "
                         f"{ts['median_task_s']:.3f} s, first {ts['first_task_s']:.3f} s; idle tail "
                         f"{ts['tail_s']:.3f} s; gaps between tasks {ts['gaps_s']:.3f} s")
        lines += [f"  same bits as the local run (every repetition): {d['identical']}",
                  f"  local / dask of each back-to-back pair, median: "
                  f"{d.get('paired_ratio_median', float('nan')):.2f} (the load's drift check)",
                  f"  target dask within {d['target_share']:.0%} of local all-core: "
                  f"{_verdict(d['met'], d['applies'], f'{N_DASK} members')} "
                  f"(dask / local = {d['ratio']:.2f})"]

    e = res["engines"]
    lines += ["", f"Engines at default settings: F = {e['case']['load_ratio']:g} F_flutter, "
              f"q0 = {tuple(e['case']['q0'])} rad, {e['case']['t_end']:g} s simulated",
              f"  {'engine[/integrator]':<24}{'step':>14}{'wall s':>9}{'s/sim s':>10}"
              f"{'max err vs exact':>18}"]
    for name, r in e["engines"].items():
        if not r["available"]:
            lines.append(f"  {name:<24}unavailable: {r['reason']}")
            continue
        step = (f"dt {r['dt']:g}" if r.get("step_kind", "fixed" if r["rtol"] is None else "adaptive")
                == "fixed" else f"rtol {_fmt(r['rtol'], 'g')}")
        lines.append(f"  {name:<24}{step:>14}{r['wall_s']:>9.3f}{_fmt(r['cost_per_sim_s'], '10.2e')}"
                     f"{_fmt(r.get('max_err_vs_exact'), '18.2e')}"
                     + ("" if r["status"] == "ok" else f"  ({r['status']})"))

    s = res["suite"]
    if not s["available"]:
        lines += ["", "Default suite wall time:", f"  {s['reason']}"]
    else:
        lines += ["", f"Default suite wall time ({s['path']}):"]
        lines.append(f"  wall {s['wall_time']:.1f} s x {s['jobs']} jobs = "
                     f"{s['worker_seconds']:.1f} worker-s; {s['n_cases']} cases "
                     f"({s['n_cached']} cached, not counted)")
        for name, v in sorted(s["simulators"].items(), key=lambda kv: -kv[1]):
            lines.append(f"  {'simulator ' + name:<28}{v:>9.1f} s {v / s['worker_seconds']:>7.1%}")
        for name, v in s["studies"].items():
            lines.append(f"  {'study ' + name:<28}{v:>9.1f} s {v / s['worker_seconds']:>7.1%}")
        lines.append(f"  {'harness (rest)':<28}{s['harness']:>9.1f} s {s['harness_share']:>7.1%}"
                     f"   (of which inside cases: {s['in_case_harness']:.1f} s)")
        lines.append(f"  target harness < {s['target_share']:.0%}: "
                     f"{'MET' if s['met'] else 'NOT MET'}")
    lines += ["", f"benchmark wall time {res['wall_time']:.1f} s ("
              + ", ".join(f"{k} {v:.0f} s" for k, v in res["section_wall_s"].items()) + ")"]
    return "\n".join(lines)
