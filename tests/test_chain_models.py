"""The analytic models of the N-link chain (reference/models/chain.py).

Predictions: the exact equations (C7) are Lagrange's equations of the chain (checked against
SymPy for N = 3, 4); at N = 2 the general path is the two-bar closed form to round-off; the
energy is conserved at F = 0 and changes at the follower's power F L sum sin(q_a - q_N) q_a'
otherwise; linearized, (C7) is the pencil (C5) of reference/continuum/chain.py; the
consistent model's error against exact is O(a^5) for any N.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from models.column import ColumnParams, ColumnState, ParameterError
from models.settings import RunSettings
from reference.continuum import chain as linear_chain
from reference.integrate import integrate
from reference.models import get_model
from reference.models.chain import (CONSISTENT_TERMS, EXACT_TERMS, LINEAR_TERMS, ChainDynamics)

RNG = np.random.default_rng(12)


def _lagrange_rhs(n_links):
    """SymPy: positions -> T, V, the follower's generalized force -> q'' = M^-1 (Q - bias)."""
    q = sp.symbols(f"q1:{n_links + 1}")
    w = sp.symbols(f"w1:{n_links + 1}")
    m, L, k, g, F, c1, c2 = sp.symbols("m L k g F c1 c2", positive=True)
    x = y = 0
    T = V = 0
    for a in range(n_links):
        x, y = x + L * sp.sin(q[a]), y + L * sp.cos(q[a])
        mass = m if a == n_links - 1 else 2 * m
        vx = sum(sp.diff(x, qq) * ww for qq, ww in zip(q, w))
        vy = sum(sp.diff(y, qq) * ww for qq, ww in zip(q, w))
        T += mass * (vx**2 + vy**2) / 2
        V += mass * g * y
        V += k * (q[a] - (q[a - 1] if a else 0)) ** 2 / 2
    # joint dampers: Rayleigh D = c1/2 q1'^2 + c2/2 sum_{j>=1} (q_{j+1}' - q_j')^2, Q = -dD/dq'
    D = c1 * w[0] ** 2 / 2 + sum(c2 * (w[a] - w[a - 1]) ** 2 / 2 for a in range(1, n_links))
    Q = [-F * sp.sin(q[-1]) * sp.diff(x, qq) - F * sp.cos(q[-1]) * sp.diff(y, qq) - sp.diff(D, ww)
         for qq, ww in zip(q, w)]
    M = sp.Matrix(n_links, n_links, lambda i, j: sp.diff(T, w[i], w[j]))
    dTdw = [sp.diff(T, ww) for ww in w]
    bias = sp.Matrix([sum(sp.diff(dTdw[a], q[b]) * w[b] for b in range(n_links))
                      - sp.diff(T, q[a]) + sp.diff(V, q[a]) - Q[a] for a in range(n_links)])
    fM = sp.lambdify((q, m, L), M, "numpy")
    fb = sp.lambdify((q, w, m, L, k, g, F, c1, c2), bias, "numpy")

    def rhs(p, state):
        qq, ww = state[:n_links], state[n_links:]
        acc = np.linalg.solve(np.array(fM(qq, p.m, p.L), dtype=float),
                              -np.array(fb(qq, ww, p.m, p.L, p.k, p.g, p.F, p.c1, p.c2), dtype=float).ravel())
        return np.concatenate([ww, acc])
    return rhs


@pytest.mark.parametrize("n_links", [3, 4])
def test_exact_chain_is_lagrange(n_links):
    ref = _lagrange_rhs(n_links)
    for _ in range(5):
        p = ColumnParams(m=RNG.uniform(0.3, 2), L=RNG.uniform(0.2, 2), k=RNG.uniform(10, 200),
                         g=RNG.uniform(0, 10), F=RNG.uniform(0, 50), c1=RNG.uniform(0, 2),
                         c2=RNG.uniform(0, 2), N=n_links)
        y = np.concatenate([RNG.uniform(-1, 1, n_links), RNG.uniform(-3, 3, n_links)])
        got = get_model("exact")(p).rhs(0.0, y)
        # two N x N solves of the same well-conditioned system: round-off ~1e-14 of the scale
        np.testing.assert_allclose(got, ref(p, y), rtol=1e-10, atol=1e-10 * np.max(np.abs(got)),
                                   err_msg=f"N={n_links}, params={p}, y={y}")


@pytest.mark.parametrize("name,terms", [("exact", EXACT_TERMS), ("consistent", CONSISTENT_TERMS),
                                        ("linear", LINEAR_TERMS)])
def test_general_path_at_two_links_is_the_closed_form(name, terms):
    """Same equations two ways: the two-bar closed-form 2x2 inverse and the general solve."""
    p = ColumnParams(F=150.0, c1=0.7, c2=0.3)
    fast, general = get_model(name)(p), ChainDynamics(p, terms)
    assert fast.chain is None  # N = 2 keeps the fast path
    Y = np.vstack([RNG.uniform(-1, 1, (2, 50)), RNG.uniform(-3, 3, (2, 50))])
    # round-off of two algebraically equal forms, ~1e-15 relative of |q''| ~ 1e3
    np.testing.assert_allclose(general.rhs(0.0, Y), fast.rhs(0.0, Y), rtol=1e-12, atol=1e-11)
    for j in range(3):
        np.testing.assert_allclose(general.rhs(0.0, Y[:, j]), fast.rhs(0.0, Y[:, j]),
                                   rtol=1e-12, atol=1e-11)


def test_batched_rhs_equals_single_rhs_for_long_chains():
    p = ColumnParams(N=16, F=3.0)
    model = get_model("exact")(p)
    Y = np.vstack([RNG.uniform(-0.5, 0.5, (16, 7)), RNG.uniform(-1, 1, (16, 7))])
    batch = model.rhs(0.0, Y)
    for j in range(7):
        np.testing.assert_allclose(batch[:, j], model.rhs(0.0, Y[:, j]), rtol=1e-13, atol=1e-12)


def test_linearized_exact_chain_is_the_pencil_of_eq_c5():
    """Central-difference Jacobian of the exact RHS at rest = state matrix of (M, K) of C5."""
    p = ColumnParams(N=6, F=4.0, g=2.0)
    model = get_model("exact")(p)
    n, h = 6, 1e-6
    J = np.column_stack([(model.rhs(0, h * e) - model.rhs(0, -h * e)) / (2 * h) for e in np.eye(2 * n)])
    M, _, K = linear_chain.linear_matrices_si(p)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), np.zeros((n, n))]])
    # central differences: O(h^2 q''') ~ 1e-12 of entries ~ 1e2; round-off eps/h ~ 1e-10
    np.testing.assert_allclose(J, A, atol=1e-7 * np.max(np.abs(A)))


def _run(name, p, q0, t_end, rtol=1e-11, atol=1e-13):
    return integrate(get_model(name)(p), ColumnState(q=q0),
                     RunSettings(t_end=t_end, dt=t_end / 200, rtol=rtol, atol=atol))


def test_energy_of_a_32_link_chain_is_conserved_without_load():
    p = ColumnParams(N=32, F=0.0, g=0.0)
    q0 = tuple(0.2 * np.sin(np.linspace(0.3, 2.0, 32)))
    tr = _run("exact", p, q0, 2.0)
    assert tr.ok, tr.message
    E = get_model("exact")(p).chain.energy(tr.y)
    drift = np.max(np.abs(E - E[0])) / (E[0] - get_model("exact")(p).chain.energy(np.zeros(64)))
    # DOP853 at rtol 1e-11 over ~10 periods of the fastest resolved motion: drift ~1e-9
    assert drift < 1e-7, f"relative energy drift {drift:.3g}"


def test_follower_power_balance_of_an_8_link_chain():
    """dE/dt = F L sum_a sin(q_a - q_N) q_a' (the follower's power; springs and gravity are
    in E). Checked on the exact trajectory by central differences of E on its grid."""
    p = ColumnParams(N=8, F=6.0, g=9.81 * 0.0)
    q0 = tuple(0.1 * np.linspace(1, -1, 8))
    tr = _run("exact", p, q0, 1.0)
    E = get_model("exact")(p).chain.energy(tr.y)
    dt = tr.t[1] - tr.t[0]
    dE = (E[2:] - E[:-2]) / (2 * dt)
    q, w = tr.q[1:-1], tr.qdot[1:-1]
    power = p.F * p.L * np.sum(np.sin(q - q[:, -1:]) * w, axis=1)
    # central difference O(dt^2 E''') with dt = 5e-3: ~1e-3 of the power's scale
    assert np.max(np.abs(dE - power)) < 3e-3 * np.max(np.abs(power))


def test_consistent_chain_error_is_fifth_order():
    """|consistent - exact| over a fixed time ~ a^5 (neglected terms O(q^5)); slope between
    a = 0.05 and 0.1, stated 5, accepted 4.6..5.4 (the a^7 term at a = 0.1: ~a^2 ~ 1e-2
    relative; integrator error 1e-11 far below the 1e-8 differences)."""
    p = ColumnParams(N=4, F=20.0, g=0.0)
    shape = np.array([1.0, 0.6, -0.3, 0.2])
    errs = []
    for a in (0.05, 0.1):
        ex, co = _run("exact", p, tuple(a * shape), 1.0), _run("consistent", p, tuple(a * shape), 1.0)
        errs.append(np.max(np.abs(ex.q - co.q)))
    slope = np.log(errs[1] / errs[0]) / np.log(2.0)
    assert get_model("consistent")(p).error_order() == 5
    assert 4.6 <= slope <= 5.4, f"slope {slope:.3f}, errors {errs}"


def test_paper_model_and_engines_refuse_other_link_counts():
    p = ColumnParams(N=3)
    with pytest.raises(ParameterError, match="^N = 3 .*paper"):
        get_model("paper")(p)
    from crossval.simulators import simulate
    with pytest.raises(ParameterError, match="^q0 = "):
        simulate("exact", p, ColumnState(q=(0.1, 0.1)), RunSettings(t_end=0.1, dt=0.01))


def test_cli_simulate_writes_n_columns(tmp_path):
    from crossval.cli import EXIT_OK, main
    out = tmp_path / "chain.csv"
    assert main(["simulate", "--engine", "exact", "--param", "N=3", "--q0", "0.1,0,-0.1",
                 "--t-end", "0.1", "--dt", "0.05", "--out", str(out)]) == EXIT_OK
    lines = out.read_text().splitlines()
    assert lines[0] == "t,q1,q2,q3,q1dot,q2dot,q3dot"
    assert len(lines) == 4 and len(lines[1].split(",")) == 7


def test_cli_stability_of_a_chain(capsys):
    import json

    from crossval.cli import EXIT_OK, main
    from reference import stability
    assert main(["stability", "--param", "N=8", "--param", "g=0", "--json"]) == EXIT_OK
    out = json.loads(capsys.readouterr().out)
    p8 = linear_chain.flutter_coefficient(8).load
    assert out["n_links"] == 8
    assert out["flutter_load_coefficient"] == pytest.approx(p8, rel=1e-12)
    # F* = f* k / L with f* = p*/N^2 for the default k = 100, L = 1
    assert out["flutter_load"] == pytest.approx(p8 / 64 * 100.0, rel=1e-12)
    assert main(["stability", "--json"]) == EXIT_OK   # N = 2: the two-bar report plus the keys
    out2 = json.loads(capsys.readouterr().out)
    assert out2["flutter_load"] == stability.flutter_load(ColumnParams())
    assert out2["flutter_load_coefficient"] == pytest.approx(4 * out2["flutter_load"] / 100.0, rel=1e-15)


def test_chain_flutter_load_with_self_weight_at_two_links_is_the_closed_form():
    from reference import stability
    for gamma in (0.0, 0.0981, 0.3):
        p = ColumnParams(g=gamma * 100.0)
        # two root finders on two forms of the same quadratic: brentq to ~4 eps each
        assert linear_chain.flutter_load_si(p) == pytest.approx(stability.flutter_load(p), rel=1e-10)


def test_suite_cases_take_n_links(tmp_path):
    """``N`` in a suite's params: q0 must have N entries, load_ratio is of the chain's own
    flutter load, and a simulator that cannot build the chain is refused at load time."""
    from crossval.suite import SuiteError, load_suite
    text = """name = "t"
[defaults]
simulators = ["exact", "linear"]
t_end = 1.0
dt_out = 0.01
params = { N = 4, g = 0.0, load_ratio = 0.5 }
q0 = [0.1, 0.0, 0.0, 0.0]
[[case]]
name = "c1"
"""
    path = tmp_path / "t.toml"
    path.write_text(text)
    case = load_suite(path).cases[0]
    assert case.params.N == 4 and case.state0.qdot == (0.0,) * 4
    assert case.flutter_load == pytest.approx(linear_chain.flutter_load_si(case.params), rel=1e-15)
    assert case.params.F == pytest.approx(0.5 * case.flutter_load, rel=1e-15)
    for bad, field in ((text.replace("0.1, 0.0, 0.0, 0.0", "0.1, 0.0"), "q0"),
                       (text.replace('"linear"]', '"linear", "paper"]'), "simulators")):
        path.write_text(bad)
        with pytest.raises(SuiteError, match=f"field '{field}'"):
            load_suite(path)


def test_damped_chain_flutter_at_two_links_is_the_damped_two_bar_load():
    """The chain's damped flutter search (max Re s through zero) against the two-bar one of
    reference.damped_stability (Hurwitz H3, closed form D1): same physics, two methods."""
    from reference import damped_stability
    for c1, c2 in ((0.5, 0.5), (1.0, 0.1), (0.1, 1.0)):
        p = ColumnParams(c1=c1, c2=c2)
        ours, theirs = linear_chain.flutter_load_si(p), damped_stability.flutter_load(p)
        # brentq on Re(s) of a 4x4 eig (~1e-15 |s|) vs a closed form: 1e-8 relative margin
        assert ours == pytest.approx(theirs, rel=1e-8), f"c1={c1}, c2={c2}"


def test_batch_integrator_refuses_chains_and_jobs_route_them_to_integrate():
    """The batch kernels are the two-bar closed form: an N-link member is refused by name, and
    ``integrate_jobs`` sends chain jobs through ``reference.integrate`` (same result)."""
    from reference.batch import integrate_batch, integrate_jobs
    p = ColumnParams(N=3, g=0.0, F=5.0)
    st = ColumnState(q=(0.05, 0.0, -0.05))
    with pytest.raises(ParameterError, match="^N = 3 "):
        integrate_batch("exact", p, st, np.linspace(0, 0.1, 11))
    settings = RunSettings(t_end=0.1, dt=0.01, rtol=1e-10, atol=1e-12)
    (tr,) = integrate_jobs([(get_model("exact")(p), st, settings)])
    ref = integrate(get_model("exact")(p), st, settings)
    assert tr.ok and np.array_equal(tr.q, ref.q)


def test_mechanical_energy_of_a_chain():
    """models.column.mechanical_energy for N links: at rest straight it is the potential of
    the lumped weights, m g L sum_a mu_a (mu_a = 2 (N - a) + 1), i.e. m g L N^2."""
    from models.column import mechanical_energy
    p = ColumnParams(N=5)
    assert mechanical_energy(p, np.zeros(10)) == pytest.approx(p.m * p.g * p.L * 25, rel=1e-15)
