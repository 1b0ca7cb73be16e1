"""The ``[postflutter]`` suite study: validated config, typed sealed result, a report that
renders the store only.

Theory, stated before it is measured: the undamped column is reversible and preserves
phase volume, so beyond flutter it has no attractor; its motion is bounded, modulated and
recurrent -- it keeps coming back near its initial state. So at one load the lower band
edge of the late-window motion of q1 keeps the memory of each run's own a0 (the envelope
period at 1.05 F_fl is ~6 s: returns fall into a 10-s window), the bands of runs from
a0 = 0.01 and 0.05 rad differ, and the attracting test says "not attracting".
"""

from __future__ import annotations

import json
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest

TINY = """\
name = "tiny-postflutter"
[defaults]
simulators = ["exact"]
t_end = 0.2
dt_out = 0.01
params = { m = 1.0, L = 1.0, k = 100.0, g = 9.81 }
[[case]]
name = "ref"
q0 = [0.01, 0.01]
params = { F = 100.0 }
[postflutter]
load_ratios = [1.05, 1.1]
g = [9.81]
amplitudes = [0.01, 0.05]
engine_a0 = 0.01
t_end = 20.0
models = ["exact", "paper"]
engines = ["mujoco"]
portraits = [[1.05, 0.01]]
[[postflutter.ladders]]
engine = "mujoco"
load_ratio = 1.05
steps = [2e-3, 1e-3]
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny suite run once (serially) into a fresh results folder; (folder, outcome)."""
    from crossval.runner import run_suite
    from crossval.suite import load_suite
    d = tmp_path_factory.mktemp("pf")
    (d / "suite.toml").write_text(TINY)
    out = d / "results"
    outcome = run_suite(load_suite(d / "suite.toml"), out, jobs=1, progress=False)
    assert outcome.failed_studies == [], outcome.studies
    return out, outcome


# -- the config: one line, exit 2, nothing run -------------------------------------------------
@pytest.mark.parametrize("old, new, field", [
    ("t_end = 20.0", "t_end = -1.0", "t_end"),
    ("load_ratios = [1.05, 1.1]", "load_ratios = [0.9]", "load_ratios"),
    ("amplitudes = [0.01, 0.05]", "amplitudes = [0.01, 2.0]", "amplitudes"),
    ("portraits = [[1.05, 0.01]]", "portraits = [[1.2, 0.01]]", "portraits"),
    ("engine_a0 = 0.01", "engine_a0 = 0.01\nwindow = [15.0, 30.0]", "window"),
    ("engines = [\"mujoco\"]", "engines = [\"nope\"]", "engines"),
    ("engine_a0 = 0.01", "engine_a0 = 0.01\nbogus = 1", "bogus"),
    ("engine = \"mujoco\"", "engine = \"nope\"", "ladders.engine"),
    ("steps = [2e-3, 1e-3]", "steps = [2e-3, -1e-3]", "ladders.steps"),
    ("steps = [2e-3, 1e-3]", "steps = [2e-3]\nstep = 1", "ladders"),
])
def test_a_bad_config_is_one_line_exit_2_before_anything_runs(tmp_path, capsys, old, new,
                                                               field, monkeypatch):
    from crossval import cases
    from crossval.cli import main
    from crossval.studies import postflutter as pf
    assert old in TINY
    suite = tmp_path / "bad.toml"
    suite.write_text(TINY.replace(old, new))

    def boom(*a, **k):
        raise AssertionError("ran")
    monkeypatch.setattr(pf, "run", boom)
    monkeypatch.setattr(cases, "run_case", boom)
    out = tmp_path / "out"
    assert main(["run", str(suite), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"'{field}'" in err and "[postflutter]" in err, err
    assert not out.exists()


# -- the stored, typed result ------------------------------------------------------------------
def test_the_result_is_typed_sealed_and_round_trips(tiny):
    from crossval.records import RecordError
    from crossval.results import load_results
    from crossval.studies.postflutter import PORTRAITS_FILE, RUNS_FILE, PostflutterStudy
    out, _ = tiny
    res = load_results(out)
    study = res.studies["postflutter"]
    assert isinstance(study, PostflutterStudy)
    stored = json.loads((out / "postflutter.json").read_text())
    assert PostflutterStudy.from_dict(stored) == study
    assert PostflutterStudy.from_dict(json.loads(json.dumps(study.as_dict()))) == study
    with pytest.raises(RecordError, match=r"runs\[0\].*unexpected field.*'extra'"):
        PostflutterStudy.from_dict({**stored, "runs": [{**stored["runs"][0], "extra": 1}]})
    # the side files are sealed: listed with their sha256 in run.json's manifest
    files = json.loads((out / "run.json").read_text())["files"]
    for rel in (PORTRAITS_FILE, RUNS_FILE):
        assert f"postflutter/{rel}" in files and (out / "postflutter" / rel).is_file()
    # the grid is the suite's; models x g x loads x amplitudes + engines x g x loads runs
    assert study.grid.load_ratios == (1.05, 1.1) and study.grid.window == (10.0, 20.0)
    kinds = [r.kind for r in study.runs]
    assert kinds.count("model") == 2 * 1 * 2 * 2 and kinds.count("engine") == 1 * 1 * 2
    assert [r.step for r in study.ladders[0].rows] == [2e-3, 1e-3]


def test_a_tampered_side_file_is_refused_with_its_name(tiny, tmp_path):
    from crossval.results import load_results
    from crossval.validate import StoredFileError
    out = tmp_path / "copy"
    shutil.copytree(tiny[0], out)
    p = out / "postflutter" / "portraits.npz"
    good = p.read_bytes()
    p.write_bytes(good[:-10])
    with pytest.raises(StoredFileError, match="portraits.npz"):
        load_results(out)                                  # the side files' schema check
    p.write_bytes(good)
    res = load_results(out)
    p.write_bytes(good[:-1] + bytes([good[-1] ^ 1]))       # one bit: the manifest's sha256
    with pytest.raises(StoredFileError, match="portraits.npz.*sha256"):
        res.study_file("postflutter", "portraits.npz")


def test_recurrence_not_attraction_beyond_flutter(tiny):
    """The prediction of the module docstring, measured by the stored study."""
    from crossval.results import load_results
    study = load_results(tiny[0]).studies["postflutter"]
    for model in ("exact", "paper"):
        t = study.attracting[f"{model} g=9.81 F/F_fl=1.05"]
        assert not t.attracting and t.spread_low > t.tol
        # the lower edge keeps the memory of a0: each run's lowest peak lies nearer its own
        # a0 than any other run's (log distance; the a0 are 5x apart). How near depends on
        # how many returns of the quasi-periodic motion the window holds (two in 10 s here,
        # ~20 in the committed 100-s window, where it is within 1e-4)
        a0s = np.log(study.grid.amplitudes)
        for low, own in zip(np.log(t.lows), a0s):
            assert np.argmin(np.abs(a0s - low)) == list(a0s).index(own), (t.lows, a0s)


def test_a_cached_rerun_recomputes_nothing(tiny):
    from crossval.runner import run_suite
    from crossval.suite import load_suite
    out, first = tiny
    before = (out / "postflutter.json").read_bytes()
    again = run_suite(load_suite(out.parent / "suite.toml"), out, jobs=1, progress=False)
    assert "postflutter" in again.cached or "[postflutter]" in again.cached, again.cached
    assert (out / "postflutter.json").read_bytes() == before


# -- the report renders the store, and only the store -----------------------------------------
def _no_study_code(monkeypatch):
    """Every function that computes the study raises: the report may only read."""
    from crossval.postflutter import golden, measures, study
    from crossval.studies import postflutter as pf

    def boom(*a, **k):
        raise AssertionError("the report computed")
    for mod, names in ((study, ("analytic_rows", "engine_rows", "run_pool", "ladder_doc",
                                "step_ladder", "summarize")), (pf, ("run",)),
                       (golden, ("compute",)), (measures, ("poincare_section",))):
        for n in names:
            monkeypatch.setattr(mod, n, boom)


def test_the_section_renders_from_the_store_only(tiny, monkeypatch, opened_files):
    from crossval import report
    from crossval.postflutter import plots
    from crossval.report import render
    from crossval.results import load_results
    from crossval.studies.postflutter import portrait_arrays
    out, _ = tiny
    drawn = {"curves": [], "portraits": []}
    monkeypatch.setattr(plots, "amplitude_vs_load",
                        lambda c, *a, **k: drawn["curves"].append(c) or _figure())
    monkeypatch.setattr(plots, "portraits",
                        lambda r, *a, **k: drawn["portraits"].append(r) or _figure())
    monkeypatch.setattr(report, "SECTIONS", [s for s in report.SECTIONS
                                             if s.id in ("postflutter", "answer")])
    _no_study_code(monkeypatch)
    res = load_results(out)
    with opened_files() as opened:
        page, md = render(res)
    root = str(out.resolve())
    assert [p for p in opened if p.startswith(str(out.parent.resolve())) and
            not p.startswith(root)] == []
    study = res.studies["postflutter"]
    assert "Beyond flutter: long runs" in page
    assert "engine mujoco vs exact over loads and g: compared 2 of 2 runs" in md
    assert "ladder mujoco at F = 1.05 F_fl, g = 9.81 m/s²" in md
    # the curves drawn are the stored amplitudes, per simulator (the models at a0 = 0.01)
    (curves,) = drawn["curves"]
    assert set(curves) == {"exact", "paper", "mujoco"}
    for sim, (dF, A, err) in curves.items():
        runs = sorted((r for r in study.runs if r.simulator == sim and r.a0 == 0.01),
                      key=lambda r: r.dF)
        assert list(A) == [r.amp_q1 for r in runs] and list(dF) == [r.dF for r in runs]
        assert (err is None) == (sim != "mujoco")
    # the portraits drawn are the stored arrays, Poincare sections included
    (runs,) = drawn["portraits"]
    npz = res.study_file("postflutter", "portraits.npz")
    for p in study.portraits:
        t, y, sec = portrait_arrays(npz, p)
        _, t2, y2, sec2 = runs[p.model]
        assert np.array_equal(t, t2) and np.array_equal(y, y2) and np.array_equal(sec, sec2)


def test_a_suite_without_the_study_shows_no_section(tmp_path, run_suite_in):
    from crossval.report.sections import SECTIONS
    from crossval.results import load_results
    text = TINY[:TINY.index("[postflutter]")]
    res = load_results(run_suite_in(tmp_path, textwrap.dedent(text)))
    (sec,) = [s for s in SECTIONS if s.id == "postflutter"]
    assert not sec.shown(res) and "postflutter" not in res.studies


def _figure():
    from matplotlib.figure import Figure
    return Figure()


def test_the_golden_figures_are_read_from_the_stored_study(tiny, tmp_path):
    from crossval.golden import GoldenFileError
    from crossval.postflutter.golden import stored_figures
    with pytest.raises(GoldenFileError, match="golden = true"):
        stored_figures(tiny[0])       # the tiny suite did not ask for them
    assert Path(tiny[0]).is_dir()


@pytest.mark.slow
def test_the_engine_pool_does_not_change_any_result():
    """Every engine run is an independent task (same inputs, same code, no shared state), so
    over two worker processes the study must store the same records, bit for bit, but for
    the wall times."""
    import tomllib

    from crossval.studies.postflutter import PostflutterConfig, run
    from models.column import DEFAULT_COLUMN
    table = tomllib.loads(TINY)["postflutter"]
    one, two = (run(DEFAULT_COLUMN, PostflutterConfig(**{**table, "jobs": j})) for j in (1, 2))
    assert one.runs == two.runs and one.engine_error_bars == two.engine_error_bars
    strip = [[{k: v for k, v in r.as_dict().items() if k != "wall_s"} for r in lad.rows]
             for lad in (one.ladders[0], two.ladders[0])]
    assert strip[0] == strip[1]
