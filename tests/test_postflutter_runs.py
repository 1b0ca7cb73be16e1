"""Long post-flutter runs of the analytic models: what theory predicts, then the measurements.

What theory predicts (stated before measuring)
----------------------------------------------
The column is undamped and its only non-conservative force is the follower force, whose
generalized force F1 = F L sin(q1 - q2), F2 = 0 depends on the angles only. Every model here
(exact, paper, consistent, linear) has the Lagrangian form d/dt dT/dq' - dT/dq + dV/dq = Q(q)
with T = (m L^2 / 2) q'^T M(q) q' (the paper's C of Eq. 36 is exactly the Christoffel term of
its M of Eq. 32), so:

1. No energy integral. Q is circulatory (curl-free it is not), so neither T + V nor any
   other obvious quantity is conserved: nothing forbids growth, and below flutter nothing
   but the linear stability keeps the motion small.
2. Phase volume is preserved. In canonical coordinates (q, p = dT/dq') the flow is
   q' = dH/dp, p' = -dH/dq + Q(q), whose divergence is zero because Q does not depend on p
   (Liouville). In the (q, q') coordinates of the code this reads
   det(d y(t) / d y0) = det M(q0) / det M(q(t)).
3. The motion is reversible: the equations are invariant under t -> -t, q' -> -q'
   (T is quadratic in q', Q has no q'). Running a state forward, flipping the rates and
   running again returns the initial state.
4. Hence no attractor. A volume-preserving flow has no asymptotically stable set (its basin
   would be an open set whose volume shrinks onto it); by Poincare recurrence almost every
   bounded motion returns arbitrarily close to its initial state. So there is no attracting
   limit cycle, stable or unstable in the dissipative sense, in any of the four models.
   Runs from different initial states at one load do NOT end in one amplitude band: a run
   that starts at rest at (a0, a0) keeps returning near it, so the lower edge of its late
   band is ~a0, while the upper edge is where the motion's excursion takes it.
5. Beyond flutter the two pairs of imaginary eigenvalues meet and split into a quadruplet
   +-sigma +-i omega (a reversible 1:1 resonance, the reversible analogue of the Hamiltonian
   Hopf bifurcation), sigma ~ dF^(1/2) with dF = F / F_fl - 1. In its normal form, when the
   cubic coefficient saturates the growth (supercritical), a small motion follows the
   unstable manifold of the equilibrium around a homoclinic loop of size ~dF^(1/2) and comes
   back: a bounded, amplitude-modulated (quasi-periodic) motion whose largest amplitude
   A ~ C dF^(1/2) forgets a0 when a0 << A. The amplitude exponent is predicted to tend to
   1/2 as dF -> 0, with a correction of order dF in the local slope.
6. The linear model has no saturating term: beyond flutter it grows like exp(sigma t)
   until it leaves the bound (reported "diverged", with the time).
"""

import math

import numpy as np
import pytest

from crossval.postflutter import attracting_test, fit_amplitude_exponent
from crossval.postflutter.runs import SWING_OVER, measure, run_long_batch
from models.column import ColumnParams
from models.trajectory import DIVERGED
from reference.batch import integrate_batch
from reference.models import MODELS, get_model
from reference.stability import eigenvalues, flutter_load

P0 = ColumnParams()                      # default column, self-weight on
F_FL = flutter_load(P0)
P105 = P0.with_(F=1.05 * F_FL)           # the supercritical load of the tests
T_END = 200.0                            # s, ~230 periods of the flutter mode


def mass_det(model, q):
    """det M(q) / (m L^2)^2 = 3 - c(q)^2 of the model."""
    c = model.coupling(q[..., 0], q[..., 1])
    return 3.0 - c * c


# -- the premises: volume and reversibility ------------------------------------------
@pytest.mark.parametrize("name", list(MODELS))
def test_flow_preserves_phase_volume(name):
    """Prediction 2: det(dy(T)/dy0) det M(q(T)) / det M(q0) = 1, by central differences."""
    y0 = np.array([0.05, 0.08, 0.1, -0.2])
    eps, T = 1e-5, 1.0
    states = [y0]
    for j in range(4):
        for s in (+1, -1):
            y = y0.copy()
            y[j] += s * eps
            states.append(y)
    res = integrate_batch(name, P105, np.array(states), np.array([0.0, T]), rtol=1e-13,
                          atol=1e-15)
    yT = np.ma.getdata(res.y[:, -1, :])
    J = np.column_stack([(yT[1 + 2 * j] - yT[2 + 2 * j]) / (2 * eps) for j in range(4)])
    model = get_model(name)(P105)
    ratio = np.linalg.det(J) * mass_det(model, yT[0, :2]) / mass_det(model, y0[:2])
    # central differences: O(eps^2 |y'''|) ~ 1e-10; integration error rtol |y| / eps ~ 1e-8
    # per entry, times the ~4 entries of size |J| ~ 3 in each product of the determinant
    assert abs(ratio - 1.0) <= 1e-6, f"{name}: volume ratio {ratio!r}"
    # the same determinant without the mass-matrix factor is not 1 (the check has teeth)
    assert abs(np.linalg.det(J) - 1.0) > 1e-4 or name == "linear"


@pytest.mark.parametrize("name", list(MODELS))
def test_motion_is_reversible(name):
    """Prediction 3: forward T, flip the rates, forward T again -> the initial state."""
    y0 = np.array([0.05, 0.08, 0.1, -0.2])
    T = 2.0
    fwd = integrate_batch(name, P105, y0, np.array([0.0, T]), rtol=1e-13, atol=1e-15)
    y1 = np.ma.getdata(fwd.y[0, -1]) * np.array([1, 1, -1, -1])
    back = integrate_batch(name, P105, y1, np.array([0.0, T]), rtol=1e-13, atol=1e-15)
    y2 = np.ma.getdata(back.y[0, -1]) * np.array([1, 1, -1, -1])
    # two legs of DOP853 at rtol 1e-13, errors amplified by at most exp(2 sigma T) ~ 700
    # (sigma = 1.64 /s at 1.05 F_fl): 1e-13 * 0.2 * 700 ~ 1.4e-11
    assert np.max(np.abs(y2 - y0)) <= 1e-10, f"{name}: {y2 - y0}"


# -- settled amplitude: independent of tolerance and output grid ---------------------
def test_exact_settled_amplitude_is_independent_of_tolerance_and_grid():
    runs = {(dt, rtol): run_long_batch("exact", P105, [0.01, 0.01, 0, 0], T_END, dt=dt,
                                       rtol=rtol, atol=rtol * 1e-2)[0]
            for dt in (0.01, 0.005) for rtol in (1e-8, 1e-10, 1e-12)}
    m = {k: measure(tr) for k, tr in runs.items()}
    ref = m[(0.005, 1e-12)].amplitude
    w = m[(0.005, 1e-12)].window
    for dt in (0.01, 0.005):
        for rtol in (1e-8, 1e-10):
            tr = runs[(dt, rtol)]
            # The amplitude is the top of the invariant torus the run lies on, not a phase
            # along it: a tolerance shifts the phase (trajectories differ by up to ~3e-3 rad
            # after 200 s at rtol 1e-8), and moves the run across neighbouring tori by at
            # most the sum of its local errors, n_steps * rtol * max|y| (no amplification
            # across tori of a volume-preserving flow beyond the linear accumulation)
            bound = tr.settings["n_steps"] * rtol * np.max(np.abs(tr.y))
            diff = np.abs(m[(dt, rtol)].amplitude - m[(dt, 1e-12)].amplitude)
            assert np.all(diff <= bound), (dt, rtol, diff, bound)
    # the output grid: each amplitude is a parabola-refined sample maximum, good to the
    # quadratic-interpolation error h^3 max|q'''| / (9 sqrt 3); q''' from third differences
    tr = runs[(0.005, 1e-12)]
    for dt in (0.01, 0.005):
        h = 0.005
        d3 = np.max(np.abs(np.diff(tr.q[w.mask(tr.t)], n=3, axis=0)), axis=0) / h**3
        bound = (dt**3 + h**3) * d3 / (9 * math.sqrt(3))
        diff = np.abs(m[(dt, 1e-12)].amplitude - ref)
        assert np.all(diff <= bound), (dt, diff, bound)
    # the stated bound, relative: 1e-3 of the amplitude covers both effects with margin
    assert np.all(np.abs(m[(0.01, 1e-8)].amplitude - ref) <= 1e-3 * ref)


# -- amplitude vs load ----------------------------------------------------------------
def test_exact_amplitude_exponent_tends_to_one_half():
    """Prediction 5: A ~ C dF^(1/2) (1 + b dF + ...), so the local slope of log A vs log dF
    is 1/2 + b dF + O(dF^2): the local slopes, fitted linearly in dF, extrapolate to 1/2."""
    dF = np.array([0.00125, 0.0025, 0.005, 0.01, 0.02])
    # a0 = 1e-4 << A (>= 0.03 rad here): the loop of the unstable manifold; 400 s so that
    # even at dF = 0.00125 (sigma = 0.26 /s, growth to A in ~22 s, envelope period ~40 s)
    # the late window [200, 400] s holds ~5 envelope periods
    trs = run_long_batch("exact", [P0.with_(F=(1 + d) * F_FL) for d in dF],
                         [1e-4, 1e-4, 0, 0], 400.0)
    A = np.array([measure(tr).amplitude[0] for tr in trs])
    local = np.diff(np.log(A)) / np.diff(np.log(dF))
    mid = np.sqrt(dF[1:] * dF[:-1])
    b, intercept = np.polyfit(mid, local - 0.5, 1)
    # each amplitude is good to ~1e-4 relative (the window's envelope maxima vary by the
    # stationarity ~1e-4); over a factor-2 step in dF that is 2e-4 / ln 2 ~ 3e-4 in a
    # local slope; 0.005 is 15x that. A wrong law (a cube root, 0.33; a fourth root,
    # 0.25) would miss by > 0.15
    assert abs(intercept) <= 0.005, f"local slopes {local} extrapolate to {0.5 + intercept}"
    assert np.all(np.diff(local) > 0), local        # the correction bends the line upwards
    fit = fit_amplitude_exponent(dF[:3], A[:3])
    assert abs(fit.slope - 0.5) <= 0.02, fit         # 0.5 + b dF at dF <= 0.005 (b ~ 4)


# -- attracting or not ------------------------------------------------------------------
@pytest.mark.parametrize("name", ["exact", "paper", "consistent"])
def test_post_flutter_motion_is_not_attracting(name):
    """Prediction 4: at one load, the late bands of runs from different a0 differ in their
    lower edge (each returns near its own a0): no attracting limit cycle."""
    a0 = [1e-3, 1e-2, 0.05, 0.2]
    trs = run_long_batch(name, P105, [[a, a, 0, 0] for a in a0], T_END)
    ms = [measure(tr) for tr in trs]
    assert all(m.ok for m in ms), [m.message for m in ms]
    # 5 %: the band of an attracting cycle would be a line after the transient; here the
    # measured spread of the lower edges is ~0.99
    test = attracting_test([m.band_q1 for m in ms], tol=0.05)
    assert not test.attracting, test.message
    for a, m in zip(a0, ms):
        # recurrence: each run comes back near its own a0. For exact the measured motion is
        # regular and its lower edge is a0 within 20 % (the half-period peaks sample the
        # envelope minimum once per half period, cf. test_postflutter_measures); a truncated
        # model stirs the return in a thin chaotic layer near the loop, and recurrence only
        # guarantees an eventual return: within this window its lower edge stays < 3 a0
        if name == "exact":
            assert abs(m.band_q1.low / a - 1) <= 0.2, (name, a, m.band_q1)
        else:
            assert m.band_q1.low <= 3 * a, (name, a, m.band_q1)
        assert m.band_q1.high > 1.4 * a                         # and it grows away from it
    # the upper edge forgets a0 when a0 << A: 1e-3 and 1e-2 rad reach the same excursion to
    # O(a0 / A): a run that starts a0 off the equilibrium enters the loop that far from it
    assert abs(ms[0].band_q1.high / ms[1].band_q1.high - 1) <= 1e-2 / ms[1].band_q1.high

def test_linear_model_beyond_flutter_is_reported_diverged_with_the_time():
    """Prediction 6: the linear model grows like exp(sigma t) and leaves |q| <= pi."""
    sigma = float(np.max(eigenvalues(P105).real))
    tr = run_long_batch("linear", P105, [0.01, 0.01, 0, 0], T_END)[0]
    m = measure(tr)
    assert m.status == DIVERGED and m.amplitude is None
    # from a0 = 0.01 with the q2 modal bound ~4.3 a0 at 1.05 F_fl (reference/stability),
    # exp(sigma t) reaches pi near t = ln(pi / (4.3 a0)) / sigma = 1.2 s; the initial mixing
    # of the two growing solutions allows a factor of 3 either way in the amplitude
    t_pred = math.log(SWING_OVER / (4.3 * 0.01)) / sigma
    assert abs(tr.t_fail - t_pred) <= math.log(3.0) / sigma, (tr.t_fail, t_pred)
    assert m.as_dict()["amplitude"] is None and m.as_dict()["t_fail"] == tr.t_fail
