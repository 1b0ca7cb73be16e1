"""The engine convergence / work-precision study (crossval.workprecision)."""

import json
import math

import numpy as np
import pytest

from crossval import workprecision as wp
from crossval.results import write_json
from models.column import ParameterError
from models.engines.base import Engine
from reference.integrate import ORDER

#: observed order of convergence must lie within this band of the declared order
ORDER_BAND = 0.3


def _series(result, name):
    return next(s for s in result.series if s.name == name)


@pytest.fixture(scope="module")
def integrators_only():
    """The canonical 10 s case with the analytic integrators only (no engine): ~3 s."""
    cfg = wp.WorkPrecisionConfig(engines=(), dop853_rtols=(1e-6, 1e-8, 1e-10),
                                 radau_rtols=(1e-4, 1e-5, 1e-6), rk4_dts=(1e-2, 5e-3, 2.5e-3))
    return wp.run_workprecision(config=cfg)


@pytest.mark.parametrize("method", ["RK4", "DOP853", "Radau"])
def test_integrator_orders_match_declared(integrators_only, method):
    """err ~ x^p with p within ORDER_BAND of reference.integrate.ORDER; x = dt for RK4, the mean
    step t_end / n_steps for the adaptive methods (the step their order refers to)."""
    s = _series(integrators_only, method)
    assert s.available, s.reason
    assert s.declared_order == ORDER[method]
    assert s.fit_points == 3, f"{method}: only {s.fit_points} points above the floor"
    p = s.fitted_order
    assert abs(p - ORDER[method]) <= ORDER_BAND, (
        f"{method}: observed order {p:.3f} vs declared {ORDER[method]} (band {ORDER_BAND})")


# absolute caps at the finest setting of each ladder: the measured errors (10 s, q0 = 0.1 rad,
# F = half the flutter load) are RK4 dt 2.5e-3: 6.8e-8, DOP853 rtol 1e-10: 5.5e-11, Radau
# rtol 1e-6: 1.2e-8 rad; each cap leaves a factor ~3 for platform/libm differences
FINEST_CAPS = {"RK4": 2e-7, "DOP853": 2e-10, "Radau": 4e-8}


@pytest.mark.parametrize("method", sorted(FINEST_CAPS))
def test_integrator_error_caps(integrators_only, method):
    pt = _series(integrators_only, method).points[-1]
    assert pt.status == "ok", pt.message
    assert pt.max_err <= FINEST_CAPS[method], (
        f"{method} at {pt.setting:g}: max_err {pt.max_err:.3e} rad > cap "
        f"{FINEST_CAPS[method]:g}")
    assert pt.wall_time > 0


def test_reference_floor_below_every_fitted_error(integrators_only):
    """The reference (exact, DOP853 at rtol 1e-13) must be far more accurate than any run fitted:
    its floor (distance to the same run at 10x the tolerance, measured 5.2e-13 rad) is
    below 1e-11, and every fitted point is FLOOR_FACTOR above it by construction."""
    ref = integrators_only.reference
    assert ref.rtol == wp.REFERENCE_RTOL
    assert 0 < ref.error_floor < 1e-11, ref.error_floor
    for s in integrators_only.series:
        fitted = [p for p in s.points if p.max_err > wp.FLOOR_FACTOR * ref.error_floor]
        assert len(fitted) == s.fit_points, s.name


def test_result_is_json(integrators_only, tmp_path):
    path = tmp_path / "workprecision.json"
    write_json(path, integrators_only)
    back = json.loads(path.read_text())
    assert back["case"]["load_ratio"] == pytest.approx(0.5, rel=1e-12)  # F set from the ratio
    assert [s["name"] for s in back["series"]] == list(wp.INTEGRATOR_NAMES)


def test_fit_order_recovers_a_power_law():
    x = np.array([1e-3, 2e-3, 4e-3, 8e-3])
    assert wp.fit_order(x, 3.0 * x**2.5) == pytest.approx(2.5, abs=1e-12)  # exact data: round-off
    assert wp.fit_order(x[:1], x[:1]) is None


class _RaisingEngine(Engine):
    name = "raising"
    description = "an engine whose simulate raises"
    step_kind = "fixed"
    order = 2.0
    default_dt = 1e-3

    def simulate(self, params, state0, settings):
        raise RuntimeError("solver exploded")

    def tip_force(self, params, state):
        raise NotImplementedError


def test_engine_that_is_missing_or_raises_is_recorded_not_fatal(monkeypatch):
    import models.engines as registry

    def fake_get_engine(name):
        if name == "exudyn":
            raise ModuleNotFoundError("No module named 'exudyn_for_this_test'")
        if name == "pybullet":
            return _RaisingEngine
        raise KeyError(name)

    monkeypatch.setattr(registry, "get_engine", fake_get_engine)
    cfg = wp.WorkPrecisionConfig(t_end=0.5, engines=("exudyn", "pybullet"),
                                 engine_dts={"pybullet": (1e-2,)}, dop853_rtols=(1e-6,),
                                 radau_rtols=(1e-4,), rk4_dts=(1e-2,))
    result = wp.run_workprecision(config=cfg)
    ex, pb = _series(result, "exudyn"), _series(result, "pybullet")
    assert not ex.available and "exudyn_for_this_test" in ex.reason
    assert not pb.available and "solver exploded" in pb.reason and "dt = 0.01" in pb.reason
    assert _series(result, "RK4").available  # the others went on
    json.dumps(result.as_dict(), allow_nan=False)


@pytest.mark.parametrize("raw, field", [
    ({"rk4_dts": [0.01, -1.0]}, "rk4_dts"),
    ({"load_ratio": 2.0}, "load_ratio"),
    ({"engines": ["ode45"]}, "engines"),
    ({"t_end": 0}, "t_end"),
    ({"repeats": 0}, "repeats"),
    ({"engine_dts": {"pybullet": []}}, "engine_dts[pybullet]"),
    ({"ladders": [1]}, "ladders"),
])
def test_bad_config_names_the_field(raw, field):
    with pytest.raises(ParameterError) as info:
        wp.validate_config(raw)
    assert info.value.field == field


@pytest.mark.slow
def test_default_study_engines_converge_at_their_declared_order():
    """The default study (all engines, ~25 s): each engine's observed order within ORDER_BAND
    of ``engine.order`` (dt for fixed-step engines, rtol for adaptive ones)."""
    result = wp.run_workprecision()
    for name in wp.ENGINE_NAMES:
        s = _series(result, name)
        assert s.available, f"{name}: {s.reason}"
        p = s.fitted_order
        assert p is not None and math.isfinite(p), name
        assert abs(p - s.declared_order) <= ORDER_BAND, (
            f"{name}: observed order {p:.3f} vs declared {s.declared_order:g}")


def _without_timing(d):
    """A result's as_dict() with the timing fields (``wp.TIMING_FIELDS``) removed, at every level."""
    if isinstance(d, dict):
        return {k: _without_timing(v) for k, v in d.items() if k not in wp.TIMING_FIELDS}
    if isinstance(d, (list, tuple)):
        return [_without_timing(v) for v in d]
    return d


def test_parallel_study_records_what_the_serial_one_does():
    """The runs are independent and deterministic (the same engine code, settings and
    reference DOP853 run in any process), so spreading them over two worker processes
    changes nothing but the timing fields; the study stores how it was spread."""
    cfg = wp.WorkPrecisionConfig(t_end=1.0, engines=("mujoco", "exudyn-tree"),
                                 engine_dts={"mujoco": (4e-3, 2e-3, 1e-3)},
                                 engine_rtols={"exudyn-tree": (1e-6, 1e-8)},
                                 dop853_rtols=(1e-6, 1e-8), radau_rtols=(1e-4,),
                                 rk4_dts=(1e-2, 5e-3))
    serial = wp.run_workprecision(config=cfg)
    parallel = wp.run_workprecision(config=cfg, jobs=2)
    assert serial.timing["backend"] == "serial" and serial.timing["concurrent_runs"] == 1
    assert parallel.timing["backend"] == "joblib" and parallel.timing["concurrent_runs"] == 2
    assert all(s.available and s.points for s in parallel.series)
    assert all(p.cpu_time is not None and p.cpu_time >= 0 for s in parallel.series for p in s.points)
    assert _without_timing(serial.as_dict()) == _without_timing(parallel.as_dict())


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True, 10_000])
def test_study_jobs_beyond_the_cores_are_refused(jobs):
    """More worker processes than cores would put two timed runs on one core."""
    with pytest.raises(ParameterError) as info:
        wp.run_workprecision(config=wp.WorkPrecisionConfig(engines=()), jobs=jobs)
    assert info.value.field == "jobs"
