"""Every engine builds the general column (mu m at B, kappa k at B, rotary inertia J at C)
from its own bodies and joints.

Prediction: if the build is the column of ``exact`` (G3), an engine's difference to exact is
its integration error alone, which shrinks with the step as dt^p (fixed-step engines, order
p) or with the tolerance (adaptive ones). A wrong mass, spring or inertia leaves a difference
that does not shrink (ratio ~1). So the test halves the step (or divides the tolerance by
100) and asks for a drop by more than half the predicted factor (2^p / 2; for first-order
PyBullet 1.5 of the predicted 2; adaptive: 10 of the ~100 of a tolerance-proportional error).
"""

import numpy as np
import pytest

from models.column import ColumnParams, ColumnState
from models.engines import ENGINES, get_engine, unavailable_engines
from models.settings import RunSettings

COLUMN = ColumnParams(mu=1.3, kappa=0.7, J=0.15, c1=0.4, c2=0.6, F=60.0)
STATE = ColumnState(q=(0.2, -0.1), qdot=(0.3, 0.0))
T_END = 2.0
AVAILABLE = [e for e in ENGINES if e not in unavailable_engines()]


@pytest.fixture(scope="module")
def reference():
    from crossval.simulators import simulate
    return simulate("exact", COLUMN, STATE, RunSettings(t_end=T_END, dt=0.01, rtol=1e-13, atol=1e-14))


def _error(name, settings, ref):
    from crossval.simulators import simulate
    tr = simulate(name, COLUMN, STATE, RunSettings(t_end=T_END, **settings))
    assert tr.status == "ok", (name, tr.message)
    return max(np.max(np.abs(np.interp(ref.t, tr.t, tr.q[:, i]) - ref.q[:, i])) for i in (0, 1))


@pytest.mark.parametrize("name", AVAILABLE)
def test_engine_builds_the_general_column(name, reference):
    eng = get_engine(name)()
    if eng.step_kind == "fixed":
        dt = 2e-3 if name != "pybullet" else 1e-3
        coarse = _error(name, {"dt": dt}, reference)
        fine = _error(name, {"dt": dt / 2}, reference)
        need = 1.5 if eng.order <= 1 else 2.0 ** eng.order / 2.0
    else:
        rtol = 1e-6
        coarse = _error(name, {"dt": 0.01, "rtol": rtol, "atol": rtol * 1e-2}, reference)
        fine = _error(name, {"dt": 0.01, "rtol": rtol / 100, "atol": rtol * 1e-4}, reference)
        need = 10.0
    # a fine error at round-off (~1e-12) has nothing left to shrink: accept it
    assert fine < 1e-11 or coarse / fine > need, (name, coarse, fine)
