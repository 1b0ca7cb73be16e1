"""The hostile-input corpus: every command fed what a hostile user would type.

One table, one test. Each row runs ``crossval.cli.main`` in-process in a fresh folder that
already holds a user's own files (``cases.csv``, ``run.json``, ``reports/keep.txt`` and, for
the rows that need one, an earlier suite's results folder) and asserts:

* the exit code (2: bad input, nothing run; 1: ran, something failed; 0: ran, all fine);
* the message: for exit 2 exactly one line on stderr, ``crossval: error: ...``, matching the
  row's pattern (the field or path, and the allowed range or the reason); for 0 and 1 the
  pattern is searched in stdout + stderr;
* no traceback printed;
* nothing stored before was changed or lost (every file that existed is there with the same
  bytes, except the files the row is meant to rewrite), and for exit 2 nothing was written.

Classes (``CLASS`` column): args (command-line values), suite (suite files), stability
(extreme valid values give the right answer), budget (step/wall budgets, output size, cases in
status error), paths (outputs checked first), store (corrupt or foreign stored files),
concurrency (one folder, two runs), interrupt (signals, leftovers). The long rows are marked
slow; the default ones are tiny analytic suites (t_end <= 0.2 s of simulated time).
"""

from __future__ import annotations

import importlib.util
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

import crossval.simulators as simulators
from crossval.cli import main as cli_main

#: a small suite: two analytic models, a short run (well under a second per case)
SUITE = """\
name = "{name}"
[defaults]
simulators = ["exact", "paper"]
t_end = 0.2
dt_out = 0.01
params = {{ m = 1.0, L = 1.0, k = 100.0, g = 9.81 }}
q0 = [0.1, 0.1]
{defaults}
[[case]]
name = "{case}"
{case_extra}
"""

#: the user's own files in the working folder before every row
USER_FILES = {
    "cases.csv": "my,own,table\n1,2,3\n",
    "run.json": '{"mine": true}\n',
    "reports/keep.txt": "a note the user keeps in reports/\n",
    "notes/readme.txt": "unrelated\n",
}


def suite_text(name="s", case="c", defaults="", case_extra="") -> str:
    return SUITE.format(name=name, case=case, defaults=defaults, case_extra=case_extra)


@dataclass
class Row:
    id: str
    cls: str
    argv: list[str]
    code: int
    message: str                      # regex
    files: dict[str, str | bytes] = field(default_factory=dict)   # created before the run
    setup: Callable | None = None     # setup(tmp_path, monkeypatch, template), after the files
    check: Callable | None = None     # check(tmp_path, out, err), extra assertions
    may_change: tuple[str, ...] = ()  # files (globs) the row is meant to rewrite
    may_add: tuple[str, ...] = ()     # files (globs) an exit-2/3 row may leave (complete ones)
    no_compute: bool = False          # exit 2 must come before any simulation
    marks: tuple = ()


def _forbid_simulation(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("a simulation started although the input is refused")
    monkeypatch.setattr(simulators, "simulate", boom)


ROWS: list[Row] = []


def row(*args, **kw):
    ROWS.append(Row(*args, **kw))


def sim(*extra):
    return ["simulate", "--engine", "exact", "--q0", "0.1,0.1", "--t-end", "0.1", *extra]


# == class args: command-line values =========================================================
A = "args"
row("simulate-unknown-engine", A, ["simulate", "--engine", "warp", "--q0", "0,0", "--t-end", "1"],
    2, r"--engine 'warp': unknown model or engine; must be one of .*exact")
row("simulate-param-no-equals", A, sim("--param", "F"), 2, r"--param 'F': expected KEY=VALUE")
row("simulate-param-unknown", A, sim("--param", "E=1"), 2, r"--param 'E': unknown key; allowed")
row("simulate-param-not-number", A, sim("--param", "F=abc"), 2, r"--param F='abc': not a number")
row("simulate-param-nan", A, sim("--param", "m=nan"), 2, r"m = nan is out of range: must be a finite")
row("simulate-param-inf", A, sim("--param", "k=inf"), 2, r"k = inf is out of range")
row("simulate-param-negative-m", A, sim("--param", "m=-1"), 2, r"m = -1.0 is out of range: .*> 0")
row("simulate-param-zero-L", A, sim("--param", "L=0"), 2, r"L = 0.0 is out of range: .*> 0")
row("simulate-param-negative-F", A, sim("--param", "F=-5"), 2, r"F = -5.0 is out of range")
# the issue's hang: F = 1e20 is f = 1e18, outside the meaningful range of the load
row("why-simulate-F-1e20", A, sim("--param", "F=1e20"), 2,
    r"f = 1e\+18 is out of range: must be <= 1e\+06 \(f = F L / k.*F = 1e\+20", no_compute=True)
row("simulate-gamma-huge", A, sim("--param", "g=1e300"), 2, r"gamma = 1e\+298 is out of range")
row("simulate-time-scale-tiny", A, sim("--param", "m=1e-310"), 2,
    r"time_scale = 1e-156 is out of range: must be >= 1e-152 and <= 1e\+152 s")
row("simulate-product-overflow", A, sim("--param", "L=1e200", "--param", "k=1e300",
                                        "--param", "g=0"), 2,
    r"m\*L\^2 = 1e\+400 is out of range: must be >= 1e-305 and <= 1e\+305 kg m\^2")
row("simulate-load-scale-overflow", A, sim("--param", "k=1e300", "--param", "L=1e-5",
                                           "--param", "m=1e11", "--param", "g=0"), 2,
    r"k/L = 1e\+305 is out of range: must be <= 1e\+299 N")
row("simulate-q0-one-number", A, ["simulate", "--engine", "exact", "--q0", "0.1", "--t-end", "1"],
    2, r"--q0 '0.1': expected two comma-separated numbers")
row("simulate-q0-text", A, ["simulate", "--engine", "exact", "--q0", "a,b", "--t-end", "1"],
    2, r"--q0 'a,b': expected two")
row("simulate-q0-beyond-pi", A, ["simulate", "--engine", "exact", "--q0", "4,0", "--t-end", "1"],
    2, r"q1 = 4.0 is out of range: .*<= 3.14159 rad")
row("simulate-qdot0-nan", A, sim("--qdot0", "nan,0"), 2, r"qdot1 = nan is out of range")
row("simulate-t-end-zero", A, ["simulate", "--engine", "exact", "--q0", "0,0", "--t-end", "0"],
    2, r"--t-end: t_end = 0.0 is out of range: must be a finite number > 0 s")
row("simulate-t-end-negative", A, ["simulate", "--engine", "exact", "--q0", "0,0", "--t-end",
                                   "-1"], 2, r"--t-end: t_end = -1.0 is out of range")
row("simulate-t-end-text", A, ["simulate", "--engine", "exact", "--q0", "0,0", "--t-end", "x"],
    2, r"argument --t-end: invalid float value: 'x'")
row("simulate-dt-above-t-end", A, sim("--dt", "1"), 2, r"--dt: dt = 1.0 is out of range: must "
    r"be > 0 and <= t_end = 0.1 s")
row("simulate-rtol-one", A, sim("--rtol", "1"), 2, r"--rtol: rtol = 1.0 is out of range: .*<= 0.1")
row("simulate-rtol-zero", A, sim("--rtol", "0"), 2, r"--rtol: rtol = 0.0 is out of range")
# the issue's memory blow-ups: the output size is checked before anything is allocated
row("why-simulate-t-end-1e9", A, ["simulate", "--engine", "exact", "--q0", "0.1,0.1",
                                  "--t-end", "1e9", "--dt", "0.01"], 2,
    r"--dt: dt = 0.01 is out of range: gives 1e\+11 output samples x 5 columns = 5e\+11 values, "
    r"above the output limit of 5e\+07 values \(400 MB", no_compute=True)
row("why-simulate-dt-1e-300", A, sim("--dt", "1e-300"), 2,
    r"--dt: dt = 1e-300 is out of range: gives 1e\+299 output samples .*output limit of 5e\+07",
    no_compute=True)
row("simulate-max-steps-zero", A, sim("--max-steps", "0"), 2,
    r"--max-steps: max_steps = 0 is out of range: must be a finite number >= 1")
row("simulate-max-steps-text", A, sim("--max-steps", "many"), 2,
    r"argument --max-steps: invalid int value: 'many'")
row("simulate-max-wall-negative", A, sim("--max-wall-time", "-1"), 2,
    r"--max-wall-time: max_wall_time = -1.0 is out of range: must be a finite number > 0 s")
row("simulate-param-empty-key", A, sim("--param", "=1"), 2, r"--param '': unknown key")
row("simulate-q0-three", A, ["simulate", "--engine", "exact", "--q0", "0.1,0.1,0.1", "--t-end",
                             "1"], 2, r"--q0 '0.1,0.1,0.1': expected two comma-separated")
row("simulate-dt-negative", A, sim("--dt", "-0.1"), 2, r"--dt: dt = -0.1 is out of range")
row("simulate-dt-nan", A, sim("--dt", "nan"), 2, r"--dt: dt = nan is out of range")
row("simulate-rtol-nan", A, sim("--rtol", "nan"), 2, r"--rtol: rtol = nan is out of range")
row("simulate-max-wall-nan", A, sim("--max-wall-time", "nan"), 2,
    r"--max-wall-time: max_wall_time = nan is out of range")
row("simulate-max-steps-huge", A, sim("--max-steps", "10000000000000"), 2,
    r"--max-steps: max_steps = 10000000000000 is out of range: .*<= 1e\+12")
row("stability-F-inf", A, ["stability", "--param", "F=inf"], 2, r"F = inf is out of range")
row("run-suite-is-directory", A, ["run", "notes"], 2,
    r"notes: suite: field 'SUITE': is a directory, not a regular file")
row("simulate-missing-q0", A, ["simulate", "--engine", "exact", "--t-end", "1"], 2,
    r"the following arguments are required: --q0")
row("unknown-command", A, ["fly"], 2, r"unknown command 'fly'; commands: run, ")
row("run-jobs-zero", A, ["run", "smoke", "--jobs", "0"], 2, r"--jobs 0: must be an integer >= 1")
row("run-unknown-suite", A, ["run", "nosuchsuite"], 2, r"nosuchsuite: suite: field 'SUITE': no "
    r"such file and no shipped suite of that name; shipped: .*default")
row("bench-n-zero", A, ["bench", "--n", "0"], 2, r"--n 0: must be an integer >= 1")
row("stability-param-unknown", A, ["stability", "--param", "c=1"], 2, r"--param 'c': unknown key")
row("why-stability-g-1e300", A, ["stability", "--param", "g=1e300"], 2,
    r"gamma = 1e\+298 is out of range: must be <= 1e\+06")
row("why-stability-L-1e300", A, ["stability", "--param", "L=1e300"], 2,
    r"gamma = 9.81e\+298 is out of range")
row("why-stability-m-1e300-k-1e-300", A, ["stability", "--param", "m=1e300", "--param",
                                          "k=1e-300"], 2, r"gamma = 9.81e\+600 is out of range")

# == class suite: suite files ================================================================
S = "suite"


def srow(id, text, message, code=2, **kw):
    row(id, S, ["run", "s.toml", "--jobs", "1"], code, message,
        files={"s.toml": text} if isinstance(text, (str, bytes)) else text, no_compute=code == 2,
        **kw)


# the issue's data loss: a suite named ".." wrote its results one folder up
srow("why-suite-name-dotdot", suite_text(name=".."),
     r"s.toml: suite: field 'name': '\.\.': must be a plain file name")
srow("suite-name-dot", suite_text(name="."), r"field 'name': '\.': must be a plain file name")
srow("suite-name-path", suite_text(name="../elsewhere"), r"field 'name': '\.\./elsewhere'")
srow("suite-name-absolute", suite_text(name="/tmp/x"), r"field 'name': '/tmp/x'")
srow("suite-name-hidden", suite_text(name=".hidden"), r"field 'name': '\.hidden'")
srow("suite-name-option", suite_text(name="-rf"), r"field 'name': '-rf'")
srow("suite-name-space", suite_text(name="my suite"), r"field 'name': 'my suite'")
srow("suite-name-too-long", suite_text(name="x" * 101), r"field 'name': 'x{101}': .*at most 100")
srow("suite-name-number", 'name = 3\n' + suite_text().split("\n", 1)[1],
     r"field 'name': 3: must be a plain file name")
srow("suite-case-name-dotdot", suite_text(case=".."), r"case #1: field 'name': '\.\.': must be "
     r"a plain file name .*names the case's files")
srow("suite-case-name-slash", suite_text(case="a/b"), r"case #1: field 'name': 'a/b'")
srow("suite-case-name-hidden", suite_text(case=".c"), r"case #1: field 'name': '\.c'")
srow("suite-case-duplicate", suite_text() + '[[case]]\nname = "c"\n',
     r"case 'c': field 'name': duplicate case name")
srow("suite-unknown-top-key", "colour = 1\n" + suite_text(), r"suite: field 'colour': unknown key")
srow("suite-unknown-case-key", suite_text(case_extra="speed = 1"),
     r"case 'c': field 'speed': unknown key")
srow("suite-toml-syntax", suite_text(case_extra="q0 = [0.1, 0.1\ndescription = 'x'"),
     r"field 'q0': TOML syntax error")
srow("suite-not-utf8", b"name = \"\xff\xfe\"\n", r"s.toml: suite: field '\?': not UTF-8 text")
srow("suite-empty", "", r"suite: field 'case': missing field: a suite needs at least one")
srow("why-suite-F-1e20", suite_text(case_extra="params = { F = 1e20 }"),
     r"case 'c': field 'params.f': f = 1e\+18 is out of range: must be <= 1e\+06")
srow("suite-load-ratio-negative", suite_text(case_extra="params = { load_ratio = -1 }"),
     r"field 'params.load_ratio'")
srow("suite-t-end-1e9", suite_text(case_extra="t_end = 1e9"),
     r"case 'c': field 'settings.exact.dt': dt = 0.01 is out of range: gives 1e\+11 output "
     r"samples x 5 columns .*limit of 5e\+07")
srow("suite-dt-out-tiny", suite_text(case_extra="dt_out = 1e-300"),
     r"field 'settings.exact.dt': dt = 1e-300 is out of range: gives")
srow("suite-engine-default-step-too-many", suite_text(
    case_extra='simulators = ["exact", "pybullet"]\nt_end = 1e4\ndt_out = 10.0'),
    r"field 'settings.pybullet.dt': pybullet's default step 0.0001 s: dt = 0.0001 is out of "
    r"range: gives 1e\+08 output samples")
srow("suite-max-steps-zero", suite_text(defaults="[defaults.settings.exact]\nmax_steps = 0"),
     r"field 'settings.exact.max_steps': max_steps = 0 is out of range")
srow("suite-max-steps-float", suite_text(defaults="[defaults.settings.exact]\nmax_steps = 1.5"),
     r"field 'settings.exact.max_steps': 1.5 \(float\) is not an integer")
srow("suite-max-wall-negative", suite_text(defaults="[defaults.settings.paper]\n"
                                                    "max_wall_time = -2"),
     r"field 'settings.paper.max_wall_time'")
srow("suite-expect-error-text", suite_text(case_extra='expect_error = "yes"'),
     r"field 'expect_error': 'yes' \(str\) is not true or false")
srow("suite-missing-file", {}, r"s.toml: suite: field 'SUITE': no such file")
srow("suite-q0-beyond-bound", suite_text(case_extra="q0 = [2.0, 0.0]\nmax_angle = 1.5"),
     r"field 'q0': \[2.0, 0.0\]: must lie inside \|q\| < max_angle")

# == class stability: extreme but valid values give the right answer =========================
ST = "stability"
ZIEGLER = (3.5 - 2 ** 0.5)


def stab_check(expected_flutter_per_kL, k=100.0, L=1.0):
    def check(tmp, out, err):
        line = next(ln for ln in out.splitlines() if ln.startswith("flutter load"))
        if expected_flutter_per_kL is None:
            assert line.split(":", 1)[1].strip() == "None", line
        else:
            got = float(line.split(":", 1)[1].split()[0])
            # the printed value has 10 significant digits; the root itself is ~4 eps
            assert got == pytest.approx(expected_flutter_per_kL * k / L, rel=1e-9), line
    return check


# the issue's silent wrong answer: at m = 1e-300 gamma ~ 1e-301 is negligible and the flutter
# load is Ziegler's (7/2 - sqrt 2) k/L = 208.58 N (it does not depend on m then)
row("why-stability-m-1e-300", ST, ["stability", "--param", "m=1e-300"], 0, r"flutter load",
    check=stab_check(ZIEGLER))
row("stability-m-1e-300-k-1e-300", ST, ["stability", "--param", "m=1e-300", "--param",
                                        "k=1e-300", "--param", "g=0"], 0, r"flutter load",
    check=stab_check(ZIEGLER, k=1e-300))
row("stability-k-1e290-m-1e290", ST, ["stability", "--param", "m=1e290", "--param", "k=1e290",
                                      "--param", "g=0"], 0, r"flutter load",
    check=stab_check(ZIEGLER, k=1e290))
row("stability-L-1e-100", ST, ["stability", "--param", "L=1e-100", "--param", "m=1e100",
                               "--param", "g=0"], 0,
    r"flutter load", check=stab_check(ZIEGLER, L=1e-100))
# gamma = 1e6 (valid, the upper end): the column buckles under its own weight at F = 0
row("stability-gamma-upper-end", ST, ["stability", "--param", "g=1e8"], 0,
    r"divergence load : 0 N", check=stab_check(None))
row("stability-json-extreme", ST, ["stability", "--json", "--param", "m=1e-300"], 0,
    r'"flutter_load": 208.578643762')

# == class budget: budgets, output size, cases in status error ================================
B = "budget"
FAST = ["--param", "k=1e8"]   # time scale 1e-4 s: ~1e5 steps per simulated second
row("simulate-step-budget", B, ["simulate", "--engine", "exact", "--q0", "0.01,0", "--t-end",
                                "10", "--dt", "0.01", "--max-steps", "200", *FAST,
                                "--out", "t.csv"], 1,
    r"crossval: exact: budget at t = .* s: DOP853: step budget of 200 steps spent",
    check=lambda tmp, out, err: (tmp / "t.csv").read_text().startswith("t,q1,q2"))
row("simulate-step-budget-radau", B, ["simulate", "--engine", "exact", "--q0", "0.01,0",
                                      "--t-end", "10", "--max-steps", "100", *FAST,
                                      "--out", "t.csv"], 1,
    r"budget at t = .*step budget of 100 steps spent")
row("simulate-wall-budget", B, ["simulate", "--engine", "paper", "--q0", "0.01,0", "--t-end",
                                "10", "--max-wall-time", "0.2", *FAST, "--out", "t.csv"], 1,
    r"crossval: paper: budget at t = .* s: DOP853: wall-clock budget of 0.2 s spent")
row("suite-case-budget-fails-suite", B, ["run", "s.toml", "--jobs", "1"], 1,
    r"FAIL case c: status error .*\n.*FAILED",
    files={"s.toml": suite_text(defaults="[defaults.settings.exact]\nmax_steps = 20",
                                case_extra="params = { k = 1e8 }\nsimulators = [\"exact\"]")},
    check=lambda tmp, out, err: "exact budget: DOP853: step budget of 20 steps" in out)
row("suite-case-budget-expected", B, ["run", "s.toml", "--jobs", "1"], 0,
    r"0 checks, 0 failed; PASSED",
    files={"s.toml": suite_text(defaults="[defaults.settings.exact]\nmax_steps = 20",
                                case_extra="params = { k = 1e8 }\nsimulators = [\"exact\"]\n"
                                           "expect_error = true")})


row("simulate-engine-step-budget", B, ["simulate", "--engine", "exudyn-tree", "--q0", "0.01,0",
                                       "--t-end", "10", "--max-steps", "100", *FAST,
                                       "--out", "t.csv"], 1,
    r"crossval: exudyn-tree: budget at t = .* s: exudyn-tree: step budget of 100 steps spent")
row("simulate-rk4-wall-budget", B, ["simulate", "--engine", "exact", "--integrator", "RK4",
                                    "--q0", "0.01,0", "--t-end", "10", "--dt", "1e-5",
                                    "--max-wall-time", "0.2", *FAST, "--out", "t.csv"], 1,
    r"crossval: exact: budget at t = .* s: RK4: wall-clock budget of 0.2 s spent")
# fixed-step engines (one shared record loop, models.trajectory.FixedStepRecorder): the wall
# budget; Drake only where its optional package is installed
for _engine in ("pybullet", "mujoco") + (("drake",) if importlib.util.find_spec("pydrake") else ()):
    row(f"simulate-{_engine}-wall-budget", B, ["simulate", "--engine", _engine, "--q0", "0.01,0",
                                               "--t-end", "10", "--dt", "1e-5",
                                               "--max-wall-time", "0.2", "--out", "t.csv"], 1,
        rf"crossval: {_engine}: budget at t = .* s: {_engine}: wall-clock budget of 0.2 s spent")
row("suite-case-wall-budget-fails-suite", B, ["run", "s.toml", "--jobs", "1"], 1,
    r"paper budget: DOP853: wall-clock budget of 0.2 s spent(.*\n)*FAIL case c: status error",
    files={"s.toml": suite_text(defaults="[defaults.settings.paper]\nmax_wall_time = 0.2",
                                case_extra="params = { k = 1e8 }\nt_end = 5.0\n"
                                           "simulators = [\"exact\", \"paper\"]\n"
                                           "[case.settings.exact]\nmax_steps = 10")})


def _memory_error(monkeypatch):
    def boom(*a, **k):
        raise MemoryError("Unable to allocate 745. GiB")
    monkeypatch.setattr(simulators, "simulate", boom)


# the issue's silent pass: every simulator of a case failed with a MemoryError, the suite
# said PASSED and exited 0
row("why-all-simulators-memoryerror", B, ["run", "s.toml", "--jobs", "1"], 1,
    r"c: exact error: MemoryError: Unable to allocate.*\n(.*\n)*FAIL case c: status error",
    files={"s.toml": suite_text()}, setup=lambda tmp, mp, tpl: _memory_error(mp))

# == class paths: every output checked before any computation ===============================
P = "paths"
RO = "/proc/crossval-hostile"     # /proc refuses new files, even to root


def prow(id, argv, message, files=None, **kw):
    row(id, P, argv, 2, message, files=files or {}, no_compute=True, **kw)


prow("why-simulate-out-is-dir", sim("--out", "notes"), r"--out notes: is a directory")
prow("why-simulate-out-under-file", sim("--out", "cases.csv/t.csv"),
     r"--out cases.csv/t.csv: cases.csv is not a directory \(a file is in the way\)")
prow("why-simulate-out-read-only", sim("--out", f"{RO}/t.csv"),
     rf"--out {RO}/t.csv: (folder /proc is not writable|/proc/crossval-hostile)")
prow("simulate-out-deep-under-file", sim("--out", "run.json/a/b/t.csv"),
     r"--out run.json/a/b/t.csv: run.json is not a directory")
prow("simulate-out-dot", sim("--out", "."), r"--out \.: is not a file name")
prow("run-out-is-file", ["run", "s.toml", "--out", "cases.csv"],
     r"--out cases.csv: exists and is not a directory", files={"s.toml": suite_text()})
prow("run-out-under-file", ["run", "s.toml", "--out", "cases.csv/res"],
     r"--out cases.csv/res: cases.csv is not a directory", files={"s.toml": suite_text()})
prow("run-out-read-only", ["run", "s.toml", "--out", f"{RO}/res"],
     rf"--out {RO}/res: folder /proc is not writable", files={"s.toml": suite_text()})
prow("run-default-folder-under-file", ["run", "s.toml"],
     r"results folder reports/s: reports/s is not a directory|results folder reports/s: exists "
     r"and is not a directory", files={"s.toml": suite_text(), "reports/s": "a file\n"})
prow("report-out-is-dir", ["report", "notes", "--out", "notes"], r"--out notes: is a directory")
prow("report-out-under-file", ["report", "notes", "--out", "run.json/r.html"],
     r"--out run.json/r.html: run.json is not a directory")
prow("report-out-read-only", ["report", "notes", "--out", f"{RO}/r.html"],
     rf"--out {RO}/r.html: folder /proc is not writable")
prow("report-summary-is-dir", ["report", "notes", "--out", "x/r.html"],
     r"summary x/summary.md: is a directory", files={"x/summary.md/keep": "dir in the way\n"})
prow("golden-update-golden-is-dir", ["golden", "--update", "--golden", "notes"],
     r"--golden notes: is a directory")
prow("golden-update-under-file", ["golden", "--update", "--golden", "cases.csv/g.json"],
     r"--golden cases.csv/g.json: cases.csv is not a directory")


# == class store: corrupt stored files -- readers ============================================
STO = "store"


def corrupt(rel, how):
    """setup: copy the results template to ./res, then apply ``how(path)`` to res/rel."""
    def setup(tmp, mp, tpl):
        import shutil
        shutil.copytree(tpl, tmp / "res")
        how(tmp / "res" / rel)
    setup.needs_results = True
    return setup


def truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def empty(path):
    path.write_bytes(b"")


def replace_text(old, new):
    def how(path):
        text = path.read_text()
        assert old in text, (path, old)
        path.write_text(text.replace(old, new, 1))
    return how


def json_edit(fn):
    def how(path):
        import json
        doc = json.loads(path.read_text())
        path.write_text(json.dumps(fn(doc)))
    return how


def npz_edit(fn):
    def how(path):
        import numpy as np
        with np.load(path) as z:
            arrays = {k: z[k] for k in z.files}
        fn(arrays)
        np.savez(path, **arrays)
    return how


def _set(d, k, v):
    d[k] = v
    return d


def srow_report(id, rel, how, message):
    row(id, STO, ["report", "res"], 2, message, setup=corrupt(rel, how), no_compute=True)


srow_report("why-report-metrics-empty", "metrics.csv", empty,
            r"res/metrics.csv: empty file, no header")
srow_report("report-metrics-not-number", "metrics.csv", replace_text("\nc,", "\nc,x,y,max_err,abc,rad\nc,"),
            r"res/metrics.csv: line 2: column 'value' = 'abc' is not a number")
srow_report("report-metrics-no-value-column", "metrics.csv",
            replace_text("case,a,b,metric,value,unit", "case,a,b,metric,val,unit"),
            r"res/metrics.csv: header lacks column\(s\) value")
srow_report("report-metrics-ragged", "metrics.csv", replace_text("\nc,", "\nc,paper\nc,"),
            r"res/metrics.csv: line 2: 6 columns expected")
srow_report("why-report-run-json-garbage", "run.json", replace_text("{", "{{", ),
            r"res/run.json: not valid JSON")
srow_report("report-run-json-empty", "run.json", empty, r"res/run.json: empty file")
srow_report("report-run-json-list", "run.json", json_edit(lambda d: [d]),
            r"res/run.json: expected a JSON object, found list")
srow_report("report-run-json-no-cases", "run.json", json_edit(lambda d: {k: v for k, v in d.items()
                                                                         if k != "cases"}),
            r"res/run.json: missing key 'cases'")
srow_report("report-run-json-cases-type", "run.json", json_edit(lambda d: _set(d, "cases", "c")),
            r"res/run.json: key 'cases' is str, expected an array")
srow_report("report-run-json-case-unnamed", "run.json",
            json_edit(lambda d: _set(d, "cases", [{"status": "ok"}])),
            r"res/run.json: cases\[0\] lacks its 'case' name")
srow_report("report-run-json-not-utf8", "run.json", lambda p: p.write_bytes(b"\xff\xfe{}"),
            r"res/run.json: not UTF-8 text")
srow_report("report-cases-no-status", "cases.csv", replace_text("case,status", "case,state"),
            r"res/cases.csv: header lacks column\(s\) status")
srow_report("why-report-npz-truncated", "trajectories/c.npz", truncate,
            r"res/trajectories/c.npz: not a readable .npz")
srow_report("report-npz-empty", "trajectories/c.npz", empty,
            r"res/trajectories/c.npz: not a readable .npz")
srow_report("report-npz-text", "trajectories/c.npz", lambda p: p.write_text("hello"),
            r"res/trajectories/c.npz: not a readable .npz")
srow_report("report-npz-wrong-shape", "trajectories/c.npz",
            npz_edit(lambda a: a.update(exact__y=a["exact__y"][:, :3])),
            r"res/trajectories/c.npz: 'exact': shapes t \(\d+,\), y \(\d+, 3\); expected")
srow_report("report-npz-nan", "trajectories/c.npz",
            npz_edit(lambda a: a["paper__y"].__setitem__((3, 1), float("nan"))),
            r"res/trajectories/c.npz: 'paper': non-finite samples")
srow_report("report-npz-time-backwards", "trajectories/c.npz",
            npz_edit(lambda a: a["exact__t"].__setitem__(2, -1.0)),
            r"res/trajectories/c.npz: 'exact': times not increasing")
srow_report("report-npz-status-unknown", "trajectories/c.npz",
            npz_edit(lambda a: a.update(paper__status=np.array("splendid"))),
            r"res/trajectories/c.npz: 'paper': unknown status 'splendid'")
srow_report("report-npz-array-missing", "trajectories/c.npz",
            npz_edit(lambda a: a.pop("exact__t")),
            r"res/trajectories/c.npz: array 'exact__t' missing")
row("report-not-a-results-dir", STO, ["report", "notes"], 2,
    r"results_dir = 'notes' is out of range: must hold run.json", no_compute=True)
row("report-missing-dir", STO, ["report", "nowhere"], 2,
    r"results_dir = 'nowhere' is out of range: must be a results directory", no_compute=True)


def golden_setup(fn):
    """setup: ./g.json = the project's golden file edited by ``fn``; recomputing is an error."""
    def setup(tmp, mp, tpl):
        import json

        import crossval.golden as golden
        src = Path(__file__).resolve().parent / "golden" / "truncation_golden.json"
        doc = json.loads(src.read_text())
        (tmp / "g.json").write_text(json.dumps(fn(doc)))

        def boom(*a, **k):
            raise AssertionError("figures recomputed although the golden file is bad")
        mp.setattr(golden, "compute_figures", boom)
    return setup


def _fig(doc, key, value=None, drop=False):
    f = doc["figures"][1]
    if drop:
        f.pop(key)
    else:
        f[key] = value
    return doc


def _drop(doc, i, *keys):
    for key in keys:
        doc["figures"][i].pop(key)
    return doc


def _detail(doc, key, value):
    doc["figures"][1]["details"][key] = value
    return doc


def _big_golden(tmp, mp, tpl):
    """a sparse golden file 1 byte beyond the size bound (no disk used): refused unread"""
    from crossval.golden_file import MAX_GOLDEN_BYTES
    with open(tmp / "big.json", "wb") as fh:
        fh.truncate(MAX_GOLDEN_BYTES + 1)


row("why-golden-figure-lacks-tolerance", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: figures\[1\] '.*': lacks 'rel'", setup=golden_setup(
        lambda d: _drop(d, 1, "rel", "abs")), no_compute=True)
row("golden-tolerance-abs-missing", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: figures\[2\] '.*': lacks 'abs'",
    setup=golden_setup(lambda d: _drop(d, 2, "abs")), no_compute=True)
row("golden-tolerance-negative", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: figures\[1\] '.*': 'abs' = -1: must be a finite number >= 0",
    setup=golden_setup(lambda d: _fig(d, "abs", -1)), no_compute=True)
row("golden-reason-missing", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: figures\[1\] '.*': lacks 'reason'",
    setup=golden_setup(lambda d: _fig(d, "reason", drop=True)), no_compute=True)
row("golden-reason-empty", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: figures\[1\] '.*': 'reason' is empty",
    setup=golden_setup(lambda d: _fig(d, "reason", "  ")), no_compute=True)
row("golden-value-text", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: figures\[1\] '.*': 'value' = '1e-3': must be a number or null",
    setup=golden_setup(lambda d: _fig(d, "value", "1e-3")), no_compute=True)
row("golden-value-nan", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: figures\[1\] '.*': 'value' = nan: must be a finite number or null",
    setup=golden_setup(lambda d: _fig(d, "value", float("nan"))), no_compute=True)
row("golden-details-inf", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: figures\[1\]\.details\.bogus: not a finite number",
    setup=golden_setup(lambda d: _detail(d, "bogus", float("inf"))), no_compute=True)
row("golden-slow-not-bool", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: figures\[1\] '.*': 'slow' = 'no': must be true/false",
    setup=golden_setup(lambda d: _fig(d, "slow", "no")), no_compute=True)
row("golden-figure-unknown-key", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: figures\[1\] '.*': unknown key 'tolerance'",
    setup=golden_setup(lambda d: _fig(d, "tolerance", {"rel": 1, "abs": 0})), no_compute=True)
row("golden-duplicate-id", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: figures\[1\] '.*': duplicate id",
    setup=golden_setup(lambda d: _fig(d, "figure", d["figures"][0]["figure"])),
    no_compute=True)
row("golden-other-group", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: 'group' = 'chain': the file of group 'truncation' was expected",
    setup=golden_setup(lambda d: {**d, "group": "chain"}), no_compute=True)
row("golden-older-schema", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: 'schema' = 1: not a golden file of schema 2",
    setup=golden_setup(lambda d: {**d, "schema": 1}), no_compute=True)
row("golden-beyond-size-bound", STO, ["golden", "--golden", "big.json"], 2,
    r"big.json: golden file of 4194305 bytes, beyond the bound of 4194304 bytes",
    setup=_big_golden, no_compute=True)
row("golden-not-json", STO, ["golden", "--golden", "notes/readme.txt"], 2,
    r"notes/readme.txt: unreadable golden file", no_compute=True)
row("golden-missing", STO, ["golden", "--golden", "nothere.json"], 2,
    r"nothere.json: no golden file; create it deliberately", no_compute=True)


# == class store, continued: corrupt cached files -- the cache is not trusted blindly =========
RES = ("res/*", "res/*/*", "res/*/*/*")   # the rerun rewrites its own folder


def sealed_edit(fn, rehash=True):
    """Edit res/cache/cases/c.json's record with ``fn``; with ``rehash`` the record hash is
    recomputed, so that the schema check (not the hash) must catch it."""
    def how(path):
        import json

        from crossval.integrity import sha256_json
        doc = json.loads(path.read_text())
        fn(doc["record"])
        if rehash:
            doc["record_sha256"] = sha256_json(doc["record"])
        path.write_text(json.dumps(doc))
    return how


def _template_metric(tpl):
    import csv
    with (tpl / "metrics.csv").open() as fh:
        return next(r["value"] for r in csv.DictReader(fh) if r["metric"] == "max_err")


def recomputed(tmp, out, err):
    """The rerun recomputed the case: its metric is the template's again, and the folder
    passes what the report checks before it reads (building the report itself takes ~8 s:
    done once, in ``recomputed_and_reported``)."""
    import csv

    from crossval.validate import check_results_dir
    with (tmp / "res" / "metrics.csv").open() as fh:
        got = next(r["value"] for r in csv.DictReader(fh) if r["metric"] == "max_err")
    assert got == _template_metric(_TEMPLATE[0]), got
    check_results_dir(tmp / "res")


def recomputed_and_reported(tmp, out, err):
    """As ``recomputed``, and the report builds (the issue: the reused truncated .npz later
    crashed it)."""
    recomputed(tmp, out, err)
    assert cli_main(["report", str(tmp / "res")]) == 0


_TEMPLATE: list[Path] = []


def rerun_row(id, rel, how, message, check=None, **kw):
    setup = corrupt(rel, how)

    def setup_and_remember(tmp, mp, tpl):
        _TEMPLATE[:] = [tpl]
        setup(tmp, mp, tpl)
    setup_and_remember.needs_results = True
    row(id, STO, ["run", "s.toml", "--jobs", "1", "--out", "res"], 0, message,
        files={"s.toml": suite_text()}, setup=setup_and_remember, may_change=RES,
        check=check or recomputed, **kw)


NOT_REUSED = r"crossval: s: cached case 'c' not reused \({}.*\); recomputing it"
rerun_row("why-run-npz-truncated", "trajectories/c.npz", truncate,
          NOT_REUSED.format(r"c.npz: content hash differs from the one written \(truncated"),
          check=recomputed_and_reported)
rerun_row("why-run-npz-emptied", "trajectories/c.npz", empty,
          NOT_REUSED.format(r"c.npz: content hash differs"))
rerun_row("run-npz-deleted", "trajectories/c.npz", lambda p: p.unlink(),
          NOT_REUSED.format(r"c.npz is missing"))
rerun_row("why-run-metric-edited", "cache/cases/c.json",
          sealed_edit(lambda r: r["metrics"][0].update(value=1e-12), rehash=False),
          NOT_REUSED.format(r"record content hash differs from the one written"))
rerun_row("why-run-record-missing-key", "cache/cases/c.json",
          sealed_edit(lambda r: r.pop("status")),
          NOT_REUSED.format(r"record: missing key 'status'"))
rerun_row("why-run-record-wrong-type", "cache/cases/c.json",
          sealed_edit(lambda r: r.update(metrics="none")),
          NOT_REUSED.format(r"record: key 'metrics' is str"))
rerun_row("run-record-metric-row-type", "cache/cases/c.json",
          sealed_edit(lambda r: r["metrics"][0].update(value="small")),
          NOT_REUSED.format(r"record metrics\[0\]: key 'value' is str"))
rerun_row("run-record-simulator-type", "cache/cases/c.json",
          sealed_edit(lambda r: r["simulators"]["exact"].update(n_samples="21")),
          NOT_REUSED.format(r"record simulators.exact: key 'n_samples' is str"))
rerun_row("run-record-not-json", "cache/cases/c.json", lambda p: p.write_text("{nope"),
          NOT_REUSED.format(r"unreadable record \(JSONDecodeError\)"))
rerun_row("run-record-list", "cache/cases/c.json", lambda p: p.write_text("[1, 2]"),
          NOT_REUSED.format(r"record is list, not an object"))
rerun_row("run-record-old-schema", "cache/cases/c.json",
          json_edit(lambda d: _set(d, "schema", 1)),
          NOT_REUSED.format(r"record of schema 1, not 2"))


def _npz_reshaped_rehashed(path):
    """Other arrays under a matching hash: the shapes check must catch it."""
    import json

    from crossval.integrity import npz_bytes, sha256_bytes
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["paper__t"], arrays["paper__y"] = arrays["paper__t"][:5], arrays["paper__y"][:5]
    blob = npz_bytes(arrays)
    path.write_bytes(blob)
    rec = path.parents[1] / "cache" / "cases" / "c.json"
    doc = json.loads(rec.read_text())
    doc["arrays_sha256"] = sha256_bytes(blob)
    rec.write_text(json.dumps(doc))


rerun_row("run-npz-shapes-changed", "trajectories/c.npz", _npz_reshaped_rehashed,
          NOT_REUSED.format(r"c.npz: array shapes differ from the ones written"))
def _users_tmp_kept(tmp, out, err):
    recomputed(tmp, out, err)
    for rel in ("res/.notes.tmp", "res/trajectories/.c.npz.mine.tmp"):
        assert (tmp / rel).read_text() == "the user's own\n", rel


rerun_row("why-run-leftover-temp-files", "trajectories/.crossval-tmp.c.npz.k2j3",
          lambda p: (p.write_bytes(b"half"),
                     (p.parents[1] / ".crossval-tmp.run.json.x1").write_text("{"),
                     (p.parents[1] / ".notes.tmp").write_text("the user's own\n"),
                     (p.parent / ".c.npz.mine.tmp").write_text("the user's own\n")),
          r"crossval: s: removed 2 temporary file\(s\) left by an interrupted run in res",
          check=_users_tmp_kept)
srow_report("report-metric-edited-after-run", "metrics.csv",
            replace_text(",max_err,", ",max_err,1", ),
            r"res/metrics.csv: content differs from the sha256 recorded in run.json")
srow_report("report-npz-replaced-after-run", "trajectories/c.npz",
            npz_edit(lambda a: a["exact__y"].__setitem__((0, 0), 0.3)),
            r"res/trajectories/c.npz: content differs from the sha256 recorded in run.json")

# == class concurrency: one folder, one suite, one run at a time ==============================
CON = "concurrency"
OTHER = suite_text(name="other", case="o")


def with_results(tmp, mp, tpl):
    import shutil
    shutil.copytree(tpl, tmp / "res")


with_results.needs_results = True


# the issue's data loss: a second suite into the folder deleted the first suite's cases
row("why-second-suite-refused", CON, ["run", "other.toml", "--out", "res", "--jobs", "1"], 2,
    r"results folder res belongs to suite 's' \(owner.json\); not running suite 'other' into "
    r"it: give --out another folder, or --replace", files={"other.toml": OTHER},
    setup=with_results, no_compute=True)


def _replaced(tmp, out, err):
    import json
    assert json.loads((tmp / "res" / "owner.json").read_text())["suite"] == "other"
    assert sorted(p.name for p in (tmp / "res" / "trajectories").iterdir()) == ["o.npz"]
    from crossval.validate import check_results_dir
    check_results_dir(tmp / "res")


row("second-suite-replace", CON, ["run", "other.toml", "--out", "res", "--jobs", "1",
                                  "--replace"], 0,
    r"crossval: other: --replace: res held suite 's'; its results were removed",
    files={"other.toml": OTHER}, setup=with_results, may_change=RES, check=_replaced)


def _stale_same_suite(tmp, out, err):
    names = sorted(p.name for p in (tmp / "res" / "trajectories").iterdir())
    assert names == ["d.npz"], names          # c belonged to this suite: removed
    assert sorted(p.name for p in (tmp / "res" / "cache" / "cases").iterdir()) == ["d.json"]


row("stale-files-same-suite-removed", CON, ["run", "s.toml", "--out", "res", "--jobs", "1"], 0,
    r"suite s: 1 cases", files={"s.toml": suite_text(case="d")}, setup=with_results,
    may_change=RES, check=_stale_same_suite)
row("run-into-user-folder", CON, ["run", "s.toml", "--out", "notes"], 2,
    r"results folder notes is not empty and holds no results of crossval \(owner.json\)",
    files={"s.toml": suite_text()}, no_compute=True)
row("run-into-working-folder", CON, ["run", "s.toml", "--out", "."], 2,
    r"results folder \. is not empty and holds no results of crossval",
    files={"s.toml": suite_text()}, no_compute=True)


def _unowned_crossval_files(tmp, mp, tpl):
    (tmp / "res" / "cache" / "cases").mkdir(parents=True)
    (tmp / "res" / "cache" / "cases" / "x.json").write_text("{}")


row("run-into-unowned-crossval-files", CON, ["run", "s.toml", "--out", "res"], 2,
    r"results folder res holds crossval files but no owner.json", files={"s.toml": suite_text()},
    setup=_unowned_crossval_files, no_compute=True)
_HELD: list[int] = []


def hold_lock(tmp, mp, tpl):
    """Another run holds the folder's lock (an flock on its own open file)."""
    import fcntl
    import json
    import shutil
    shutil.copytree(tpl, tmp / "res")
    fd = os.open(tmp / "res" / ".crossval.lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps({"pid": 4242, "host": "h", "what": "crossval run s",
                              "since": "t0"}).encode(), 0)
    _HELD.append(fd)


hold_lock.needs_results = True


def release(tmp, out, err):
    while _HELD:
        os.close(_HELD.pop())


row("why-concurrent-run-refused", CON, ["run", "s.toml", "--out", "res", "--jobs", "1"], 2,
    r"results folder res is in use by another crossval run \(pid 4242 on h, crossval run s "
    r"since t0\); wait for it to finish", files={"s.toml": suite_text()}, setup=hold_lock,
    check=release, no_compute=True)
row("report-while-run-in-progress", CON, ["report", "res"], 2,
    r"results folder res is in use by another crossval run \(pid 4242", setup=hold_lock,
    check=release, no_compute=True)
row("concurrent-other-suite-refused", CON, ["run", "other.toml", "--out", "res", "--jobs", "1"],
    2, r"results folder res belongs to suite 's'", files={"other.toml": OTHER},
    setup=hold_lock, check=release, no_compute=True)

# == class interrupt: Ctrl-C, SIGTERM, an interrupted write ===================================
INT = "interrupt"
THREE = suite_text() + '[[case]]\nname = "c2"\nq0 = [0.2, 0.1]\n[[case]]\nname = "c3"\nq0 = [0.05, 0.0]\n'


def _raise_on_case(exc, q1):
    """setup: the simulator raises ``exc`` when it starts the case with q1 = ``q1``."""
    def setup(tmp, mp, tpl):
        real = simulators.simulate

        def sim_(name, params, state0, settings, **kw):
            if state0.q[0] == q1:
                raise exc
            return real(name, params, state0, settings, **kw)
        mp.setattr(simulators, "simulate", sim_)
    return setup


def _no_temp_files(keep_done=()):
    def check(tmp, out, err):
        left = [p for p in tmp.rglob("*") if ".tmp" in p.name
                or p.name.startswith((".crossval-probe", ".crossval-tmp"))]
        assert not left, f"temporary files left: {left}"
        for rel in keep_done:
            assert (tmp / rel).is_file(), f"{rel}: a finished case was not kept"
    return check


def _terminated():
    from crossval.lifecycle import Terminated
    return Terminated(15)


row("interrupt-ctrl-c-during-run", INT, ["run", "s.toml", "--jobs", "1", "--out", "res"], 130,
    r"crossval: 1 finished case\(s\) are kept in res; run the same command again to resume\n"
    r"crossval: interrupted", files={"s.toml": THREE},
    setup=_raise_on_case(KeyboardInterrupt(), 0.2),
    check=_no_temp_files(("res/trajectories/c.npz",)))
row("interrupt-sigterm-during-run", INT, ["run", "s.toml", "--jobs", "1", "--out", "res"], 143,
    r"crossval: terminated \(SIGTERM\)", files={"s.toml": THREE},
    setup=_raise_on_case(_terminated(), 0.2), check=_no_temp_files(("res/trajectories/c.npz",)))
row("interrupt-ctrl-c-simulate", INT, sim("--out", "t.csv"), 130, r"crossval: interrupted",
    setup=_raise_on_case(KeyboardInterrupt(), 0.1), check=_no_temp_files())


def _interrupt_write(tmp, mp, tpl):
    """np.savez_compressed writes half a file, then Ctrl-C arrives."""
    import numpy as np_

    def half(fh, **arrays):
        fh.write(b"PK\x03\x04 half an npz")
        raise KeyboardInterrupt
    mp.setattr(np_, "savez_compressed", half)


row("interrupt-during-write", INT, ["run", "s.toml", "--jobs", "1", "--out", "res"], 130,
    r"crossval: interrupted", files={"s.toml": suite_text()}, setup=_interrupt_write,
    check=_no_temp_files())

# == sentinel tree outside the working folder: a link row must leave it as it was =============
#: files outside the working folder (``_outside(tmp)``) that links point to; every row
#: hashes the tree before and after and asserts it is unchanged
OUTSIDE_FILES = {
    "c.npz": b"PK outside: a cached case file of someone else\n",
    "x.npz": b"PK outside: another one\n",
    "c.json": b'{"outside": true}\n',
    "cells.json": b'{"cells": []}\n',
    "keep.json": b'{"keep": true}\n',
    ".leftover.tmp": b"a user's own temporary file\n",
    ".crossval-tmp.c.npz.1": b"named like a leftover of crossval, but outside\n",
    "t.csv": b"t,q1,q2\n",
    "lock.txt": b"not a lock\n",
    "g.json": b'{"figures": []}\n',
    "cells/cells.json": b'{"cells": []}\n',
    "cells/keep.json": b'{"keep": true}\n',
    "s.toml": suite_text().encode(),
}


def _outside(tmp: Path) -> Path:
    return tmp.parent / f"{tmp.name}-outside"


def _tree_hash(root: Path) -> dict[str, str]:
    """Every entry below ``root`` (not followed): kind and, for files, the sha256."""
    import hashlib
    import stat as stat_
    out = {}
    for p in sorted(root.rglob("*")):
        st = os.lstat(p)
        kind = "link" if stat_.S_ISLNK(st.st_mode) else "dir" if stat_.S_ISDIR(st.st_mode) \
            else "file" if stat_.S_ISREG(st.st_mode) else f"special:{stat_.S_IFMT(st.st_mode)}"
        out[str(p.relative_to(root))] = (kind + ":" + hashlib.sha256(p.read_bytes()).hexdigest()
                                         if kind == "file" else kind)
    return out


# == class links: no link is followed for writing or deleting ==================================
L = "links"


def linked(rel, target="", results=True, extra=None):
    """setup: (a copy of the results template at ./res, then) ./res/``rel`` replaced by a
    symbolic link to the outside folder's ``target`` ('' -- the folder itself)."""
    def setup(tmp, mp, tpl):
        import shutil
        if results:
            shutil.copytree(tpl, tmp / "res")
        p = tmp / rel
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        elif p.exists() or p.is_symlink():
            p.unlink()
        p.parent.mkdir(parents=True, exist_ok=True)
        os.symlink(_outside(tmp) / target if target else _outside(tmp), p)
        if extra is not None:
            extra(tmp, mp, tpl)
    setup.needs_results = results
    return setup


def lrow(id, argv, message, rel, target="", results=True, code=2, **kw):
    row(id, L, argv, code, message, setup=linked(rel, target, results), no_compute=code == 2,
        files=kw.pop("files", {"s.toml": suite_text()}), **kw)


RUN_RES = ["run", "s.toml", "--out", "res", "--jobs", "1"]
INSIDE = r"is a symbolic link \(to .*\) inside the results folder res: crossval neither writes"
# the issue's data loss: the rerun's cleanup deleted a cached case file outside through a link
lrow("why-run-linked-trajectories", RUN_RES, rf"res/trajectories: {INSIDE}", "res/trajectories")
lrow("run-linked-cache-cases", RUN_RES, rf"res/cache/cases: {INSIDE}", "res/cache/cases")
lrow("run-linked-cache", RUN_RES, rf"res/cache: {INSIDE}", "res/cache")
lrow("run-linked-case-npz", RUN_RES, rf"res/trajectories/c.npz: {INSIDE}",
     "res/trajectories/c.npz", "c.npz")
lrow("why-run-linked-lock", RUN_RES, rf"res/.crossval.lock: {INSIDE}", "res/.crossval.lock",
     "lock.txt")
lrow("run-linked-leftover-name", RUN_RES, rf"res/.crossval-tmp.run.json.ab12: {INSIDE}",
     "res/.crossval-tmp.run.json.ab12", ".crossval-tmp.c.npz.1")
lrow("run-linked-metrics", RUN_RES, rf"res/metrics.csv: {INSIDE}", "res/metrics.csv", "t.csv")
lrow("run-linked-owner", RUN_RES, rf"res/owner.json: {INSIDE}", "res/owner.json", "keep.json")
lrow("why-replace-linked-trajectories", ["run", "other.toml", "--out", "res", "--jobs", "1",
                                         "--replace"],
     rf"res/trajectories: {INSIDE}", "res/trajectories", files={"other.toml": OTHER})
lrow("replace-linked-folder", ["run", "other.toml", "--out", "lres", "--jobs", "1", "--replace"],
     r"--out lres: is a symbolic link \(.*\): crossval writes and deletes only inside a real "
     r"folder", "lres", results=False, files={"other.toml": OTHER})
lrow("run-out-dangling-link", ["run", "s.toml", "--out", "dl"], r"--out dl: is a symbolic link",
     "dl", "nothing-here", results=False)
lrow("why-map-force-linked-cells", ["map", "--model", "exact", "--n", "2", "--t-end", "1",
                                    "--out", "m", "--force"],
     r"m/exact/cells: is a symbolic link \(to .*\) inside the results folder m", "m/exact/cells",
     "cells", results=False)
lrow("map-out-link", ["map", "--model", "exact", "--n", "2", "--t-end", "1", "--out", "ml"],
     r"--out ml: is a symbolic link", "ml", results=False)
lrow("simulate-out-link", sim("--out", "l.csv"),
     r"--out l.csv: is a symbolic link to a regular file \(.*\): crossval does not write "
     r"through links", "l.csv", "t.csv", results=False)
lrow("report-out-link", ["report", "notes", "--out", "l.html"], r"--out l.html: is a symbolic "
     r"link", "l.html", "t.csv", results=False)
lrow("report-default-html-link", ["report", "res"], r"report res/report.html: is a symbolic "
     r"link", "res/report.html", "t.csv")
lrow("golden-update-link", ["golden", "--update", "--golden", "l.json"],
     r"--golden l.json: is a symbolic link", "l.json", "g.json", results=False)


# reading through a link is fine (the suite file is only read): the run writes its own folder
row("run-suite-read-through-link", L, ["run", "ls.toml", "--jobs", "1", "--out", "res"], 0,
    r"suite s: 1 cases", setup=linked("ls.toml", "s.toml", results=False))

# == class devices: outputs are regular files; a FIFO or device is never replaced or read =====
D = "devices"


def special(rel, kind):
    """setup: ./``rel`` made a character device (the null device's numbers, 1:3), a FIFO,
    a socket or a directory; the check asserts it is still one afterwards."""
    def setup(tmp, mp, tpl):
        import shutil
        import socket
        import stat as stat_
        if tpl is not None:
            shutil.copytree(tpl, tmp / "res")
        p = tmp / rel
        if p.exists():
            p.unlink()
        p.parent.mkdir(parents=True, exist_ok=True)
        if kind == "chr":
            try:
                os.mknod(p, stat_.S_IFCHR | 0o666, os.makedev(1, 3))
            except PermissionError:
                pytest.skip("mknod needs root")
        elif kind == "fifo":
            os.mkfifo(p)
        elif kind == "sock":
            s = socket.socket(socket.AF_UNIX)
            s.bind(str(p))
            _SOCKETS.append(s)
    return setup


_SOCKETS: list = []


def still(rel, kind):
    def check(tmp, out, err):
        import stat as stat_
        mode = os.lstat(tmp / rel).st_mode
        test = {"chr": stat_.S_ISCHR, "fifo": stat_.S_ISFIFO, "sock": stat_.S_ISSOCK}[kind]
        assert test(mode), f"{rel} is no longer a {kind}"
        while _SOCKETS:
            _SOCKETS.pop().close()
    return check


def drow(id, argv, message, rel, kind, results=False, code=2, **kw):
    setup = special(rel, kind)
    setup.needs_results = results
    row(id, D, argv, code, message, setup=setup, check=still(rel, kind), no_compute=code == 2,
        **kw)


NOT_REGULAR = r"is {}, not a regular file: not replaced"
# the issue's replaced device: --out naming a device node replaced it with a regular file
drow("why-simulate-out-char-device", sim("--out", "dev"),
     r"--out dev: " + NOT_REGULAR.format("a character device"), "dev", "chr")
drow("simulate-out-fifo", sim("--out", "ff"), r"--out ff: " + NOT_REGULAR.format(
    r"a FIFO \(named pipe\)"), "ff", "fifo")
drow("simulate-out-socket", sim("--out", "so"), r"--out so: " + NOT_REGULAR.format("a socket"),
     "so", "sock")
drow("report-out-char-device", ["report", "notes", "--out", "dev"],
     r"--out dev: " + NOT_REGULAR.format("a character device"), "dev", "chr")
drow("golden-update-fifo", ["golden", "--update", "--golden", "ff"],
     r"--golden ff: " + NOT_REGULAR.format(r"a FIFO \(named pipe\)"), "ff", "fifo")
drow("run-out-fifo", ["run", "s.toml", "--out", "ff"], r"--out ff: exists and is not a "
     r"directory", "ff", "fifo", files={"s.toml": suite_text()})
drow("map-out-char-device", ["map", "--model", "exact", "--n", "2", "--t-end", "1", "--out",
                             "dev"], r"--out dev: exists and is not a directory", "dev", "chr")
# inputs: a FIFO would block the reader forever, a device never end
drow("run-suite-fifo", ["run", "ff.toml"], r"ff.toml: suite: field 'SUITE': is a FIFO \(named "
     r"pipe\), not a regular file", "ff.toml", "fifo")
drow("golden-read-fifo", ["golden", "--golden", "ff"], r"ff: golden file is a FIFO \(named "
     r"pipe\), not a regular file", "ff", "fifo")
drow("report-results-fifo", ["report", "res"], r"res/metrics.csv: is a FIFO \(named pipe\) "
     r"inside the results folder res", "res/metrics.csv", "fifo", results=True)
drow("run-results-char-device", RUN_RES, r"res/cases.csv: is a character device inside the "
     r"results folder res", "res/cases.csv", "chr", results=True, files={"s.toml": suite_text()})


def _dev_null(tmp, mp, tpl):
    import stat as stat_
    assert stat_.S_ISCHR(os.stat("/dev/null").st_mode)


def _dev_null_still(tmp, out, err):
    import stat as stat_
    assert stat_.S_ISCHR(os.stat("/dev/null").st_mode), "/dev/null was replaced"


# run as root, the pattern of the issue would have replaced the system's /dev/null
row("why-simulate-out-dev-null", D, sim("--out", "/dev/null"),
    2, r"--out /dev/null: " + NOT_REGULAR.format("a character device"), setup=_dev_null,
    check=_dev_null_still, no_compute=True)
# /dev/stdout is a link (to /proc/self/fd/1): refused; stdout is what simulate writes without
# --out, to the terminal or a pipe, never replacing anything
row("simulate-out-dev-stdout", D, sim("--out", "/dev/stdout"), 2,
    r"--out /dev/stdout: is a symbolic link to .*crossval does not write through links",
    no_compute=True)
row("simulate-stdout-without-out", D, sim(), 0, r"^t,q1,q2,q1dot,q2dot\n0,0.1000+1,0.1000+1,0,0\n")

# == class resource: every resource error is one line, nothing half-written =================
R = "resource"


class _FailingFile:
    """A file whose writes fail with ``err`` after ``after`` bytes (a full disk, a read-only
    remount, permissions taken away while the command runs)."""

    def __init__(self, fh, err, after):
        self._fh, self._err, self._left = fh, err, after

    def write(self, data):
        import errno as errno_
        if len(data) > self._left:
            self._fh.write(data[: self._left])
            raise OSError(self._err, os.strerror(self._err)) if self._err != errno_.ENOENT \
                else FileNotFoundError(self._err, os.strerror(self._err))
        self._left -= len(data)
        return self._fh.write(data)

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()


def failing_writes(err, nth=0, after=10):
    """setup: the ``nth`` file crossval writes (0: the first) fails with ``err``."""
    def setup(tmp, mp, tpl):
        import shutil

        import crossval.paths as paths
        if getattr(setup, "needs_results", False):
            shutil.copytree(tpl, tmp / "res")
        real, count = paths._fdopen, [0]

        def fdopen(fd, *a, **k):
            fh = real(fd, *a, **k)
            count[0] += 1
            return _FailingFile(fh, err, after) if count[0] - 1 == nth else fh
        mp.setattr(paths, "_fdopen", fdopen)
    return setup


def rrow(id, argv, message, err, code=2, nth=0, results=False, **kw):
    setup = failing_writes(err, nth)
    setup.needs_results = results
    row(id, R, argv, code, message, setup=setup, check=_no_temp_files(), **kw)


import errno  # noqa: E402

# the issue's tracebacks on a full disk (simulate, run, report)
rrow("why-simulate-disk-full", sim("--out", "t.csv"),
     r"t.csv: No space left on device \(ENOSPC\)$", errno.ENOSPC)
rrow("simulate-read-only-fs", sim("--out", "t.csv"), r"t.csv: Read-only file system \(EROFS\)",
     errno.EROFS)
rrow("simulate-permission-denied", sim("--out", "t.csv"), r"t.csv: Permission denied \(EACCES\)",
     errno.EACCES)
rrow("simulate-folder-gone", sim("--out", "t.csv"), r"t.csv: No such file or directory "
     r"\(ENOENT\)", errno.ENOENT)
rrow("simulate-quota", sim("--out", "t.csv"), r"t.csv: Disk quota exceeded \(EDQUOT\)",
     errno.EDQUOT)
# an I/O error is the machine's, not fixable by another input: internal (exit 3), one line
rrow("simulate-io-error", sim("--out", "t.csv"), r"t.csv: Input/output error \(EIO\)",
     errno.EIO, code=3)
rrow("why-run-disk-full", RUN_RES, r"res/owner.json: No space left on device \(ENOSPC\)",
     errno.ENOSPC, files={"s.toml": suite_text()})
rrow("run-disk-full-mid-run", RUN_RES, r"res/trajectories/c.npz: No space left on device",
     errno.ENOSPC, nth=1, files={"s.toml": suite_text()}, may_add=("res/owner.json",))
rrow("why-report-disk-full", ["report", "res"], r"res/report.html: No space left on device",
     errno.ENOSPC, results=True)
rrow("map-disk-full", ["map", "--model", "exact", "--n", "2", "--t-end", "1", "--out", "m"],
     r"m/exact/cells/chunk-\d+.json: No space left on device \(ENOSPC\)", errno.ENOSPC)
row("map-out-under-file", R, ["map", "--model", "exact", "--n", "2", "--t-end", "1", "--out",
                              "cases.csv/m"], 2, r"--out cases.csv/m: cases.csv is not a "
    r"directory", no_compute=True)
row("map-out-read-only", R, ["map", "--model", "exact", "--n", "2", "--t-end", "1", "--out",
                             f"{RO}/m"], 2, rf"--out {RO}/m: folder /proc is not writable",
    no_compute=True)


def _raise_in(module, name, exc):
    def setup(tmp, mp, tpl):
        import importlib

        def boom(*a, **k):
            raise exc
        mp.setattr(importlib.import_module(module), name, boom)
    return setup


row("why-map-memory-error", R, ["map", "--model", "exact", "--n", "2", "--t-end", "1", "--out",
                                "m"], 2,
    r"out of memory: Unable to allocate 74.5 GiB for an array with shape",
    setup=_raise_in("crossval.postflutter.maps", "run_map", MemoryError(
        "Unable to allocate 74.5 GiB for an array with shape (500, 4000001, 5) and data type "
        "float64")), may_add=("m/*",))
row("simulate-memory-error", R, sim(), 2, r"out of memory: Unable to allocate 3 GiB",
    setup=_raise_in("crossval.simulators", "simulate", MemoryError("Unable to allocate 3 GiB")))
row("why-map-t-end-huge", R, ["map", "--model", "exact", "--n", "2", "--t-end", "1e9"], 2,
    r"--t-end = 1000000000.0 is out of range: the late window of 1e\+10 samples x 500 cells "
    r"per chunk x 4 states would take .* GiB, above the limit of 4 GiB", no_compute=True)
row("simulate-internal-error", R, sim(), 3, r"^crossval: internal error: TypeError: an "
    r"unforeseen bug \(set CROSSVAL_TRACEBACK=1 for the traceback\)$", setup=_raise_in(
        "crossval.simulators", "simulate", TypeError("an unforeseen bug")))

# == class budget, continued: runs that cannot finish in their budget are refused first ======
row("why-simulate-stiff-c1", B, ["simulate", "--engine", "exact", "--q0", "0.1,0.1", "--t-end",
                                 "10", "--param", "c1=1e7"], 2,
    r"--t-end: t_end = 10.0 is out of range: the column's fastest time scale 1/\|lambda\| = "
    r".* s needs at least .* steps of an explicit method \(DOP853\) over 10 s, above the step "
    r"budget of 1e\+06", no_compute=True)
row("why-simulate-fast-m-k", B, ["simulate", "--engine", "exact", "--q0", "0.1,0.1", "--t-end",
                                 "10", "--param", "m=1e-6", "--param", "k=1e6"], 2,
    r"--t-end: .* needs at least .* steps of an explicit method", no_compute=True)
row("why-simulate-t-end-1e300", B, ["simulate", "--engine", "exact", "--q0", "0.1,0.1",
                                    "--t-end", "1e300"], 2,
    r"--t-end: t_end = 1e\+300 is out of range: .* needs at least", no_compute=True)
row("simulate-stiff-within-budget", B, ["simulate", "--engine", "exact", "--q0", "0.1,0.1",
                                        "--t-end", "1e-3", "--dt", "1e-4", "--param", "c1=1e7",
                                        "--out", "t.csv"], 0, r"^$")
srow("why-suite-too-many-cases", suite_text() + "".join(
    f'[[case]]\nname = "c{i}"\n' for i in range(10_000)),
    r"suite: field 'case': 10001 cases: at most 10000 per suite")

# == class validate: everything checked before anything runs ==================================
V = "validate"
row("simulate-param-twice", V, sim("--param", "F=1", "--param", "F=2"), 2,
    r"--param F: given twice; give each key once", no_compute=True)
srow("why-suite-unclosed-array-at-end", suite_text(case_extra="q0 = [0.1, 0.1"),
     r"case 'c': field 'q0': TOML syntax error \(line 11\)")
srow("why-suite-q0-nested-deeply", suite_text(case_extra="q0 = " + "[" * 100_000 + "]" * 100_000),
     r"suite: field '\?': TOML nested too deeply")


# the issue's malformed golden files: one line naming the file, nothing recomputed
row("golden-a-list", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: a golden file is a JSON object, found list",
    setup=golden_setup(lambda d: [d]), no_compute=True)
row("golden-no-figures", STO, ["golden", "--golden", "g.json"], 2,
    r"g.json: lacks 'figures'", setup=golden_setup(
        lambda d: {k: v for k, v in d.items() if k != "figures"}), no_compute=True)
row("golden-truncated-json", STO, ["golden", "--golden", "cut.json"], 2,
    r"cut.json: unreadable golden file: .*", files={"cut.json": '{"schema": 2, "figu'},
    no_compute=True)
# the issue's silent skip: without run.json's files manifest an edit was rendered, exit 0
srow_report("why-report-run-json-without-files", "run.json",
            json_edit(lambda d: {k: v for k, v in d.items() if k != "files"}),
            r"res/run.json: missing key 'files' \(the sha256 of every file the run wrote\)")


def _tampered_cell(tmp, mp, tpl):
    """A map folder whose one stored cell lost amp_q1, its hash recomputed to match."""
    import json

    from crossval.postflutter.cells import sha256_json   # the map cache's own hash
    assert cli_main(["map", "--model", "exact", "--n", "2", "--t-end", "1", "--out", "m"]) == 0
    path = next((tmp / "m" / "exact" / "cells").glob("*.json"))
    doc = json.loads(path.read_text())
    cell = doc["cells"][0]
    cell["record"].pop("amp_q1", None)
    cell["record"]["status"] = "ok"
    cell["sha256"] = sha256_json({"key": cell["key"], "record": cell["record"]})
    path.write_text(json.dumps(doc))


# the issue's KeyError 'amp_q1': a tampered cell is not reused, said in one line, recomputed
row("why-map-tampered-cell", STO, ["map", "--model", "exact", "--n", "2", "--t-end", "1",
                                   "--out", "m"], 0,
    r"crossval: map exact: 1 stored cell\(s\) not reused \(cells.json: 'amp_q1' = None is not "
    r"a finite number\); computing them again", setup=_tampered_cell, may_change=("m/*",
                                                                                 "m/*/*",
                                                                                 "m/*/*/*"))

# --scheduler: tcp://HOST:PORT only; an address where no scheduler speaks ends in seconds
for _id, _addr in (("ucx", "ucx://127.0.0.1:8786"), ("tls", "tls://127.0.0.1:8786"),
                   ("inproc", "inproc://x"), ("empty-host", "tcp://:8786"),
                   ("path", "tcp://127.0.0.1:1/../x"), ("port-too-big", "tcp://127.0.0.1:99999")):
    row(f"scheduler-{_id}", V, ["run", "s.toml", "--scheduler", _addr], 2,
        r"--scheduler .*: must be an address like tcp://HOST:PORT", files={"s.toml": suite_text()},
        no_compute=True)
row("scheduler-nothing-listens", V, ["run", "s.toml", "--scheduler", "tcp://127.0.0.1:1"], 2,
    r"--scheduler tcp://127.0.0.1:1: no Dask scheduler answers there", files={"s.toml":
                                                                              suite_text()},
    no_compute=True)


def _http_server(tmp, mp, tpl):
    """An HTTP server (not a Dask scheduler) on a free port; the probe waits 0.5 s."""
    import http.server
    import threading

    import crossval.distributed as cd
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    _SERVERS.append(srv)
    mp.setattr(cd, "CONNECT_TIMEOUT", 0.5)
    (tmp / "port.txt").write_text(str(srv.server_address[1]))


_SERVERS: list = []


def _stop_server(tmp, out, err):
    while _SERVERS:
        _SERVERS.pop().shutdown()


class _Port(str):
    """The argv item that becomes the HTTP server's address once its port is known."""


def _http_argv():
    return ["run", "s.toml", "--scheduler", _Port("tcp://127.0.0.1:{port}")]


row("why-scheduler-http-server", V, _http_argv(), 2,
    r"--scheduler tcp://127.0.0.1:\d+: the server there did not speak the Dask protocol within "
    r"0.5 s", files={"s.toml": suite_text()}, setup=_http_server, check=_stop_server,
    no_compute=True)
row("simulate-rk4-without-dt", V, ["simulate", "--engine", "exact", "--integrator", "RK4",
                                   "--q0", "0.1,0.1", "--t-end", "1"], 2,
    r"--dt: required by the fixed-step RK4 integrator", no_compute=True)
if importlib.util.find_spec("pydrake") is None:
    row("simulate-drake-not-installed", V, sim()[:2] + ["drake"] + sim()[3:], 2,
        r"(drake|pydrake).*(not installed|optional)", no_compute=True)
row("why-stability-N-1024", B, ["stability", "--param", "N=1024"], 2,
    r"--param N=1024: at most 128 links for the linear stability of a chain")
for _key, _val, _msg in (("rtol", "-1", r"field 'rtol': rtol = -1 is out of range"),
                         ("load_fractions", "[1.5]", r"field 'load_fractions'"),
                         ("models", '["bogus"]', r"field 'models': models = \['bogus'\]"),
                         ("sweep_amplitudes", "[]", r"field 'sweep_amplitudes'")):
    srow(f"why-suite-truncation-{_key}", suite_text() + f"[truncation]\n{_key} = {_val}\n",
         r"s.toml: \[truncation\]: " + _msg)
row("why-pinocchio-huge-rate-budget", B, ["simulate", "--engine", "pinocchio", "--q0", "0.1,0.1",
                                          "--qdot0", "1e300,0", "--t-end", "10", "--max-steps",
                                          "100", "--max-wall-time", "5", "--out", "t.csv"], 1,
    r"crossval: pinocchio: budget at t = .*(step budget of 100 steps spent|wall-clock budget "
    r"of 5 s spent)", marks=(pytest.mark.slow,))


def test_library_budgets_refused():
    """integrate_batch's budgets are checked like a suite's (the issue: max_steps=0 and
    max_wall_time=-1 were accepted)."""
    from models.column import ColumnParams, ColumnState, ParameterError
    from reference.batch import integrate_batch
    t = np.linspace(0.0, 0.1, 11)
    for kw, msg in ((dict(max_steps=0), "max_steps = 0 is out of range"),
                    (dict(max_wall_time=-1), "max_wall_time = -1 is out of range"),
                    (dict(max_steps=2.5), "max_steps = 2.5 is out of range")):
        with pytest.raises(ParameterError, match=msg):
            integrate_batch(["exact"], [ColumnParams()], [ColumnState(q=(0.1, 0.1))], t, **kw)


# commands added later, specific rows (the walk covers every option of each as well)
drow("errata-write-fifo", ["errata", "--write", "ff"], r"--write ff: " + NOT_REGULAR.format(
    r"a FIFO \(named pipe\)"), "ff", "fifo")
lrow("errata-write-link", ["errata", "--write", "l.md"], r"--write l.md: is a symbolic link to "
     r"a regular file", "l.md", "t.csv", results=False)
drow("animate-out-char-device", ["animate", "res", "c", "--out", "dev.gif"],
     r"--out dev.gif: " + NOT_REGULAR.format("a character device"), "dev.gif", "chr",
     results=True)
lrow("animate-out-link", ["animate", "res", "c", "--out", "l.gif"], r"--out l.gif: is a "
     r"symbolic link", "l.gif", "t.csv")
row("animate-not-results", A, ["animate", "notes", "c", "--out", "a.gif"], 2,
    r"results_dir = 'notes' is out of range", no_compute=True)


def _no_chromium(tmp, mp, tpl):
    import crossval.report.browser as browser
    mp.setattr(browser, "find_chromium", lambda: None)


row("report-browser-no-chromium", A, ["report", "res", "--browser"], 2,
    r"--browser: chromium or playwright is not installed \(apt-get install chromium",
    setup=_no_chromium, no_compute=True)
drow("report-browser-screenshot-fifo", ["report", "res", "--browser", "--out", "r/report.html"],
     r"--browser screenshot r/first-screen-1280.png: " + NOT_REGULAR.format(r"a FIFO \(named pipe\)"),
     "r/first-screen-1280.png", "fifo", results=True)

# == class tables: study tables, study budgets and the flags added with them ===================
T = "tables"


def trow(id, table: str, message: str, code: int = 2, **kw):
    """A suite of the small case plus one study table (``table``: its TOML lines)."""
    srow(id, suite_text() + table + "\n", message, code=code, **kw)
    ROWS[-1].cls = T


# [damping]: one row per input; each refused at parse time naming the field and its range
for _id, _line, _msg in (
        ("decay-unknown-case", 'decay = ["nope"]', r"field 'decay': names case 'nope', which is "
         r"not a case of the suite \(cases: c\)"),
        ("paradox-unknown-case", 'paradox = ["c", "zz"]', r"field 'paradox': names case 'zz'"),
        ("late-fraction-above", "late_fraction = 1.5", r"field 'late_fraction': late_fraction = "
         r"1.5 is out of range: must be a number in \(0, 0.5\]"),
        ("late-fraction-nan", "late_fraction = nan", r"field 'late_fraction': late_fraction = nan"),
        ("map-betas-zero", "map_betas = 0", r"field 'map_betas': .*must be an integer in 2..1000"),
        ("map-zetas-empty", "map_zetas = []", r"field 'map_zetas': .*list of 1..20 numbers"),
        ("beta-range-reversed", "map_beta_range = [100.0, 0.01]",
         r"field 'map_beta_range': .*\[low, high\] with 1e-4 <= low < high <= 1e4"),
        ("error-bars-text", 'error_bars = "yes"', r"field 'error_bars': .*must be true or false"),
        ("jobs-negative", "jobs = -1", r"field 'jobs': jobs = -1 is out of range"),
        ("attracting-tol-negative", "attracting_tol = -1", r"field 'attracting_tol'"),
        ("unknown-key", "colour = 1", r"field 'colour': unknown key; allowed: attracting_tol")):
    trow(f"damping-{_id}", f"[damping]\n{_line}", r"s.toml: \[damping\]: " + _msg)

# [map]: one row per input
for _id, _line, _msg in (
        ("n-zero", "n = 0", r"field 'n': n = 0 is out of range: must be an integer in 2 .. 1000"),
        ("n-huge", "n = 100000", r"field 'n': n = 100000 is out of range"),
        ("t-end-negative", "t_end = -1", r"field 't_end': t_end = -1 is out of range"),
        ("t-end-inf", "t_end = inf", r"field 't_end': t_end = inf is out of range"),
        ("models-bogus", 'models = ["bogus"]', r"field 'models': .*among exact, paper"),
        ("planes-bogus", 'planes = ["bogus"]', r"field 'planes': .*among load-amplitude"),
        ("engines-unknown", 'engines = ["warp"]', r"field 'engines': .*among exudyn"),
        ("max-steps-zero", "max_steps = 0", r"field 'max_steps': max_steps = 0 is out of range"),
        ("max-wall-negative", "max_wall_time = -1", r"field 'max_wall_time': max_wall_time = -1"),
        ("jobs-negative", "jobs = -1", r"field 'jobs': jobs = -1 is out of range"),
        ("mujoco-dt-zero", "mujoco_dt = 0", r"field 'mujoco_dt': mujoco_dt = 0 is out of range"),
        ("engine-cells-negative", "engine_cells = -5", r"field 'engine_cells'"),
        ("sensitivity-number", "sensitivity = 3", r"field 'sensitivity': .*true or false"),
        ("ladders-not-tables", "ladders = [1]", r"field 'ladders\[0\]': .*must be a table")):
    trow(f"map-{_id}", f"[map]\n{_line}", r"s.toml: \[map\]: " + _msg)

# a study's budget table ([STUDY.budget]: max_wall_time, max_steps), in any study table
WP = "[workprecision]\nt_end = 0.2\nengines = []\ndop853_rtols = [1e-6]\nradau_rtols = [1e-4]\n" \
     "rk4_dts = [1e-2]\n"
for _id, _val, _msg in (
        ("not-a-table", "5", r"field 'budget': budget = 5 is out of range: must be a table"),
        ("wall-negative", "{ max_wall_time = -1 }", r"field 'budget.max_wall_time': "
         r"max_wall_time = -1 is out of range: must be a number of seconds > 0"),
        ("wall-zero", "{ max_wall_time = 0 }", r"field 'budget.max_wall_time'"),
        ("wall-nan", "{ max_wall_time = nan }", r"field 'budget.max_wall_time': .*= nan"),
        ("wall-inf", "{ max_wall_time = inf }", r"field 'budget.max_wall_time': .*= inf"),
        ("wall-huge", "{ max_wall_time = 1e300 }", r"field 'budget.max_wall_time'"),
        ("wall-text", '{ max_wall_time = "1 h" }', r"field 'budget.max_wall_time': .*'1 h'"),
        ("steps-zero", "{ max_steps = 0 }", r"field 'budget.max_steps': max_steps = 0 is out "
         r"of range: must be an integer >= 1"),
        ("steps-float", "{ max_steps = 2.5 }", r"field 'budget.max_steps': max_steps = 2.5"),
        ("steps-bool", "{ max_steps = true }", r"field 'budget.max_steps'"),
        ("steps-huge", "{ max_steps = 10000000000000 }", r"field 'budget.max_steps'"),
        ("unknown-key", "{ max_stepz = 3 }", r"field 'budget.max_stepz': .*unknown key; "
         r"allowed: max_wall_time, max_steps")):
    trow(f"study-budget-{_id}", WP + f"budget = {_val}", r"s.toml: \[workprecision\]: " + _msg)
trow("study-budget-in-truncation", "[truncation]\nbudget = { max_steps = -1 }",
     r"s.toml: \[truncation\]: field 'budget.max_steps'")
trow("study-budget-in-map", "[map]\nn = 2\nbudget = { max_steps = -1 }",
     r"s.toml: \[map\]: field 'budget.max_steps'")
# [map] has its own wall-time budget (max_wall_time, keeping the cells computed by then):
# [map.budget] max_wall_time, any value, is refused naming the key to use instead
trow("study-budget-wall-in-map", "[map]\nn = 2\nbudget = { max_wall_time = 60 }",
     r"s.toml: \[map\]: field 'budget.max_wall_time': not taken in \[map.budget\]; use "
     r"max_wall_time in \[map\] instead")
# a study that spends its budget: ran, status budget with the time and how far it got, exit 1
trow("study-budget-spent", WP + "budget = { max_steps = 1 }",
     r"\[workprecision\]: budget .*study budget spent: max_steps = 1 \(units of work\), at "
     r".* s, after 2 runs of work", code=1, may_change=("res/*",), marks=())
ROWS[-1].argv = ["run", "s.toml", "--jobs", "1", "--out", "res"]

# [postflutter]: one row per input
for _id, _line, _msg in (
        ("load-below-flutter", "load_ratios = [0.5]", r"field 'load_ratios': load_ratios = "
         r"\[0.5\] is out of range: must be a non-empty list of distinct load ratios F/F_fl in "
         r"\(1, 2\]"),
        ("loads-empty", "load_ratios = []", r"field 'load_ratios': load_ratios = \[\]"),
        ("g-huge", "g = [1000]", r"field 'g': g = \[1000\] is out of range: .*in \[0, 100\]"),
        ("amplitude-zero", "amplitudes = [0]", r"field 'amplitudes': .*in \(0, 1\]"),
        ("engine-a0-above", "engine_a0 = 2", r"field 'engine_a0': engine_a0 = 2 is out of range"),
        ("t-end-negative", "t_end = -1", r"field 't_end': t_end = -1 is out of range: must be a "
         r"run length \(s\) in \(0, 10000\]"),
        ("t-end-huge", "t_end = 1e9", r"field 't_end': t_end = 1000000000.0 is out of range"),
        ("window-reversed", "window = [150, 100]", r"field 'window': .*0 <= t0 < t1 <= t_end"),
        ("models-bogus", 'models = ["bogus"]', r"field 'models': models = 'bogus' is out of "
         r"range: must be one of exact"),
        ("engines-unknown", 'engines = ["warp"]', r"field 'engines': engines = 'warp'"),
        ("portrait-off-grid", "portraits = [[1.5, 0.01]]", r"field 'portraits': .*pairs of the "
         r"grid"),
        ("portrait-g-off-grid", "portrait_g = 3.0", r"field 'portrait_g': .*must be one of g"),
        ("default-step-g-negative", "default_step_g = -1", r"field 'default_step_g'"),
        ("jobs-zero", "jobs = 0", r"field 'jobs': jobs = 0 is out of range: .*1..64"),
        ("jobs-too-many", "jobs = 65", r"field 'jobs': jobs = 65 is out of range"),
        ("golden-text", 'golden = "yes"', r"field 'golden': .*must be true or false"),
        ("ladder-engine-unknown", '[[postflutter.ladders]]\nengine = "warp"\nsteps = [0.01]',
         r"field 'ladders.engine': ladders.engine = 'warp' is out of range"),
        ("ladder-step-negative", '[[postflutter.ladders]]\nengine = "mujoco"\nsteps = [-1]',
         r"field 'ladders.steps': ladders.steps = \[-1\] is out of range"),
        ("unknown-key", "colour = 1", r"field 'colour': unknown key; allowed: amplitudes")):
    trow(f"postflutter-{_id}", f"[postflutter]\n{_line}", r"s.toml: \[postflutter\]: " + _msg)
trow("study-budget-in-postflutter", "[postflutter]\nbudget = { max_steps = 0 }",
     r"s.toml: \[postflutter\]: field 'budget.max_steps'")

# crossval ladder: --jobs (1 to the cores) and --scheduler
for _id, _val, _msg in (("zero", "0", r"--jobs 0: must be an integer from 1 to \d+ \(the cores"),
                        ("beyond-cores", "100000", r"--jobs 100000: must be an integer from 1"),
                        ("text", "two", r"argument --jobs: invalid int value: 'two'")):
    row(f"ladder-jobs-{_id}", T, ["ladder", "mujoco", "--jobs", _val], 2, _msg, no_compute=True)
row("ladder-scheduler-other-protocol", T, ["ladder", "mujoco", "--scheduler",
                                           "ucx://127.0.0.1:8786"], 2,
    r"--scheduler .*: must be an address like tcp://HOST:PORT", no_compute=True)
row("ladder-table-with-integrator", T, ["ladder", "--table", "--integrator", "RK4"], 2,
    r"--integrator: --table runs every integrator", no_compute=True)

# crossval map: the cell runs' step budget and the command's wall-clock budget
MAPCMD = ["map", "--model", "exact", "--n", "2", "--t-end", "1", "--out", "mp"]
for _id, _flag, _val, _msg in (
        ("steps-zero", "--max-steps", "0", r"--max-steps = 0 is out of range: must be an "
         r"integer in 1 .. 1e12"),
        ("steps-negative", "--max-steps", "-5", r"--max-steps = -5 is out of range"),
        ("steps-text", "--max-steps", "many", r"argument --max-steps: invalid int value: 'many'"),
        ("steps-huge", "--max-steps", "10000000000000", r"--max-steps = 10000000000000 is out"),
        ("wall-negative", "--max-wall-time", "-1", r"--max-wall-time = -1.0 is out of range: "
         r"must be a number of seconds in \(0, 604800\]"),
        ("wall-zero", "--max-wall-time", "0", r"--max-wall-time = 0.0 is out of range"),
        ("wall-nan", "--max-wall-time", "nan", r"--max-wall-time = nan is out of range"),
        ("wall-inf", "--max-wall-time", "inf", r"--max-wall-time = inf is out of range")):
    row(f"map-budget-{_id}", T, MAPCMD + [_flag, _val], 2, _msg, no_compute=True)
# a budget that every cell spends: the map runs, its cells are "not finished", exit 1
row("map-budget-spent", T, MAPCMD + ["--max-steps", "1"], 1,
    r"exact +status budget: 4 cell\(s\) stopped by the step budget of 1 steps",
    may_change=("mp/*", "mp/*/*", "mp/*/*/*"))

# crossval bench --out: the results file is checked before anything is measured
BENCH = ["bench", "engines", "--quick"]
prow("bench-out-is-dir", BENCH + ["--out", "notes"], r"--out notes: is a directory")
prow("bench-out-under-file", BENCH + ["--out", "cases.csv/b.json"],
     r"--out cases.csv/b.json: cases.csv is not a directory \(a file is in the way\)")
prow("bench-out-read-only", BENCH + ["--out", f"{RO}/b.json"],
     rf"--out {RO}/b.json: (folder /proc is not writable|/proc/crossval-hostile)")
prow("bench-out-empty", BENCH + ["--out", ""], r"--out : is not a file name")
drow("bench-out-fifo", BENCH + ["--out", "ff"], r"--out ff: " + NOT_REGULAR.format(
    r"a FIFO \(named pipe\)"), "ff", "fifo")
drow("bench-out-char-device", BENCH + ["--out", "dev"], r"--out dev: " + NOT_REGULAR.format(
    "a character device"), "dev", "chr")
lrow("bench-out-link", BENCH + ["--out", "l.json"], r"--out l.json: is a symbolic link",
     "l.json", "t.csv", results=False)
row("bench-unknown-section", A, ["bench", "warp"], 2, r"argument section: invalid choice: "
    r"'warp'", no_compute=True)
row("bench-workers-zero", A, ["bench", "--workers", "0", "--no-dask"], 2,
    r"--workers 0: must be an integer >= 1", no_compute=True)

# the column's mass ratio mu, spring ratio kappa and tip inertia J: every command that takes
# the column's parameters, one row per input
MU_KAPPA_J = (
    ("mu-zero", "mu=0", r"mu = 0.0 is out of range: must be a finite number >= 0.001 and <= "
     r"1000 \(mass at B / mass at C\)"),
    ("mu-negative", "mu=-1", r"mu = -1.0 is out of range"),
    ("mu-nan", "mu=nan", r"mu = nan is out of range"),
    ("mu-huge", "mu=1e300", r"mu = 1e\+300 is out of range"),
    ("kappa-zero", "kappa=0", r"kappa = 0.0 is out of range: .*\(spring at B / spring at A\)"),
    ("kappa-negative", "kappa=-2", r"kappa = -2.0 is out of range"),
    ("kappa-inf", "kappa=inf", r"kappa = inf is out of range"),
    ("J-negative", "J=-1", r"J = -1.0 is out of range: must be a finite number >= 0 kg m\^2"),
    ("J-nan", "J=nan", r"J = nan is out of range"),
    ("J-huge", "J=1e300", r"J/\(m\*L\^2\) = 1e\+300 is out of range: must be <= 1000"))
for _id, _kv, _msg in MU_KAPPA_J:
    row(f"simulate-{_id}", T, sim("--param", _kv), 2, _msg, no_compute=True)
    row(f"stability-{_id}", T, ["stability", "--param", _kv], 2, _msg, no_compute=True)
for _id, _toml, _msg in (("mu-zero", "mu = 0.0", r"field 'params.mu': mu = 0.0 is out of range"),
                         ("kappa-text", 'kappa = "x"', r"field 'params.kappa': 'x' \(str\) is "
                          r"not a number"),
                         ("J-negative", "J = -1", r"field 'params.J': J = -1 is out of range")):
    trow(f"suite-{_id}", "", r"s.toml: case 'c': " + _msg)
    ROWS[-1].files = {"s.toml": suite_text(case_extra=f"params = {{ {_toml} }}")}

# crossval golden: groups, --golden-dir and --reformat
for _id, _argv, _msg in (
        ("unknown-group", ["golden", "warp"], r"unknown golden group 'warp'; groups: truncation"),
        ("dir-missing", ["golden", "--golden-dir", "nosuch"],
         r"nosuch/truncation_golden.json: no golden file; create it deliberately"),
        ("dir-is-file", ["golden", "--golden-dir", "cases.csv"],
         r"cases.csv/truncation_golden.json: unreadable golden file: .*Not a directory"),
        ("reformat-empty-dir", ["golden", "--reformat", "--golden-dir", "notes"],
         r"notes/truncation_golden.json: no golden file"),
        ("reformat-and-update", ["golden", "--reformat", "--update"],
         r"--update and --reformat: choose one")):
    row(f"golden-{_id}", T, _argv, 2, _msg, no_compute=True)

# == the test ====================================================================================
def _snapshot(root: Path) -> dict[str, bytes]:
    """Every stored file and its bytes (the lock file is bookkeeping: its holder changes)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != ".crossval.lock"}


def _run(argv, capsys) -> tuple[int, str, str]:
    code = cli_main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


@pytest.fixture(scope="session")
def results_template(tmp_path_factory):
    """A results folder of the small suite (one case "c": exact, paper), written once."""
    root = tmp_path_factory.mktemp("results_template")
    (root / "s.toml").write_text(suite_text())
    assert cli_main(["run", str(root / "s.toml"), "--out", str(root / "res"), "--jobs", "1"]) == 0
    return root / "res"


def _params(rows):
    return [pytest.param(r, id=f"{r.cls}:{r.id}", marks=r.marks) for r in rows]


@pytest.mark.parametrize("r", _params(ROWS))
def test_hostile(r: Row, tmp_path, monkeypatch, capsys, request):
    template = (request.getfixturevalue("results_template")   # before any monkeypatching
                if getattr(r.setup, "needs_results", False) else None)
    capsys.readouterr()   # what making the template printed
    monkeypatch.chdir(tmp_path)
    outside = _outside(tmp_path)
    for rel, data in OUTSIDE_FILES.items():
        (outside / rel).parent.mkdir(parents=True, exist_ok=True)
        (outside / rel).write_bytes(data)
    outside_before = _tree_hash(outside)
    for rel, text in {**USER_FILES, **r.files}.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        (p.write_bytes if isinstance(text, bytes) else p.write_text)(text)
    if r.no_compute:
        _forbid_simulation(monkeypatch)
    if r.setup is not None:
        r.setup(tmp_path, monkeypatch, template)
    before = _snapshot(tmp_path)

    argv = [a.format(port=(tmp_path / "port.txt").read_text()) if isinstance(a, _Port) else a
            for a in r.argv]
    code, out, err = _run(argv, capsys)

    both = out + err
    assert "Traceback" not in both, f"{r.id}: traceback printed:\n{both}"
    assert code == r.code, f"{r.id}: exit {code}, expected {r.code}\nstdout:\n{out}\nstderr:\n{err}"
    if r.code in (2, 3):
        # one error line, the last; before it only a run's progress lines (none when the
        # input is refused before anything runs)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        errors = [ln for ln in lines if ln.startswith(("crossval: error: ",
                                                       "crossval: internal error: "))]
        assert len(errors) == 1 and lines[-1] == errors[0], \
            f"{r.id}: expected one error line on stderr, the last, got:\n{err}"
        assert not r.no_compute or len(lines) == 1, f"{r.id}: expected one line, got:\n{err}"
        assert re.search(r.message, errors[0]), f"{r.id}: {errors[0]!r} !~ {r.message!r}"
    else:
        assert re.search(r.message, both), f"{r.id}: output !~ {r.message!r}:\n{both}"
    after = _snapshot(tmp_path)
    for rel, data in before.items():
        if any(Path(rel).match(g) for g in r.may_change):
            continue
        assert rel in after, f"{r.id}: {rel} was deleted"
        assert after[rel] == data, f"{r.id}: {rel} was changed"
    if r.code in (2, 3):
        new = {p for p in set(after) - set(before)
               if not any(Path(p).match(g) for g in r.may_add)}
        assert not new, f"{r.id}: files written: {new}"
    assert _tree_hash(outside) == outside_before, f"{r.id}: the tree outside the folder changed"
    if r.check is not None:
        r.check(tmp_path, out, err)


def test_corpus_size():
    """The issue asks for at least 100 rows across all commands and classes."""
    from collections import Counter
    counts = Counter(r.cls for r in ROWS)
    assert len(ROWS) >= 100, (len(ROWS), counts)
    assert len({r.id for r in ROWS}) == len(ROWS), "duplicate row ids"


# == interrupts by real signals (slow: a subprocess with a pool of two workers) ==============
SLOW_SUITE = suite_text(defaults="", case_extra="params = { k = 1e6 }\nt_end = 1.0") + "".join(
    f'[[case]]\nname = "c{i}"\nparams = {{ k = 1e6 }}\nt_end = 1.0\nq0 = [0.1, 0.0{i}]\n'
    for i in range(2, 6))
#: signal -> (exit code of the command, its last line); None: SIGKILL, no last words
SIGNALS = {"SIGINT": (130, "crossval: interrupted"),
           "SIGTERM": (143, "crossval: terminated (SIGTERM)"), "SIGKILL": (None, None)}


def _children(pid: int) -> list[int]:
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                stat = (p / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid and "popen_loky" in \
                    (p / "cmdline").read_bytes().decode(errors="replace"):
                out.append(int(p.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.serial  # timed signals to a running command: a loaded machine shifts the timing
@pytest.mark.parametrize("signame", list(SIGNALS))
def test_signal_ends_the_run_and_its_workers(signame, tmp_path):
    """The parent gets the signal while two loky workers compute: the command exits with its
    code and one last line, and no worker outlives it by more than the watchdog interval
    (plus scheduling under load: 10 s). No temporary file is left behind by SIGINT/SIGTERM."""
    import signal
    import subprocess
    import sys
    import time
    (tmp_path / "slow.toml").write_text(SLOW_SUITE)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen([sys.executable, "-m", "crossval.cli", "run", "slow.toml", "--out",
                             "res", "--jobs", "2"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    workers = []
    while time.monotonic() < deadline and len(workers) < 2:   # both workers computing
        time.sleep(0.5)
        workers = _children(proc.pid)
        if proc.poll() is not None:
            pytest.fail(f"the run ended before the signal: {proc.communicate()}")
    time.sleep(3.0)   # let them import and start their first case
    os.kill(proc.pid, getattr(signal, signame))
    out, err = proc.communicate(timeout=60)
    code, last = SIGNALS[signame]
    if code is not None:
        assert proc.returncode == code, (proc.returncode, err)
        assert err.strip().splitlines()[-1] == last, err
        assert "Traceback" not in err, err
        left = [p for p in tmp_path.rglob("*") if ".tmp" in p.name]
        assert not left, left
    t0 = time.monotonic()
    while any(_alive(w) for w in workers) and time.monotonic() - t0 < 10:
        time.sleep(0.2)
    assert not any(_alive(w) for w in workers), f"workers outlived the parent: {workers}"


@pytest.mark.slow
@pytest.mark.serial  # two commands racing for one lock, timed
def test_two_runs_at_once_into_one_folder(tmp_path):
    """A second run into a folder while the first computes: refused at once (exit 2, one
    line naming the holder), the first finishes, and every case its tables list has its
    files (the issue: interleaved runs left tables listing cases whose files were deleted)."""
    import csv
    import subprocess
    import sys
    import time
    (tmp_path / "slow.toml").write_text(SLOW_SUITE.replace('name = "s"', 'name = "slow"'))
    (tmp_path / "other.toml").write_text(OTHER)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    cmd = [sys.executable, "-m", "crossval.cli", "run"]
    first = subprocess.Popen(cmd + ["slow.toml", "--out", "res", "--jobs", "1"], cwd=tmp_path,
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (tmp_path / "res" / "owner.json").is_file() and time.monotonic() < deadline:
        time.sleep(0.2)
    for suite, expect in (("slow.toml", r"results folder res is in use by another crossval run "
                                        rf"\(pid {first.pid} on "),
                          ("other.toml", r"results folder res belongs to suite 'slow'")):
        second = subprocess.run(cmd + [suite, "--out", "res", "--jobs", "1"], cwd=tmp_path,
                                env=env, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2, second
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1 and re.search(expect, lines[0]), second.stderr
    out, err = first.communicate(timeout=600)
    assert first.returncode == 0, err
    with (tmp_path / "res" / "cases.csv").open() as fh:
        listed = [r["case"] for r in csv.DictReader(fh)]
    assert listed == ["c", "c2", "c3", "c4", "c5"]
    for name in listed:
        assert (tmp_path / "res" / "trajectories" / f"{name}.npz").is_file(), name
    assert cli_main(["report", str(tmp_path / "res")]) == 0


# == every subcommand walked with a generic hostile set ========================================
# The subcommands and their options are read from the parser itself, so that a command or an
# option added later is walked too. Each option (and positional) gets, one at a time:
#   numbers (type int/float): NaN, inf, -inf, 1e999 (inf), '', 'abc' -- refused (exit 2, one
#     line) or, where the value means something (``--damping-limit inf``), done without
#     computing anything heavy; and the huge finite 1e300 / -1e300 -- refused, or accepted;
#   text: '', 'nan', 5,000 characters, a NUL byte, and paths: a link to a file outside, a
#     dangling link, a character device, a FIFO, a directory -- never a traceback, never an
#     internal error, no write through the link (the outside tree hashes the same), the
#     device and the FIFO still what they were, and no hang (a FIFO read would block).
# A heavy computation starting is caught by tripwires (the library entry points raise
# ``_Started``) and a 10 s alarm (a hang or a run nobody bounded): for a non-finite number
# that counts as a failure (it was not refused), for the rest as "accepted".
import argparse  # noqa: E402
import signal  # noqa: E402


class _Started(BaseException):
    """A tripwire: the command started a heavy computation (or ran past the alarm)."""


#: a valid, cheap value of each option some command requires: the walk fills them in (a new
#: required option must be added here -- the walk fails naming it)
REQUIRED_VALUES = {"--engine": "exact", "--q0": "0.1,0.1", "--t-end": "0.1", "--param": "F=1",
                   "--out": "walk.out", "results_dir": "res", "case": "c"}
NON_FINITE = ["nan", "inf", "-inf", "1e999", "", "abc"]
FINITE_HUGE = ["1e300", "-1e300"]
TEXT = ["", "nan", "x" * 5000, "a\x00b"]
PATHS = ["link", "dangling", "device", "fifo", "directory"]
#: library entry points that start the heavy work of some command
TRIPWIRES = [("crossval.simulators", "simulate"), ("crossval.runner", "run_suite"),
             ("reference.batch", "integrate_batch"), ("reference.batch", "integrate_batch_summary"),
             ("crossval.report", "build_report"), ("crossval.bench", "run_benchmark"),
             ("crossval.golden", "compute_figures"), ("crossval.postflutter.runs", "run_long"),
             ("crossval.postflutter.maps", "run_map"),
             # ``crossval errata --write``: the errata's effects, 10-s runs of five models
             # (~20 s). Its one input that gets there is the file name 'nan' (every other
             # value is refused before): accepted, as when the alarm ended it after 10 s
             ("reference.errata", "measure_effects")]
ALARM_S = 10.0


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    from crossval.cli import build_parser
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    seen, out = set(), {}
    for name, p in sub.choices.items():
        if id(p) not in seen:
            seen.add(id(p))
            out[name] = p
    return out


def _valued_actions(p: argparse.ArgumentParser):
    for a in p._actions:
        if isinstance(a, argparse._HelpAction) or a.nargs == 0:
            continue
        if isinstance(a, argparse._SubParsersAction):
            continue
        yield a


def _base_argv(name: str, p: argparse.ArgumentParser, skip) -> list[str]:
    argv, positionals = [name], []
    for a in _valued_actions(p):
        if a is skip:
            continue
        if not a.option_strings:        # a positional: a value it takes, unless optional
            if a.nargs not in ("?", "*"):
                positionals.append(REQUIRED_VALUES.get(a.dest, "x"))
            continue
        if not a.required:
            continue
        flag = a.option_strings[-1]
        assert flag in REQUIRED_VALUES, (f"crossval {name}: required option {flag} has no valid "
                                         "value in REQUIRED_VALUES of the hostile walk")
        argv += [flag, REQUIRED_VALUES[flag]]
    return argv + positionals


def _make_path(tmp: Path, kind: str) -> str:
    import stat as stat_
    p = tmp / f"hostile-{kind}"
    if os.path.lexists(p):
        return p.name
    if kind == "link":
        os.symlink(_outside(tmp) / "t.csv", p)
    elif kind == "dangling":
        os.symlink(_outside(tmp) / "nothing-here", p)
    elif kind == "device":
        try:
            os.mknod(p, stat_.S_IFCHR | 0o666, os.makedev(1, 3))
        except PermissionError:
            os.mkfifo(p)
    elif kind == "fifo":
        os.mkfifo(p)
    else:
        p.mkdir()
    return p.name


_FIRED: list[str] = []     # the tripwires (or the alarm) that fired during one input


def _alarm(signum, frame):
    _FIRED.append(f"still running after {ALARM_S:g} s")
    raise _Started(_FIRED[-1])


@pytest.mark.parametrize("command", sorted(_subcommands()))
def test_every_subcommand_walked(command, tmp_path, monkeypatch, capsys):
    import importlib
    import stat as stat_
    p = _subcommands()[command]
    monkeypatch.chdir(tmp_path)
    out_dir = _outside(tmp_path)
    for rel, data in OUTSIDE_FILES.items():
        (out_dir / rel).parent.mkdir(parents=True, exist_ok=True)
        (out_dir / rel).write_bytes(data)
    for rel, text in USER_FILES.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    outside_before = _tree_hash(out_dir)
    user_before = {rel: (tmp_path / rel).read_bytes() for rel in USER_FILES}
    for mod, fn in TRIPWIRES:
        try:
            m = importlib.import_module(mod)
        except ImportError:
            continue
        if hasattr(m, fn):
            def wire(*a, _where=f"{mod}.{fn}", **k):
                _FIRED.append(_where)
                raise _Started(_where)
            monkeypatch.setattr(m, fn, wire)
    previous = signal.signal(signal.SIGALRM, _alarm)
    problems, n = [], 0
    try:
        for action in _valued_actions(p):
            numeric = action.type in (int, float)
            values = ([(v, "non-finite") for v in NON_FINITE] + [(v, "finite") for v in FINITE_HUGE]
                      if numeric else [(v, "text") for v in TEXT] + [(k, "path") for k in PATHS])
            if action.choices is not None:
                values = [(v, "non-finite") for v in ("nan", "", "no-such-choice")]
            for value, kind in values:
                shown = value if kind == "path" else repr(value[:20])
                if kind == "path":
                    value = _make_path(tmp_path, value)
                if value == "" and action.const == "":
                    continue                   # '' is the option's own "default path"
                argv = _base_argv(command, p, action)
                if action.option_strings:
                    argv.append(f"{action.option_strings[-1]}={value}")
                else:                           # the positional in its place among the others
                    pos = [a for a in _valued_actions(p) if not a.option_strings
                           and (a is action or a.nargs not in ("?", "*"))]
                    k = len(argv) - (len(pos) - 1) + pos.index(action)
                    argv.insert(k, value if not value.startswith("-") else f"./{value}")
                n += 1
                _FIRED.clear()
                signal.setitimer(signal.ITIMER_REAL, ALARM_S)
                try:
                    code = cli_main(argv)
                except _Started:          # (the CLI turns it into exit 3: either is fine)
                    code = None
                finally:
                    signal.setitimer(signal.ITIMER_REAL, 0)
                started = _FIRED[0] if _FIRED else ""
                if started:
                    code = None
                cap = capsys.readouterr()
                where = f"crossval {' '.join(a[:40] for a in argv)} [{shown}]"
                lines = [ln for ln in cap.err.splitlines() if ln.strip()]
                if "Traceback" in cap.out + cap.err:
                    problems.append(f"{where}: traceback")
                if started.startswith("still running") and kind in ("non-finite", "path"):
                    problems.append(f"{where}: {started} (a hang, or a run without a bound)")
                elif started and kind == "non-finite":
                    problems.append(f"{where}: not refused; computing started ({started})")
                if code == 3:
                    problems.append(f"{where}: internal error: {lines}")
                if code == 2 and (len(lines) != 1 or not lines[0].startswith("crossval: error: ")):
                    problems.append(f"{where}: exit 2 without exactly one error line: {lines}")
                if code not in (None, 0, 1, 2):
                    problems.append(f"{where}: exit {code}")
                if _tree_hash(out_dir) != outside_before:
                    problems.append(f"{where}: the tree outside changed")
                    for rel, data in OUTSIDE_FILES.items():
                        (out_dir / rel).write_bytes(data)
                    outside_before = _tree_hash(out_dir)
                for rel, data in user_before.items():
                    if (tmp_path / rel).read_bytes() != data:
                        problems.append(f"{where}: the user's {rel} changed")
                        (tmp_path / rel).write_bytes(data)
                for kind_, test in (("device", stat_.S_ISCHR), ("fifo", stat_.S_ISFIFO)):
                    q = tmp_path / f"hostile-{kind_}"
                    if q.exists() or q.is_symlink():
                        mode = os.lstat(q).st_mode
                        if not (test(mode) or stat_.S_ISFIFO(mode)):
                            problems.append(f"{where}: hostile-{kind_} was replaced")
                            q.unlink()
    finally:
        signal.signal(signal.SIGALRM, previous)
    assert n > 0 or not list(_valued_actions(p))
    assert not problems, f"{len(problems)} of {n} inputs mishandled:\n" + "\n".join(problems)


# == every ``python -m`` entry point: a thin alias of a crossval command =======================
# The modules that run as ``python -m`` are found by reading the source (``if __name__ ==
# "__main__"`` in crossval/, models/, reference/), so a new one cannot be missed. Each must be
# named in ALIASES with the crossval command it stands for; it is thin when its --help is that
# command's help, byte for byte (so the walk above covers its options), and its bad input ends
# as the CLI's does: one line ``crossval: error: ...``, exit 2, no traceback.
ROOT = Path(__file__).resolve().parents[1]
#: module run by ``python -m`` -> the crossval arguments it stands for
ALIASES = {"crossval.cli": (), "models.engines.ladder": ("ladder",)}
#: bad input every alias must refuse: an unknown option, and an unknown first word (a
#: command, an engine ...)
ALIAS_BAD_INPUT = (["--no-such-option"], ["no-such-thing"])


def _python_m_modules() -> set[str]:
    found = set()
    for top in ("crossval", "models", "reference"):
        for path in (ROOT / top).rglob("*.py"):
            text = path.read_text(encoding="utf-8")
            if re.search(r"^if __name__ == .__main__.:", text, re.M) or path.name == "__main__.py":
                rel = path.relative_to(ROOT).with_suffix("")
                parts = rel.parts[:-1] if rel.name == "__main__" else rel.parts
                found.add(".".join(parts))
    return found


def test_every_python_m_module_is_an_alias():
    assert _python_m_modules() == set(ALIASES), (
        "python -m modules that are not a thin alias of a crossval command (make them one and "
        "name them in ALIASES, or remove them): "
        f"{sorted(_python_m_modules() - set(ALIASES))}; named but gone: "
        f"{sorted(set(ALIASES) - _python_m_modules())}")


def _python_m(module, argv):
    env = {**os.environ, "COLUMNS": "100", "PYTHONPATH": str(ROOT)}
    return __import__("subprocess").run([__import__("sys").executable, "-m", module, *argv],
                                        capture_output=True, text=True, cwd=ROOT, timeout=300,
                                        env=env)


@pytest.mark.parametrize("module", sorted(ALIASES))
def test_python_m_alias_is_thin_and_refuses_bad_input(module):
    proc = _python_m(module, ["--help"])
    via_cli = _python_m("crossval.cli", [*ALIASES[module], "--help"])
    assert proc.returncode == via_cli.returncode == 0, proc.stderr + via_cli.stderr
    assert proc.stdout == via_cli.stdout, f"python -m {module} --help is not crossval's help"
    for argv in ALIAS_BAD_INPUT:
        proc = _python_m(module, argv)
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        where = f"python -m {module} {' '.join(argv)}"
        assert "Traceback" not in proc.stdout + proc.stderr, f"{where}: {proc.stderr}"
        assert proc.returncode == 2, f"{where}: exit {proc.returncode}: {proc.stderr}"
        assert len(lines) == 1 and lines[0].startswith("crossval: error: "), f"{where}: {lines}"
