"""The benchmark results file of ``crossval bench [SECTION] --out FILE``.

One JSON document, written atomically by the safe writer (``crossval.paths``)::

    {"kind": "crossval bench", "schema": 1, "section": "all" | "engines" | "peers" | "maps",
     "provenance": {command, crossval, git_commit, uncommitted_changes, versions, python,
                    machine, cpu_count,
                    load_average_start, load_average_end, date_utc},
     "ratios": {...},          # what the benchmark claims: figures measured against a
                               # baseline in the same run, comparable across machines
     "targets": {...},         # each target with its measured ratio and MET / NOT MET
     "measurements": {...},    # the raw result (seconds, traj/s, MB) of THIS machine at
                               # the load recorded beside it: context for the ratios only
     "note": "..."}

Absolute times depend on the machine (up to 4x between machines) and on its load; only the
ratios are claims. Paths in the document are relative to the project (``portable_path``).
"""

from __future__ import annotations

import json
import math
import platform
import time

SCHEMA = 1
KIND = "crossval bench"
NOTE = ("ratios and targets are measured against baselines in the same run; the absolute "
        "figures under measurements are this machine's at the load average recorded in "
        "provenance (machines differ by up to 4x): compare them only within this file")


def _finite(x):
    return x if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else None


def _ratio(a, b):
    a, b = _finite(a), _finite(b)
    return a / b if a is not None and b else None


def ratios_all(res: dict) -> tuple[dict, dict]:
    """(ratios, targets) of ``crossval bench`` (every section)."""
    ratios, targets = {}, {}
    a = res.get("analytic") or {}
    if a.get("paths"):
        ratios["analytic_x_linalg_solve_baseline"] = {
            k: _finite(r.get("speedup")) for k, r in a["paths"].items()}
        ratios["analytic_x_scalar_rhs_loop"] = {
            k: _finite(r.get("speedup_scalar")) for k, r in a["paths"].items()}
        t = a.get("target") or {}
        targets["analytic"] = {k: t.get(k) for k in ("best", "applies", "speedup",
                                                     "speedup_target", "speedup_met",
                                                     "speedup_scalar", "speedup_scalar_target",
                                                     "speedup_scalar_met", "traj_met")}
    sc = res.get("scaling") or {}
    if "flatness" in sc:
        ratios["scaling_time_per_member_largest_over_smallest"] = _finite(sc["flatness"])
    m = res.get("memory") or {}
    tr, su = m.get("trajectories") or {}, m.get("summaries") or {}
    if tr.get("available") and su.get("available"):
        ratios["memory_trajectories_over_summaries"] = _ratio(tr.get("peak_mb"), su.get("peak_mb"))
    d = res.get("dask") or {}
    if d.get("available"):
        ratios["dask_over_local_throughput"] = _finite(d.get("ratio"))
        targets["dask"] = {k: d.get(k) for k in ("ratio", "target_share", "applies", "met")}
    e = (res.get("engines") or {}).get("engines") or {}
    costs = {k: r.get("cost_per_sim_s") for k, r in e.items() if r.get("available")}
    cheapest = min((c for c in costs.values() if _finite(c)), default=None)
    if cheapest:
        ratios["engine_cost_over_cheapest"] = {k: _ratio(c, cheapest) for k, c in costs.items()}
    s = res.get("suite") or {}
    if s.get("available"):
        ratios["suite_harness_share"] = _finite(s.get("harness_share"))
        targets["suite_harness"] = {"share": s.get("harness_share"),
                                    "target_share": s.get("target_share"), "met": s.get("met")}
    return ratios, targets


def ratios_engines(res: dict) -> tuple[dict, dict]:
    """(ratios, targets) of ``crossval bench engines``: each engine's glue factor."""
    ratios, targets = {}, {}
    for name, r in (res.get("engines") or {}).items():
        if not r.get("available"):
            continue
        ratios[name] = {k: _finite(r.get(k)) for k in ("glue_factor", "reference_glue_factor",
                                                        "speedup_vs_reference")}
        if r.get("targeted"):
            targets[name] = {"glue_factor": r.get("glue_factor"), "met": r.get("met")}
    return ratios, targets


def ratios_peers(res: dict) -> tuple[dict, dict]:
    """(ratios, targets) of ``crossval bench peers``: diffrax's wall time over the batch
    path's on the same members."""
    if not res.get("available"):
        return {}, {}
    return {"diffrax_over_batch_wall": _finite(res.get("ratio"))}, {}


def ratios_maps(res: dict) -> tuple[dict, dict]:
    """(ratios, targets) of ``crossval bench maps``: time per cell over the smallest map's,
    and the first run over its cached rerun."""
    ratios = {"per_cell_over_smallest_map": {str(r.get("cells")): _finite(r.get("per_cell_ratio"))
                                             for r in res.get("rows") or ()}}
    c = res.get("cache") or {}
    ratios["first_run_over_cached_rerun"] = _finite(c.get("ratio"))
    from crossval.postflutter.bench import TARGET_CACHE_RATIO
    targets = {"cached_rerun": {"ratio": c.get("ratio"), "target": TARGET_CACHE_RATIO,
                                "met": (c.get("ratio") or 0) >= TARGET_CACHE_RATIO}}
    return ratios, targets


RATIOS = {"all": ratios_all, "engines": ratios_engines, "peers": ratios_peers,
          "maps": ratios_maps}


def _dirty() -> bool | None:
    """Whether the project's tracked files differ from its commit (None: no git)."""
    import subprocess

    from crossval.provenance import project_root
    try:
        res = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                             cwd=project_root(), capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return bool(res.stdout.strip()) if res.returncode == 0 else None


def provenance(command: str, res: dict) -> dict:
    from crossval import __version__
    from crossval.provenance import git_commit, package_versions
    import os
    return {"command": command, "crossval": __version__, "git_commit": git_commit(),
            "uncommitted_changes": _dirty(),
            "versions": package_versions(), "python": platform.python_version(),
            "machine": platform.machine(), "cpu_count": os.cpu_count(),
            "load_average_start": res.get("load_average"),
            "load_average_end": res.get("load_average_end"),
            "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def document(section: str, res: dict, command: str) -> dict:
    """The results file's content for the result ``res`` of ``section``."""
    from crossval.provenance import portable_path
    from crossval.serialize import jsonable
    res = json.loads(json.dumps(jsonable(res)))           # a copy, JSON types only
    suite = res.get("suite")
    if isinstance(suite, dict) and suite.get("path"):
        suite["path"] = portable_path(suite["path"])      # never an absolute machine path
    ratios, targets = RATIOS[section](res)
    return {"kind": KIND, "schema": SCHEMA, "section": section,
            "provenance": provenance(command, res), "ratios": ratios, "targets": targets,
            "measurements": res, "note": NOTE}


def write(path, doc: dict) -> None:
    """``doc`` as JSON at ``path``, atomically (a reader sees the old file or the new one);
    no link followed, nothing but a regular file replaced."""
    from crossval.paths import safe_atomic_write
    text = json.dumps(doc, indent=1, allow_nan=False) + "\n"
    safe_atomic_write(path, lambda fh: fh.write(text))
