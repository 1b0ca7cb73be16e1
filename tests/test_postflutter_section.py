"""The 'Beyond flutter' section shows what was run: every model and engine on the
amplitude-vs-load curves, every engine's agreement on the map cells, every disagreement;
and the engine-vs-exact comparison samples both sides alike."""

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from crossval.postflutter import engine_cells as ec
from crossval.postflutter import plots, section
from models.column import DEFAULT_COLUMN
from models.engines import BUILTIN_ENGINES, ENGINES
from reference.models import MODELS

REPORTS = Path(__file__).resolve().parents[1] / "reports"


def _capture(mp):
    """Patch the plotting functions to record the data handed to them (no figure drawn)."""
    seen = {"curves": [], "marks": []}

    def curves(c, title, *a, **k):
        seen["curves"].append((title, c))
        return Figure()

    def smap(*a, **k):
        seen["marks"].append(a[9] if len(a) > 9 else k.get("marks"))
        return Figure()

    mp.setattr(plots, "amplitude_vs_load", curves)
    mp.setattr(plots, "stability_map", smap)
    mp.setattr(plots, "portraits", lambda *a, **k: Figure())
    return seen


@pytest.fixture
def captured(monkeypatch):
    return _capture(monkeypatch)


@pytest.fixture(scope="module")
def committed():
    """The section rendered once from the committed reports/ (plots captured)."""
    with pytest.MonkeyPatch.context() as mp:
        seen = _capture(mp)
        html, md = section.render(REPORTS)
    return seen, html, md


def test_amplitude_curves_show_every_model_and_engine_with_and_without_self_weight(committed):
    captured = committed[0]
    assert len(captured["curves"]) == 2                                    # g on, g off
    for title, curves in captured["curves"]:
        # the linear model leaves |q| <= pi in every run (reported, not drawn)
        # every installed engine is drawn; an optional engine (drake) where the committed
        # study holds its runs (the suite lists the engines of the machine that ran it)
        models = set(MODELS) - {"linear"}
        assert models | set(ENGINES) <= set(curves) <= models | set(BUILTIN_ENGINES), title
        for name in ENGINES:
            dF, A, err = curves[name]
            assert len(dF) >= 3 and err is not None, (title, name)       # with error bars


def test_engine_table_and_cells_name_every_engine(committed):
    captured, html, md = committed
    for name in ENGINES:
        assert f"engine {name} vs exact over loads and g" in md, name
    # every step ladder the study stored is tabulated (the maps' own ladders, engine cells
    # and marks: tests/test_map_section.py)
    from crossval.results import load_results
    study = load_results(REPORTS / "postflutter").studies["postflutter"]
    study_ladders = [line for line in md.splitlines()
                     if line.startswith("- ladder ") and " cell (" not in line]
    assert study.ladders and len(study_ladders) == len(study.ladders)


def test_subsampled_exact_is_the_run_on_the_coarser_grid():
    from crossval.postflutter.runs import run_long_batch
    p = DEFAULT_COLUMN
    fine = run_long_batch("exact", p, [0.05, 0.05, 0, 0], 10.0, dt=ec.EXACT_DT)[0]
    coarse = run_long_batch("exact", p, [0.05, 0.05, 0, 0], 10.0, dt=0.01)[0]
    sub = ec.subsample(fine, 0.01)
    assert np.allclose(sub.t, coarse.t, rtol=0, atol=1e-12)
    # same steps, dense output at the same times: equal to round-off
    assert np.max(np.abs(sub.q - coarse.q)) < 1e-12
    with pytest.raises(ValueError, match="multiple"):
        ec.subsample(fine, 0.0015)


def test_exact_sensitivity_counts_an_engine_class_inside_exact_s_spread(tmp_path):
    from crossval.postflutter.maps import MapSpec, run_map
    spec = MapSpec("load-gamma", "exact", n=3, t_end=10.0)
    m = run_map(spec, tmp_path)
    content = {k: v for k, v in spec.content().items() if k != "base"}
    rows = [{"engine": "exact", "i": 0, "j": 0, "x": float(m.x[0]), "y": float(m.y[0]),
             "class": int(m.klass[0, 0])}]
    other = (int(m.klass[0, 0]) + 1) % 3
    rows += [{"engine": "e", "i": 0, "j": 0, "x": rows[0]["x"], "y": rows[0]["y"],
              "class": int(m.klass[0, 0]), "amp_q1": None},
             {"engine": "f", "i": 0, "j": 0, "x": rows[0]["x"], "y": rows[0]["y"],
              "class": other, "amp_q1": None}]
    doc = {"map": content, "cells": [[0, 0]], "rows": rows, "comparison": {"e": {}, "f": {}}}
    s = ec.exact_sensitivity(doc)["sensitivity"]
    # f = 0, gamma = 0: a stable cell, the same class at every tolerance
    assert s["cells"]["0,0"]["classes"] == [int(m.klass[0, 0])] * len(ec.SENSITIVITY_RTOLS)
    assert s["engines"]["e"]["class_within_exact_spread"] == 1
    assert s["engines"]["f"]["class_within_exact_spread"] == 0
