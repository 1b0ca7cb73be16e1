"""``crossval stability --engine NAME [--dt DT] [--integrator I] [--rtol R] --json``: one
engine's numerical flutter and divergence loads (the command's engine branch, called from
``crossval.cli.stability``)."""

from __future__ import annotations

import json


def add_engine_arguments(s) -> None:
    """The options of the engine branch on the ``stability`` parser ``s``."""
    s.add_argument("--engine", metavar="NAME",
                   help="the numerical flutter and divergence loads of this engine or model "
                   "(its own step map, measured from its runs)")
    s.add_argument("--dt", type=float, metavar="DT", help="with --engine: its fixed step (s)")
    s.add_argument("--rtol", type=float, metavar="R",
                   help="with --engine: its tolerance (adaptive)")
    s.add_argument("--integrator", metavar="I", help="with --engine: one of its integrators")

METHOD = ("central differences (Richardson in eps) of the engine's own runs from perturbed "
          "upright states give its linear map over a window of K steps (adaptive: its flow "
          "over the window at its tolerance); the loads are where that map's lowest pair "
          "collides (undamped) or its largest growth rate ln|mu|/(K dt) crosses zero "
          "(damped; or past the collision for a dissipative step), and where its unstable "
          "pair re-collides on the real axis (divergence), by brentq")


def check_inputs(engine: str, integrator, dt, rtol, params):
    """The Stepper for the inputs, or ParameterError naming the flag (before any run)."""
    from crossval.boundaries.step_map import Stepper
    from crossval.simulators import check_simulator
    from models.column import ParameterError, check_real
    from models.engines import get_engine
    from reference.models import MODELS
    check_simulator(engine, "--engine")
    cls = None if engine in MODELS else get_engine(engine)
    if integrator is not None:
        allowed = (cls.integrators if cls is not None else {}) or {}
        if integrator not in allowed:
            raise ParameterError("--integrator", integrator,
                                 f"must be one of {', '.join(allowed)}" if allowed
                                 else f"{engine} has one scheme: leave --integrator out")
    eng = None if cls is None else (cls(integrator=integrator) if cls.integrators else cls())
    fixed = eng is not None and eng.step_kind == "fixed"
    if dt is not None:
        if not fixed:
            raise ParameterError("--dt", dt, f"{engine} is adaptive here: give --rtol, not --dt")
        dt = check_real("--dt", dt, lower=0.0, unit="s")
        limit = eng.max_dt_over_time_scale
        if limit is not None and dt > limit * params.time_scale:
            raise ParameterError("--dt", dt, f"must be > 0 and <= {limit * params.time_scale:g} s "
                                 f"for {engine}")
    if rtol is not None:
        if fixed:
            raise ParameterError("--rtol", rtol, f"{engine} steps at a fixed dt: give --dt")
        rtol = check_real("--rtol", rtol, lower=0.0, upper=0.1)
    if params.damped and params.N != 2:
        raise ParameterError("--param", params.as_dict(), "damped chains: N must be 2 here")
    return Stepper(engine, integrator, dt, rtol)


def engine_stability(args, params) -> int:
    """Print the engine's loads (JSON or text); exit 1 if a boundary was not found or an
    engine run failed (said in one line), 0 otherwise."""
    import sys

    from crossval.boundaries.loads import BoundaryNotFound
    from crossval.boundaries.measured import DIVERGENCE, FLUTTER, boundary, exact_load
    from crossval.boundaries.step_map import StepMapError
    st = check_inputs(args.engine, args.integrator, args.dt, args.rtol, params)
    out = {"engine": st.name, "integrator": st.integrator or (st.engine().default_integrator
                                                              if st.engine() else None),
           "dt": st.resolved_dt(), "rtol": st.resolved_rtol(), "params": params.as_dict(),
           "method": METHOD, "units": {"loads": "N"}}
    status = 0
    for kind in (FLUTTER, DIVERGENCE):
        F0 = exact_load(params, kind)
        out[f"exact_{kind}_load"] = F0
        if F0 is None:
            out[f"{kind}_load"] = None
            continue
        try:
            b = boundary(st, params, kind)
        except (BoundaryNotFound, StepMapError) as exc:
            out[f"{kind}_load"] = None
            out[f"{kind}_error"] = str(exc)
            print(f"crossval: {kind} load of {st.label()} not found: {exc}", file=sys.stderr)
            status = 1
            continue
        out[f"{kind}_load"] = b.load
        out[f"{kind}_shift"] = b.load / F0 - 1.0
        out[f"{kind}_criterion"] = b.criterion
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for kind in (FLUTTER, DIVERGENCE):
            v = out.get(f"{kind}_load")
            shift = out.get(f"{kind}_shift")
            print(f"{kind} load ({st.label()}): "
                  + ("none" if v is None else f"{v:.10g} N (shift from exact {shift:+.3e})"))
    return status
