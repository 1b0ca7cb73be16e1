"""Dynamic stability maps: classes, disagreement, the content-checked cell cache, the CLI."""

import json

import numpy as np
import pytest

from crossval.cli import EXIT_BAD_INPUT, EXIT_OK, main
from crossval.postflutter.maps import (ESCAPED, NEAR, NEAR_RATIO, POST, CellCache, MapResult,
                                       MapSpec, classify, disagreement, run_map)
from models.column import ParameterError

SMALL = dict(n=4, t_end=20.0)        # 16 cells of 20 s: ~0.1 s of integration


def test_classes_follow_the_stated_thresholds():
    ok = {"status": "ok", "amp_q1": NEAR_RATIO * 0.01, "t_fail": None}
    assert classify(ok, a0=0.01) == NEAR                      # at the threshold: near
    assert classify({**ok, "amp_q1": NEAR_RATIO * 0.01 * (1 + 1e-12)}, a0=0.01) == POST
    assert classify({"status": "diverged", "amp_q1": None, "t_fail": 3.0}, a0=0.01) == ESCAPED
    assert classify({"status": "failed", "amp_q1": None, "t_fail": 3.0}, a0=0.01) == ESCAPED


def fake_map(klass, plane="load-gamma"):
    spec = MapSpec(plane, "exact", n=klass.shape[0])
    n = klass.shape[0]
    return MapResult(spec, spec.x, spec.y, klass, np.zeros((n, n, 2)), np.zeros((n, n)),
                     np.zeros((n, n)))


def test_disagreement_area_of_two_known_maps():
    a = np.zeros((10, 10), dtype=int)
    b = a.copy()
    b[:3, :2] = POST          # 6 cells of 100 differ
    d = disagreement(fake_map(b), fake_map(a))
    assert d["cells"] == 6 and d["fraction"] == 0.06
    # load-gamma default plane: f in [0, 6] x gamma in [0, 0.5] -> area 3; 6 % of it
    assert d["area"] == pytest.approx(0.06 * 3.0, rel=1e-12)
    assert d["by_class"] == {"bounded post-flutter motion -> bounded near the equilibrium": 6}
    with pytest.raises(ParameterError, match="maps"):
        disagreement(fake_map(b), fake_map(np.zeros((5, 5), dtype=int)))


def test_map_spec_rejects_bad_input_naming_the_field():
    with pytest.raises(ParameterError, match="plane"):
        MapSpec("load-speed", "exact")
    with pytest.raises(ParameterError, match="model"):
        MapSpec("load-gamma", "nope")
    with pytest.raises(ParameterError, match="n"):
        MapSpec("load-gamma", "exact", n=1)
    with pytest.raises(ParameterError, match="y_range"):
        MapSpec("load-amplitude", "exact", y_range=(0.0, 1.0))   # a0 = 0 has no ratio


def test_cached_rerun_integrates_nothing_and_is_identical(tmp_path, monkeypatch):
    spec = MapSpec("load-amplitude", "exact", n=10, t_end=100.0)
    first = run_map(spec, tmp_path)

    def no_integration(*args, **kwargs):
        raise AssertionError("a cached rerun called the integrator")

    # every cell is read from the cache: the batch integrator must not be reached at all
    # (how much faster that is lives in the benchmark, crossval bench maps)
    monkeypatch.setattr("reference.batch.integrate_batch", no_integration)
    again = run_map(spec, tmp_path)
    assert (first.n_computed, again.n_computed, again.n_cached) == (100, 0, 100)
    assert np.array_equal(first.klass, again.klass)
    assert np.array_equal(first.amp, again.amp, equal_nan=True)


def test_a_corrupt_or_truncated_cached_cell_is_recomputed_not_used(tmp_path):
    spec = MapSpec("load-gamma", "paper", **SMALL)
    first = run_map(spec, tmp_path)
    path = tmp_path / "paper" / "cells" / "cells.json"
    data = json.loads(path.read_text())
    # corrupt one stored amplitude: its record no longer hashes to its sha256
    victim = next(c for c in data["cells"] if c["record"]["status"] == "ok")
    victim["record"]["amp_q1"] = 123.0
    path.write_text(json.dumps(data))
    second = run_map(spec, tmp_path)
    assert (second.n_computed, second.n_cached) == (1, 15)
    assert np.array_equal(first.amp, second.amp, equal_nan=True)      # not 123
    # truncate the file: nothing in it is trusted, every cell is recomputed
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    third = run_map(spec, tmp_path)
    assert third.n_computed == 16
    assert np.array_equal(first.klass, third.klass)
    assert len(CellCache(tmp_path / "paper").load()) == 16


def test_a_grown_map_reuses_the_cells_it_shares(tmp_path):
    # grids 0, 0.5, ..., 6 (n = 13) and 0, 1, ..., 6 (n = 7) share 7 x 7 cells of f x gamma
    # when gamma's range is chosen so as well: gamma in [0, 0.48], steps 0.04 and 0.08
    small = MapSpec("load-gamma", "consistent", n=7, t_end=10.0, y_range=(0.0, 0.48))
    big = MapSpec("load-gamma", "consistent", n=13, t_end=10.0, y_range=(0.0, 0.48))
    run_map(small, tmp_path)
    grown = run_map(big, tmp_path)
    assert (grown.n_cached, grown.n_computed) == (49, 13 * 13 - 49)


def test_map_cli_writes_tidy_tables_and_a_summary(tmp_path, capsys):
    out = tmp_path / "m"
    code = main(["map", "--plane", "load-gamma", "--model", "exact", "--model", "paper",
                 "--n", "4", "--t-end", "20", "--out", str(out), "--json"])
    assert code == EXIT_OK
    summary = json.loads(capsys.readouterr().out)
    assert set(summary["maps"]) == {"exact", "paper"}
    assert "paper vs exact" in summary["disagreement"]
    lines = (out / "paper.csv").read_text().splitlines()
    assert lines[0].startswith("model,plane,i,j,x,y,F,g,f,gamma,a0,status")
    assert len(lines) == 1 + 16
    assert json.loads((out / "map.json").read_text())["plane"] == "load-gamma"
    assert main(["map", "--n", "0", "--out", str(tmp_path / "x")]) == EXIT_BAD_INPUT
    assert "--n" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()                    # nothing ran, nothing written


def test_engine_cells_straddle_boundaries_and_sit_inside_regions():
    from crossval.postflutter.engine_cells import compare, pick_cells
    k = np.zeros((10, 10), dtype=int)
    k[5:, :] = POST
    k[8:, 8:] = ESCAPED
    cells = pick_cells(fake_map(k), n_cells=30)
    assert len(cells) >= 30
    pad = np.pad(k, 1, mode="edge")
    def on_boundary(i, j):
        return len({pad[i, j + 1], pad[i + 2, j + 1], pad[i + 1, j], pad[i + 1, j + 2]} | {k[i, j]}) > 1
    n_bnd = sum(on_boundary(i, j) for i, j in cells)
    assert n_bnd >= 10 and len(cells) - n_bnd >= 10          # both kinds present
    assert {int(k[i, j]) for i, j in cells} == {NEAR, POST, ESCAPED}
    rows = [{"engine": "exact", "i": 0, "j": 0, "class": POST, "amp_q1": 0.2, "amp_q2": 1.0},
            {"engine": "e", "i": 0, "j": 0, "class": POST, "amp_q1": 0.21, "amp_q2": 1.0,
             "err_bar_q1": 0.02, "err_bar_q2": 0.01},
            {"engine": "exact", "i": 1, "j": 0, "class": NEAR, "amp_q1": 0.02, "amp_q2": 0.1},
            {"engine": "e", "i": 1, "j": 0, "class": POST, "amp_q1": 0.2, "amp_q2": 1.0,
             "err_bar_q1": 0.01, "err_bar_q2": 0.01}]
    c = compare(rows)["e"]
    assert (c["cells"], c["class_agrees"], c["amplitude_within_error_bar"]) == (2, 1, 1)


def test_section_names_missing_results_instead_of_inventing_them(tmp_path):
    from crossval.postflutter.section import render
    page, md = render(tmp_path)
    assert "No post-flutter study" in page and "No map results" in page
    from crossval.report.sections import SECTIONS
    assert "postflutter" in [s.id for s in SECTIONS]


def test_a_budget_stop_is_not_counted_as_an_escape():
    from crossval.postflutter.maps import UNFINISHED
    assert classify({"status": "budget", "amp_q1": None, "t_fail": 50.0}, a0=0.01) == UNFINISHED
