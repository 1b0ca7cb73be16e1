"""``crossval run`` end to end: stored results, checks and exit codes,
cache and resume after an interrupt, engines that raise, runs that diverge, flutter.

Everything runs through ``crossval.cli.main`` into ``tmp_path`` with small suites of the
analytic models (each case well under a second) and at most one short engine run.
"""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import crossval.cases as cases
import crossval.simulators as simulators
from crossval.cli import main as cli_main
from crossval.metrics import METRIC_NAMES
from crossval.suite import SUITES_DIR, load_suite, metric_pairs

#: four short analytic cases (the interrupt test stops at the third)
ANALYTIC = """\
name = "analytic"

[defaults]
simulators = ["exact", "paper", "consistent", "linear"]
t_end = 1.0
dt_out = 0.01
max_angle = 1.5
params = { m = 1.0, L = 1.0, k = 100.0, g = 9.81 }

[[case]]
name = "c1"
params = { load_ratio = 0.5 }
q0 = [0.05, 0.05]

[[case]]
name = "c2"
params = { g = 0.0, load_ratio = 0.25 }
q0 = [0.1, 0.0]
qdot0 = [0.0, 0.3]

[[case]]
name = "c3"
params = { load_ratio = 0.75 }
q0 = [0.2, 0.2]

[[case]]
name = "c4"
params = { load_ratio = 0.0 }
q0 = [0.01, 0.01]

# paper misses the cubic self-weight terms: relative error O(a^2), a <= 0.2 -> <= 0.04 x O(1)
[[checks]]
metric = "rel_max_err"
a = "paper"
b = "exact"
max = 0.5
"""


def _read_csv(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _metrics(out: Path) -> dict[tuple, str]:
    return {(r["case"], r["a"], r["b"], r["metric"]): r["value"]
            for r in _read_csv(out / "metrics.csv")}


def test_smoke_suite_end_to_end(tmp_path, capsys):
    out = tmp_path / "out"
    code = cli_main(["run", "smoke", "--out", str(out), "--jobs", "2"])
    captured = capsys.readouterr()
    assert code == 0, captured.out + captured.err
    suite = load_suite("smoke")
    for name in ("run.json", "cases.csv", "metrics.csv"):
        assert (out / name).is_file(), name
    # every pair that matters, every metric of compare, in every case
    metrics = _metrics(out)
    for case in suite.cases:
        assert (out / "trajectories" / f"{case.name}.npz").is_file()
        for a, b in metric_pairs(case.simulators):
            for m in METRIC_NAMES:
                assert (case.name, a, b, m) in metrics, (case.name, a, b, m)
    # trajectories: per simulator t, y (n, 4), status, message, t_fail, on the output grid
    with np.load(out / "trajectories" / "engine_f050.npz") as z:
        for s in ("exact", "paper", "pybullet"):
            t, y = z[f"{s}__t"], z[f"{s}__y"]
            assert y.shape == (len(t), 4) and str(z[f"{s}__status"]) == "ok"
            np.testing.assert_allclose(np.diff(t), 0.01, rtol=1e-9)  # float steps of dt_out
    # provenance
    run = json.loads((out / "run.json").read_text())
    assert run["suite"]["sha256"] == hashlib.sha256((SUITES_DIR / "smoke.toml").read_bytes()).hexdigest()
    for pkg in ("numpy", "scipy", "sympy", "exudyn", "pybullet"):
        assert run["versions"][pkg], pkg
    assert run["start_time"] <= run["end_time"] and run["passed"] is True
    for c in run["cases"]:
        assert c["resolved"]["params"]["F"] == pytest.approx(suite.case(c["case"]).params.F, rel=0)
        for s, info in c["simulators"].items():
            assert info["status"] == "ok" and info["wall_time"] > 0, (c["case"], s)
    assert run["checks"] and all(ch["passed"] for ch in run["checks"])
    rows = {r["case"]: r for r in _read_csv(out / "cases.csv")}
    assert {r["status"] for r in rows.values()} == {"ok", "flutter"}
    # the summary table: every case, with the engine's error bar beside the truncation errors
    assert all(c.name in captured.out for c in suite.cases)
    assert "pybullet" in captured.out and "paper" in captured.out and "PASSED" in captured.out
    # stderr is not a terminal here: one plain progress line per finished case, no bar
    progress = [ln for ln in captured.err.splitlines() if ln.startswith("crossval: [")]
    assert sorted(ln.split("] ")[1].split()[0] for ln in progress) == sorted(c.name for c in suite.cases)
    assert "%|" not in captured.err


def test_default_results_directory_and_missing_report_module(tmp_path, write_suite, monkeypatch, capsys):
    import sys
    path = write_suite(ANALYTIC)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setitem(sys.modules, "crossval.report", None)  # as if not built: ImportError
    assert cli_main(["run", str(path), "--jobs", "1", "--report"]) == 0
    err = capsys.readouterr().err
    assert "--report skipped" in err and "crossval.report" in err
    out = work / "reports" / "analytic"
    assert (out / "run.json").is_file() and (out / "metrics.csv").is_file()
    assert [p.name for p in work.iterdir()] == ["reports"]


def test_impossible_tolerance_exits_1_naming_case_and_metric(tmp_path, write_suite, capsys):
    text = ANALYTIC + """
[[checks]]
metric = "max_err"
a = "paper"
b = "exact"
max = 1e-30
cases = ["c3"]
"""
    out = tmp_path / "out"
    code = cli_main(["run", str(write_suite(text)), "--out", str(out), "--jobs", "1"])
    stdout = capsys.readouterr().out
    assert code == 1
    fails = [ln for ln in stdout.splitlines() if ln.startswith("FAIL")]
    assert len(fails) == 1, stdout
    assert "case c3" in fails[0] and "max_err" in fails[0] and "paper vs exact" in fails[0]
    assert "1e-30" in fails[0]
    run = json.loads((out / "run.json").read_text())
    failed = [c for c in run["checks"] if not c["passed"]]
    assert [(c["case"], c["metric"], c["pair"]) for c in failed] == [("c3", "max_err", "paper vs exact")]
    assert failed[0]["value"] > 0 and run["passed"] is False


def test_interrupted_run_keeps_finished_cases_and_resumes(tmp_path, write_suite, monkeypatch, capsys):
    path = write_suite(ANALYTIC)
    out = tmp_path / "out"
    real_run_case = cases.run_case
    calls: list[str] = []

    def interrupting(case):
        calls.append(case.name)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real_run_case(case)

    monkeypatch.setattr(cases, "run_case", interrupting)
    assert cli_main(["run", str(path), "--out", str(out), "--jobs", "1"]) == 130
    assert "2 finished case(s) are kept" in capsys.readouterr().err
    assert calls == ["c1", "c2", "c3"]
    assert sorted(p.stem for p in (out / "trajectories").glob("*.npz")) == ["c1", "c2"]
    assert sorted(p.stem for p in (out / "cache" / "cases").glob("*.json")) == ["c1", "c2"]
    assert not (out / "run.json").exists()  # the summary files are written at the end only
    assert not list(out.rglob("*.tmp"))      # no half-written file left behind

    calls.clear()
    monkeypatch.setattr(cases, "run_case", lambda case: (calls.append(case.name),
                                                          real_run_case(case))[1])
    assert cli_main(["run", str(path), "--out", str(out), "--jobs", "1"]) == 0
    assert calls == ["c3", "c4"], "finished cases were recomputed"
    run = json.loads((out / "run.json").read_text())
    assert [c["cached"] for c in run["cases"]] == [True, True, False, False]

    # the same metrics as an uninterrupted run
    fresh = tmp_path / "fresh"
    assert cli_main(["run", str(path), "--out", str(fresh), "--jobs", "1"]) == 0
    assert _metrics(out) == _metrics(fresh)

    # a third run reuses everything; --force recomputes everything
    calls.clear()
    assert cli_main(["run", str(path), "--out", str(out), "--jobs", "1"]) == 0
    assert calls == []
    assert cli_main(["run", str(path), "--out", str(out), "--jobs", "1", "--force"]) == 0
    assert calls == ["c1", "c2", "c3", "c4"]
    capsys.readouterr()


def test_changed_case_is_recomputed(tmp_path, write_suite, monkeypatch):
    path = write_suite(ANALYTIC)
    out = tmp_path / "out"
    assert cli_main(["run", str(path), "--out", str(out), "--jobs", "1"]) == 0
    real_run_case = cases.run_case
    calls: list[str] = []
    monkeypatch.setattr(cases, "run_case", lambda case: (calls.append(case.name),
                                                          real_run_case(case))[1])
    path.write_text(ANALYTIC.replace("q0 = [0.2, 0.2]", "q0 = [0.2, 0.1]"))
    assert cli_main(["run", str(path), "--out", str(out), "--jobs", "1"]) == 0
    assert calls == ["c3"]


def test_engine_that_raises_is_an_error_for_that_case_only(tmp_path, write_suite, monkeypatch, capsys):
    text = """\
name = "raising"
[defaults]
simulators = ["exact", "paper", "pybullet"]
t_end = 0.2
dt_out = 0.01
params = { load_ratio = 0.5 }
[[case]]
name = "broken"
q0 = [0.1, 0.1]
[[case]]
name = "fine"
q0 = [0.05, 0.05]
# pybullet's first-order error over 0.2 s at its default step: ~1e-6 rad
[[checks]]
metric = "max_err"
a = "pybullet"
b = "exact"
max = 1e-3
"""
    real_simulate = simulators.simulate

    def simulate(name, params, state0, settings, **kw):
        if name == "pybullet" and state0.q[0] == 0.1:
            raise RuntimeError("engine exploded on purpose")
        return real_simulate(name, params, state0, settings, **kw)

    monkeypatch.setattr(simulators, "simulate", simulate)
    out = tmp_path / "out"
    code = cli_main(["run", str(write_suite(text)), "--out", str(out), "--jobs", "1"])
    stdout = capsys.readouterr().out
    assert code == 1  # the pybullet check cannot be evaluated in case "broken"
    rows = {r["case"]: r for r in _read_csv(out / "cases.csv")}
    assert rows["broken"]["status"] == "error" and rows["fine"]["status"] == "ok"
    run = {c["case"]: c for c in json.loads((out / "run.json").read_text())["cases"]}
    broken = run["broken"]["simulators"]
    assert broken["pybullet"]["status"] == "error"
    assert "engine exploded on purpose" in broken["pybullet"]["message"]
    assert broken["exact"]["status"] == broken["paper"]["status"] == "ok"
    metrics = _metrics(out)
    assert ("broken", "paper", "exact", "max_err") in metrics       # the others carried on
    assert ("broken", "pybullet", "exact", "max_err") not in metrics
    assert ("fine", "pybullet", "exact", "max_err") in metrics
    with np.load(out / "trajectories" / "broken.npz") as z:
        assert str(z["pybullet__status"]) == "error" and len(z["pybullet__t"]) == 0
        assert "exploded" in str(z["pybullet__message"])
    fail = [ln for ln in stdout.splitlines() if ln.startswith("FAIL")]
    # the check that cannot be evaluated, and the case in status error itself (#15: a case
    # in status error fails the suite unless it says expect_error = true)
    assert len(fail) == 2 and "case broken" in fail[0] and "exploded" in fail[0]
    assert fail[1].startswith("FAIL case broken: status error")
    assert "broken: pybullet error: RuntimeError: engine exploded on purpose" in stdout


def test_diverging_run_is_reported_with_its_time(tmp_path, write_suite, capsys):
    # near the flutter load the linear model's beating reaches 1.33 rad from 0.3 rad, the exact
    # motion stays below 0.99 rad (measured): with a bound of 1.2 rad only `linear` is stopped
    text = """\
name = "diverging"
[defaults]
simulators = ["exact", "linear"]
t_end = 10.0
dt_out = 0.01
max_angle = 1.2
params = { load_ratio = 0.95 }
[[case]]
name = "beating"
q0 = [0.3, 0.3]
[[case]]
name = "calm"
q0 = [0.01, 0.01]
"""
    out = tmp_path / "out"
    assert cli_main(["run", str(write_suite(text)), "--out", str(out), "--jobs", "1"]) == 0
    stdout = capsys.readouterr().out
    rows = {r["case"]: r for r in _read_csv(out / "cases.csv")}
    assert rows["beating"]["status"] == "diverged" and rows["calm"]["status"] == "ok"
    t_fail = float(rows["beating"]["t_fail"])
    assert 0 < t_fail < 10.0
    run = {c["case"]: c for c in json.loads((out / "run.json").read_text())["cases"]}
    lin = run["beating"]["simulators"]["linear"]
    assert lin["status"] == "diverged" and lin["t_fail"] == t_fail
    assert run["beating"]["simulators"]["exact"]["status"] == "ok"
    with np.load(out / "trajectories" / "beating.npz") as z:
        t, y = z["linear__t"], z["linear__y"]
        assert float(z["linear__t_fail"]) == t_fail and t[-1] <= t_fail
        assert np.all(np.isfinite(y)) and np.max(np.abs(y[:, :2])) <= 1.2
    assert f"beating: linear diverged at t = {t_fail:.4g} s" in stdout


def test_supercritical_case_is_flutter_with_the_linear_growth_rate(tmp_path, write_suite, capsys):
    text = """\
name = "flutter"
[defaults]
simulators = ["exact", "linear"]
dt_out = 0.01
max_angle = 1.5
[[case]]
name = "g_on"
params = { load_ratio = 1.1 }
q0 = [1e-4, 1e-4]
t_end = 3.2
[[case]]
name = "g_off_v"
params = { g = 0.0, load_ratio = 1.05 }
q0 = [0.0, 1e-4]
qdot0 = [1e-3, 0.0]
t_end = 4.5
"""
    out = tmp_path / "out"
    assert cli_main(["run", str(write_suite(text)), "--out", str(out), "--jobs", "1"]) == 0
    capsys.readouterr()
    rows = {r["case"]: r for r in _read_csv(out / "cases.csv")}
    run = {c["case"]: c for c in json.loads((out / "run.json").read_text())["cases"]}
    for name, row in rows.items():
        assert row["status"] == "flutter", name
        measured, linear = float(row["growth_rate_measured"]), float(row["growth_rate_linear"])
        growth = run[name]["growth"]
        assert growth["n_peaks"] >= 3, growth
        # 1 %: the window stops at 0.1 rad, where the cubic terms change the motion by
        # O(a^2) ~ 1e-2 at most; it starts at 10 x the initial amplitude, where the decaying
        # partner of the flutter pair is <~ 1/400 of the growing one; the half-period peaks are
        # parabola-refined on a 0.01 s grid (omega dt ~ 0.08)
        assert measured == pytest.approx(linear, rel=1e-2), (name, measured, linear, growth)
        assert run[name]["simulators"]["exact"]["status"] == "ok"  # stopped before blow-up


@pytest.mark.slow
def test_default_suite_end_to_end_then_fully_cached(tmp_path, capsys):
    """The shipped default suite, fresh (no cache), with both studies: exit 0 and every result
    file; the rerun reuses all 20 cases and writes the same metrics. (Its wall time, < 3 min
    on the 2-core machine, is measured by ``crossval bench`` from run.json, not asserted here.)"""
    out = tmp_path / "out"
    code = cli_main(["run", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.out[-4000:]
    for name in ("run.json", "cases.csv", "metrics.csv", "truncation.json", "workprecision.json"):
        assert (out / name).is_file(), name
    first = (out / "metrics.csv").read_bytes()
    assert cli_main(["run", "--out", str(out)]) == 0
    assert "(0 run, 20 cached)" in capsys.readouterr().out
    assert (out / "metrics.csv").read_bytes() == first, "cached rerun changed metrics.csv"
