"""The results folder (crossval.results) and the typed study records (crossval.records,
crossval.study_results): what is written reads back as the same typed value, and a file
without its declared shape is refused with the path of the field, never read by guessing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from crossval.cli import main as cli_main
from crossval.executor import serial_executor
from crossval.records import Record, RecordError, optional
from crossval.results import RUN_JSON, load_results
from crossval.study_results import TruncationStudy, WorkPrecisionStudy

#: the committed results of the default suite (written by `crossval run`)
STORED = Path(__file__).resolve().parents[1] / "reports" / "default"

TWO_CASES = """\
name = "two"
[defaults]
simulators = ["exact", "paper"]
t_end = 0.2
dt_out = 0.01
params = { m = 1.0, L = 1.0, k = 100.0, g = 9.81 }
[[case]]
name = "a"
params = { load_ratio = 0.5 }
q0 = [0.05, 0.05]
[[case]]
name = "b"
params = { load_ratio = 0.25 }
q0 = [0.1, 0.0]
"""


class _Point(Record):
    x: float
    label: str
    note: str | None = optional()


class _Series(Record):
    name: str
    points: tuple[_Point, ...]
    by_name: dict[str, _Point]


def test_record_round_trip_and_optional_field():
    s = _Series.from_dict({"name": "s", "points": [{"x": 1, "label": "a"}],
                           "by_name": {"p": {"x": 2.5, "label": "b", "note": "n"}}})
    assert isinstance(s.points[0], _Point) and s.by_name["p"].note == "n"
    assert s.points[0].note is None
    # as_dict gives back exactly what was read: the absent optional stays absent, 1 stays 1
    assert s.as_dict() == {"name": "s", "points": [{"x": 1, "label": "a"}],
                           "by_name": {"p": {"x": 2.5, "label": "b", "note": "n"}}}


@pytest.mark.parametrize("data, where", [
    ({"name": "s", "points": [{"x": 1}], "by_name": {}}, "f.points[0]: missing field 'label'"),
    ({"name": "s", "points": [], "by_name": {"p": {"x": "one", "label": "a"}}},
     "f.by_name.p.x: expected float"),
    ({"name": "s", "points": [], "by_name": {}, "fraction_of_paper_error": 0.1},
     "unexpected field(s) 'fraction_of_paper_error'"),
    ({"name": "s", "points": {}, "by_name": {}}, "f.points: expected a list"),
])
def test_record_errors_name_the_field(data, where):
    with pytest.raises(RecordError) as err:
        _Series.from_dict(data, "f")
    assert where in str(err.value)


@pytest.mark.parametrize("name, cls", [("truncation.json", TruncationStudy),
                                       ("workprecision.json", WorkPrecisionStudy)])
def test_stored_study_files_read_back_typed(name, cls):
    """The committed study files of the default suite are typed records whose as_dict is the
    stored content (nothing dropped, nothing invented)."""
    path = STORED / name
    if not path.is_file():
        pytest.skip(f"{path} absent: the committed results of `crossval run`")
    data = json.loads(path.read_text())
    record = cls.from_dict(data, name)
    assert record.as_dict() == data


def test_report_refuses_a_study_file_without_its_fields(tmp_path, run_suite_in, capsys):
    """A truncation.json whose error budget lost a field: the report names file and field
    (exit 2) instead of drawing a budget from a guessed key."""
    results = run_suite_in(tmp_path, TWO_CASES)
    study = json.loads((STORED / "truncation.json").read_text()) \
        if (STORED / "truncation.json").is_file() else None
    if study is None:
        pytest.skip("no committed truncation.json to corrupt")
    del study["variants"][0]["error_budget"]["remainder_share"]
    (results / "truncation.json").write_text(json.dumps(study))
    run = json.loads((results / RUN_JSON).read_text())   # as if the suite had asked for it
    run["studies"] = {"truncation": {"status": "ok", "message": "", "file": "truncation.json"}}
    (results / RUN_JSON).write_text(json.dumps(run))
    assert cli_main(["report", str(results)]) == 2
    err = capsys.readouterr().err
    assert "truncation.json.variants[0].error_budget: missing field 'remainder_share'" in err
    assert not (results / "report.html").exists()


def test_run_suite_uses_the_given_executor(tmp_path):
    """The executor seam: run_suite hands every task to the executor it is given and stores
    what comes back (here: serial, recording the tasks)."""
    from crossval.runner import run_suite
    from crossval.suite import load_suite
    path = tmp_path / "two.toml"
    path.write_text(TWO_CASES)
    seen = []

    def recording(tasks, jobs):
        seen.extend((kind, spec.name) for kind, spec in tasks)
        return serial_executor(tasks, jobs)

    outcome = run_suite(load_suite(path), tmp_path / "out", jobs=2, progress=False,
                        executor=recording)
    assert seen == [("case", "a"), ("case", "b")]
    assert outcome.passed and (tmp_path / "out" / RUN_JSON).is_file()
    res = load_results(tmp_path / "out")
    assert res.case_names == ["a", "b"] and res.simulators() == ["exact", "paper"]
    # the suite asked for no study: none is missing, none is shown
    assert res.missing == [] and res.requested == [] and res.studies == {}
