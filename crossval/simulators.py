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
    if name not in SIMULATORS:
        raise ParameterError(field, name, f"must be one of {', '.join(SIMULATORS)}")
    return name


def simulate(name: str, params: ColumnParams, state0: ColumnState,
             settings: RunSettings, **engine_options) -> Trajectory:
    """Simulate the column with the analytic model or engine ``name``."""
    check_simulator(name)
    check_state_matches(params, state0)
    if name in MODELS:
        return simulate_model(name, params, state0, settings)
    engine = get_engine(name)(**engine_options)
    engine.check_links(params)
    return engine.simulate(params, state0, engine.resolve(settings))
