"""``crossval stability``: linear stability of the column (flutter and divergence loads)."""

from __future__ import annotations

import json

from crossval.cli.common import UsageError, add_param_argument, parse_params
from crossval.errors import EXIT_OK

HELP = "linear stability: flutter and divergence loads"


def add_arguments(s) -> None:
    add_param_argument(s, "with c1 or c2 > 0 the flutter load and eigenvalues are the "
                       "damped ones")
    s.add_argument("--damping-limit", type=float, metavar="BETA",
                   help="also give the flutter load of vanishing damping along c2/c1 = BETA")
    s.add_argument("--json", action="store_true", help="print a JSON object")
    s.add_argument("--continuum", action="store_true",
                   help="Beck's continuous column instead: flutter coefficient P L^2/EI")
    from crossval.boundaries.cli import add_engine_arguments
    add_engine_arguments(s)


def run(args) -> int:
    from reference.stability import report as stability_report

    if args.continuum:
        from reference.continuum.beck import report as continuum_report
        if args.param:
            raise UsageError("--continuum: takes no --param (the continuum is dimensionless)")
        report = continuum_report()
        if args.json:
            print(json.dumps(report, indent=2))
        else:
            print(f"Beck flutter coefficient P L^2/EI : {report['flutter_coefficient']:.12g}")
        return EXIT_OK
    beta = args.damping_limit
    if beta is not None and not (0.0 <= beta <= 1e100 or beta == float("inf")):
        raise UsageError(f"--damping-limit {beta!r}: must be a number >= 0 and <= 1e100 "
                         "(c2/c1), or inf")
    params = parse_params(args.param)
    if args.engine is not None:                 # one engine's own numerical loads
        from crossval.boundaries.cli import engine_stability
        return engine_stability(args, params)
    for flag in ("dt", "rtol", "integrator"):
        if getattr(args, flag) is not None:
            raise UsageError(f"--{flag}: only with --engine")
    from crossval.budgets import STABILITY_MAX_LINKS
    if params.N > STABILITY_MAX_LINKS:
        raise UsageError(f"--param N={params.N}: at most {STABILITY_MAX_LINKS} links for the "
                         "linear stability of a chain (its flutter-load search solves a "
                         "2N x 2N eigenproblem per trial load: the cost grows ~4.6x per "
                         "doubling of N)")
    report = stability_report(params, beta)  # damped loads and eigenvalues if c1, c2 > 0
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        fl, dv = report["flutter_load"], report.get("divergence_load")
        print(f"flutter load    : {fl if fl is None else f'{fl:.10g} N'}"
              + (" (damped)" if params.damped else ""))
        print(f"divergence load : {dv if dv is None else f'{dv:.10g} N'}")
        fc = report["flutter_load_coefficient"]
        shown = fc if fc is None else f"{fc:.10g}"
        print(f"flutter P L_total^2/EI : {shown} (N = {report['n_links']} links)")
        print("frequencies     : " + ", ".join(f"{w:.8g}" for w in report["frequencies"]) + " rad/s")
        if "damping_limit" in report:
            lim = report["damping_limit"]
            print(f"vanishing-damping flutter load (beta = c2/c1 = {lim['beta']:g}): "
                  f"{lim['F']:.10g} N (f = {lim['f']:.12g})")
    return EXIT_OK
