"""Budgets of whole studies (``crossval.study_budget``): a study table's ``budget`` table
(``max_wall_time``, ``max_steps``) is read apart from its config, validated at parse time (one line naming the
key, exit 2), and honoured by the executor: a study that spends its budget ends with
status "budget", the budget, the time and how far it got -- exit 1, no result stored as if
whole, never reused from the cache. No timed assertion: the wall budgets used are tiny or
the loop never ends, so the outcome does not depend on the machine's speed."""

from __future__ import annotations

import json
import time

import pytest

from crossval.cli import main
from crossval.study_budget import StudyBudget, StudyBudgetSpent, checkpoint, enforce

#: one tiny analytic case and a work-precision study of the analytic integrators only:
#: DOP853 x 2, Radau x 1, RK4 x 2 = 5 runs of 0.5 s (well under a second in all)
SUITE = """\
name = "budgeted"

[defaults]
simulators = ["exact"]
t_end = 0.5
dt_out = 0.01
params = {{ m = 1.0, L = 1.0, k = 100.0, g = 9.81 }}

[[case]]
name = "c1"
params = {{ load_ratio = 0.5 }}
q0 = [0.05, 0.05]

[workprecision]
t_end = 0.5
engines = []
dop853_rtols = [1e-6, 1e-8]
radau_rtols = [1e-4]
rk4_dts = [1e-2, 5e-3]
{budget}
"""


def _run(tmp_path, budget: str, capsys):
    (tmp_path / "s.toml").write_text(SUITE.format(budget=budget))
    code = main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "res"), "--jobs", "1"])
    return code, capsys.readouterr()


def test_budget_keys_are_not_part_of_the_config_or_the_key(tmp_path):
    from crossval.cache import suite_keys
    from crossval.suite import load_suite
    (tmp_path / "a.toml").write_text(SUITE.format(budget=""))
    (tmp_path / "b.toml").write_text(SUITE.format(budget="budget = { max_wall_time = 600, "
                                                        "max_steps = 40 }"))
    a, b = load_suite(tmp_path / "a.toml"), load_suite(tmp_path / "b.toml")
    spec = b.studies["workprecision"]
    assert spec.budget == StudyBudget(max_wall_time=600.0, max_steps=40)
    assert "max_steps" not in spec.config and a.studies["workprecision"].budget is None
    assert spec.config == a.studies["workprecision"].config
    # the same study with any budget gives the same result: the cache key is the same
    assert suite_keys(a, a.studies, {})[1] == suite_keys(b, b.studies, {})[1]


@pytest.mark.parametrize("line,field", [
    ("max_wall_time = -1", "budget.max_wall_time"), ("max_wall_time = 0", "budget.max_wall_time"),
    ("max_wall_time = nan", "budget.max_wall_time"), ("max_wall_time = inf", "budget.max_wall_time"),
    ('max_wall_time = "1 h"', "budget.max_wall_time"),
    ("max_wall_time = 1e300", "budget.max_wall_time"),
    ("max_steps = 0", "budget.max_steps"), ("max_steps = 1.5", "budget.max_steps"),
    ("max_steps = true", "budget.max_steps"), ("max_steps = 1e13", "budget.max_steps"),
    ("max_stepz = 3", "budget.max_stepz"),
])
def test_bad_budget_is_refused_before_anything_runs(tmp_path, capsys, line, field):
    code, out = _run(tmp_path, f"budget = {{ {line} }}", capsys)
    err = out.err.strip().splitlines()
    assert code == 2 and len(err) == 1, out.err
    assert err[0].startswith("crossval: error: ") and "[workprecision]" in err[0] and field in err[0]
    assert not (tmp_path / "res").exists()


def test_a_study_past_its_step_budget_ends_in_status_budget(tmp_path, capsys):
    """5 runs, each one unit of the study's progress: max_steps = 2 stops it when the third
    is reported -- status budget with the budget, the time and the units done; exit 1; the
    study is stored without a result and run again next time (never reused)."""
    code, out = _run(tmp_path, "budget = { max_steps = 2 }", capsys)
    assert code == 1, out.err
    rec = json.loads((tmp_path / "res" / "cache" / "studies" / "workprecision.json").read_text())
    rec = rec.get("record", rec)
    assert rec["status"] == "budget"
    assert "max_steps = 2 (units of work)" in rec["message"]
    assert "after 3 runs of work" in rec["message"] and " s, " in rec["message"]
    assert rec["wall_time"] > 0
    assert not (tmp_path / "res" / "workprecision.json").exists()
    assert "budget" in out.out
    code, out = _run(tmp_path, "budget = { max_steps = 5 }", capsys)   # within it: runs again
    assert code == 0, out.err
    assert (tmp_path / "res" / "workprecision.json").exists()


@pytest.mark.parametrize("ending", ["budget", "error"])
def test_a_rerun_that_ends_in_budget_or_error_leaves_no_older_result(tmp_path, capsys,
                                                                     monkeypatch, ending):
    """A folder holds an ok result of the study; a rerun of it (--force) ends in status
    budget (its max_steps spent) or error (a run raises): exit 1, and the folder says what
    this run measured -- no workprecision.json (the older one is gone, not sealed in run.json
    as this run's), the status and message in run.json, the study read back as absent and
    not "missing", the report saying it did not finish. A folder where the older result was
    left in place and sealed (as this fix's predecessor wrote it) is refused by the reader,
    one line naming the file (exit 2)."""
    import hashlib

    import crossval.report as report
    import crossval.workprecision as wp
    from crossval.results import load_results
    code, out = _run(tmp_path, "", capsys)
    root = tmp_path / "res"
    older = (root / "workprecision.json").read_bytes()
    assert code == 0, out.err
    if ending == "error":
        def boom(task):
            raise RuntimeError("this run fails")
        monkeypatch.setattr(wp, "run_point", boom)
    (tmp_path / "s.toml").write_text(SUITE.format(
        budget="budget = { max_steps = 2 }" if ending == "budget" else ""))
    code = main(["run", str(tmp_path / "s.toml"), "--out", str(root), "--jobs", "1", "--force"])
    capsys.readouterr()
    assert code == 1
    assert not (root / "workprecision.json").exists()
    run = json.loads((root / "run.json").read_text())
    assert run["studies"]["workprecision"]["status"] == ending
    assert "workprecision.json" not in run["files"]
    res = load_results(root)
    assert res.studies["workprecision"] is None and res.missing == []
    assert list(res.unfinished) == ["workprecision"]
    monkeypatch.setattr(report, "SECTIONS", [])         # the intro alone: no figures to draw
    assert main(["report", str(root)]) == 0
    capsys.readouterr()
    summary = (root / "summary.md").read_text()
    assert f"[workprecision] did not finish (status {ending}: " in summary, summary
    assert "Missing from the results" not in summary
    # the older result left in place and sealed in run.json, as if this run's
    (root / "workprecision.json").write_bytes(older)
    run["files"]["workprecision.json"] = hashlib.sha256(older).hexdigest()
    (root / "run.json").write_text(json.dumps(run))
    assert main(["report", str(root)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "workprecision.json: a result of status 'ok', but run.json says "\
        f"this run's [workprecision] study ended in status '{ending}'" in err[0], err


def test_the_timer_ends_a_study_that_reports_nothing(tmp_path, capsys, monkeypatch):
    """A study stuck in a loop that never reports a unit is ended by the wall-clock timer
    (it runs in this process's main thread: one job)."""
    import crossval.workprecision as wp

    def stuck(task):
        while True:
            time.sleep(0.01)
    monkeypatch.setattr(wp, "run_point", stuck)
    code, out = _run(tmp_path, "budget = { max_wall_time = 0.3 }", capsys)
    assert code == 1, out.err
    rec = json.loads((tmp_path / "res" / "cache" / "studies" / "workprecision.json").read_text())
    rec = rec.get("record", rec)
    assert rec["status"] == "budget" and "max_wall_time = 0.3 s" in rec["message"], rec


def test_a_study_whose_own_keys_are_called_max_steps_keeps_them(tmp_path):
    """The [map] study's max_steps (each cell's step budget) and max_wall_time (the whole
    study's, which keeps the cells computed by then) are its own config: they stay in it;
    the study budget is only the ``budget`` table."""
    from crossval.suite import load_suite
    (tmp_path / "m.toml").write_text(SUITE.format(budget="").split("[workprecision]")[0]
                                     + "[map]\nn = 2\n"
                                     "max_steps = 1234\nmax_wall_time = 60.0\n"
                                     "budget = { max_steps = 7 }\n")
    spec = load_suite(tmp_path / "m.toml").studies["map"]
    assert spec.config["max_steps"] == 1234 and spec.config["max_wall_time"] == 60.0
    assert spec.budget == StudyBudget(max_steps=7) and "budget" not in spec.config


def test_the_map_study_takes_its_wall_time_budget_in_its_own_table_only(tmp_path, capsys):
    """[map] max_wall_time keeps the cells computed by then; [map.budget] max_wall_time would
    end the study with no map: refused when the suite is read -- exit 2, one line naming the
    table, the field and the key to use instead, nothing written."""
    (tmp_path / "m.toml").write_text(SUITE.format(budget="").split("[workprecision]")[0]
                                     + "[map]\nn = 2\nbudget = { max_wall_time = 60.0 }\n")
    code = main(["run", str(tmp_path / "m.toml"), "--out", str(tmp_path / "res")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert ("[map]: field 'budget.max_wall_time': not taken in [map.budget]; use "
            "max_wall_time in [map] instead") in err[0], err
    assert not (tmp_path / "res").exists()


def test_checkpoint_is_free_without_a_budget_and_counts_with_one():
    checkpoint(10**9)                       # no budget: nothing happens
    with enforce(StudyBudget(max_steps=3)):
        checkpoint(3, "cell")
        with pytest.raises(StudyBudgetSpent, match="after 4 cells of work"):
            checkpoint(1, "cell")
    checkpoint(10**9)                       # the budget ended with its study
    assert not isinstance(StudyBudgetSpent("x"), Exception)   # no except Exception takes it


@pytest.mark.parametrize("command", ["simulate", "postflutter"])
def test_a_single_run_gets_the_default_wall_budget(command, monkeypatch, capsys, tmp_path):
    """Without --max-wall-time a single run carries DEFAULT_RUN_WALL_TIME; shrunk to 1 ns
    (monkeypatched: no timing involved) the run ends in status budget, exit 1, one line."""
    import crossval.budgets as budgets
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(budgets, "DEFAULT_RUN_WALL_TIME", 1e-9)
    argv = [command, "--engine", "exact", "--q0", "0.1,0.1", "--t-end", "2"]
    assert main(argv) == 1
    out = capsys.readouterr()
    # simulate reports the status on stderr (stdout is the CSV), postflutter on stdout
    lines = (out.err if command == "simulate" else out.out).strip().splitlines()
    assert "budget at t = " in lines[-1 if command == "simulate" else 0], lines
    assert "wall-clock budget of 1e-09 s spent" in lines[-1 if command == "simulate" else 0]
    assert budgets.run_wall_time(5.0) == 5.0


def test_the_default_wall_budget_is_what_a_single_run_gets(monkeypatch):
    import crossval.budgets as budgets
    import crossval.simulators as simulators
    seen = {}

    def fake(name, params, state0, settings, **kw):
        seen["settings"] = settings
        raise KeyboardInterrupt            # stop here: only the settings matter
    monkeypatch.setattr(simulators, "simulate", fake)
    assert main(["simulate", "--engine", "exact", "--q0", "0.1,0.1", "--t-end", "1"]) == 130
    assert seen["settings"].max_wall_time == budgets.DEFAULT_RUN_WALL_TIME == 3600.0
    assert main(["simulate", "--engine", "exact", "--q0", "0.1,0.1", "--t-end", "1",
                 "--max-wall-time", "7"]) == 130
    assert seen["settings"].max_wall_time == 7.0


@pytest.mark.slow   # two suite runs and a pool of two processes: ~20 s on a loaded machine
def test_a_study_alone_in_its_suite_run_gets_the_cores(tmp_path, capsys):
    """With other tasks in flight every pool worker has one core and the work-precision
    study runs its runs serially; once it is the only task left (its case cached) it runs
    in the command's process with the machine to itself and spreads its runs over the
    cores -- its stored timing says which (the results are the same: test_workprecision)."""
    import os
    suite = tmp_path / "s.toml"
    suite.write_text(SUITE.format(budget=""))
    argv = ["run", str(suite), "--out", str(tmp_path / "res"), "--jobs", "2"]
    assert main(argv) == 0
    first = json.loads((tmp_path / "res" / "workprecision.json").read_text())["timing"]
    assert first["backend"] == "serial" and first["concurrent_runs"] == 1
    (tmp_path / "res" / "cache" / "studies" / "workprecision.json").unlink()   # study only
    assert main(argv) == 0
    again = json.loads((tmp_path / "res" / "workprecision.json").read_text())["timing"]
    assert again["concurrent_runs"] == min(2, os.cpu_count() or 1)
    capsys.readouterr()
