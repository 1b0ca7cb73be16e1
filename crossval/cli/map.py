"""``crossval map``: dynamic stability maps of analytic models -> tidy tables + map.json."""

from __future__ import annotations

import json
import os
from pathlib import Path

from crossval.cli.common import (add_quiet_argument, add_scheduler_argument, scheduler_client,
                                 writable)
from crossval.errors import EXIT_CHECK_FAILED, EXIT_OK, UsageError

HELP = ("dynamic stability maps (long runs on a grid, each cell classified) of analytic "
        "models -> tidy tables")


#: the default folder of ``crossval map`` (one sub-folder per plane): outside every suite's
#: results folder (``reports/<suite>``), ignored by git (``reports/_scratch*/``)
DEFAULT_OUT = "reports/_scratch-map"


def _bad(flag: str, value, allowed: str):
    from models.column import ParameterError
    return ParameterError(flag, value, allowed)


def add_arguments(s) -> None:
    add_quiet_argument(s)
    from crossval.postflutter.maps import PLANES
    from reference.models import MODELS

    s.add_argument("--plane", choices=PLANES, default=PLANES[0],
                   help="load-amplitude: F/F_fl x a0; load-gamma: f x gamma at a0 = 0.05 rad")
    s.add_argument("--model", action="append", choices=list(MODELS),
                   help="analytic model (repeatable; default exact, paper, consistent)")
    s.add_argument("--n", type=int, default=100, help="cells per axis (default 100)")
    s.add_argument("--t-end", type=float, default=200.0, metavar="T",
                   help="run length per cell (s, default 200)")
    s.add_argument("--out", metavar="DIR",
                   help=f"folder of the tables and map.json (default {DEFAULT_OUT}/PLANE, a "
                   "scratch folder git ignores); never inside a suite's results folder, whose "
                   "files its run.json seals (the maps of the maps suite: `crossval run maps`)")
    s.add_argument("--force", action="store_true", help="ignore cached cells")
    from models.settings import DEFAULT_MAX_STEPS
    s.add_argument("--max-steps", type=int, default=DEFAULT_MAX_STEPS, metavar="N",
                   help=f"step budget per cell: accepted steps (default {DEFAULT_MAX_STEPS:,}, "
                   "~100x what a 200-s cell takes); a cell that needs more is 'not finished'")
    s.add_argument("--max-wall-time", type=float, default=None, metavar="S",
                   help="wall-clock budget of the whole command (s; default none): the cells "
                   "not computed when it runs out are 'not finished' (the finished ones are "
                   "cached: the same command resumes), exit 1")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_scheduler_argument(s, "chunks of cells")


def run(args) -> int:
    """Dynamic stability maps of analytic models -> tidy tables + map.json in --out."""
    from crossval.postflutter.maps import DEFAULT_MODELS, MapSpec, map_study
    from models.column import ParameterError

    models = args.model or list(DEFAULT_MODELS)
    out = Path(args.out) if args.out else Path(DEFAULT_OUT) / args.plane
    writable("dir", "--out" if args.out else "results folder", out)  # no link, no device
    from crossval.integrity import suite_folder_holding
    owner = suite_folder_holding(out)
    if owner is not None:     # its files are sealed in its run.json: not ours to write
        where = os.path.relpath(owner[0]) if owner[0].is_relative_to(Path.cwd()) else owner[0]
        raise UsageError(f"--out {out}: inside the results folder {where} of suite "
                         f"'{owner[1]}', whose files its run.json seals (`crossval run "
                         f"{owner[1]}` writes it); give a folder outside it (default "
                         f"{DEFAULT_OUT}/PLANE)")
    try:
        specs = [MapSpec(args.plane, m, n=args.n, t_end=args.t_end) for m in models]
    except ParameterError as exc:
        flag = {"model": "--model", "n": "--n", "t_end": "--t-end"}.get(exc.field, exc.field)
        raise _bad(flag, exc.value, exc.allowed) from None
    from crossval.postflutter.maps import check_map_budgets
    try:
        check_map_budgets(args.max_steps, args.max_wall_time)
    except ParameterError as exc:
        raise _bad("--" + exc.field.replace("_", "-"), exc.value, exc.allowed) from None
    client = scheduler_client(args.scheduler)
    try:
        summary = map_study(specs, out, force=args.force, scheduler=client,
                            max_steps=args.max_steps, max_wall_time=args.max_wall_time,
                            progress=True)
    finally:
        if client is not None:
            client.close()
    print(json.dumps(summary, indent=2) if args.json else format_map_summary(summary))
    return EXIT_OK if summary["status"] == "ok" else EXIT_CHECK_FAILED


def format_map_summary(summary: dict) -> str:
    lines = [f"maps of the {summary['plane']} plane in {summary['out']}"]
    for name, m in summary["maps"].items():
        fr = ", ".join(f"{k} {v:.1%}" for k, v in m["fractions"].items())
        lines.append(f"  {name:<11} {m['n']}x{m['n']} cells ({m['computed']} computed, "
                     f"{m['cached']} cached) in {m['wall_time']:.1f} s: {fr}")
        if m.get("status", "ok") != "ok":
            lines.append(f"  {name:<11} status {m['status']}: {m['message']}")
    for pair, d in summary.get("disagreement", {}).items():
        lines.append(f"  disagreement {pair}: {d['cells']} cells = {d['fraction']:.2%} of the "
                     f"map, area {d['area']:.4g} ({d['area_units']})")
    return "\n".join(lines)
