"""The general column: mass ratio mu, spring ratio kappa, tip rotary inertia J.

Predictions stated before measuring:
* the Lagrangian G1-G2 of reference/derivation_general.py gives, at mu = 2, kappa = 1, J = 0,
  exactly the paper column's derived equations (D7 + R2, and their truncation D9 + R2);
* an independent derivation with sympy.physics.mechanics.LagrangesMethod (frames, points,
  a follower force on point C) gives the same equations G3;
* the closed-form models (reference/models) and the derivation's lambdified RHS are the same
  function of the state: they differ by round-off only (~1e-15 relative);
* the linearization of stability.py / damped_stability.py is G5;
* with F = 0 and no dampers the exact general column conserves T + U + V_g.
"""

import math

import numpy as np
import pytest
import sympy as sp

from models.column import ColumnParams, ColumnState, ParameterError, mechanical_energy
from reference import damped_stability as ds
from reference import stability
from reference import derivation_general as dg
from reference.models import ConsistentModel, ExactModel, LinearModel, PaperModel

GENERAL = ColumnParams(mu=1.3, kappa=0.7, J=0.15, c1=0.4, c2=0.6, F=60.0)


def test_paper_column_is_the_default_and_left_out_of_records():
    p = ColumnParams()
    assert (p.mu, p.kappa, p.J) == (2.0, 1.0, 0.0) and not p.general
    # records and cache keys of the paper's column carry the fields they always did
    assert list(p.as_dict()) == ["m", "L", "k", "g", "F", "c1", "c2", "N"]
    q = p.with_(J=0.2)
    assert q.general and q.as_dict()["J"] == 0.2 and ColumnParams(**q.as_dict()) == q


@pytest.mark.parametrize("kw, field", [
    ({"mu": 0.0}, "mu"), ({"mu": 2e3}, "mu"), ({"kappa": -1.0}, "kappa"), ({"kappa": "x"}, "kappa"),
    ({"J": -0.1}, "J"), ({"J": math.nan}, "J"), ({"J": 2e3}, "J/(m*L^2)"),
    ({"N": 3, "mu": 1.0}, "mu"), ({"N": 4, "J": 0.1}, "J")])
def test_bad_general_parameters_name_field_and_range(kw, field):
    with pytest.raises(ParameterError) as e:
        ColumnParams(**kw)
    assert e.value.field == field
    assert "\n" not in str(e.value) and ("must be" in str(e.value))


def test_paper_model_refuses_the_general_column():
    with pytest.raises(ParameterError, match="kappa = 0.7 .*Eq. \\(41\\) as printed"):
        PaperModel(ColumnParams(kappa=0.7))
    PaperModel(ColumnParams())   # the paper's column is accepted


@pytest.mark.slow    # the paper column's derivation (D9 by series expansion) takes minutes
def test_general_derivation_reduces_to_the_paper_column():
    from reference.derivation_damping import damped_equations
    gen, paper = dg.general_equations(), damped_equations()
    for key in ("exact", "consistent"):
        diff = (gen[key].subs(dg.PAPER_VALUES) - paper[key]).applyfunc(
            lambda e: sp.simplify(sp.expand(e)))
        assert diff == sp.zeros(2, 1), key


def test_general_equations_against_sympys_lagranges_method():
    """G3 (undamped) from an independent derivation: sympy.physics.mechanics."""
    from sympy.physics.mechanics import LagrangesMethod, Point, ReferenceFrame, dynamicsymbols
    from reference.derivation import F, L, g, k, m, Q, QD, QDD
    from reference.derivation_general import J, kappa, mu
    a1, a2 = dynamicsymbols("a1 a2")
    N = ReferenceFrame("N")                       # N.x right, N.y up
    A = Point("A")
    A.set_vel(N, 0)
    B = A.locatenew("B", L * (sp.sin(a1) * N.x + sp.cos(a1) * N.y))
    C = B.locatenew("C", L * (sp.sin(a2) * N.x + sp.cos(a2) * N.y))
    B.set_vel(N, B.pos_from(A).dt(N))
    C.set_vel(N, C.pos_from(A).dt(N))
    T = (mu * m * B.vel(N).dot(B.vel(N)) + m * C.vel(N).dot(C.vel(N))
         + J * a2.diff() ** 2) / 2
    V = (k / 2 * (a1**2 + kappa * (a2 - a1) ** 2)
         + m * g * (mu * B.pos_from(A).dot(N.y) + C.pos_from(A).dot(N.y)))
    follower = F * (B.pos_from(C)) / L            # along C -> B, |.| = F
    lm = LagrangesMethod(T - V, [a1, a2], forcelist=[(C, follower)], frame=N)
    eqs = lm.form_lagranges_equations()
    sub = {a1.diff().diff(): QDD[0], a2.diff().diff(): QDD[1], a1.diff(): QD[0],
           a2.diff(): QD[1]}
    eqs = eqs.subs(sub).subs({a1: Q[0], a2: Q[1]})
    ours = dg.general_equations()["exact"].subs({dg.c1: 0, dg.c2: 0})
    assert (eqs - ours).applyfunc(lambda e: sp.simplify(sp.expand_trig(sp.expand(e)))) == sp.zeros(2, 1)


@pytest.mark.parametrize("column", [GENERAL, ColumnParams(c1=0.4, c2=0.6, F=60.0)],
                         ids=["general", "paper-column"])
@pytest.mark.parametrize("cls, key", [(ExactModel, "exact"), (ConsistentModel, "consistent")])
def test_models_match_the_derivation_on_the_general_column(cls, key, column):
    """On the general column and on the paper's (there reference/models are the derivation
    D7/D9 of tests/test_derivation.py: G3, G4 reduce to them)."""
    rng = np.random.default_rng(3)
    model, rhs = cls(column), dg.numeric_rhs(key, column)
    for y in rng.uniform(-0.8, 0.8, size=(20, 4)):
        a, b = model.rhs(0.0, y), rhs(0.0, y)
        # two evaluations of the same closed form: round-off of O(10) operations on O(10) terms
        assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, np.max(np.abs(b))), (key, y)


def test_linear_model_is_the_linearization_g5():
    A = dg.state_matrix(GENERAL)
    # damped state matrix of damped_stability (M, K of stability.linear_matrices): the same
    # numbers by two routes, round-off only
    assert np.allclose(ds.state_matrix(GENERAL), A, rtol=1e-13, atol=1e-12)
    undamped = GENERAL.with_(c1=0.0, c2=0.0)
    assert np.allclose(stability.state_matrix(undamped), dg.state_matrix(undamped),
                       rtol=1e-13, atol=1e-12)
    y = np.array([1e-3, -2e-3, 3e-3, 1e-3])
    lin = LinearModel(GENERAL).rhs(0.0, y)
    assert np.allclose(lin, A @ y, rtol=1e-13, atol=1e-16)


def test_general_column_loads_and_paper_closed_forms():
    p = ColumnParams(mu=1.0, kappa=2.0, J=0.1)
    # the undamped flutter load from the (general) matrices is a coalescence: equal
    # frequencies at F_fl within the root-finder's tolerance
    Ffl = stability.flutter_load(p)
    assert Ffl is not None and stability.classify(p.with_(F=0.999 * Ffl)) == "stable"
    assert stability.classify(p.with_(F=1.001 * Ffl)) == "flutter"
    assert stability.flutter_load_closed_form(p) is None     # (S2) is the paper's column's
    pd = p.with_(c1=1.0, c2=1.0)
    Fc = ds.flutter_load(pd)
    assert ds.classify(pd.with_(F=0.999 * Fc)) == "stable"
    assert ds.classify(pd.with_(F=1.001 * Fc)) == "flutter"
    assert ds.flutter_load_closed_form(pd) is None
    with pytest.raises(ParameterError, match="damping-limit"):
        ds.report_fields(pd, beta=1.0)


def test_exact_general_column_conserves_energy():
    from reference.integrate import integrate
    from models.settings import RunSettings
    p = ColumnParams(mu=0.8, kappa=1.6, J=0.3)
    tr = integrate(ExactModel(p), ColumnState(q=(0.3, -0.2)),
                   RunSettings(t_end=5.0, dt=0.01, rtol=1e-12, atol=1e-12))
    E = mechanical_energy(p, tr.y)
    # DOP853 at rtol 1e-12 over ~10 periods: drift ~1e-11 of the energy scale
    assert np.max(np.abs(E - E[0])) <= 1e-9 * abs(E[0])


def test_batch_path_refuses_the_general_column():
    from reference.batch import integrate_batch
    with pytest.raises(ParameterError, match="mu = 1.5 .*batch integrator"):
        integrate_batch("exact", ColumnParams(mu=1.5), ColumnState(q=(0.1, 0.1)), [0.0, 1.0])
