"""The command line as a whole: every subcommand's ``--help``, the generated reference in
docs/cli.md (one line and exit 2 for bad input at every entry point: tests/test_hostile.py),
the exit-code mapping, "did you mean", ``--version``, and an optional engine that is not
installed (a stub registered like drake)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import crossval
from crossval.cli import COMMANDS, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_OK, build_parser, main
from crossval.cli.help import render_markdown

ROOT = Path(__file__).resolve().parents[1]


def _one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err, err
    assert len(lines) == 1, f"expected one line on stderr, got {err!r}"
    return lines[0]


@pytest.mark.parametrize("name", list(COMMANDS))
def test_every_subcommand_help_runs(name, capsys):
    with pytest.raises(SystemExit) as exc:
        main([name, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: crossval {name}"), out[:200]
    assert COMMANDS and name in main.__globals__["COMMANDS"]
    # named first, the command parses with its own parser alone: the same help as its
    # parser beside all the others'
    import argparse
    sub = next(a for a in build_parser(commands=(name,))._actions
               if isinstance(a, argparse._SubParsersAction))
    assert out == sub.choices[name].format_help()


def test_help_before_a_command_lists_every_command(capsys):
    with pytest.raises(SystemExit):
        main(["-h", "run"])
    out = capsys.readouterr().out
    assert out.startswith("usage: crossval [-h]"), out[:200]
    for name in COMMANDS:
        assert f"    {name}" in out, name


def test_docs_cli_reference_is_current():
    """docs/cli.md is the parser's own help, so it cannot drift from the code."""
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    assert text == render_markdown(), ("docs/cli.md is stale: regenerate it with "
                                       "`crossval help --markdown > docs/cli.md`")
    for name in COMMANDS:
        assert f"## crossval {name}\n" in text, name


def test_top_level_help_lists_commands_and_exit_codes(capsys):
    assert main([]) == EXIT_OK  # bare `crossval`: the command list, not an error
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert f"    {name}" in out, name
    assert "exit codes: 0 success" in out and "3 internal error" in out
    assert " ".join(out.split()).endswith("143 terminated.")  # not cut mid-sentence


def test_version_is_the_package_metadata(capsys):
    from importlib.metadata import version
    assert crossval.__version__ == version(crossval.DISTRIBUTION)
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"crossval {crossval.__version__}"


#: one bad input per subcommand: (argv, a fragment of the one line); each is refused before
#: anything runs
BAD_INPUT = [
    (["simulat"], "unknown command 'simulat' (did you mean 'simulate'?)"),
    (["run", "nosuchsuite"], "no shipped suite of that name"),
    (["run", "--jobs", "0"], "--jobs 0"),
    (["report", "--out", "/proc/x/report.html"], "--out"),
    (["animate", "no_such_results", "c", "--out", "x.gif"], "no_such_results"),
    (["simulate", "--engine", "mujuco", "--q0", "0.1,0.1", "--t-end", "1"],
     "(did you mean 'mujoco'?)"),
    (["simulate", "--engine", "exact", "--q0", "0.1,0.1", "--t-end", "1", "--param", "c11=1"],
     "(did you mean 'c1'?)"),
    (["simulate", "--engine", "exact", "--q0", "0.1", "--t-end", "1"], "--q0"),
    (["simulate", "--engine", "exact", "--q0", "0.1,0.1", "--t-end", "1", "--param", "F=1",
      "--load-ratio", "0.5"], "give either --param F=... or --load-ratio"),
    (["stability", "--param", "k=-1"], "k = -1.0 is out of range"),
    (["postflutter", "--engine", "exact", "--q0", "0.1,0.1", "--t-end", "-1"], "--t-end"),
    (["map", "--n", "0"], "--n"),
    (["golden", "nosuchgroup"], "nosuchgroup"),
    (["bench", "--n", "0"], "--n 0"),
    (["ladder", "exudin"], "(did you mean 'exudyn'?)"),
    (["ladder", "mujoco", "--integrator", "RK5"], "--integrator 'RK5'"),
    (["errata", "--write", "/proc/x/ERRATA.md"], "--write"),
    (["help", "simulat"], "(did you mean 'simulate'?)"),
]


def test_bad_input_table_covers_every_command():
    assert {argv[0] for argv, _ in BAD_INPUT} >= set(COMMANDS)


@pytest.mark.parametrize("argv,fragment", BAD_INPUT, ids=[" ".join(a)[:40] for a, _ in BAD_INPUT])
def test_bad_input_is_one_line_and_exit_2(argv, fragment, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may be written; a stray file would show here
    code = main(argv)
    line = _one_error_line(capsys.readouterr().err)
    assert code == EXIT_BAD_INPUT, line
    assert line.startswith("crossval: error: ") and fragment in line, line
    assert list(tmp_path.iterdir()) == []


def test_internal_error_is_one_line_and_exit_3(capsys, monkeypatch):
    """An unexpected exception (a bug) is not bad input: exit 3, one line, no traceback
    unless CROSSVAL_TRACEBACK is set."""
    import crossval.cli.stability as stab

    def boom(args):
        raise RuntimeError("simulated bug\nsecond line")

    monkeypatch.setattr(stab, "run", boom)
    monkeypatch.delenv("CROSSVAL_TRACEBACK", raising=False)
    assert main(["stability"]) == EXIT_INTERNAL
    line = _one_error_line(capsys.readouterr().err)
    assert line == ("crossval: internal error: RuntimeError: simulated bug (set "
                    "CROSSVAL_TRACEBACK=1 for the traceback)")
    monkeypatch.setenv("CROSSVAL_TRACEBACK", "1")
    assert main(["stability"]) == EXIT_INTERNAL
    assert "Traceback" in capsys.readouterr().err


def test_load_ratio_is_relative_to_the_damped_flutter_load(capsys):
    """``--load-ratio`` means what a suite's ``load_ratio`` means: F over the flutter load of
    the column as given, dampers included (at zeta = 0.1 the damped load is well below the
    undamped one, so the undamped reading would put R = 1.05 far past the damped load)."""
    from crossval.cli.common import column_flutter_load, params_with_load_ratio
    from crossval.suite_cases import _resolve_params
    from reference.stability import undamped_flutter_load as undamped

    for extra in (["c1=1", "c2=1"], ["c1=0.5", "c2=0.2", "g=0"], ["N=4", "g=0"]):
        items = [f"{kv}" for kv in extra]
        p = params_with_load_ratio(items, 1.05)
        table = {kv.split("=")[0]: float(kv.split("=")[1]) for kv in extra}
        table["load_ratio"] = 1.05
        p_suite, fl_suite, ratio = _resolve_params("t.toml", "case", table)
        assert p.F == p_suite.F and ratio == 1.05, extra  # one rule, bit for bit
        assert p.F == 1.05 * column_flutter_load(p)
    damped = params_with_load_ratio(["c1=1", "c2=1"], 1.0)
    assert damped.F < 0.99 * undamped(damped)  # the dampers move the reference load
    code = main(["postflutter", "--engine", "linear", "--param", "c1=1", "--param", "c2=1",
                 "--load-ratio", "1.05", "--q0", "0.01,0.01", "--t-end", "1", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code in (0, 1) and out["load_ratio"] == pytest.approx(1.05, rel=1e-12)
    assert out["params"]["F"] == pytest.approx(params_with_load_ratio(["c1=1", "c2=1"], 1.05).F,
                                               rel=1e-15)


# -- an optional engine that is not installed ------------------------------------------------
_STUB = """
import models.engines as E
E.OPTIONAL["stub-missing"] = E.OptionalEngine("no_such_pkg_for_tests.engine:Stub",
                                              "no_such_pkg_for_tests", "pip install stub-missing")
# a control: the same mechanism with a module that exists is registered (MuJoCo's build
# under its own name, so that it also runs)
from models.engines.mujoco_column import MujocoColumn
class StubPresent(MujocoColumn):
    name = "stub-present"
E.OPTIONAL["stub-present"] = E.OptionalEngine("__main__:StubPresent", "json",
                                              "pip install stub-present")
E.BUILTIN_ENGINES = (*E.BUILTIN_ENGINES, "stub-missing", "stub-present")
E.refresh()
"""
#: the names the suites, the work-precision study and the registry offer (run after _STUB)
_PROBE = """
import json, crossval.suite as S, crossval.workprecision as W
print(json.dumps([list(S.SIMULATOR_NAMES), list(W.ENGINE_NAMES), list(E.ENGINES)]))
"""

#: the suite of the "asked for" test: it names the engine that is not installed
_MISSING_SUITE = ('[defaults]\nsimulators = ["exact", "stub-missing"]\nt_end = 0.1\n'
                  'dt_out = 0.01\nmax_angle = 1.5\nparams = { F = 1.0 }\n'
                  '[[case]]\nname = "c"\nq0 = [0.1, 0.1]\n')
#: the suite of the report test: the control engine runs in it
_PRESENT_SUITE = ('[defaults]\nsimulators = ["exact", "linear", "stub-present"]\n'
                  't_end = 0.2\ndt_out = 0.01\nmax_angle = 1.5\nparams = { F = 10.0 }\n'
                  '[[case]]\nname = "c"\nq0 = [0.01, 0.01]\n')
_HELPS = (["simulate", "--help"], ["ladder", "--help"], ["postflutter", "--help"])


@pytest.fixture(scope="module")
def stubbed(tmp_path_factory, one_process):
    """Every command of the three tests below, run in ONE process with the stubs registered
    (conftest's ``run_in_one_process``; the process start and the imports are most of a
    small command's time): the helps, the probe, the three commands asking for the missing
    engine, then the tiny suite run with its report. -> (folder of the run, {label: result})."""
    import os
    tmp = tmp_path_factory.mktemp("stub")
    (tmp / "missing.toml").write_text(_MISSING_SUITE)
    (tmp / "present.toml").write_text(_PRESENT_SUITE)
    commands = {
        **{" ".join(h): ("crossval", h, ROOT) for h in _HELPS},
        "probe": ("python", _PROBE, ROOT),
        "simulate": ("crossval", ["simulate", "--engine", "stub-missing", "--q0", "0.1,0.1",
                                  "--t-end", "1"], ROOT),
        "ladder": ("crossval", ["ladder", "stub-missing"], ROOT),
        "run missing": ("crossval", ["run", str(tmp / "missing.toml"), "--out",
                                     str(tmp / "missing-res")], ROOT),
        "run present": ("crossval", ["run", str(tmp / "present.toml"), "--out", str(tmp / "res"),
                                     "--jobs", "1", "--report", "--quiet"], tmp),
    }
    env = {**os.environ, "COLUMNS": "400"}  # help lines unwrapped: names are never split
    done = one_process(list(commands.values()), setup=_STUB, env=env)
    return tmp, dict(zip(commands, done))


def test_not_installed_optional_engine_is_absent_from_help_and_studies(stubbed):
    _, done = stubbed
    for cmd in _HELPS:
        proc = done[" ".join(cmd)]
        assert proc.returncode == 0, proc.stderr
        assert "stub-present" in proc.stdout, cmd  # the control is listed ...
        assert "stub-missing" not in proc.stdout, cmd  # ... the missing one is not
    probe = done["probe"]
    assert probe.returncode == 0, probe.stderr
    for names in json.loads(probe.stdout):  # suites, the work-precision study, the registry
        assert "stub-present" in names and "stub-missing" not in names


def test_not_installed_optional_engine_asked_for_gives_the_install_command(stubbed):
    tmp, done = stubbed
    proc = done["simulate"]
    assert proc.returncode == EXIT_BAD_INPUT
    assert _one_error_line(proc.stderr) == (
        "crossval: error: --engine 'stub-missing': engine 'stub-missing' is not installed "
        "here; install it with: pip install stub-missing")
    proc = done["ladder"]
    assert proc.returncode == EXIT_BAD_INPUT
    assert "install it with: pip install stub-missing" in _one_error_line(proc.stderr)
    proc = done["run missing"]
    assert proc.returncode == EXIT_BAD_INPUT
    assert "install it with: pip install stub-missing" in _one_error_line(proc.stderr)
    assert not (tmp / "missing-res").exists()


def test_not_installed_optional_engine_is_absent_from_reports(stubbed):
    """A tiny suite run and its report rendered with both stubs registered: the control
    (installed) is a simulator of the suite and appears in report.html and summary.md, so the
    report does name registered engines where they ran; the one not installed appears in
    neither file -- not in a legend, a table, the provenance or a "raised" line."""
    tmp, done = stubbed
    res = tmp / "res"
    proc = done["run present"]
    assert proc.returncode == EXIT_OK, proc.stdout + proc.stderr
    for name in ("report.html", "summary.md"):
        text = (res / name).read_text(encoding="utf-8")
        assert "stub-present" in text, name              # the control: a ran engine is named
        assert "stub-missing" not in text, name      # the engine not installed is not
    others = [p for p in res.rglob("*") if p.is_file() and p.suffix in (".json", ".csv")]
    assert others and not [p for p in others if "stub-missing" in p.read_text(errors="replace")]


def test_drake_is_optional_here_or_registered():
    """drake is in the registry exactly when its package is found."""
    import importlib.util

    from models.engines import ENGINES, NOT_INSTALLED
    found = importlib.util.find_spec("pydrake") is not None
    assert ("drake" in ENGINES) == found and ("drake" in NOT_INSTALLED) == (not found)


# -- progress ------------------------------------------------------------------------------
def test_progress_bar_lines_and_quiet(capsys):
    """On a terminal a tqdm bar with rate and ETA; otherwise one line per task start/end;
    nothing when quiet; never anything on stdout."""
    from crossval import progress
    with progress.Progress(2, "demo", tty=True) as bar:
        bar.begin(["a", "b"], workers=2)
        for name in ("a", "b"):
            bar.started(name)
            bar.done(name, "ok", 0.1)
    out, err = capsys.readouterr()
    assert out == "" and "demo: starting 2 task(s) on 2 worker(s): a, b" in err
    assert "2/2" in err and "100%|" in err and "<" in err  # done/total, bar, elapsed<ETA
    with progress.Progress(2, "demo", tty=False) as bar:
        bar.started("a")
        bar.done("a", "ok", 0.25)
    out, err = capsys.readouterr()
    assert out == "" and err.splitlines() == ["crossval: [1/2] a started",
                                              "crossval: [1/2] a ok 0.2 s"]  # 0.25 -> %.1f
    progress.set_quiet(True)
    try:
        with progress.Progress(2, "demo", tty=True) as bar:
            bar.begin(["a"])
            bar.started("a")
            bar.done("a", "ok", 0.1)
    finally:
        progress.set_quiet(False)
    assert capsys.readouterr() == ("", "")


def test_study_steps_bar_lines_eta_and_quiet(capsys, monkeypatch):
    """``progress.steps``, the hook a study's long loop calls: under the name of the task it
    runs in; a tqdm bar in the driving process on a terminal; plain lines with done/total,
    rate and ETA elsewhere (a pool worker even on a terminal), at most one per interval,
    and one at the end; nothing when quiet; never anything on stdout."""
    from crossval import progress
    with progress.task("mystudy"):
        with progress.steps(3, "cell", tty=True) as step:
            for _ in range(3):
                step()
    out, err = capsys.readouterr()
    assert out == "" and "mystudy" in err and "3/3" in err and "100%|" in err, err
    clock = iter([0.0, 2.0, 4.0, 4.0, 4.0, 6.0])  # t0; each step; the line; the last step; close
    monkeypatch.setattr(progress.time, "monotonic", lambda: next(clock))
    with progress.task("mystudy"):
        step = progress.steps(4, "cell", tty=False, interval=3.0)
        step()           # t = 2 s: inside the interval, no line
        step()           # t = 4 s: a line; 2 of 4 at 0.5 cells/s -> ETA 4 s
        step(2)          # t = 4 s: done, the final line comes from close
        step.close()
        step.close()     # once
    out, err = capsys.readouterr()
    assert out == "" and err.splitlines() == [
        "crossval: mystudy: 2/4 cells (50 %), 0.5 cells/s, ETA 0:04",
        "crossval: mystudy: 4/4 cells (100 %) in 0:06"], err
    monkeypatch.undo()
    monkeypatch.setattr(progress, "_MAIN_PID", -1)       # as in a pool worker
    with progress.steps(1, "row", label="w", tty=True, interval=0.0) as step:
        step()
    assert capsys.readouterr().err == "crossval: w: 1/1 rows (100 %) in 0:00\n"
    progress.set_quiet(True)
    try:
        with progress.steps(2, "cell", tty=True) as step:
            step(2)
        with progress.steps(2, "cell", tty=False, interval=0.0) as step:
            step(2)
    finally:
        progress.set_quiet(False)
    assert capsys.readouterr() == ("", "")


def test_every_study_runs_under_its_name_and_quiet_reaches_workers(monkeypatch):
    """The executor wraps each study in ``progress.task(kind)`` (what its steps are labelled
    with); ``--quiet`` is in the environment the pool workers inherit."""
    import os

    from crossval import executor, progress
    from crossval.suite import StudySpec
    from models.column import ColumnParams
    seen = []
    monkeypatch.setattr(executor, "run_study_payload", lambda spec, context=None: (
        seen.append(progress._STATE["task"]) or {}, {}, None))
    payload = executor._execute_study(StudySpec(kind="chain", params=ColumnParams(), config={}))
    assert payload["status"] == "ok" and seen == ["chain"] and progress._STATE["task"] is None
    progress.set_quiet(True)
    try:
        assert os.environ["CROSSVAL_QUIET"] == "1"
    finally:
        progress.set_quiet(False)
    assert os.environ["CROSSVAL_QUIET"] == "0"


def test_bench_reports_its_sections_as_they_run(capsys, monkeypatch, tmp_path):
    """``crossval bench``: a line when each section starts and ends (a bar on a terminal);
    the sections themselves replaced by stand-ins (the real ones take minutes)."""
    import crossval.bench.run as bench_run
    for name in ("_analytic", "_profile", "_scaling", "_memory", "_dask", "_engines"):
        monkeypatch.setattr(bench_run, name, lambda *a, **k: {"available": False, "reason": "x"})
    res = bench_run.run_benchmark(quick=True, run_json=tmp_path / "none.json")
    err = capsys.readouterr().err
    for i, name in enumerate(("analytic", "profile", "scaling", "memory", "dask", "engines",
                              "suite"), start=1):
        assert f"crossval: [{i}/7] {name} started" in err and f"[{i}/7] {name} done" in err, err
    assert set(res["section_wall_s"]) == {"analytic", "profile", "scaling", "memory", "dask",
                                         "engines", "suite"}


def test_quiet_flag_silences_a_run_and_is_restored(tmp_path, capsys, monkeypatch):
    from crossval import progress
    monkeypatch.chdir(tmp_path)
    suite = tmp_path / "s.toml"
    suite.write_text('[defaults]\nsimulators = ["exact", "linear"]\nt_end = 0.2\ndt_out = 0.01\n'
                     'max_angle = 1.5\nparams = { F = 10.0 }\n[[case]]\nname = "c"\n'
                     'q0 = [0.01, 0.01]\n')
    assert main(["run", str(suite), "--out", "res", "--jobs", "1", "--quiet"]) == EXIT_OK
    assert "crossval: [" not in capsys.readouterr().err
    assert not progress.is_quiet()
    assert main(["run", str(suite), "--out", "res2", "--jobs", "1"]) == EXIT_OK
    assert "crossval: [1/1] c " in capsys.readouterr().err
