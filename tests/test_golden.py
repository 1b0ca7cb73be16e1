"""Regression tests of truncation accuracy: fresh runs against the golden file
``tests/golden/truncation_golden.json``, through the engines, and proof that the tests bite.

The golden file is written only by ``crossval golden --update`` (``crossval.golden``); these
tests never rewrite it (checked by ``golden_file_untouched``). Every tolerance used here is the
golden file's own, stored beside each figure with its reason (integration contribution measured
at update time, engine error bars 5 %, ...; see ``crossval.golden_tolerances.assign_tolerances``).

Default run (~30 s on the shared 2-core box): every analytic figure (suite cases, fitted orders,
error budget, validity amplitudes, stability loads), the cheapest engine (exudyn-tree: ms per
simulated second) with its through-the-engine check, the mutation tests and the CLI.
``-m slow``: the exudyn and pybullet figures and their mutations (1-3 s per 10 s run each).
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
from pathlib import Path

import pytest

from crossval import golden as G
from crossval.cli import main as cli_main
from models.engines import get_engine
from models.engines.base import Engine
import reference.models.paper as paper_model

ANALYTIC = ("exact", "paper", "consistent", "linear")
FAST_ENGINE = "exudyn-tree"
SLOW_ENGINES = tuple(e for e in G.ENGINES_CHECKED if e != FAST_ENGINE)
RESULTS_DIR = Path(__file__).resolve().parents[1] / "reports" / G.SUITE

#: spec list at collection time (loads the suite and the study config; integrates nothing)
SPECS = G.golden_specs()
DEFAULT_SPECS = G.select_specs(SPECS, allowed=ANALYTIC + (FAST_ENGINE,))
SLOW_SPECS = [s for s in SPECS if s not in DEFAULT_SPECS]

#: the paper-model figures recomputed under each mutation: every study figure (sweep, budget,
#: validity), the canonical case (g on), a g = 0 case (where the follower cubic and the
#: inertia terms lead the error) and the through-the-engine figure of exudyn-tree
MUTATION_CASES = (G.CANONICAL_CASE, "a050_f050_g0")
MUTATION_SPECS = [s for s in G.select_specs(SPECS, allowed=ANALYTIC + (FAST_ENGINE,),
                                            touching={"paper"})
                  if s.group != "suite" or s.case in MUTATION_CASES]

#: coefficients of Eq. (41) changed in-process (reference.models.paper reads them at call
#: time; the numba batch path compiles their current values in). Each must move at least the
#: canonical paper-vs-exact figure CANONICAL_PAPER (measured: by 23 % to 191 % of itself, i.e.
#: >= 1.9e5 x its tolerance; 27-29 of the 30 paper figures move)
PAPER_MUTATIONS = [
    ("FOLLOWER_CUBE", 1.0 / 5.0),   # q1^3/6 - q2^3/6 of F1^nc (Eq. 29) -> /5
    ("GYRO", 0.0),                  # the gyroscopic entries +-q'(q1 - q2) of [C] (Eq. 36) removed
    ("INERTIA_HALF", 1.0 / 3.0),    # 1 - (q1 - q2)^2/2 of M12 (Eq. 32) -> /3
    ("FOLLOWER_MIXED", 0.4),        # q1 q2^2/2 - q2 q1^2/2 of F1^nc (Eq. 29): 1/2 -> 0.4
]
CANONICAL_PAPER = f"suite/{G.CANONICAL_CASE}/max_err/paper~exact"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module", autouse=True)
def golden_file_untouched(golden_file):
    """The tests never rewrite the golden file: its bytes are the same after the module."""
    before = _sha256(golden_file) if golden_file.is_file() else None
    yield
    after = _sha256(golden_file) if golden_file.is_file() else None
    assert before == after, f"{golden_file} was modified by the tests"


@pytest.fixture(scope="module")
def golden(golden_file) -> dict:
    try:
        return G.load_golden(golden_file)
    except G.GoldenFileError as exc:
        pytest.fail(str(exc))


#: simulators that no coefficient of reference.models.paper reaches (the exact model is built
#: on the base class and the chain's exact terms, the engine on models/engines; neither
#: imports the paper module): their runs are the same with and without a paper mutation, so
#: the mutation tests take them from the default run instead of integrating them again
PAPER_FREE = ("exact", FAST_ENGINE)
_PAPER_FREE_RUNS: dict[tuple, object] = {}


@contextlib.contextmanager
def paper_free_runs_shared():
    """Within the block, ``crossval.simulators.simulate`` of a PAPER_FREE simulator is run
    once per (name, column, state, settings) for the module; the others run as always."""
    import crossval.simulators as sims
    real = sims.simulate

    def simulate(name, params, state0, settings, **engine_options):
        if name not in PAPER_FREE or engine_options:
            return real(name, params, state0, settings, **engine_options)
        key = (name, params, state0, settings)
        if key not in _PAPER_FREE_RUNS:
            _PAPER_FREE_RUNS[key] = real(name, params, state0, settings)
        return _PAPER_FREE_RUNS[key]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sims, "simulate", simulate)
        yield


@pytest.fixture(scope="module")
def fresh_default() -> G.Fresh:
    """Every figure of the default run, computed once per module (~10 s)."""
    with paper_free_runs_shared():
        return G.compute_figures(DEFAULT_SPECS)


@pytest.fixture(scope="module")
def fresh_slow() -> G.Fresh:
    return G.compute_figures(SLOW_SPECS)


def _assert_checks_pass(checks: list[G.FigureCheck]) -> None:
    """The one assert helper: every check passed, else the messages of those that moved."""
    moved = [c.message for c in checks if not c.passed]
    assert not moved, "\n".join(moved)


# -- the golden file itself ---------------------------------------------------------------
def test_golden_file_holds_every_figure_with_tolerance_and_reason(golden):
    ids = [f["figure"] for f in golden["figures"]]
    assert len(ids) == len(set(ids)), "duplicate figure ids in the golden file"
    spec_ids = {s.id for s in SPECS}
    assert set(ids) == spec_ids, (
        f"golden file and crossval.golden.golden_specs() differ: missing from the file "
        f"{sorted(spec_ids - set(ids))}, not in the specs {sorted(set(ids) - spec_ids)} "
        f"(regenerate deliberately: crossval golden --update)")
    for f in golden["figures"]:
        assert f["rel"] >= 0 and f["abs"] >= 0 and (f["rel"] > 0 or f["abs"] > 0), f["figure"]
        assert len(f["reason"]) > 40, f"{f['figure']}: tolerance without a reason"
        assert "value" in f and f["details"]["case"] and f["details"]["description"], f["figure"]
    prov = golden["provenance"]
    assert prov["created"] and prov["versions"]["scipy"] and prov["versions"]["exudyn"]


def test_comparison_rule_is_abs_plus_rel_and_null_stays_null():
    # abs + rel |golden|: 1e-3 + 1e-2 * 2 = 0.021 allowed around 2
    assert G.within(2.0, 2.0209, rel=1e-2, abs_=1e-3)
    assert not G.within(2.0, 2.0211, rel=1e-2, abs_=1e-3)
    assert not G.within(2.0, 1.9789, rel=1e-2, abs_=1e-3)
    assert G.within(None, None, rel=0.0, abs_=0.0)
    assert not G.within(None, 0.1, rel=1.0, abs_=1.0)
    assert not G.within(0.1, None, rel=1.0, abs_=1.0)
    assert not G.within(0.1, float("nan"), rel=1.0, abs_=1.0)


# -- fresh runs against the golden file ------------------------------------------------------
def _param(spec: G.FigureSpec):
    marks = [pytest.mark.slow] if spec in SLOW_SPECS else []
    return pytest.param(spec, id=spec.id, marks=marks)


@pytest.mark.parametrize("spec", [_param(s) for s in SPECS])
def test_figure_matches_golden(spec, golden, request):
    fresh = request.getfixturevalue("fresh_slow" if spec in SLOW_SPECS else "fresh_default")
    checks = G.compare_figures(golden, fresh.values, fresh.details, ids=[spec.id])
    assert len(checks) == 1 and checks[0].id == spec.id
    _assert_checks_pass(checks)


def _through(engine: str, golden: dict, fresh: G.Fresh):
    # engine-vs-paper error equals exact-vs-paper error within the engine's own error bar:
    # checked with the GOLDEN error bar and truncation error (crossval.golden.engine_through_checks)
    checks = G.engine_through_checks(golden, fresh.values)
    mine = [c for c in checks if c.id == f"through/{G.CANONICAL_CASE}/{engine}"]
    assert len(mine) == 1, [c.id for c in checks]
    _assert_checks_pass(mine)
    # and on the fresh runs themselves, all three errors on the same common grid: the max norm
    # obeys |err(E, paper) - err(exact, paper)| <= err(E, exact) up to round-off (1e-15 rad);
    # a failure means the three comparisons were not made on the same grid or span
    pe = fresh.values[f"suite/{G.CANONICAL_CASE}/max_err/paper~{engine}"]
    px = fresh.values[CANONICAL_PAPER]
    ee = fresh.values[f"suite/{G.CANONICAL_CASE}/max_err/{engine}~exact"]
    assert abs(pe - px) <= ee + 1e-15, (
        f"{engine}, case {G.CANONICAL_CASE}: |err(paper, {engine}) {pe:.10g} - err(paper, exact) "
        f"{px:.10g}| = {abs(pe - px):.3g} > err({engine}, exact) = {ee:.3g} on the same grid")


def test_through_the_fast_engine(golden, fresh_default):
    _through(FAST_ENGINE, golden, fresh_default)


@pytest.mark.slow
@pytest.mark.parametrize("engine", SLOW_ENGINES)
def test_through_the_slow_engines(engine, golden, fresh_slow, fresh_default):
    fresh = G.Fresh({**fresh_default.values, **fresh_slow.values})
    _through(engine, golden, fresh)


# -- mutation proof: the tests bite -------------------------------------------------------------
def _assert_moved(checks: list[G.FigureCheck], must_move: str, mutation: str) -> None:
    moved = [c for c in checks if not c.passed]
    assert moved, f"{mutation}: no regression figure moved beyond its tolerance"
    assert must_move in {c.id for c in moved}, (
        f"{mutation}: {must_move} did not move; moved: {[c.id for c in moved]}")
    for c in moved:  # each failure names the figure, the case, the golden and the new value
        assert c.id in c.message and f"case {c.case}" in c.message, c.message
        assert f"golden {G.fmt_figure(c.golden)}" in c.message and G.fmt_figure(c.new) in c.message, c.message


def test_unmutated_mutation_set_passes(golden, fresh_default):
    # the control of the mutation tests: the same figures, unmutated, are within tolerance
    _assert_checks_pass(G.compare_figures(golden, fresh_default.values, fresh_default.details,
                                          ids=[s.id for s in MUTATION_SPECS]))


# in the group of the module's fixture users (tests/conftest.py): the runs they share with the
# default figures (PAPER_FREE) are then integrated once in a parallel run too
@pytest.mark.xdist_group("tests/test_golden.py")
@pytest.mark.parametrize("name,value", PAPER_MUTATIONS, ids=[m[0] for m in PAPER_MUTATIONS])
def test_mutated_paper_coefficient_is_caught(name, value, golden, monkeypatch):
    assert getattr(paper_model, name) != value
    monkeypatch.setattr(paper_model, name, value)
    with paper_free_runs_shared():
        fresh = G.compute_figures(MUTATION_SPECS)
    checks = G.compare_figures(golden, fresh.values, fresh.details)
    _assert_moved(checks, CANONICAL_PAPER, f"paper.{name} -> {value:g}")
    # the through-the-engine check sees it too: err(paper, engine) left err(paper, exact)
    through = G.engine_through_checks(golden, fresh.values)
    assert through and not any(c.passed for c in through), [c.message for c in through]


def _dead_load_engine(monkeypatch, engine: str) -> None:
    """Make ``engine``'s default tip load a dead load (fixed direction) in-process."""
    cls = get_engine(engine)
    monkeypatch.setattr(cls, "__init__",
                        lambda self, tip_load="dead": Engine.__init__(self, tip_load))
    assert cls().tip_load == "dead"


def _check_dead_load(engine: str, golden: dict, monkeypatch) -> None:
    _dead_load_engine(monkeypatch, engine)
    fresh = G.compute_figures(G.select_specs(SPECS, touching={engine}))
    checks = G.compare_figures(golden, fresh.values, fresh.details)
    must = f"suite/{G.CANONICAL_CASE}/max_err/{engine}~exact"
    moved = [c for c in checks if not c.passed]
    assert must in {c.id for c in moved}, f"dead tip load of {engine}: {must} did not move"
    for c in moved:
        assert c.id in c.message and f"case {c.case}" in c.message, c.message
        assert f"golden {G.fmt_figure(c.golden)}" in c.message, c.message
    through = G.engine_through_checks(golden, fresh.values)
    assert through and not through[0].passed, [c.message for c in through]


def test_dead_tip_load_of_the_fast_engine_is_caught(golden, monkeypatch):
    _check_dead_load(FAST_ENGINE, golden, monkeypatch)


@pytest.mark.slow
@pytest.mark.parametrize("engine", SLOW_ENGINES)
def test_dead_tip_load_of_the_slow_engines_is_caught(engine, golden, monkeypatch):
    _check_dead_load(engine, golden, monkeypatch)


# -- the suite's stored results ------------------------------------------------------------------
def test_stored_suite_results_agree_with_golden(golden):
    if not (RESULTS_DIR / "metrics.csv").is_file():
        pytest.skip(f"{RESULTS_DIR / 'metrics.csv'} absent: the stored results of `crossval run` "
                    "are committed with the project; nothing to compare yet")
    values, details, notes = G.stored_values(RESULTS_DIR, golden)
    run_json = RESULTS_DIR / "run.json"
    stored_sha = (json.loads(run_json.read_text()).get("suite", {}).get("sha256")
                  if run_json.is_file() else None)
    same_suite = stored_sha == golden["sources"]["suite_sha256"]
    missing = [n for n in notes if "no metrics.csv row" in n]
    # a stored run of the golden file's own suite must hold every figure; a run of an older
    # suite (before simulators were added to it; until reports/default is regenerated) lacks
    # theirs, and the figures it does hold are compared
    assert not missing or not same_suite, ("golden suite figures without a stored counterpart:\n"
                                           + "\n".join(missing))
    checks = G.compare_figures(golden, values, details, source="stored")
    if not same_suite:
        checks = [c for c in checks if c.id in values]
    assert any(c.id.startswith("suite/") for c in checks)
    suite_note = ""
    if not same_suite:
        suite_note = (f" (NOTE: the stored run used suite sha256 {stored_sha}, the golden file "
                      f"{golden['sources']['suite_sha256']})")
    moved = [c.message + suite_note for c in checks if not c.passed]
    assert not moved, "\n".join(moved)


# -- the command ---------------------------------------------------------------------------------
def _patched_compute(monkeypatch, fresh: G.Fresh) -> None:
    """``crossval golden`` with the module's fresh figures instead of a recomputation; the
    probe is the same figures (zero integration contribution: the tolerance floors apply)."""
    monkeypatch.setattr(G, "compute_figures",
                        lambda specs=None, probe=False: G.Fresh(dict(fresh.values),
                                                                dict(fresh.details)))


def test_cli_golden_passes_and_then_reports_a_moved_figure(tmp_path, monkeypatch, capsys,
                                                           golden, fresh_default):
    _patched_compute(monkeypatch, fresh_default)
    path = tmp_path / "golden.json"
    path.write_text(json.dumps(golden))
    assert cli_main(["golden", "--golden", str(path)]) == 0
    assert "PASSED" in capsys.readouterr().out
    doc = copy.deepcopy(golden)
    entry = next(f for f in doc["figures"] if f["figure"] == CANONICAL_PAPER)
    entry["value"] *= 1.001  # 1e-3 relative: ~800 x this figure's tolerance (1.2e-6 rel.)
    path.write_text(json.dumps(doc))
    assert cli_main(["golden", "--golden", str(path)]) == 1
    out = capsys.readouterr().out
    d = entry["details"]
    assert f"MOVED {d['description']} [case {d['case']}] ({CANONICAL_PAPER})" in out
    assert G.fmt_figure(entry["value"]) in out and G.fmt_figure(fresh_default.values[CANONICAL_PAPER]) in out
    assert "FAILED" in out


def test_cli_golden_update_rewrites_only_the_given_file(tmp_path, monkeypatch, capsys, golden,
                                                        fresh_default):
    _patched_compute(monkeypatch, fresh_default)
    path = tmp_path / "golden.json"
    doc = copy.deepcopy(golden)
    entry = next(f for f in doc["figures"] if f["figure"] == CANONICAL_PAPER)
    entry["value"] *= 1.001  # moved by ~800 x its tolerance: must be listed as moved
    path.write_text(json.dumps(doc))
    assert cli_main(["golden", "--update", "--golden", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"rewrote {path}" in out and f"MOVED {entry['details']['description']}" in out
    new = G.load_golden(path)
    value = next(f["value"] for f in new["figures"] if f["figure"] == CANONICAL_PAPER)
    assert value == fresh_default.values[CANONICAL_PAPER]
    assert not list(tmp_path.glob(".*.tmp")), "atomic write left a temp file"


def test_cli_golden_missing_file_is_bad_input(tmp_path, capsys):
    assert cli_main(["golden", "--golden", str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err
    assert "none.json" in err and "crossval golden --update" in err


def test_cli_default_golden_file_is_the_tests_one(golden_file):
    """The library takes the golden file's path as an argument; the CLI's default, relative to
    the project root (where the commands run), is the file these tests read."""
    from crossval.cli.golden import DEFAULT_GOLDEN_FILE
    assert (golden_file.parents[2] / DEFAULT_GOLDEN_FILE).resolve() == golden_file
