"""Golden figures beyond flutter (tests/golden/postflutter_golden.json): they hold, and a
change of one printed coefficient of Eq. (41) moves a paper figure beyond its tolerance."""

import json

import pytest

import reference.models.paper as paper_model
from crossval.postflutter.golden import GOLDEN_FILE, compare, compute


@pytest.fixture(scope="module")
def golden():
    return json.loads(GOLDEN_FILE.read_text())


def test_every_figure_has_a_tolerance_and_a_reason(golden):
    for name, fig in golden["figures"].items():
        assert fig["reason"] and fig["abs"] >= 0 and fig["rel"] > 0, name
        # a tolerance that could never fail would be a defect: < 1e-4 of the value here
        assert fig["abs"] + fig["rel"] * abs(fig["value"]) < 1e-4 * max(abs(fig["value"]), 1e-2), name


def test_postflutter_figures_hold(golden):
    rows = compare(golden, compute())
    moved = [r for r in rows if not r["passed"]]
    assert not moved, moved


def test_a_mutated_paper_coefficient_moves_a_paper_figure(golden, monkeypatch):
    # 1 - (q1 - q2)^2 / 2 of M12 (Eq. 32) -> / 3: the cubic inertia sets part of the
    # saturation, so the settled amplitude must move
    monkeypatch.setattr(paper_model, "INERTIA_HALF", 1.0 / 3.0)
    rows = {r["name"]: r for r in compare(golden, compute())}
    assert not rows["amp_q1/paper"]["passed"], rows["amp_q1/paper"]
    assert rows["amp_q1/exact"]["passed"]                    # exact does not read it
