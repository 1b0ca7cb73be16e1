"""Tests of the truncation study (``crossval.truncation``) on the default column at half its
flutter load, self-weight on and off.

Runs use the study's defaults (t_end = 10 s, DOP853 at rtol 1e-12, output every 2 ms)
through ``truncation.integrate_jobs`` (batched: the whole file takes a few seconds).
"""

import json

import numpy as np
import pytest

from crossval import truncation as tr
from crossval.study_results import TruncationStudy
from crossval.metrics import fit_loglog_slope
from models.column import DEFAULT_COLUMN, ParameterError
from reference.models import ExactModel, PaperModel
from reference.stability import flutter_load, natural_frequencies

T_END = tr.DEFAULT_T_END
#: order band of the brief: the fit range (see truncation.FIT_*) keeps integration noise
#: below ~1e-3 of the error and the error below 1 % of the amplitude, so the bias of the
#: slope is ~1e-2 (next term of the expansion, ~a^2 relative); +-0.3 is generous yet far
#: from the neighbouring orders (3 vs 5)
ORDER_BAND = 0.3


def column(gravity: bool, load_fraction: float = 0.5):
    p = DEFAULT_COLUMN if gravity else DEFAULT_COLUMN.with_(g=0.0)
    return p.with_(F=load_fraction * flutter_load(p))


@pytest.fixture(scope="module")
def sweeps():
    # 6 amplitudes 0.005..0.16 rad: 4-6 of them fall in each model's fit range
    amps = np.geomspace(0.005, 0.16, 6)
    return {g: tr.amplitude_sweep(column(g), amps, t_end=T_END) for g in (True, False)}


@pytest.mark.parametrize("gravity", [True, False])
@pytest.mark.parametrize("model", ["paper", "consistent", "linear"])
def test_fitted_order_matches_the_models_error_order(sweeps, gravity, model):
    d = sweeps[gravity]["models"][model]
    p_obs, p_pred = d["fitted_order"], d["predicted_order"]
    msg = (f"{model}, g {'on' if gravity else 'off'}: fitted {p_obs} vs predicted {p_pred} "
           f"over a in {d['a_range']} ({d['n_points']} points, spread {d['spread_decades']})")
    assert d["n_points"] >= 3, msg
    assert abs(p_obs - p_pred) <= ORDER_BAND, msg
    # absolute cap: at the smallest fitted amplitude the relative error is far below the
    # fit cap (for order p, rel ~ a^(p-1): 1e-2 * (a_min / a_cap)^(p-1) with a_cap >= a_min)
    assert min(e for e in d["rel_err"] if e is not None) < tr.FIT_REL_CAP, msg


def test_predicted_orders_are_the_models_own():
    # the predicted order is taken from the model object, not typed in the study
    s = tr.amplitude_sweep(column(True), [0.05], t_end=0.5)
    assert s["models"]["paper"]["predicted_order"] == PaperModel(column(True)).error_order() == 3
    s0 = tr.amplitude_sweep(column(False), [0.05], t_end=0.5)
    assert s0["models"]["paper"]["predicted_order"] == 5


# -- hybrid models -------------------------------------------------------------------
@pytest.mark.parametrize("term", tr.TERMS)
def test_hybrid_differs_from_paper_only_in_the_restored_term(term):
    rng = np.random.default_rng(7)
    q1, q2 = rng.uniform(-0.8, 0.8, (2, 200))
    cls = tr.hybrid_model({term})
    assert issubclass(cls, PaperModel)
    for name in tr.TERMS:
        got = np.asarray(getattr(cls, name)(q1, q2))
        want = np.asarray(getattr(ExactModel if name == term else PaperModel, name)(q1, q2))
        assert np.array_equal(got, want), f"hybrid {cls.name}: term {name} is not the expected one"
        if name == term:   # and it really differs from the paper's on these states
            assert not np.array_equal(got, np.asarray(getattr(PaperModel, name)(q1, q2)))


def test_hybrid_with_every_term_restored_is_the_exact_rhs():
    rng = np.random.default_rng(3)
    y = rng.uniform(-0.8, 0.8, (4, 100))
    p = column(True)
    # same four functions through the same base-class RHS: bit-identical
    assert np.array_equal(tr.hybrid_model(tr.TERMS)(p).rhs(0.0, y), ExactModel(p).rhs(0.0, y))
    assert tr.hybrid_model(set()) is tr.hybrid_model(())   # cached classes


def test_gravity_hybrid_is_the_paper_model_without_self_weight():
    y = np.random.default_rng(5).uniform(-0.8, 0.8, (4, 100))
    p0 = column(False)
    assert np.array_equal(tr.hybrid_model({"gravity"})(p0).rhs(0.0, y), PaperModel(p0).rhs(0.0, y))


def test_unknown_term_is_rejected():
    with pytest.raises(ParameterError) as err:
        tr.hybrid_model({"damping"})
    assert err.value.field == "restored"


# -- error budget --------------------------------------------------------------------
def test_backbone_tends_to_the_linear_frequency():
    p = column(True)
    amps = [0.05, 0.1, 0.2]
    b = tr.backbone(p, amps, simulators=("exact", "linear"))
    w1 = natural_frequencies(p)[0]
    assert b["linear_frequency"] == w1
    # the linear model oscillates at w1 at every amplitude: crossing interpolation error
    # w^2 h^3 / 8 per crossing (h = dt_out) over ~5 periods, plus the 1e-12 integration error
    h = tr.DEFAULT_DT_OUT
    tol = 2 * w1**2 * h**3 / 8 / (4 * 2 * np.pi / w1) + 1e-10
    for w in b["simulators"]["linear"]["frequency"]:
        assert abs(w / w1 - 1) <= tol
    # the exact frequency shift grows like a^2 (first nonlinear correction of a backbone)
    shift = [abs(w - w1) for w in b["simulators"]["exact"]["frequency"]]
    fit = fit_loglog_slope(amps, shift)
    assert abs(fit.slope - 2) <= ORDER_BAND, f"backbone shift slope {fit.slope}"


def test_backbone_rejects_unknown_simulators():
    with pytest.raises(ParameterError) as err:
        tr.backbone(column(True), [0.1], simulators=("exact", "ansys"))
    assert err.value.field == "simulators"


# -- the whole study --------------------------------------------------------------------
def test_run_truncation_study_is_json_and_complete():
    cfg = {"gravity": [True], "t_end": 1.0, "sweep_amplitudes": [0.01, 0.05],
           "backbone_amplitudes": [0.05], "backbone_t_end": 2.0, "include_engines": False,
           "validity_thresholds": [0.5]}
    res = tr.run_truncation_study(DEFAULT_COLUMN, cfg)
    assert isinstance(res, TruncationStudy)
    text = json.dumps(res.as_dict(), allow_nan=False)  # NaN would not be valid JSON
    assert json.loads(text)["config"]["t_end"] == 1.0
    assert TruncationStudy.from_dict(json.loads(text)) == res  # what is written reads back
    (v,) = res.variants
    # the same product of the same floats: equal up to one rounding
    assert v.params["F"] == pytest.approx(0.5 * flutter_load(DEFAULT_COLUMN), rel=1e-15)
    assert set(v.backbone.simulators) == {"exact", "paper", "consistent", "linear"}


def test_study_config_is_validated():
    with pytest.raises(ParameterError) as err:
        tr.run_truncation_study(DEFAULT_COLUMN, {"amplitude": [0.1]})
    assert err.value.field == "config"
    with pytest.raises(ParameterError):
        tr.amplitude_sweep(DEFAULT_COLUMN, [0.0, 0.1])


def test_integrate_jobs_keeps_the_order_of_the_jobs():
    from models.column import ColumnState
    from models.settings import RunSettings
    p = column(True)
    jobs = [(cls(p), ColumnState(q=(a, -a)), RunSettings(t_end=0.1, dt=0.01, rtol=1e-10))
            for a in (0.1, 0.2, 0.3) for cls in (ExactModel, PaperModel)]
    out = tr.integrate_jobs(jobs)
    for (model, st, _), traj in zip(jobs, out):
        assert traj.source == model.name and tuple(traj.q[0]) == st.q


def test_a_failing_engine_is_reported_not_fatal(monkeypatch):
    import crossval.simulators as sim

    def broken(name, *args, **kw):
        raise RuntimeError("engine exploded")
    monkeypatch.setattr(sim, "simulate", broken)
    b = tr.backbone(column(True), [0.05], simulators=("linear", "pybullet"), t_end=2.0)
    e = b["simulators"]["pybullet"]
    assert e["kind"] == "engine" and e["status"] == ["error"] and e["frequency"] == [None]
    assert "engine exploded" in e["message"][0]
    assert b["simulators"]["linear"]["status"] == ["ok"]
