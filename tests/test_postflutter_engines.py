"""Engines beyond flutter: at one supercritical load every engine's settled amplitude agrees
with ``exact`` within the engine's own error bar from a step refinement.

Prediction: an engine that integrates the same mechanics converges to the exact ODE's
motion, and the top of the late-window band (a property of the invariant torus the motion
lies on, not of its phase) converges with the engine's order. An integrator that is not
volume-preserving (first-order semi-implicit Euler, a coarse RK4) adds numerical damping or
anti-damping: it shifts the band, and the refinement must show that shift as a large error
bar, never hide it.
"""

import numpy as np
import pytest

from crossval.postflutter.runs import DT_OUT, measure, refined_amplitude, run_long_batch
from models.column import ColumnParams, ColumnState
from models.engines import ENGINES
from reference.stability import flutter_load

P0 = ColumnParams()
P105 = P0.with_(F=1.05 * flutter_load(P0))
Q0 = (0.01, 0.01)
T_END = 200.0


def exact_amplitude(dt: float):
    """exact (DOP853 rtol 1e-12: tolerance effect < 1e-7 rad, test_postflutter_runs) sampled
    on the engine's own output grid: the parabola-refined window maximum moves by ~8e-8 rad
    between the 0.01-s and a 1e-3-s grid, more than the finest engines' error bars, so both
    sides of the comparison must be sampled alike."""
    tr = run_long_batch("exact", P105, [*Q0, 0, 0], T_END, dt=dt, rtol=1e-12, atol=1e-14)[0]
    return measure(tr).amplitude


@pytest.mark.slow
@pytest.mark.parametrize("engine", list(ENGINES))
def test_engine_settled_amplitude_agrees_with_exact_within_its_error_bar(engine):
    r = refined_amplitude(engine, P105, ColumnState(q=Q0), T_END)
    assert r.ok, (r.fine.message, r.coarse.message)
    err = np.abs(r.amplitude - exact_amplitude(r.settings["fine"].get("dt", DT_OUT)))
    # the bar |A(h) - A(h_coarse)| bounds the fine run's error for any convergent engine of
    # order >= 1 whose error is monotone in its step (it over-estimates it 2^p - 1 fold)
    for j, name in enumerate(("q1", "q2")):
        assert err[j] <= r.error_bar[j], (f"{engine} {name}: |A - A_exact| = {err[j]:.3e} > "
                                          f"error bar {r.error_bar[j]:.3e} ({r.settings})")
