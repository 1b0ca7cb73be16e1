"""The ``[map]`` suite study: its table validated before any work, its typed result stored
sealed in the suite's results folder (map.json + one table per map), read back typed, and
its budgets enforced as a status.

Theory for the tiny map used here (3 x 3 cells of 4 s, load-amplitude plane, F / F_fl in
{0.5, 1.0, 1.5}, a0 in {0.01, 0.1, 1.0} rad): below the flutter load the linear motion from
rest at (a0, a0) stays within ~1.0 a0 (modal superposition, ``crossval.postflutter.maps``),
so the three cells at 0.5 F_fl are "near the equilibrium"; MuJoCo at dt = 1e-2 s steps the
same column (RK4 error (omega dt)^5 ~ 2e-4 relative per radian of phase) and must land in
the same class as exact in every cell of a map this coarse (a class can differ only where a
cell sits within ~1e-3 of a class threshold; none of these nine does -- measured: identical).
"""

from __future__ import annotations

import json
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest

from crossval.cli import EXIT_BAD_INPUT, EXIT_CHECK_FAILED, EXIT_OK, main

REPO = Path(__file__).resolve().parents[1]


def _suite(tmp_path, text, name="suite.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture
def tiny(tiny_map_run):
    """The tiny map suite (``tests/conftest.py``: TINY_MAP_SUITE) as run once per session by
    ``crossval run``: (results folder, exit code)."""
    return tiny_map_run


def test_tiny_map_suite_end_to_end(tiny):
    from crossval.results import load_results
    from crossval.studies.maps import MapStudy
    root, code = tiny
    assert code == EXIT_OK
    res = load_results(root)
    study = res.studies["map"]
    assert isinstance(study, MapStudy) and study.status == "ok"
    plane = study.planes["load-amplitude"]
    assert set(plane.maps) == {"exact", "mujoco"}
    # every table is in run.json's manifest and sealed in the study's cache record
    run = json.loads((root / "run.json").read_text())
    for model in ("exact", "mujoco"):
        assert f"map/load-amplitude/{model}.csv" in run["files"]
        assert f"map/load-amplitude/{model}.csv" in run["studies"]["map"]["files_sha256"]
    ex, mj = study.grid(res, "load-amplitude", "exact"), study.grid(res, "load-amplitude", "mujoco")
    assert ex.klass.shape == (3, 3) and ex.amp.shape == (3, 3, 2) and ex.x.shape == (3,)
    assert (ex.klass[0] == 0).all()                      # below flutter: near (theory above)
    assert (mj.klass == ex.klass).all()
    dis = plane.disagreement["mujoco vs exact"]
    assert dis.cells == 0 and dis.amplitude.cells_both_bounded == 9
    # the disagreement counts every cell of exact's classes once
    assert sum(c.cells for c in dis.by_reference_class.values()) == 9
    assert plane.engine_cells is not None and plane.engine_cells.comparison["mujoco"].cells >= 2


def test_cached_rerun_computes_nothing(tiny, tmp_path, tiny_map_suite):
    """A second run of the same suite reuses the study from the folder's cache."""
    from crossval.results import load_results
    root, _ = tiny
    copy = tmp_path / "results"
    shutil.copytree(root, copy)
    suite = _suite(tmp_path, tiny_map_suite)
    assert main(["run", "--quiet", str(suite), "--out", str(copy), "--jobs", "1"]) == EXIT_OK
    a, b = (json.loads((p / "map.json").read_text()) for p in (root, copy))
    assert a == b
    assert load_results(copy).studies["map"].status == "ok"


def test_typed_round_trip(tiny):
    from crossval.studies.maps import MapStudy
    root, _ = tiny
    data = json.loads((root / "map.json").read_text())
    study = MapStudy.from_dict(data)
    assert study.as_dict() == data
    assert MapStudy.from_dict(study.as_dict()) == study


def test_map_grid_reads_what_was_written(tiny):
    """The table read back holds the MapResult's arrays (same cells, same floats)."""
    from crossval.postflutter.maps import MapSpec, run_map
    from crossval.results import load_results
    root, _ = tiny
    res = load_results(root)
    grid = res.studies["map"].grid(res, "load-amplitude", "exact")
    r = run_map(MapSpec("load-amplitude", "exact", n=3, t_end=4.0),
                root / "cache" / "map" / "load-amplitude", cache_top=root / "cache" / "map")
    assert r.n_computed == 0                              # every cell from the cache
    assert np.array_equal(grid.klass, r.klass) and np.array_equal(grid.regions, r.regions)
    assert np.array_equal(np.isnan(grid.amp), np.isnan(r.amp))
    assert np.array_equal(grid.amp[~np.isnan(grid.amp)], r.amp[~np.isnan(r.amp)])


@pytest.mark.parametrize("edit, field", [
    ("n = 3", "n = 1"),
    ('planes = ["load-amplitude"]', 'planes = ["bogus"]'),
    ('models = ["exact"]', 'models = ["paper"]'),           # mujoco needs exact
    ("mujoco = true", "mujoco = 1"),
    ("n = 3", "n = 3\ngrid = 4"),
    ("n = 3", "n = 3\nmax_steps = 0"),
    ("n = 3", "n = 3\nmax_wall_time = -1"),
    ("n = 3", "n = 3\nbudget = { max_wall_time = 60 }"),  # [map]'s own max_wall_time instead
    ("n = 3", "n = 3\nmujoco_dt = 0.03"),                   # does not divide 0.05 s
    ("n = 3", 'n = 3\nladders = [{ engine = "bogus", plane = "load-amplitude", i = 0, j = 0, '
              "steps = [1e-3] }]"),
    ("n = 3", 'n = 3\nladders = [{ engine = "mujoco", plane = "load-amplitude", i = 3, j = 0, '
              "steps = [1e-3] }]"),
    ("n = 3", "n = 3\nengines = [\"nope\"]"),
])
def test_bad_map_table_refused_before_any_work(tmp_path, capsys, edit, field, tiny_map_suite):
    """Exit 2, one line naming the file, the [map] table and the field, and no folder."""
    key = field.split("\n")[-1].split(" = ")[0]
    suite = _suite(tmp_path, tiny_map_suite.replace(edit, field))
    out = tmp_path / "results"
    code = main(["run", "--quiet", str(suite), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_BAD_INPUT
    assert len(err) == 1 and "[map]" in err[0] and key in err[0], err
    assert not out.exists()


def test_wall_time_budget_ends_the_study_in_status_budget(tmp_path, capsys, tiny_map_suite):
    """A budget far below one chunk's cost: the study is stored with status "budget", every
    cell not computed is class "not finished" (record status "budget", no amplitude), the
    run exits 1 -- no NaN standing in for a result."""
    from crossval.postflutter.maps import UNFINISHED
    from crossval.results import load_results
    text = tiny_map_suite.replace("n = 3", "n = 3\nmax_wall_time = 1e-6").replace(
        "mujoco = true", "mujoco = false")
    text = text.replace("engine_cells = 2", "engine_cells = 0")
    suite = _suite(tmp_path, text)
    code = main(["run", "--quiet", str(suite), "--out", str(tmp_path / "r"), "--jobs", "1"])
    assert code == EXIT_CHECK_FAILED
    res = load_results(tmp_path / "r")
    study = res.studies["map"]
    assert study.status == "budget" and "not finished" in study.message
    grid = study.grid(res, "load-amplitude", "exact")
    assert (grid.klass == UNFINISHED).all() and np.isnan(grid.amp).all()
    rows = (tmp_path / "r" / "map" / "load-amplitude" / "exact.csv").read_text().splitlines()
    assert all(",budget," in r for r in rows[1:])
    assert json.loads((tmp_path / "r" / "run.json").read_text())["studies"]["map"]["status"] \
        == "budget"


def test_step_budget_leaves_cells_unfinished(tmp_path):
    """max_steps = 5 accepted steps cannot cover 4 s (the column's period is ~1 s and DOP853
    at rtol 1e-9 takes tens of steps per period): every cell ends in status "budget", class
    "not finished", with the time it stopped; the budget is part of the cells' keys."""
    from crossval.postflutter.maps import UNFINISHED, MapSpec, run_map
    spec = MapSpec("load-amplitude", "exact", n=2, t_end=4.0)
    r = run_map(spec, tmp_path, max_steps=5)
    assert (r.klass == UNFINISHED).all()
    assert all(row["status"] == "budget" and 0 < row["t_fail"] < 4.0 for row in r.rows)
    again = run_map(spec, tmp_path)                       # default budget: other keys
    assert again.n_computed == 4 and (again.klass != UNFINISHED).all()


def test_mujoco_step_budget_and_deadline(tmp_path):
    """MuJoCo cells: 100 RK4 steps of 1e-2 s stop every finite cell at t = 1 s in status
    "budget"; a deadline already passed computes nothing and caches nothing."""
    import time

    from crossval.postflutter.engine_map import run_engine_map
    from crossval.postflutter.maps import UNFINISHED, MapSpec
    spec = MapSpec("load-amplitude", "exact", n=2, t_end=4.0)
    r = run_engine_map(spec, tmp_path / "a", max_steps=100)
    assert (r.klass == UNFINISHED).all() and {row["t_fail"] for row in r.rows} == {1.0}
    late = run_engine_map(spec, tmp_path / "b", deadline=time.perf_counter() - 1.0)
    assert late.status == "budget" and late.n_computed == 0 and (late.klass == UNFINISHED).all()
    assert not (tmp_path / "b" / "cells").exists()


def _report(root, capsys):
    code = main(["report", str(root)])
    return code, capsys.readouterr().err.strip().splitlines()


def test_tampered_cell_is_one_line_naming_file_and_field(tiny, tmp_path, capsys):
    root, _ = tiny
    copy = tmp_path / "results"
    shutil.copytree(root, copy)
    table = copy / "map" / "load-amplitude" / "exact.csv"
    lines = table.read_text().splitlines()
    cols = lines[0].split(",")
    row = lines[3].split(",")
    row[cols.index("amp_q1")] = "abc"
    lines[3] = ",".join(row)
    table.write_text("\n".join(lines) + "\n")
    code, err = _report(copy, capsys)
    assert code == EXIT_BAD_INPUT and len(err) == 1
    assert "exact.csv" in err[0] and "row 4" in err[0] and "amp_q1" in err[0], err


def test_edited_but_valid_cell_is_caught_by_the_seal(tiny, tmp_path, capsys):
    root, _ = tiny
    copy = tmp_path / "results"
    shutil.copytree(root, copy)
    table = copy / "map" / "load-amplitude" / "mujoco.csv"
    lines = table.read_text().splitlines()
    cols = lines[0].split(",")
    row = lines[2].split(",")
    row[cols.index("amp_q1")] = repr(float(row[cols.index("amp_q1")]) * 1.01)
    lines[2] = ",".join(row)
    table.write_text("\n".join(lines) + "\n")
    code, err = _report(copy, capsys)
    assert code == EXIT_BAD_INPUT and len(err) == 1
    assert "mujoco.csv" in err[0] and "sha256" in err[0], err


@pytest.mark.parametrize("flag, value", [("--max-steps", "0"), ("--max-steps", "-3"),
                                         ("--max-steps", "10000000000000"),
                                         ("--max-steps", "abc"), ("--max-wall-time", "0"),
                                         ("--max-wall-time", "-1"), ("--max-wall-time", "nan"),
                                         ("--max-wall-time", "inf"), ("--max-wall-time", "1e99")])
def test_map_command_refuses_bad_budgets(tmp_path, capsys, flag, value):
    out = tmp_path / "m"
    code = main(["map", "--n", "3", "--out", str(out), flag, value])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_BAD_INPUT and len(err) == 1 and flag in err[0], err
    assert not out.exists()


def test_map_command_budgets_end_in_status_budget_and_progress_goes_to_stderr(tmp_path, capsys):
    """The step budget (3 accepted steps cannot cover 4 s) and the wall-time budget (spent
    before the first chunk) both end the command with exit 1 and the cells 'not finished';
    progress (done/total and the time) is a line on stderr, nothing with --quiet, and never
    on stdout."""
    out = tmp_path / "m"
    base = ["map", "--n", "3", "--t-end", "4", "--model", "exact", "--out", str(out), "--json"]
    assert main(base + ["--max-steps", "3"]) == EXIT_CHECK_FAILED
    cap = capsys.readouterr()
    summary = json.loads(cap.out)
    assert summary["status"] == "budget" and "step budget" in summary["maps"]["exact"]["message"]
    assert "map load-amplitude exact: 9/9 cells (100 %)" in cap.err
    assert main(base + ["--max-wall-time", "1e-9", "--quiet"]) == EXIT_CHECK_FAILED
    cap = capsys.readouterr()
    assert cap.err == ""
    m = json.loads(cap.out)["maps"]["exact"]
    assert m["computed"] == 0 and "wall-time budget" in m["message"]
    assert main(base + ["--quiet"]) == EXIT_OK                 # the default budgets: finished
    assert json.loads(capsys.readouterr().out)["status"] == "ok"


def test_map_command_writes_by_default_outside_every_suite_folder(tmp_path, monkeypatch, capsys):
    """Without --out the maps go to reports/_scratch-map/PLANE: a folder git ignores and no
    shipped suite's results folder (reports/<suite>). A wall-time budget already spent
    computes no cell, so only the folder is at stake here."""
    import fnmatch

    from crossval.cli.map import DEFAULT_OUT
    from crossval.suite import SUITES_DIR
    top = Path(DEFAULT_OUT)
    assert top.parts[0] == "reports" and top.parts[1] not in {p.stem for p in
                                                              SUITES_DIR.glob("*.toml")}
    ignored = [line.strip() for line in (REPO / ".gitignore").read_text().splitlines()]
    assert any(fnmatch.fnmatch(f"{DEFAULT_OUT}/", pat) for pat in ignored), ignored
    monkeypatch.chdir(tmp_path)
    argv = ["map", "--n", "2", "--t-end", "4", "--model", "exact", "--quiet",
            "--plane", "load-gamma", "--max-wall-time", "1e-9"]
    assert main(argv) == EXIT_CHECK_FAILED                   # budget spent: nothing computed
    capsys.readouterr()
    assert (tmp_path / DEFAULT_OUT / "load-gamma" / "map.json").is_file()
    assert sorted(p.name for p in (tmp_path / "reports").iterdir()) == [top.name]


def test_map_command_refuses_an_out_inside_a_suite_folder(tmp_path, monkeypatch, capsys):
    """A folder holding a suite's results (owner.json) is that suite's: --out inside it is
    refused before any cell runs -- exit 2, one line naming --out and the suite."""
    import json as json_
    monkeypatch.chdir(tmp_path)
    suite_dir = tmp_path / "reports" / "maps"
    suite_dir.mkdir(parents=True)
    (suite_dir / "owner.json").write_text(json_.dumps({"suite": "maps"}))
    code = main(["map", "--n", "2", "--out", "reports/maps/load-amplitude"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_BAD_INPUT and len(err) == 1, err
    assert "--out reports/maps/load-amplitude: inside the results folder reports/maps of " \
        "suite 'maps'" in err[0], err
    assert sorted(p.name for p in suite_dir.iterdir()) == ["owner.json"]


def test_a_cell_runs_no_code_left_out_of_its_fingerprint():
    """The cells' code fingerprint leaves out reference/ files a two-bar cell never runs
    (``maps.NOT_IN_CELLS``): a cell of every mapped model, run under a profiler after every
    module is imported, calls no Python function defined in them."""
    import sys

    from crossval.postflutter import maps
    from crossval.postflutter.cells import _ROOT, late_grid
    spec = maps.MapSpec("load-amplitude", "exact", n=2, t_end=2.0)
    params, y0 = spec.cell_inputs(1.2, 0.1)
    items = [(m, [params], np.array([y0]), late_grid(2.0, 0.05), 1e-9, 1e-11, 1, 10**6)
             for m in ("exact", "paper", "consistent")]
    maps.measure_chunk_budget(items[0])                   # imports and compiles first
    called = set()

    def profile(frame, event, arg):
        if event == "call":
            called.add(frame.f_code.co_filename)
    sys.setprofile(profile)
    try:
        for item in items:
            maps.measure_chunk_budget(item)
    finally:
        sys.setprofile(None)
    left_out = [str(_ROOT / p) for p in maps.NOT_IN_CELLS]
    assert any(f.startswith(str(_ROOT / "reference")) for f in called)     # it did run them
    assert not [f for f in called if f.startswith(tuple(left_out))]


def test_ladder_at_a_cell_where_exact_escapes_is_a_record_without_exact_amplitude():
    """At f = 3, gamma = 0.25 (load-gamma plane, beyond the upper flutter boundary) exact
    swings over within a few seconds: the ladder row has no exact amplitude to compare with
    (None, not a crash and not NaN), and the typed Ladder takes it."""
    from crossval.postflutter.study import step_ladder
    from crossval.serialize import jsonable
    from crossval.studies.maps import Ladder
    doc = step_ladder("mujoco", 0.0, 0.0, [1e-2], 4.0, ("load-gamma", 3.0, 0.25))
    lad = Ladder.from_dict(jsonable(doc))
    assert lad.rows[0].exact_amp_q1 is None and lad.rows[0].rel_err_q1 is None
