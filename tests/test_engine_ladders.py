"""Convergence ladders of every engine integrator on the canonical run.

One base class; each subclass names only the engine and the integrator. The expected order
is read from the engine object under test (``Engine.integrators`` / ``order``), the ladder
from its class data (``ladders``), so the test cannot be tuned to the result. Prediction for
each: RK4 order 4, Euler/implicit/implicitfast order 1 (MuJoCo's implicit schemes are
implicit in the velocity only: first order), DOP853 and RK45 order 1 in rtol (tolerance
proportionality). The bound is +-0.3; the fitted orders are 4.00 and 1.02.
Only the cheapest ladder (MuJoCo RK4, ~0.3 s) runs by default; the others are slow.
"""

from __future__ import annotations

import numpy as np
import pytest

from models.engines import get_engine
from models.engines.ladder import convergence_ladder


class EngineLadder:
    engine_name: str
    integrator: str | None = None
    #: the order must match the declared one within this (+-0.3)
    ORDER_TOL = 0.3

    def test_fitted_order_matches_declared(self):
        engine = get_engine(self.engine_name)(integrator=self.integrator)
        rows, order = convergence_ladder(engine)
        assert all(r["status"] == "ok" for r in rows), rows
        errs = [r["error"] for r in rows]
        assert np.all(np.diff(errs) < 0), f"errors not decreasing: {errs}"
        assert abs(order - engine.order) <= self.ORDER_TOL, (
            f"{self.engine_name}/{engine.integrator}: fitted {order:.3f}, declared {engine.order}; "
            f"{engine.setting} {[r['value'] for r in rows]} -> {['%.3e' % e for e in errs]}")


class TestMujocoRK4(EngineLadder):
    engine_name, integrator = "mujoco", "RK4"


@pytest.mark.slow
class TestMujocoEuler(EngineLadder):
    engine_name, integrator = "mujoco", "Euler"


@pytest.mark.slow
class TestMujocoImplicit(EngineLadder):
    engine_name, integrator = "mujoco", "implicit"


@pytest.mark.slow
class TestMujocoImplicitfast(EngineLadder):
    engine_name, integrator = "mujoco", "implicitfast"


@pytest.mark.slow
class TestPinocchioDOP853(EngineLadder):
    engine_name, integrator = "pinocchio", "DOP853"


@pytest.mark.slow
class TestPinocchioRK45(EngineLadder):
    engine_name, integrator = "pinocchio", "RK45"


@pytest.mark.slow
class TestPinocchioRK4(EngineLadder):
    engine_name, integrator = "pinocchio", "RK4"


def _drake():
    try:
        import pydrake  # noqa: F401
        return True
    except ImportError:
        return False


needs_drake = pytest.mark.skipif(not _drake(), reason="drake is an optional extra")


@pytest.mark.slow
@needs_drake
class TestDrakeRK5(EngineLadder):
    engine_name, integrator = "drake", "RK5"


@pytest.mark.slow
@needs_drake
class TestDrakeRK3(EngineLadder):
    engine_name, integrator = "drake", "RK3"


@pytest.mark.slow
@needs_drake
class TestDrakeRK2(EngineLadder):
    engine_name, integrator = "drake", "RK2"



@pytest.mark.slow   # starting two worker processes that import the engines: ~20 s when loaded
def test_parallel_ladder_rows_are_the_serial_ones():
    """The runs of a ladder (and of the engine table) are independent and deterministic:
    over two worker processes they give the same rows but for each run's own wall time
    (``wall_per_s``, measured where it ran). exudyn-tree (milliseconds a run): the cost is
    the two worker processes' start."""
    from models.engines.ladder import engine_table

    def strip(rows):
        return [{k: v for k, v in r.items() if k != "wall_per_s"} for r in rows]

    engine = get_engine("exudyn-tree")()
    serial, order = convergence_ladder(engine)
    parallel, order_p = convergence_ladder(engine, jobs=2)
    assert strip(serial) == strip(parallel) and order == order_p
    tab, tab_p = engine_table(["exudyn-tree"]), engine_table(["exudyn-tree"], jobs=2)
    for a, b in zip(tab, tab_p, strict=True):
        assert a.pop("wall_per_s") > 0 and b.pop("wall_per_s") > 0
        assert {**a, "ladder": strip(a["ladder"])} == {**b, "ladder": strip(b["ladder"])}
