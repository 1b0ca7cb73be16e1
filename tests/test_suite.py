"""Suite files: the TOML schema, its validation, and the shipped suites.

Bad suite files must be refused before anything runs or is written: ``crossval run`` exits 2
with one line naming the file, the case and the field (and the allowed range where there is
one), and neither the results directory nor ``reports/`` is created.
"""

from __future__ import annotations

import math

import pytest

from crossval.cli import main as cli_main
from crossval.suite import SIMULATOR_NAMES, SuiteError, load_suite, metric_pairs
from models.engines import ENGINES, OPTIONAL_ENGINES
from reference.stability import flutter_load

#: a small valid suite; the bad files below are this text with one thing broken
GOOD = """\
name = "mini"

[defaults]
simulators = ["exact", "paper"]
t_end = 0.5
dt_out = 0.01
params = { m = 1.0, L = 1.0, k = 100.0, g = 9.81 }

[[case]]
name = "first"
params = { load_ratio = 0.5 }
q0 = [0.05, 0.05]

[[case]]
name = "second"
params = { g = 0.0, F = 100.0 }
q0 = [0.1, 0.0]
qdot0 = [0.0, 0.2]

[[checks]]
metric = "max_err"
a = "paper"
b = "exact"
max = 1e-2
"""

#: (label, old text, new text, case named in the message, field named in the message,
#:  further text the message must hold)
BAD = [
    ("toml syntax error", "q0 = [0.1, 0.0]\n", "q0 = [0.1, 0.0\n", "case 'second'", "q0", "TOML"),
    ("unknown key", "q0 = [0.05, 0.05]", "q0 = [0.05, 0.05]\nq_0 = [0.1, 0.1]", "case 'first'",
     "q_0", "unknown key"),
    ("wrong type", 'name = "second"\n', 'name = "second"\nt_end = "ten"\n', "case 'second'",
     "t_end", "not a number"),
    ("missing field", "q0 = [0.05, 0.05]\n", "", "case 'first'", "q0", "missing field"),
    ("impossible parameter", "params = { load_ratio = 0.5 }",
     "params = { m = -1.0, load_ratio = 0.5 }", "case 'first'", "params.m", "> 0 kg"),
    ("impossible state", "q0 = [0.05, 0.05]", "q0 = [4.0, 0.05]", "case 'first'", "q1",
     "<= 3.14159"),
    ("unknown engine", 'name = "second"\n', 'name = "second"\nsimulators = ["exact", "bullet"]\n',
     "case 'second'", "simulators", "bullet"),
    ("unknown simulator in settings", 'name = "first"\n',
     'name = "first"\nsettings.exudyn2 = { dt = 1e-3 }\n', "case 'first'", "settings.exudyn2",
     "unknown simulator"),
    ("bad engine setting", 'name = "first"\n',
     'name = "first"\nsimulators = ["exact", "exudyn"]\nsettings.exudyn = { method = "RK4" }\n',
     "case 'first'", "settings.exudyn.method", "unknown key"),
    ("F and load_ratio", "params = { g = 0.0, F = 100.0 }",
     "params = { g = 0.0, F = 100.0, load_ratio = 0.5 }", "case 'second'", "params.load_ratio",
     "not both"),
    ("unknown metric", 'metric = "max_err"', 'metric = "max_error"', "[[checks]] #1", "metric",
     "max_error"),
    ("check on no case", 'max = 1e-2\n', 'max = 1e-2\ncases = ["third*"]\n', "[[checks]] #1",
     "cases", "matches no case"),
    ("pair never compared", 'a = "paper"', 'a = "linear"', "[[checks]] #1", "a",
     "not compared"),
    ("dt beyond t_end", 'name = "first"\n', 'name = "first"\ndt_out = 2.0\n', "case 'first'",
     "dt_out", "<= 0.5"),
]


def test_good_suite_resolves_defaults_and_load_ratio(tmp_path, write_suite):
    suite = load_suite(write_suite(GOOD))
    assert suite.name == "mini" and [c.name for c in suite.cases] == ["first", "second"]
    first, second = suite.cases
    # load_ratio is F over the flutter load of that very column (self-weight on here)
    fl = flutter_load(first.params.with_(F=0.0))
    assert first.params.F == pytest.approx(0.5 * fl, rel=1e-15)  # one multiplication
    assert first.load_ratio == 0.5 and first.flutter_load == fl
    # a case's params merge over the defaults key by key
    assert second.params.g == 0.0 and second.params.k == 100.0 and second.params.F == 100.0
    assert second.state0.qdot == (0.0, 0.2)
    # analytic models output on the case grid; t_end and the defaults reach every simulator
    assert all(s.dt == 0.01 and s.t_end == 0.5 for s in first.settings.values())
    assert suite.checks[0].applies_to("first") and suite.checks[0].applies_to("second")


@pytest.mark.parametrize("label, old, new, case, field, extra", BAD, ids=[b[0] for b in BAD])
def test_bad_suite_exits_2_naming_file_case_field_and_writes_nothing(tmp_path, monkeypatch, capsys,
                                                                      write_suite,
                                                                      label, old, new, case, field,
                                                                      extra):
    assert GOOD.count(old) >= 1, f"{label}: the test's text edit does not apply"
    bad_text = GOOD.replace(old, new, 1)
    suite_dir = tmp_path / "suites"
    suite_dir.mkdir()
    path = write_suite(bad_text, directory=suite_dir)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)  # the default results directory reports/<name> would go here
    out = tmp_path / "out"
    code = cli_main(["run", str(path), "--out", str(out), "--jobs", "1"])
    err = capsys.readouterr().err
    assert code == 2, f"{label}: exit {code}, stderr {err!r}"
    assert str(path) in err, f"{label}: the message does not name the file: {err!r}"
    assert case in err, f"{label}: the message does not name {case}: {err!r}"
    assert f"'{field}'" in err, f"{label}: the message does not name field {field!r}: {err!r}"
    assert extra in err, f"{label}: the message does not say {extra!r}: {err!r}"
    assert len(err.strip().splitlines()) == 1, f"{label}: not one line: {err!r}"
    assert not out.exists(), f"{label}: {out} was created"
    assert list(work.iterdir()) == [], f"{label}: something was written in the working directory"
    assert [p.name for p in suite_dir.iterdir()] == ["suite.toml"]
    # without --out: nothing under reports/ either
    assert cli_main(["run", str(path)]) == 2
    assert list(work.iterdir()) == []


CHAIN_DEFAULTS = """\
[defaults]
simulators = ["exact", "linear"]
t_end = 0.2
dt_out = 0.01
params = {{ m = 1.0, L = 1.0, k = 100.0, g = 0.0 }}
{defaults}

[[case]]
name = "chain"
params = {{ N = 4, load_ratio = 0.5 }}
{case}

[[case]]
name = "two"
params = {{ load_ratio = 0.5 }}
"""


def test_defaults_vectors_broadcast_to_the_cases_links(write_suite):
    """A [defaults] q0 / qdot0 of one number, or of equal numbers, is the same value on
    every link of each case, whatever its N (the two-bar [0.0, 0.0] fits a 4-link case); a
    case's own vector is taken as written."""
    suite = load_suite(write_suite(CHAIN_DEFAULTS.format(
        defaults="q0 = [0.05, 0.05]\nqdot0 = [0.0, 0.0]", case="")))
    chain, two = suite.cases
    assert chain.state0.q == (0.05,) * 4 and chain.state0.qdot == (0.0,) * 4
    assert two.state0.q == (0.05, 0.05) and two.state0.qdot == (0.0, 0.0)
    suite = load_suite(write_suite(CHAIN_DEFAULTS.format(
        defaults="q0 = [0.02]", case="qdot0 = [0.1, 0.0, 0.0, 0.0]")))
    chain, two = suite.cases
    assert chain.state0.q == (0.02,) * 4 and chain.state0.qdot == (0.1, 0.0, 0.0, 0.0)
    assert two.state0.q == (0.02, 0.02) and two.state0.qdot == (0.0, 0.0)


@pytest.mark.parametrize("defaults, case, message", [
    # differing entries: no broadcast, and the message says where the value came from
    ("q0 = [0.1, 0.2]", "", "field 'q0': [0.1, 0.2] (from [defaults]) has 2 different entries "
     "and cannot be broadcast to this case's N = 4 links: set q0 in the case (4 numbers, one "
     "per link) or give [defaults] one value for every link (e.g. [0.1])"),
    ("q0 = [0.05, 0.05]\nqdot0 = [0.0, 0.3]", "", "field 'qdot0': [0.0, 0.3] (from [defaults])"),
    # a case's own vector is never broadcast: it must have N entries
    ("q0 = [0.05, 0.05]", "qdot0 = [0.0]", "field 'qdot0': [0.0] (list) is not a list of 4 "
     "numbers (one per link, N = 4)"),
    # an entry that is not a number is named with its index, from [defaults] as well
    ('q0 = ["a"]', "", "field 'q0[0]': 'a' (str) is not a number"),
])
def test_defaults_vector_that_cannot_be_broadcast_is_one_line(defaults, case, message, tmp_path,
                                                              write_suite, capsys):
    path = write_suite(CHAIN_DEFAULTS.format(defaults=defaults, case=case))
    with pytest.raises(SuiteError) as info:
        load_suite(path)
    assert "case 'chain'" in str(info.value) and message in str(info.value), str(info.value)
    assert cli_main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and not (tmp_path / "out").exists()


def test_suite_error_fields(tmp_path, write_suite):
    with pytest.raises(SuiteError) as info:
        load_suite(write_suite(GOOD.replace("load_ratio = 0.5", "load_ratio = -0.5")))
    exc = info.value
    assert (exc.case, exc.field) == ("case 'first'", "params.load_ratio")
    assert ">= 0" in exc.detail


def test_load_ratio_without_a_flutter_load_is_refused(tmp_path, write_suite):
    # gamma = m g L / k = 0.8 > 2/3: the column has no flutter load to take a fraction of
    text = GOOD.replace("params = { load_ratio = 0.5 }", "params = { g = 80.0, load_ratio = 0.5 }")
    with pytest.raises(SuiteError, match="no flutter load"):
        load_suite(write_suite(text))


def test_unknown_suite_name_is_bad_input(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli_main(["run", "no_such_suite"]) == 2
    assert "no_such_suite" in capsys.readouterr().err and list(tmp_path.iterdir()) == []


def test_metric_pairs_cover_every_pair_that_matters():
    pairs = metric_pairs(SIMULATOR_NAMES)
    engines = list(ENGINES)
    for e in engines:  # each engine's error bar
        assert (e, "exact") in pairs
    for i, e1 in enumerate(engines):  # engine vs engine, once per pair
        for e2 in engines[i + 1:]:
            assert ((e2, e1) in pairs) != ((e1, e2) in pairs)
    for m in ("paper", "consistent", "linear"):  # truncation errors vs exact and every engine
        assert (m, "exact") in pairs and all((m, e) in pairs for e in engines)
    n = len(engines)  # error bars + engine pairs + three models vs exact and every engine
    assert len(pairs) == len(set(pairs)) == n + n * (n - 1) // 2 + 3 * (n + 1)


def test_shipped_default_suite_spans_the_issue():
    suite = load_suite("default")
    amps = [max(abs(q) for q in c.state0.q) for c in suite.cases
            if c.load_ratio < 1 and any(c.state0.q)]
    ratios = [c.load_ratio for c in suite.cases]
    assert min(amps) == pytest.approx(0.01) and max(amps) == pytest.approx(0.5)
    assert min(ratios) == 0.0 and 0.9 < max(r for r in ratios if r < 1) < 1.0
    assert sum(r > 1 for r in ratios) >= 2, "a few supercritical cases"
    assert {c.params.g > 0 for c in suite.cases} == {True, False}
    assert {any(c.state0.qdot) for c in suite.cases} == {True, False}
    for c in suite.cases:
        # every simulator but the optional engines (not installed everywhere, e.g. drake)
        assert set(c.simulators) == set(SIMULATOR_NAMES) - set(OPTIONAL_ENGINES), c.name
        assert c.t_end <= 10.0 and math.isfinite(c.max_angle)
    assert suite.truncation is not None and suite.workprecision is not None
    assert suite.checks


def test_shipped_smoke_suite_is_small():
    suite = load_suite("smoke")
    engine_runs = [(c.name, s) for c in suite.cases for s in c.simulators if s in ENGINES]
    assert len(engine_runs) <= 1 and all(c.t_end <= 3.2 for c in suite.cases)


def test_default_suite_runs_every_builtin_engine_through_its_keyword():
    """The default suite names its engines by the keyword ``required-engines`` (no engine by
    name), which resolves to every built-in engine every installation has: exactly the
    engines whose error bars are golden figures."""
    import re
    from crossval.golden_specs import ENGINES_CHECKED
    from crossval.suite import SUITES_DIR
    from models.engines import ENGINES
    text = (SUITES_DIR / "default.toml").read_text()
    m = re.search(r"^simulators = \[(.*?)\]", text, re.M | re.S)
    listed = re.findall(r'"([^"]+)"', m.group(1))
    assert "required-engines" in listed and not set(listed) & set(ENGINES), listed
    suite = load_suite("default")
    for c in suite.cases:
        engines = [s for s in c.simulators if s in ENGINES]
        assert tuple(engines) == ENGINES_CHECKED, (c.name, engines)


def test_a_new_builtin_engine_is_taken_up_without_a_hand_edit(monkeypatch):
    """Adding a built-in engine (its module, one registry line): the default suite runs it
    and the golden truncation figures include its error bar with no edit; what then has to
    be regenerated is said in one line (``REGENERATE_NEW_ENGINE``), and ``crossval golden``
    names it for the figures the file does not hold yet."""
    import sys
    import types
    from pathlib import Path

    from crossval import golden as G
    from crossval import golden_specs
    from crossval.golden_file import read_golden
    from models import engines as reg
    from models.engines.mujoco_column import MujocoColumn

    class NewEngine(MujocoColumn):                       # a stand-in build under a new name
        name = "newengine"
    module = types.ModuleType("newengine_build")
    module.NewEngine = NewEngine
    monkeypatch.setitem(sys.modules, "newengine_build", module)
    target = "newengine_build:NewEngine"
    monkeypatch.setitem(reg.REQUIRED, "newengine", target)
    monkeypatch.setitem(reg.ENGINES, "newengine", target)
    suite = load_suite("default")
    assert all("newengine" in c.simulators for c in suite.cases)
    assert "newengine" in golden_specs.engines_checked()
    new = [s.id for s in golden_specs.golden_specs() if "newengine" in s.id]
    assert new == [f"suite/{golden_specs.CANONICAL_CASE}/max_err/newengine~exact",
                   f"suite/{golden_specs.CANONICAL_CASE}/max_err/paper~newengine"]
    golden = read_golden(Path(__file__).parent / "golden" / "truncation_golden.json").as_dict()
    checks = G.compare_figures(golden, {fid: 1e-6 for fid in new})
    assert not any(c.passed for c in checks)
    assert all("crossval golden truncation --update" in c.message for c in checks)
    assert "crossval golden truncation --update" in golden_specs.REGENERATE_NEW_ENGINE
    assert "crossval run default --report" in golden_specs.REGENERATE_NEW_ENGINE


def test_engine_keywords_resolve_and_refuse_a_doubled_engine(tmp_path):
    from models.engines import ENGINES
    base = ('[defaults]\nt_end = 1.0\ndt_out = 0.01\nmax_angle = 1.5\nq0 = [0.1, 0.1]\n'
            '[[case]]\nname = "c"\nsimulators = {}\n')
    p = tmp_path / "s.toml"
    p.write_text(base.format('["exact", "installed-engines"]'))
    assert load_suite(p).cases[0].simulators == ("exact", *ENGINES)
    p.write_text(base.format('["exact", "mujoco", "required-engines"]'))
    with pytest.raises(SuiteError, match=r"field 'simulators': .* names a simulator twice "
                                         r"\(mujoco, through a keyword\)"):
        load_suite(p)
    p.write_text(base.format('["exact", "every-engine"]'))
    with pytest.raises(SuiteError, match=r"or the keywords required-engines, installed-engines"):
        load_suite(p)
