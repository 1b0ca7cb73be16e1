"""Joint damping in the parameters, the SymPy derivation and every analytic model."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from models.column import DEFAULT_COLUMN, ColumnParams, ColumnState, ParameterError, mechanical_energy
from models.settings import RunSettings
from reference import derivation as D
from reference import derivation_damping as DD
from reference.batch import integrate_batch
from reference.integrate import simulate_model
from reference.models import MODELS

DAMPED = DEFAULT_COLUMN.with_(F=120.0, c1=0.7, c2=0.3)


def random_states(n, seed=11):
    rng = np.random.default_rng(seed)
    y = rng.uniform(-1.0, 1.0, size=(n, 4))
    y[:, 2:] *= 3.0
    return y


# -- parameters -----------------------------------------------------------------------------
def test_damping_fields_default_to_zero_and_are_validated():
    assert DEFAULT_COLUMN.c1 == 0.0 and DEFAULT_COLUMN.c2 == 0.0 and not DEFAULT_COLUMN.damped
    for field, bad in (("c1", -0.1), ("c2", float("nan")), ("c1", "x")):
        with pytest.raises(ParameterError, match=f"^{field} = .*>= 0 N m s/rad"):
            DEFAULT_COLUMN.with_(**{field: bad})
    p = ColumnParams(m=2.0, L=0.5, k=8.0, c1=1.0, c2=2.0)
    # one sqrt and one division: a few ulps
    assert p.zeta1 == pytest.approx(1.0 / np.sqrt(8.0 * 2.0 * 0.25), rel=1e-15)
    assert p.zeta2 == pytest.approx(2.0 * p.zeta1, rel=1e-15)


# -- derivation -----------------------------------------------------------------------------
def test_rayleigh_forces_and_matrix():
    """Q^D = -dD/dq' = -C_D q' with the damper at B acting on the relative rate (R1, R2)."""
    Q = DD.damping_forces()
    C = DD.damping_matrix()
    assert sp.simplify(Q + C * sp.Matrix(D.QD)) == sp.zeros(2, 1)
    assert C == sp.Matrix([[DD.c1 + DD.c2, -DD.c2], [-DD.c2, DD.c2]])
    # the truncation to third order leaves the (linear) damper forces untouched (R4)
    eq = DD.damped_equations()
    assert D.is_zero(eq["consistent"] - D.derive().eom_consistent + Q)


@pytest.mark.parametrize("name", list(MODELS))
def test_every_model_carries_the_rayleigh_damping(name):
    """model(c) - model(0) = M_model^-1 Q^D for random states: the same Rayleigh forces in
    every model (for ``paper`` as an added term). Both sides evaluate the same few products in
    a different order: round-off ~1e-16 x |rhs| (<= ~1e3), so 1e-12 absolute."""
    cls = MODELS[name]
    on, off = cls(DAMPED), cls(DAMPED.with_(c1=0.0, c2=0.0))
    fQ = sp.lambdify(D.QD + DD.DAMPING, list(DD.damping_forces()), "numpy")
    for y in random_states(20):
        diff = on.rhs(0.0, y)[2:] - off.rhs(0.0, y)[2:]
        M = DAMPED.m * DAMPED.L**2 * on.mass_matrix(y)
        want = np.linalg.solve(M, np.array(fQ(y[2], y[3], DAMPED.c1, DAMPED.c2), dtype=float))
        assert np.max(np.abs(diff - want)) < 1e-12, f"{name}: damping term != Rayleigh at y = {y}"
    assert cls.damping_source.startswith("ADDED") == (name == "paper")


@pytest.mark.parametrize("key", ["exact", "consistent"])
def test_exact_and_consistent_models_are_the_derived_damped_equations(key):
    """Closed-form RHS of the code vs numpy.linalg.solve of the lambdified R3 / R4: same
    terms in another order, round-off ~1e-16 x the largest term (~1e3): 1e-11."""
    model = MODELS[key](DAMPED)
    ref = DD.numeric_rhs(key, DAMPED)
    for y in random_states(20, seed=3):
        err = np.max(np.abs(model.rhs(0.0, y) - ref(0.0, y)))
        assert err < 1e-11, f"{key}: |rhs - derived| = {err:.3g} at y = {y}"


def test_energy_falls_at_twice_the_dissipation():
    """R6 at F = 0: E(t) - E(0) = -int 2 D dt. The lost energy is integrated as a fifth state
    beside the exact damped model (DOP853 at rtol 1e-12): the balance then holds to the
    integration error, ~1e-12 x E x steps ~ 1e-8 J (measured drop ~15 J)."""
    from scipy.integrate import solve_ivp
    p = DEFAULT_COLUMN.with_(c1=0.5, c2=0.5)
    model = MODELS["exact"](p)

    def rhs(t, z):
        return np.append(model.rhs(t, z[:4]), 2.0 * DD.dissipation(p, z[:4]))

    sol = solve_ivp(rhs, (0.0, 3.0), [0.3, -0.2, 0.0, 0.0, 0.0], method="DOP853", rtol=1e-12,
                    atol=1e-14, t_eval=np.linspace(0.0, 3.0, 301))
    E = mechanical_energy(p, sol.y[:4].T)
    assert E[0] - E[-1] > 10.0, "damped energy did not fall"
    assert np.max(np.abs(E - E[0] + sol.y[4])) < 1e-7


# -- batch paths (numpy lock-step and numba) -------------------------------------------------
@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_batch_backends_carry_the_damping(backend):
    """A damped and an undamped member in one batch against the single path: DOP853 with the
    same tableau and controller, so they agree to the step error budget (~1e-9 here)."""
    t = np.linspace(0.0, 2.0, 201)
    params = [DAMPED, DAMPED.with_(c1=0.0, c2=0.0)]
    res = integrate_batch(["exact", "paper"], params, [[0.1, 0.1, 0, 0]] * 2, t, rtol=1e-10,
                          atol=1e-12, backend=backend)
    for i, (name, p) in enumerate(zip(["exact", "paper"], params)):
        single = simulate_model(name, p, ColumnState(q=(0.1, 0.1)),
                                RunSettings(t_end=2.0, dt=0.01, rtol=1e-10, atol=1e-12))
        err = np.max(np.abs(res.trajectory(i).q - single.q))
        assert err < 1e-8, f"[{backend}] member {i} ({name}): batch vs single {err:.3g}"
    # and the damping acts: the damped member ends well below the undamped one
    amp = [np.max(np.abs(res.trajectory(i).q[-50:])) for i in (0, 1)]
    assert amp[0] < 0.9 * amp[1]


def test_zero_damping_is_bit_identical():
    """c1 = c2 = 0 adds exact zeros (x - 0.0 * v == x): the RHS is bit for bit the undamped
    one of every model, on single states and on a batch."""
    y = random_states(50).T
    for cls in MODELS.values():
        model = cls(DEFAULT_COLUMN.with_(F=100.0))
        r1, r2 = model.residual(y)
        s = cls.gyroscopic(y[0], y[1])
        g1, g2 = cls.gravity(y[0], y[1])
        old1 = (-s * y[3] * y[3] - model.w_k * (2 * y[0] - y[1]) + model.w_g * g1
                + model.w_F * cls.follower(y[0], y[1]))
        old2 = s * y[2] * y[2] - model.w_k * (y[1] - y[0]) + model.w_g * g2
        np.testing.assert_array_equal(r1, old1, err_msg=f"{cls.name}: R1 changed at c = 0")
        np.testing.assert_array_equal(r2, old2, err_msg=f"{cls.name}: R2 changed at c = 0")
