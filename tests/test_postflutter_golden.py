"""Golden figures beyond flutter (tests/golden/postflutter_golden.json): they hold, and a
change of one printed coefficient of Eq. (41) moves a paper figure beyond its tolerance.

At 1.05 F_fl the motion lies on a torus and every figure is deterministic. At 1.2 F_fl it is
chaotic: the figures there are the first excursion (over before nearby orbits separate) and
ensemble means of the late-window maximum (a statistic of the chaotic motion).
"""

import math
from pathlib import Path

import numpy as np
import pytest

import reference.models.paper as paper_model
from crossval import golden_groups as gg
from crossval.postflutter import golden as pg
from crossval.postflutter.golden import compute


@pytest.fixture(scope="module")
def golden():
    return gg.read_group(gg.GROUPS["postflutter"], Path(__file__).parent / "golden")


def compare(golden, values) -> list:
    """The one rule (crossval.golden_groups.compare), rows with their id and passed."""
    return gg.compare("postflutter", golden, values)


def test_every_figure_has_a_tolerance_and_a_reason(golden):
    kinds = set()
    for name, fig in golden.items():
        d = fig.details
        kinds.add(d["kind"])
        assert fig.reason and fig.abs >= 0 and fig.rel > 0, name
        if d["kind"] == "deterministic":
            # a tolerance that could never fail would be a defect: < 1e-4 of the value here
            assert fig.abs + fig.rel * abs(fig.value) < 1e-4 * max(abs(fig.value), 1e-2), name
        else:
            # the stated rule, and an ensemble large enough that the mean is a figure: its
            # standard error below 1 % of an amplitude (~0.6 ... 1.9 rad) or of a relative error
            assert fig.abs == pytest.approx(pg.ENS_SIGMAS * math.sqrt(2) * d["standard_error"]), name
            assert d["standard_error"] < 0.01 * max(abs(fig.value), 1.0), name
            assert d["measured"] <= fig.abs, name
    assert kinds == {"deterministic", "ensemble"}


def test_postflutter_figures_hold(golden):
    rows = compare(golden, compute())
    moved = [r for r in rows if not r.passed]
    assert not moved, moved


def test_first_excursion_is_deterministic_and_the_late_motion_chaotic():
    """Prediction: at 1.2 F_fl the loop of the unstable manifold is no longer a smooth torus
    (broadband spectrum, measured), so nearby orbits separate exponentially; the first
    excursion (max at ~1.9 s) is over long before a 1e-10-level difference has grown, the late
    window long after. Two tolerances stand for two nearby orbits."""
    from crossval.postflutter.runs import run_long_batch
    from reference.stability import flutter_load

    p = pg.DEFAULT_COLUMN.with_(F=pg.CHAOTIC_RATIO * flutter_load(pg.DEFAULT_COLUMN))
    a, b = (run_long_batch("exact", p, [pg.A0, pg.A0, 0, 0], 50.0, rtol=rt, atol=rt * 1e-2)[0]
            for rt in (pg.FIG_RTOL, pg.PROBE_RTOL))
    sep = np.max(np.abs(a.q - b.q), axis=1)
    first = a.t <= pg.T_FIRST
    t_peak = a.t[first][np.argmax(np.abs(a.q[first, 0]))]
    assert t_peak < pg.T_FIRST / 2, t_peak          # the window holds the peak, not an edge
    # up to the peak the difference is the tolerances' (measured 1.8e-10 rad): 1e-8 bounds it
    assert sep[a.t <= t_peak].max() < 1e-8, sep[a.t <= t_peak].max()
    # the late motion forgets it: unrelated orbits (measured 3.5 rad by 30 s); on a torus it
    # would grow only linearly in t (~1e-8 by 50 s)
    assert sep[a.t >= 25.0].max() > 1e-2, sep[a.t >= 25.0].max()


def test_a_mutated_paper_coefficient_moves_a_paper_figure(golden, monkeypatch):
    # 1 - (q1 - q2)^2 / 2 of M12 (Eq. 32) -> / 3: the cubic inertia sets part of the
    # saturation, so the settled amplitude must move (measured at 1.2 F_fl: the ensemble
    # mean of the paper's late-window max |q1| from 0.594 to 0.516 rad)
    monkeypatch.setattr(paper_model, "INERTIA_HALF", 1.0 / 3.0)
    rows = {r.id: r for r in compare(golden, compute(models=("paper",)))}
    for name in ("amp_q1/paper", "first_q1/paper", "ens_q1/paper", "ens_rel_err_q1/paper"):
        assert not rows[name].passed, rows[name]
    assert rows["amp_q1/exact"].passed and rows["ens_q1/exact"].passed   # exact does not read it
