"""The Hopf studies: sign(l1) maps, the unstable cycle below F_c, the Lyapunov exponent.

Predictions stated before measuring:
* maps: at the paper's damped column l1 < 0 (the measured supercritical Hopf); in the
  subcritical cell of the (kappa, beta) plane (a stiff spring and a strong damper at B,
  gamma = 0.2) l1 > 0;
* where l1 > 0, at 0.99 F_c (linearly stable: both pairs Re s < 0) a start along the flutter
  mode below the normal form's A* = c2 sqrt(1 - F/F_c) decays at about the linear rate sigma,
  one above A* grows (here: swings over, the angle leaves +-pi);
* Lyapunov: on a chaotic orbit (1.2 F_fl) lambda(t) settles at a positive value; on a torus
  (1.03 F_fl) it falls like ln(t)/t.
"""

import math

import numpy as np
import pytest



def test_map_cells_signs_and_round_trip():
    from crossval.hopf_study import HopfMaps, hopf_cell, run_maps
    l1_paper, fc = hopf_cell("mu_j", 2.0, 0.0, 0.0981)
    assert l1_paper < 0
    # the paper column's cell is the default damped column in units of T = 0.1 s
    from reference.hopf import hopf_point
    from crossval.damping_study import cycle_column
    assert math.isclose(l1_paper / 0.1, hopf_point(cycle_column()).l1, rel_tol=1e-9)
    l1_sub, _ = hopf_cell("kappa_beta", 30.0, 30.0, 0.2)
    assert l1_sub > 0
    res = run_maps(n=2, gammas=(0.2,), planes=("kappa_beta",))
    assert HopfMaps.from_dict(res.as_dict()) == res
    assert res.maps[0].counts()["cells"] == 4


def test_subcritical_column_small_start_decays_large_grows():
    """The short case: exact at 0.99 F_c of the subcritical column."""
    from crossval.bistability_study import SUBCRITICAL_COLUMN, flutter_data, run
    from reference import damped_stability as ds
    Fc, h = flutter_data()
    assert h.criticality == "subcritical"
    p = SUBCRITICAL_COLUMN.with_(F=0.99 * Fc)
    assert ds.classify(p) == "stable"
    pred = h.amplitude_q2 * math.sqrt(0.01)
    small = run("exact", p, 0.5 * pred, 40.0)
    large = run("exact", p, 2.0 * pred, 40.0)
    sigma = h.dsigma_dF * (p.F - Fc)
    assert small["status"] == "ok" and small["rate"] < 0
    # near the origin the decay is linear: the rate within 30 % of sigma (the start at
    # 0.5 A* carries a cubic correction l1 a^2 / |sigma| ~ 25 %)
    assert abs(small["rate"] - sigma) < 0.3 * abs(sigma)
    assert large["status"] == "diverged"     # grows and swings over


def test_lyapunov_positive_on_chaos_and_falling_on_a_torus():
    from reference.lyapunov import estimate, largest_exponents
    from crossval.postflutter.study import column
    runs = largest_exponents(["exact", "exact"], [column(9.81, 1.2), column(9.81, 1.03)],
                             [[0.01, 0.01, 0.0, 0.0]] * 2, t_end=60.0, renorm=1.0)
    chaos, torus = (estimate("exact", r, run, 60.0, 1.0) for r, run in zip((1.2, 1.03), runs))
    assert chaos.status == torus.status == "ok"
    assert chaos.lambda_max > 3 * chaos.error        # positive beyond its convergence spread
    lam_t = np.array(torus.curve_lambda)
    t = np.array(torus.curve_t)
    # ln(t)/t: lambda at 60 s below half its value at 10 s (ln 60/60 over ln 10/10: 0.30)
    assert lam_t[-1] < 0.5 * lam_t[np.searchsorted(t, 10.0)]


def test_registered_studies_and_their_configs():
    from crossval.studies.registry import study_type
    from models.column import ParameterError
    from crossval.studies.hopf import HopfMapsConfig
    from crossval.lyapunov_study import LyapunovConfig
    assert study_type("hopf_maps").config_class() is HopfMapsConfig
    assert study_type("lyapunov").config_class() is LyapunovConfig
    for kw, field in (({"n": 1}, "n"), ({"planes": ["xy"]}, "planes"), ({"gammas": [-1.0]}, "gammas")):
        with pytest.raises(ParameterError) as e:
            HopfMapsConfig(**kw)
        assert e.value.field == field
    for kw, field in (({"models": ["fem"]}, "models"), ({"a0": 2.0}, "a0"), ({"t_end": 2.0}, "t_end")):
        with pytest.raises(ParameterError) as e:
            LyapunovConfig(**kw)
        assert e.value.field == field


def test_lyapunov_study_stores_poincare_sections_and_the_report_draws_them():
    """The sections are part of the stored result (the suite study is the only way to run it).
    Prediction: the orbit crosses q1 = 0 upwards once per period of the coalesced flutter pair,
    60 s x |Im s| / 2 pi = 73.5 times at 1.03 F_fl (s the linear eigenvalues there). Its
    amplitude (~0.3 rad) shifts the frequency by O(a^2) ~ 10 %, and on the torus the q1
    envelope's beating can skip a crossing: between 0.8 and 1.05 x the linear count."""
    import numpy as np

    from crossval.lyapunov_study import (LyapunovConfig, LyapunovStudy, column_at,
                                         run_lyapunov)
    from crossval.report.sections.hopf import body_lyapunov
    from models.column import ParameterError
    from reference.stability import eigenvalues
    for kw, field in (({"section_loads": [-1.0]}, "section_loads"),
                      ({"section_loads": "1.2"}, "section_loads"),
                      ({"section_t_end": 0.0}, "section_t_end")):
        with pytest.raises(ParameterError) as e:
            LyapunovConfig(**kw)
        assert e.value.field == field
    cfg = LyapunovConfig(load_ratios=(1.03,), models=("exact",), t_end=8.0,
                         section_loads=(1.03,), section_t_end=60.0)
    st = run_lyapunov(cfg)
    assert LyapunovStudy.from_dict(st.as_dict()) == st
    (sec,) = st.sections
    assert (sec.model, sec.load_ratio, sec.t_end) == ("exact", 1.03, 60.0)
    linear = 60.0 * np.abs(eigenvalues(column_at(cfg.g, 1.03)).imag).max() / (2 * np.pi)
    assert 0.8 * linear <= len(sec.q2) <= 1.05 * linear, (len(sec.q2), linear)
    assert sec.points().shape == (len(sec.q2), 2)

    class Res:
        studies = {"lyapunov": st}
    assert "Poincare sections" in body_lyapunov(Res())
    assert "Poincare sections" not in body_lyapunov(
        type("R", (), {"studies": {"lyapunov": LyapunovStudy(cfg, st.estimates, ())}})())


def test_bistability_config_and_result_round_trip():
    from crossval.bistability_study import BistabilityConfig, BistabilityStudy, Bracket
    from models.column import ParameterError
    for kw, field in (({"engine_ratio": 0.98}, "engine_ratio"), ({"analytic_ratios": [1.2]},
                      "analytic_ratios"), ({"simulators": ["nope"]}, "simulators")):
        with pytest.raises(ParameterError) as e:
            BistabilityConfig(**kw)
        assert e.value.field == field
    st = BistabilityStudy(column={"mu": 4.0}, F_c=1.0, hopf={"l1": 0.1},
                          brackets=(Bracket("exact", 0.99, 0.1, 0.2, 0.15, ({"a0": 0.1},)),),
                          two_starts=({"simulator": "exact"},))
    assert BistabilityStudy.from_dict(st.as_dict()) == st
