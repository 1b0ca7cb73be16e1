"""One entry point for every simulator: the analytic models and the engine builds."""

from __future__ import annotations

from models.column import ColumnParams, ColumnState, ParameterError, check_state_matches
from models.engines import ENGINES, get_engine
from models.settings import RunSettings
from models.trajectory import Trajectory
from reference.integrate import simulate_model
from reference.models import MODELS

#: every name accepted by ``simulate`` / ``crossval simulate --engine``
SIMULATORS: tuple[str, ...] = tuple(MODELS) + tuple(ENGINES)


def ordered(names) -> list[str]:
    """``names`` in registry order (models, then engines), unknown names after, sorted."""
    names = set(names)
    known = [n for n in SIMULATORS if n in names]
    return known + sorted(n for n in names if n not in known)


def check_simulator(name: str, field: str = "engine") -> str:
    """``name`` if it is a model or a usable engine; else ParameterError naming ``field``
    (the install command for an optional engine not installed, "did you mean" for a typo)."""
    if name in SIMULATORS:
        return name
    from models.engines import NOT_INSTALLED, check_engine_name
    if name in NOT_INSTALLED:
        check_engine_name(name, field)
    import difflib
    close = difflib.get_close_matches(str(name), list(SIMULATORS), n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ParameterError(field, name, f"unknown model or engine{hint}; must be one of {', '.join(SIMULATORS)}")


def simulate(name: str, params: ColumnParams, state0: ColumnState,
             settings: RunSettings, **engine_options) -> Trajectory:
    """Simulate the column with the analytic model or engine ``name``.

    An analytic model's DOP853 run with an output grid goes through the compiled DOP853
    (``reference.integrate_compiled``: scipy's algorithm and controller, ~100x less time
    than ``solve_ivp`` with the Python right-hand side, the same trajectory within
    round-off); any other run of a model through ``reference.integrate.integrate``."""
    check_simulator(name)
    check_state_matches(params, state0)
    if name in MODELS:
        return simulate_model(name, params, state0, settings, compiled=True)
    engine = get_engine(name)(**engine_options)
    engine.check_links(params)
    return engine.simulate(params, state0, engine.resolve(settings))


def unknown_simulator_text(name: str) -> str:
    """Why ``name`` is no simulator here, in a few words: the install command of an optional
    engine that is not installed, else "unknown simulator" with the closest name."""
    from models.engines import NOT_INSTALLED
    if name in NOT_INSTALLED:
        return f"engine {name!r} is not installed here; install it with: {NOT_INSTALLED[name]}"
    import difflib
    close = difflib.get_close_matches(str(name), list(SIMULATORS), n=1, cutoff=0.6)
    return f"unknown simulator {name!r}" + (f" (did you mean {close[0]!r}?)" if close else "")
