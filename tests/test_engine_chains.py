"""Every engine builds the N-link chain from its own bodies and joints and is
cross-validated against ``exact`` for that N.

Prediction, before measuring: each engine integrates the chain with the same integrator and
the same default step/tolerance as the two-bar column. The chain's linear frequencies are
bounded: omega_max sqrt(m L^2/k) rises from 1.83 (N = 2) to 2.50 (N = 4), 2.73 (N = 8) and
tends to 2 sqrt 2 (``reference.continuum.chain``: 2m per joint, springs k), so a fixed step
meets no new stability limit and the error constants grow by at most (2.83/1.83)^(p+1); the
canonical chain run (2 s, 0.05 rad, F = 0.5 x the chain's flutter load, g = 0) is shorter and
smaller than the two-bar canonical run, so each engine's two-bar floor (``engine.floor``,
with its reason) bounds its chain error too. Flutter onset: on the least stable linear mode,
growth ~0 at 0.97 x and ~Re(s) > 0 at 1.03 x the chain's flutter load.
"""

from __future__ import annotations

import pytest

from crossval.chain_study import onset, run_against_exact
from models.column import ColumnParams
from models.engines import OPTIONAL_ENGINES, engine_classes, get_engine

#: every registered engine that imports here (an optional one not installed is left out)
ENGINE_NAMES = list(engine_classes())


def _check_run(name, n_links):
    """At the engine's floor setting (floor.setting = floor.value), like the two-bar floor
    test of tests/test_engines.py; the default-setting errors are in the closing note."""
    floor = get_engine(name).floor
    run = run_against_exact(name, n_links, setting={floor.setting: floor.value})
    assert run.status == "ok", f"{name}, N={n_links}: status {run.status}"
    # the engine's two-bar floor (module docstring); its reason: floor.reason
    assert run.error <= floor.bound, (
        f"{name}, N={n_links}: max |q - q_exact| = {run.error:.3g} rad > floor {floor.bound:g} "
        f"({floor.reason})")
    return run


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in OPTIONAL_ENGINES
                                  else n for n in ENGINE_NAMES])
def test_four_link_chain_against_exact(name):
    _check_run(name, 4)


@pytest.mark.slow
@pytest.mark.parametrize("n_links", [8, 16])
@pytest.mark.parametrize("name", ENGINE_NAMES)
def test_long_chains_against_exact(name, n_links):
    _check_run(name, n_links)


@pytest.mark.parametrize("name", ENGINE_NAMES)
def test_engines_refuse_chains_they_cannot_build(name):
    from models.column import ParameterError
    eng = get_engine(name)()
    with pytest.raises(ParameterError, match="^N = "):
        eng.check_links(ColumnParams(N=eng.max_links + 1))
    with pytest.raises(ParameterError, match="^N = 1 "):
        eng.check_links(ColumnParams(N=1))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["exact"] + ENGINE_NAMES)
def test_flutter_onset_sign_of_a_four_link_chain(name):
    """Growth-rate sign on both sides of the chain's flutter load. Above: within 5 % of the
    linear Re(s) (amplitude 1e-3 rad grows e^4-fold: cubic terms ~(5e-2)^2 relative at the
    end; the windowed-maximum estimator on a sampled envelope: ~1 %). Below: |rate| under
    2 % of the rate above (undamped: neutral up to each integrator's numerical damping)."""
    o = onset(name, 4)
    assert o.predicted_above > 0 and abs(o.predicted_below) < 1e-9
    assert o.rate_above == pytest.approx(o.predicted_above, rel=0.05), o
    assert abs(o.rate_below) < 0.02 * o.predicted_above, o
