"""The report of a results folder reads that folder only, and shows the studies its suite
asked for, and only those.

Theory: a report is a function of the results folder it is given (plus the project's own
package files, e.g. reference/ERRATA.md). A sibling folder under the same parent -- another
suite's results, the post-flutter study, the maps -- is none of its business: it must not be
opened, and nothing of it may appear. A study the suite never asked for is not "missing".
"""

from __future__ import annotations

import shutil
from pathlib import Path


REPO = Path(__file__).resolve().parents[1]
SUITE = """\
name = "mine"
[defaults]
simulators = ["exact", "paper"]
t_end = 0.5
dt_out = 0.01
[[case]]
name = "small"
params = { load_ratio = 0.5 }
q0 = [0.05, 0.05]
"""

def _siblings(parent: Path) -> None:
    """Other results beside the suite's folder: the committed post-flutter study and maps,
    and another suite's results folder with truncation and work-precision studies."""
    src = REPO / "reports"
    for rel in ("postflutter", "maps", "maps/map/load-gamma", "maps/map/load-amplitude"):
        dst = parent / rel
        dst.mkdir(parents=True)
        for p in (src / rel).iterdir():
            if p.is_file() and p.suffix in (".json", ".csv", ".npz"):
                shutil.copy2(p, dst / p.name)
    shutil.copytree(src / "default", parent / "default")


def _without_stability_map(monkeypatch):
    """The report without its linear stability section: a closed-form map that reads no file
    and takes most of the report's time."""
    from crossval import report
    monkeypatch.setattr(report, "SECTIONS", [s for s in report.SECTIONS if s.id != "stability"])


def test_sibling_results_are_neither_read_nor_shown(tmp_path, monkeypatch, run_suite_in,
                                                    opened_files):
    from crossval.report import build_report
    parent = tmp_path / "reports"
    _siblings(parent)
    out = run_suite_in(parent, SUITE)   # -> reports/results, beside reports/postflutter ...
    _without_stability_map(monkeypatch)
    with opened_files() as opened:
        page = build_report(out).read_text()
    md = (out / "summary.md").read_text()
    outside = [p for p in opened
               if p.startswith(str(parent.resolve())) and not p.startswith(str(out.resolve()))]
    assert outside == [], outside
    assert not [p for p in opened if p.startswith(str((REPO / "reports").resolve()))]
    for text in (page, md):
        assert "Beyond flutter" not in text
        assert "Missing from the results" not in text
        assert "Truncation study" not in text and "truncation.json" not in text
        assert "Engine accuracy and cost" not in text and "workprecision.json" not in text


def test_a_study_asked_for_but_absent_is_named_missing(tmp_path, monkeypatch, run_suite_in):
    """The other side: a suite that asked for the truncation study whose file is gone says so;
    one whose run ended the study with no result (status error) says that instead."""
    import json

    from crossval.report import render
    from crossval.results import load_results
    out = run_suite_in(tmp_path, SUITE)
    run = json.loads((out / "run.json").read_text())
    run["studies"] = {"truncation": {"status": "ok", "message": ""}}
    (out / "run.json").write_text(json.dumps(run))
    _without_stability_map(monkeypatch)
    res = load_results(out)
    assert res.missing == ["truncation.json"] and res.requested == ["truncation"]
    page, md = render(res)
    assert "Missing from the results: truncation.json" in page and "Truncation study" in page
    run["studies"] = {"truncation": {"status": "error", "message": "boom"}}
    (out / "run.json").write_text(json.dumps(run))
    res = load_results(out)
    assert res.missing == [] and res.unfinished == {"truncation": ("error", "boom")}
    import crossval.report as report
    monkeypatch.setattr(report, "SECTIONS", [])         # the intro is the part at stake
    page, md = render(res)
    assert "[truncation] did not finish (status error: boom)." in page
    assert "Missing from the results" not in page + md
