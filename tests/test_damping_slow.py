"""Long damped runs in every model and engine, under ``-m slow``: the paradox with
error bars, linear (not quadratic) engine dampers, the limit cycle and its Hopf classification.

Predictions (stated before measuring):

* Paradox: at 0.98 / 1.02 x the damped flutter load and 0.99 x Ziegler's load every simulator's
  growth rate has the sign and the size of the linear eigenvalue's real part, within its error
  bar (``damping_study.paradox_table``: the difference to a run at half the step / a tenth of
  the tolerance scaled by the order, plus the amplitude effect of the cubic terms measured on
  the exact model); the bar is below |sigma_linear| (the sign is resolved).
* Linear dampers: the decrement of a run at 10x the amplitude (1e-2 rad) equals that at 1e-3 up
  to the cubic terms' O(a^2) effect (measured on the exact model); a quadratic damper
  (tau ~ c |theta'| theta') would make it 10x larger.
* Limit cycle (zeta = 0.1, g on): supercritical Hopf. At F = F_c the envelope decays with
  1/a^2 linear in t (l1 < 0); above F_c every simulator settles on one cycle from inside and from
  outside (attracting, band spread < 1e-3); near onset A ~ dF^(1/2) (fitted exponent over the
  three smallest dF within 0.05 of 1/2, the O(dF) correction of the normal form), and the normal
  form's A = sqrt(sigma / |l1|) at dF = 0.01 within 10 % (next order O(dF)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crossval import damping_study as S
from crossval.postflutter import fit_amplitude_exponent
from models.engines import BUILTIN_ENGINES, OPTIONAL_ENGINES
from reference import damped_stability as ds

#: the required built-in engines (an optional one, e.g. drake, is not part of these studies)
ENGINES = tuple(e for e in BUILTIN_ENGINES if e not in OPTIONAL_ENGINES)

pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore::DeprecationWarning")]

SIMULATORS = ["exact", "paper", "consistent", *ENGINES]


@pytest.fixture(scope="module")
def paradox():
    rows = S.paradox_table(SIMULATORS)
    print("\n" + S.format_paradox(rows))   # the closing note's table (pytest -s)
    return rows


def test_paradox_every_simulator(paradox):
    for r in paradox:
        where = f"{r['simulator']} at {r['case']}"
        assert r["status"] == "ok", f"{where}: {r['message']}"
        bar = r["error_bar"]
        assert bar is not None and bar < abs(r["sigma_linear"]), f"{where}: error bar {bar}"
        assert np.sign(r["sigma"]) == np.sign(r["sigma_linear"]), where
        # 3 x the Richardson bar: the bar estimates the error, 3 covers its own uncertainty
        assert abs(r["sigma"] - r["sigma_linear"]) <= 3.0 * bar + 1e-9, (
            f"{where}: sigma {r['sigma']:.6e} vs linear {r['sigma_linear']:.6e}, bar {bar:.2e}")
        assert r["ratio_to_ziegler"] < 1.0
        # the runner's peak fit says the same
        assert np.sign(r["sigma_peaks"]) == np.sign(r["sigma_linear"]), where


@pytest.mark.parametrize("engine", list(ENGINES))
def test_engine_dampers_are_linear_not_quadratic(engine):
    settings = S.PARADOX_SETTINGS.get(engine)
    small = S.free_decay(engine, amplitude=1e-3, settings=settings)
    large = S.free_decay(engine, amplitude=1e-2, settings=settings)
    ref_s, ref_l = S.free_decay("exact", amplitude=1e-3), S.free_decay("exact", amplitude=1e-2)
    for ms, ml, es, el in zip(small["modes"], large["modes"], ref_s["modes"], ref_l["modes"]):
        amp = abs(el["decrement"] - es["decrement"])          # the cubic terms' effect, O(a^2)
        engine_err = abs(ms["decrement"] - es["decrement"]) + abs(ml["decrement"] - el["decrement"])
        change = abs(ml["decrement"] - ms["decrement"])
        assert change <= 2.0 * (amp + engine_err) + 1e-9, (
            f"{engine}: decrement {ms['decrement']:.8f} at 1e-3 rad, {ml['decrement']:.8f} at 1e-2")
        assert change < 0.01 * ms["decrement"]       # a quadratic damper: x10


@pytest.fixture(scope="module")
def hopf():
    out = {sim: S.critical_envelope(sim, settings=S.PARADOX_SETTINGS.get(sim))
           for sim in SIMULATORS}
    for sim, h in out.items():
        print(f"\nHopf {sim:<12} l1 = {h['l1']}  {h.get('hopf')}  residual {h.get('fit_residual')}")
    return out


def test_hopf_is_supercritical_everywhere(hopf):
    for sim, h in hopf.items():
        assert h["status"] == "ok", sim
        assert h["hopf"] == "supercritical" and h["l1"] < 0, f"{sim}: l1 = {h['l1']}"
        # 1/a^2 linear in t to 1e-3 of its range (the quintic terms: O(a^2) ~ 1 %  of l1 a^2)
        assert h["fit_residual"] < 1e-3, sim
    # every engine's l1 against exact's. An engine whose discrete growth rate at F_c is off by
    # d_sigma (its step error) biases the fit: d(1/a^2)/dt = -2 sigma/a^2 - 2 l1, so the fitted
    # l1 moves by ~ d_sigma / <a^2>. d_sigma is bounded by the engine's eigenvalue error in the
    # free decay of the lower mode (measured: 5.5e-6 1/s for PyBullet, < 1e-7 for the others);
    # <a^2> ~ 0.0088 rad^2 here. Bound: 1 % (the fit's own spread) + that bias.
    # Eq. (41) is off by more (its cubic self-weight terms are missing)
    l1 = hopf["exact"]["l1"]
    a2 = hopf["exact"]["peak_first"] * hopf["exact"]["peak_last"]
    for sim in ENGINES:
        d_sigma = S.free_decay(sim, settings=S.PARADOX_SETTINGS.get(sim))["modes"][0]["error"]
        bound = 0.01 + d_sigma / (a2 * abs(l1))
        assert abs(hopf[sim]["l1"] / l1 - 1) < bound, (
            f"{sim}: l1 {hopf[sim]['l1']} vs {l1}, bound {bound:.3g}")
    assert abs(hopf["paper"]["l1"] / l1 - 1) > 0.05


@pytest.fixture(scope="module")
def cycles():
    models = ["exact", "paper", "consistent"]
    rows = (S.limit_cycle_study(models, S.CYCLE_DF_MODELS)
            + S.limit_cycle_study(list(ENGINES), S.CYCLE_DF_ENGINES,
                                  settings={"exudyn-tree": {"rtol": 1e-10}}))
    print("\n" + S.format_cycles(rows))
    return rows


def test_limit_cycle_is_attracting_in_every_simulator(cycles):
    for r in cycles:
        for start, run in r["runs"].items():
            assert run["status"] == "ok", f"{r['simulator']} dF {r['dF']} {start}: {run['message']}"
        assert r["attracting"]["attracting"], f"{r['simulator']} dF {r['dF']}: {r['attracting']['message']}"


def test_limit_cycle_amplitude_engines_against_exact(cycles):
    """Each engine's cycle amplitude against exact's: the cycle is an attractor, so the engine's
    error does not accumulate; it is the engine's perturbation of the vector field (its step
    error, relative ~ C (|s| h)^p, largest for PyBullet: ~1e-4 |s| h ~ 1e-3) amplified by the
    sensitivity of A to the growth rate near onset, dA/A = dsigma / (2 sigma): 1 % bounds all."""
    exact = {r["dF"]: r["runs"]["inside"]["amplitude"][1] for r in cycles if r["simulator"] == "exact"}
    for r in cycles:
        if r["simulator"] in ENGINES:
            a = r["runs"]["inside"]["amplitude"][1]
            assert abs(a / exact[r["dF"]] - 1) < 0.01, (
                f"{r['simulator']} dF {r['dF']}: {a} vs {exact[r['dF']]}")


def test_hopf_amplitude_law_and_eq41_error(cycles, hopf):
    ex = sorted((r["dF"], r["runs"]["inside"]["amplitude"][1]) for r in cycles
                if r["simulator"] == "exact")
    d, a = np.array([x[0] for x in ex]), np.array([x[1] for x in ex])
    fit = fit_amplitude_exponent(d[:3], a[:3])
    assert abs(fit.slope - 0.5) < 0.05, f"amplitude exponent {fit.slope:.3f}"
    # normal form at the smallest dF
    col = S.cycle_column()
    params = col.with_(F=(1 + d[0]) * ds.flutter_load(col))
    sigma = max(ds.modal_summary(params).growth_rates)
    predicted = math.sqrt(sigma / abs(hopf["exact"]["l1"]))
    assert abs(a[0] / predicted - 1) < 0.10, f"A = {a[0]:.4f} vs normal form {predicted:.4f}"
    # Eq. (41) overestimates the cycle amplitude by several per cent at every dF
    pap = {r["dF"]: r["runs"]["inside"]["amplitude"][1] for r in cycles if r["simulator"] == "paper"}
    for dF, amp in ex:
        assert pap[dF] / amp - 1 > 0.01, f"paper at dF {dF}: {pap[dF]} vs exact {amp}"
