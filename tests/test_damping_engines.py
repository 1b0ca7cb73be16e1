"""Joint damping in every engine: each engine's own damper convention, the damped
free decay at F = 0 against the linear eigenvalues, and the destabilization paradox.

Prediction for the free decay (before measuring). The fitted eigenvalue s^ of a run differs
from the linear s by (i) the amplitude effect of the cubic terms, O(a^2), measured on the
exact model in the same test, and (ii) the engine's integration error: a fixed-step method of
order p with leading error constant C maps s to s (1 + C (s h)^p + ...), so
|s^ - s| <= 2 |C| h^p |s|^(p+1) (factor 2: margin for the modal coupling of the 2-dof system):
semi-implicit Euler p = 1, C = 1/2 (PyBullet); the trapezoidal rule p = 2, C = 1/12
(Exudyn); classical RK4 p = 4, C = 1/120 (MuJoCo, R(z) = 1 + z + ... + z^4/24 = e^z (1 - z^5/120)).
Exudyn's adaptive DOPRI5 is run at rtol 1e-12 here (atol 1e-10, 1e-7 of the amplitude) and
Pinocchio's DOP853 at its default rtol 1e-12: their share is then below the amplitude
effect; bound 5e-7 |s| + 2 x the amplitude effect.
A damper at B on the ABSOLUTE rate q2' instead of the relative one moves the eigenvalues by
0.056 and 0.43 1/s, >= 10x every bound: the test tells the two conventions apart.
"""

from __future__ import annotations

import numpy as np
import pytest

from crossval import damping_study as S
from models.engines import ENGINES, get_engine
from reference import damped_stability as ds

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

#: engine -> (order p, leading error constant C) of its fixed step, or None (adaptive)
STEP_ERROR = {"exudyn": (2, 1.0 / 12.0), "pybullet": (1, 0.5), "exudyn-tree": None,
              "mujoco": (4, 1.0 / 120.0), "pinocchio": None}
ADAPTIVE_SETTINGS = {"exudyn-tree": {"rtol": 1e-12}}
#: s, length of the free-decay runs (exact and engines alike): 2.3 periods of the slow mode
#: (2.14 s) and 14 of the fast one (0.36 s) are enough for the fit; the bounds above do not
#: depend on it (an error per step, and the amplitude effect measured on exact over the same
#: run). Measured against the 10-s runs: every |ds| within 1.5x of its 10-s value (the slow
#: mode's, from fewer periods), every bound within 1.3x, the smallest margin (mujoco's slow
#: mode, 2x below its bound) unchanged
DECAY_T_END = 5.0


def engines_with_damping():
    return [e for e in ENGINES if e in STEP_ERROR]


@pytest.fixture(scope="module")
def exact_decay():
    return S.free_decay("exact", t_end=DECAY_T_END)


def decay_bound(engine: str, s_lin: complex, amplitude_effect: float) -> float:
    err = STEP_ERROR[engine]
    if err is None:
        return 5e-7 * abs(s_lin) + 2.0 * amplitude_effect
    p, C = err
    h = get_engine(engine).default_dt
    return 2.0 * C * h**p * abs(s_lin) ** (p + 1) + 2.0 * amplitude_effect


def test_exact_free_decay_is_the_linear_one(exact_decay):
    """At a = 1e-3 the cubic terms shift s by O(a^2 |s|) ~ 1e-6 |s|; DOP853 at rtol 1e-12
    adds ~1e-10."""
    for mode in exact_decay["modes"]:
        s_lin = complex(*mode["s_linear"])
        assert mode["error"] < 2e-6 * abs(s_lin), f"exact mode {s_lin}: |ds| = {mode['error']:.3g}"
        assert mode["decrement"] == pytest.approx(mode["decrement_linear"], rel=1e-5)


@pytest.mark.parametrize("engine", engines_with_damping())
def test_engine_free_decay_matches_the_linear_eigenvalues(engine, exact_decay):
    res = S.free_decay(engine, t_end=DECAY_T_END, settings=ADAPTIVE_SETTINGS.get(engine))
    assert res["status"] == "ok", res["message"]
    params, _ = S.free_decay_case()
    wrong = sorted((z for z in ds.eigenvalues(params, np.diag([params.c1, params.c2]))
                    if z.imag > 0), key=lambda z: z.imag)
    for mode, ref, s_wrong in zip(res["modes"], exact_decay["modes"], wrong):
        s_fit, s_lin = complex(*mode["s"]), complex(*mode["s_linear"])
        bound = decay_bound(engine, s_lin, ref["error"])
        assert mode["error"] <= bound, (
            f"{engine}: mode at {s_lin.imag:.3f} rad/s: fitted {s_fit:.8g} vs linear "
            f"{s_lin:.8g}, |ds| = {mode['error']:.3g} > bound {bound:.3g}")
        assert abs(s_fit - s_wrong) > 10 * bound, f"{engine}: cannot tell absolute from relative damper"
        # decrement -2 pi Re s / Im s and frequency, as an engineer reads them: their relative
        # errors follow from |ds| <= bound
        d_rel = bound / abs(s_lin.real) + bound / abs(s_lin.imag)
        assert abs(mode["decrement"] / mode["decrement_linear"] - 1) <= d_rel, f"{engine}: decrement"
        assert abs(mode["frequency"] / mode["frequency_linear"] - 1) <= bound / abs(s_lin.imag)


def test_pybullet_joint_damping_is_the_explicit_linear_joint_torque():
    """PyBullet's own ``jointDamping`` c: one step from a state with rates gives exactly the
    velocity update of the torque -c theta' applied by TORQUE_CONTROL (same arithmetic in
    Bullet: identical to the last digit or to 1e-12 relative), and its share of the velocity
    update doubles with c and with theta' (linear, not quadratic, in the joint rate)."""
    from models.column import ColumnParams, ColumnState
    from models.engines.pybullet_column import JOINTS, LINK_BC, PyBulletColumnBuild, p

    P = ColumnParams(F=50.0)
    dt = 1e-4

    def dv(state, c, builtin):
        with PyBulletColumnBuild(P, state, dt) as b:
            if builtin:
                for j in JOINTS:
                    p.changeDynamics(b.body, j, jointDamping=c, physicsClientId=b.client)
            th, thd = b.joint_state()
            tau = b.spring_torques(th)
            if not builtin:
                tau = [tau[0] - c * thd[0], tau[1] - c * thd[1]]
            p.setJointMotorControlArray(b.body, list(JOINTS), p.TORQUE_CONTROL, forces=tau,
                                        physicsClientId=b.client)
            C, force = b.tip_load()
            p.applyExternalForce(b.body, LINK_BC, force, C, p.WORLD_FRAME, physicsClientId=b.client)
            b.step(dt)
            return np.array(b.joint_state()[1]) - np.array(thd)

    st = ColumnState(q=(0.1, 0.05), qdot=(1.0, -2.0))
    st2 = ColumnState(q=(0.1, 0.05), qdot=(2.0, -4.0))
    base, base2 = dv(st, 0.0, True), dv(st2, 0.0, True)
    one = dv(st, 0.5, True) - base
    np.testing.assert_allclose(dv(st, 0.5, True), dv(st, 0.5, False), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(dv(st, 1.0, True) - base, 2 * one, rtol=1e-9)
    np.testing.assert_allclose(dv(st2, 0.5, True) - base2, 2 * one, rtol=1e-9)


def test_paradox_short_in_exudyn_tree():
    """The headline in one engine in the default set (the others under -m slow): c = 0.01
    sqrt(k m L^2), beta = 1, g = 0. Predicted: decay at 0.98 F_c, growth at 1.02 F_c and at
    0.99 F_Ziegler, each at the linear rate sigma (|sigma| ~ 7e-4 1/s at +-2 %): the engine's
    error on sigma at rtol 1e-12 and a = 1e-3 is < 1e-7 1/s, 1e-4 of sigma (measured on the
    exact model the amplitude effect at 0.99 F_Ziegler, where the motion grows 5x, is 2e-5
    1/s = 1e-4 sigma): 2 % of |sigma| bounds both."""
    for case in S.paradox_cases():
        t_end = 30.0 if case["ratio_to_ziegler"] < 0.95 else 8.0
        r = S.paradox_run("exudyn-tree", case, t_end=t_end, settings={"rtol": 1e-12})
        assert r["status"] == "ok", r["message"]
        assert np.sign(r["sigma"]) == np.sign(r["sigma_linear"]) == (1 if case["ratio_to_damped"] > 1 else -1)
        assert abs(r["sigma"] - r["sigma_linear"]) < 0.02 * abs(r["sigma_linear"]), case["name"]
        assert r["ratio_to_ziegler"] < 1.0


def test_mujoco_joint_damping_is_the_passive_force_on_the_relative_rate():
    """MuJoCo's own joint ``damping``: compiled into dof_damping = (c1, c2), and its passive
    force is exactly -k theta - c theta' on each hinge's relative coordinate (linear)."""
    import mujoco

    from models.column import ColumnParams, ColumnState
    from models.engines.mujoco_column import MujocoColumnBuild

    P = ColumnParams(F=50.0, c1=0.7, c2=0.3)
    st = ColumnState(q=(0.1, 0.05), qdot=(1.0, -2.0))
    b = MujocoColumnBuild(P, st, 1e-3)
    np.testing.assert_array_equal(b.model.dof_damping, [0.7, 0.3])
    mujoco.mj_forward(b.model, b.data)
    theta, omega = np.array([0.1, -0.05]), np.array([1.0, -3.0])
    # qfrc_passive = -k theta - c omega: two products and a sum, round-off 1e-15
    np.testing.assert_allclose(b.data.qfrc_passive, -P.k * theta - np.array([0.7, 0.3]) * omega,
                               rtol=1e-13, atol=1e-13)


def test_pinocchio_has_no_built_in_joint_damper_so_the_torque_interface_is_used():
    """pin.Model carries a ``damping`` vector, but ``pin.aba`` does not apply it: setting it
    changes no acceleration (bit for bit). The build therefore adds -c theta' to the joint
    torques (``joint_torques``), which does change them by M^-1 (-c theta')."""
    from models.column import ColumnParams, ColumnState
    from models.engines.pinocchio_column import PinocchioColumnBuild

    P = ColumnParams(F=50.0)
    b = PinocchioColumnBuild(P, "follower", ColumnState(q=(0.1, 0.05)))
    th, om = np.array([0.1, -0.05]), np.array([1.0, -3.0])
    a0 = b.joint_accelerations(th, om).copy()
    b.model.damping[:] = [5.0, 5.0]
    np.testing.assert_array_equal(b.joint_accelerations(th, om), a0)
    damped = PinocchioColumnBuild(P.with_(c1=5.0, c2=5.0), "follower", ColumnState(q=(0.1, 0.05)))
    assert np.max(np.abs(damped.joint_accelerations(th, om) - a0)) > 1.0


def test_limit_cycle_short_exact_and_exudyn_tree():
    """The post-flutter limit cycle in the default set (every engine under -m slow): at 1.2 x
    the damped flutter load (zeta = 0.1, g on) exact and exudyn-tree settle on ONE cycle from
    0.5x and 1.5x its amplitude (band spread < 1e-3, the depth of a settled band), and the
    engine's cycle amplitude equals exact's: an attractor does not accumulate the engine's error,
    which at rtol 1e-10 is ~1e-8 rad (measured 1e-9 over 100 s): 1e-6 relative bounds it."""
    rows = S.limit_cycle_study(["exact", "exudyn-tree"], [0.2])
    amp = {}
    for r in rows:
        assert r["attracting"]["attracting"], f"{r['simulator']}: {r['attracting']['message']}"
        amp[r["simulator"]] = r["runs"]["inside"]["amplitude"][1]
    assert abs(amp["exudyn-tree"] / amp["exact"] - 1) < 1e-6, amp
