"""The report's map section renders the stored ``[map]`` study and nothing else: every
number and figure from the results folder's map.json and its map tables, no file opened
outside the folder, each engine's agreement on the map cells, every disagreement listed."""

from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

from crossval.postflutter import engine_cells as ec
from crossval.postflutter import plots
from crossval.postflutter.maps import NEAR, POST
from crossval.report.sections import maps as maps_section


def _cells_doc():
    """Two engine cells, two engines: e1 agrees in class at both (amplitude outside its bar
    at the first: |0.2015 - 0.2| = 1.5e-3 > 1e-3), e2 differs in class at the second."""
    rows = [{"engine": "exact", "i": 0, "j": 0, "x": 1.0, "y": 0.1, "class": POST,
             "amp_q1": 0.2, "amp_q2": 1.0, "low_q1": 0.01, "t_fail": None,
             "amp_by_grid": {"0.001": [0.2, 1.0]}, "bar_by_grid": {"0.001": [1e-3, 1e-3]}},
            {"engine": "exact", "i": 1, "j": 0, "x": 2.0, "y": 0.1, "class": NEAR,
             "amp_q1": 0.02, "amp_q2": 0.1, "low_q1": 0.01, "t_fail": None,
             "amp_by_grid": {"0.001": [0.02, 0.1]}, "bar_by_grid": {"0.001": [0.0, 0.0]}}]
    for name in ("e1", "e2"):
        rows += [{"engine": name, "i": 0, "j": 0, "x": 1.0, "y": 0.1, "class": POST,
                  "amp_q1": 0.2015, "amp_q2": 1.0, "err_bar_q1": 1e-3, "err_bar_q2": 1e-3,
                  "low_q1": 0.05, "dt_out": 0.001, "t_fail": None},
                 {"engine": name, "i": 1, "j": 0, "x": 2.0, "y": 0.1,
                  "class": POST if name == "e2" else NEAR, "amp_q1": 0.02, "amp_q2": 0.1,
                  "err_bar_q1": 1e-4, "err_bar_q2": 1e-4, "low_q1": 0.01, "dt_out": 0.001,
                  "t_fail": None}]
    comparison = ec.compare(rows)
    for r in rows:
        r.setdefault("a0", 0.1)
        r.setdefault("status", "ok")
        r.setdefault("amp_q2", None)
        r.setdefault("spectrum", None)
        r.setdefault("dt_out", 0.001)
        r.setdefault("wall", 0.0)
    return {"cells": [[0, 0], [1, 0]], "rows": rows, "comparison": comparison}


def _cells_record():
    from crossval.studies.maps import EngineCells, _row_record
    doc = _cells_doc()
    return EngineCells.from_dict({
        "cells": doc["cells"], "comparison": doc["comparison"],
        "rows": [_row_record(r).as_dict() for r in doc["rows"]],
        "exact": {"rtol": 1e-11, "bar_rtol": 1e-9}, "provenance": {"git_commit": "abc"},
        "executor": {}, "reused": 0, "wall_time": 0.0, "load_average_start": None,
        "load_average_end": None})


def test_compare_uses_exact_on_the_engine_grid_and_counts_exact_s_own_bar():
    c = _cells_doc()["comparison"]
    # |0.2015 - 0.2| = 1.5e-3 > the engine's bar 1e-3, < 1e-3 + exact's 1e-3
    assert c["e1"]["amplitude_within_error_bar"] == 1          # only the near cell
    assert c["e1"]["amplitude_within_combined_bar"] == 2
    assert (c["e1"]["class_agrees"], c["e2"]["class_agrees"]) == (2, 1)


def test_cells_part_lists_every_disagreement():
    md: list[str] = []
    html = "".join(maps_section._engine_cells_part("load-gamma", _cells_record(), md))
    text = "\n".join(md)
    assert "load-gamma engine cells, e1: class agrees 2/2" in text
    assert "load-gamma engine cells, e2: class agrees 1/2" in text
    # the disagreements as a count, the list in a closed block
    assert "3 engine runs on 2 cells disagree with exact" in html
    table = html[html.index("Every engine run that disagrees with exact (3 rows)"):]
    # e1, e2 at cell 0 (amplitude outside the bar), e2 at cell 1 (class)
    assert table.count("<tr><td>e1") == 1 and table.count("<tr><td>e2") == 2
    assert "class bounded post-flutter motion vs exact&#x27;s bounded near the equilibrium" in table
    # the dissipation indicator: median of 0.05/0.01 and 0.01/0.01
    assert "<td>3</td>" in html


def test_engine_marks_colour_by_agreement_and_sit_side_by_side():
    marks = maps_section.engine_marks(_cells_record(), np.linspace(0.0, 6.0, 7))
    (x1, _, c1), (x2, _, c2) = marks["e1"], marks["e2"]
    assert c1 == [maps_section.ORANGE, maps_section.GREEN]
    assert c2 == [maps_section.ORANGE, maps_section.RED]
    assert x1[0] < 1.0 < x2[0] and x2[0] - x1[0] < 1.0          # within one cell width


@pytest.fixture
def results(tiny_map_run):
    """The results folder of the tiny map suite (``tests/conftest.py``: TINY_MAP_SUITE), run
    once per session."""
    root, code = tiny_map_run
    assert code == 0
    return root


def test_section_renders_the_store_and_opens_nothing_outside(results, tmp_path, monkeypatch):
    """Copied beside other results (a sibling folder with a map.json of its own): the
    section's figures get exactly the stored tables' arrays, its text the stored figures,
    and no file outside the folder is opened (an audit hook on open)."""
    from crossval.results import load_results
    root = tmp_path / "reports" / "mine"
    shutil.copytree(results, root)
    sibling = tmp_path / "reports" / "maps"
    shutil.copytree(results, sibling)
    drawn = []
    monkeypatch.setattr(plots, "stability_map", lambda *a, **k: drawn.append(a) or Figure())
    res = load_results(root)
    opened = []

    def hook(event, args):
        if event == "open" and isinstance(args[0], (str, bytes, type(root))):
            opened.append(str(args[0]))
    sys.addaudithook(hook)
    html, md = maps_section.render_results(res)
    mine = [p for p in opened if str(tmp_path) in p]
    assert mine and all(p.startswith(str(root)) for p in mine), mine
    study = res.studies["map"]
    assert len(drawn) == 2                                     # exact, mujoco
    for args, model in zip(drawn, ("exact", "mujoco")):
        g = study.grid(res, "load-amplitude", model)
        assert np.array_equal(args[0], g.x) and np.array_equal(args[2], g.klass)
        assert np.array_equal(np.isnan(args[3]), np.isnan(g.amp))
    dis = study.planes["load-amplitude"].disagreement["mujoco vs exact"]
    assert f"disagreement mujoco vs exact: {dis.cells} cells" in md
    assert "load-amplitude engine cells, mujoco: class agrees" in md
    # the exact map carries the engine marks, the others none
    assert drawn[0][9] is not None and drawn[1][9] is None


def test_ladder_table_from_the_record():
    from crossval.studies.maps import Ladder
    lad = Ladder.from_dict({
        "engine": "mujoco", "cell": {"plane": "load-amplitude", "x": 1.5, "y": 0.1},
        "params": {}, "y0": [0.1, 0.1, 0.0, 0.0], "t_end": 4.0, "step_kind": "fixed",
        "rows": [{"step": 1e-2, "status": "ok", "t_fail": None, "wall_s": 0.1,
                  "exact_amp_q1": 0.3, "exact_low_q1": 0.1, "amp_q1": 0.31, "rel_err_q1": 0.0333},
                 {"step": 5e-3, "status": "diverged", "t_fail": 2.5, "wall_s": 0.2,
                  "exact_amp_q1": 0.3, "exact_low_q1": 0.1}],
        "provenance": {}, "load_average_start": None, "load_average_end": None})
    md: list[str] = []
    html = maps_section._ladder_table(lad, md)
    assert md == ["- ladder mujoco at load-amplitude cell (1.5, 0.1): finest step 0.005: "
                  "diverged, relative error –"]
    assert html.count("<tr><td>") == 2 and "<td>diverged</td><td>2.5</td>" in html


@pytest.mark.slow
def test_report_of_the_suite_has_the_map_section(results, tmp_path):
    from crossval.cli import main
    copy = tmp_path / "r"
    shutil.copytree(results, copy)
    assert main(["report", str(copy)]) == 0
    text = (copy / "summary.md").read_text()
    assert "Dynamic stability maps" in text and "mujoco vs exact" in text
