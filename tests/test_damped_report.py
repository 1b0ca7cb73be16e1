"""The damped suite and its report section: a two-case suite run serially, then the
section measures decay and paradox growth from the stored trajectories."""

from __future__ import annotations

import pytest

from crossval.report import build_report, load_results
from crossval.report.sections import damped as R
from crossval.suite import load_suite

SUITE = """
name = "damped_small"
description = "two short damped cases"
[defaults]
simulators = ["exact", "linear", "exudyn-tree"]
dt_out = 0.01
max_angle = 3.0
params = { m = 1.0, L = 1.0, k = 100.0, g = 0.0 }
[defaults.settings.exact]
rtol = 1e-12
atol = 1e-14
[defaults.settings.linear]
rtol = 1e-12
atol = 1e-14
[defaults.settings.exudyn-tree]
rtol = 1e-12
[[case]]
name = "decay_short"
description = "free decay"
params = { c1 = 0.5, c2 = 0.5, load_ratio = 0.0 }
q0 = [1e-3, 0.0]
t_end = 5.0
[[case]]
name = "paradox_102_short"
description = "1.02 x the damped flutter load"
params = { c1 = 0.1, c2 = 0.1, load_ratio = 1.02 }
q0 = [1e-3, 1e-3]
t_end = 12.0
"""


def test_shipped_damped_suite_loads():
    suite = load_suite("damped")
    names = [c.name for c in suite.cases]
    assert any(n.startswith("decay") for n in names) and any(n.startswith("paradox") for n in names)
    assert {n.rsplit("_", 1)[1] for n in names if n.startswith("cycle")} == {"in", "out"}
    # load_ratio is relative to the DAMPED flutter load of the case's column
    case = suite.case("paradox_102_fc")
    assert case.params.F == pytest.approx(1.02 * 146.4335714285714, rel=1e-12)


def test_damped_section_from_a_suite_run(tmp_path, run_suite_in):
    out = run_suite_in(tmp_path, SUITE)
    res = load_results(out)
    dec = R.decay_rows(res)
    assert {r["simulator"] for r in dec} == {"exact", "linear", "exudyn-tree"}
    for r in dec:
        for m in r["modes"]:
            # linear: exact to round-off; others: the cubic terms at 1e-3 rad, ~2e-6 1/s
            assert m["error"] < 1e-5, (r["simulator"], m)
    par = R.paradox_rows(res)
    for r in par:
        assert r["sigma"] > 0 and abs(r["sigma"] / r["sigma_linear"] - 1) < 0.02, r
    html = R.section(res)
    assert "destabilization paradox" in html and "Free decay" in html
    page = build_report(out).read_text()
    assert 'id="damped"' in page
