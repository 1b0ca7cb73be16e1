"""The chain report section, the chain golden figures and the chain suite file."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from crossval import chain_golden
from crossval import golden_groups as gg
from crossval.report.sections import chain as report_chain


def _results(tmp_path, n_links):
    params = {"m": 1.0, "L": 1.0, "k": 100.0, "g": 0.0, "F": 43.0, "c1": 0.0, "c2": 0.0,
              "N": n_links}
    metrics = [{"case": "c", "a": "mujoco", "b": "exact", "metric": "max_err", "value": 1e-9}]
    res = SimpleNamespace(root=tmp_path, run={"cases": [{"case": "c", "resolved": {"params": params}}]},
                          metrics=metrics, studies={})
    res.asked = lambda kind: kind in res.studies
    res.metric = lambda case, a, b, m: next(
        (r["value"] for r in metrics if (r["case"], r["a"], r["b"], r["metric"]) == (case, a, b, m)),
        None)
    return res


def test_section_is_empty_for_the_two_bar_column(tmp_path):
    """A suite without the [chain] study (the default one) has no chain section and no chain
    summary lines."""
    res = _results(tmp_path, 2)
    assert report_chain.section(res) == "" and report_chain.summary_md(res) == []


def _golden():
    return gg.read_group(gg.GROUPS["chain"], Path(__file__).parent / "golden")


def _moved(fresh, golden) -> list[str]:
    """The one rule (crossval.golden_groups.compare) on the figures recomputed here."""
    rows = gg.compare("chain", {k: g for k, g in golden.items() if k in fresh},
                      {k: f["value"] for k, f in fresh.items()})
    return [r.id for r in rows if not r.passed]


def test_chain_golden_figures_have_tolerance_and_reason():
    for key, g in _golden().items():
        assert g.rel > 0 and g.reason.strip(), key


def test_fast_chain_golden_figures():
    golden = _golden()
    fresh = chain_golden.golden_figures(slow=False)
    assert set(fresh) == {k for k, g in golden.items() if not g.slow}
    moved = _moved(fresh, golden)
    assert not moved, moved


def test_chain_golden_comparison_bites(monkeypatch):
    """The tip mass lumped as 2m like the interior joints (the lumping slip) moves every chain
    coefficient far outside its tolerance, and leaves Beck and the FEM alone."""
    from reference.continuum import chain
    orig = chain.mass_coefficients
    monkeypatch.setattr(chain, "mass_coefficients", lambda n: orig(n) + 1.0)
    moved = _moved(chain_golden.golden_figures(slow=False), _golden())
    assert any(m.startswith("chain/n4/coefficient") for m in moved)
    assert not any(m.startswith(("fem/", "continuum/")) for m in moved)


@pytest.mark.slow
def test_slow_chain_golden_figures():
    moved = _moved(chain_golden.golden_figures(slow=True), _golden())
    assert not moved, moved


def test_chain_suite_loads():
    from crossval.suite import load_suite
    suite = load_suite("chain")
    assert {c.params.N for c in suite.cases} == {4, 8}
    for c in suite.cases:
        assert c.params.g == 0.0 and c.state0.n_links == c.params.N


def test_stored_chain_trajectories_validate_with_their_link_count(tmp_path):
    """A results folder's trajectories hold 2N columns for an N-link case: accepted with the
    case's N, refused (naming the file and the shape) with another."""
    import numpy as np
    from crossval.validate import StoredFileError, check_trajectories
    path = tmp_path / "c.npz"
    np.savez(path, exact__t=np.linspace(0, 1, 5), exact__y=np.zeros((5, 8)),
             exact__status=np.array("ok"))
    assert check_trajectories(path, n_links=4) == {"exact": 5}
    with pytest.raises(StoredFileError, match=r"\(n, 4\)"):
        check_trajectories(path)


def test_a_chain_suite_runs_stores_and_reports(tmp_path, run_suite_in):
    """End to end for N = 4 with the [chain] study: the runner stores 2N-column
    trajectories and the typed study, the results folder validates, metrics compare all
    links, and the chain section renders the stored study (convergence and cost figures)."""
    from crossval.results import load_results
    out = run_suite_in(tmp_path, """
        name = "mini_chain"
        [defaults]
        simulators = ["exact", "linear", "mujoco"]
        t_end = 0.3
        dt_out = 0.01
        params = { N = 4, g = 0.0, load_ratio = 0.5 }
        q0 = [0.05, 0.0, 0.0, 0.0]
        [[case]]
        name = "n4"
        [chain]
        cost_engines = ["mujoco"]
        cost_ns = [4, 8]
        cost_t_end = 0.05
        cost_repeats = 1
        """)
    res = load_results(out)
    assert res.asked("chain") and res.studies["chain"].cost["ns"] == [4, 8]
    err = res.metric("n4", "mujoco", "exact", "max_err")
    # MuJoCo RK4 at dt = 1e-3 over 0.3 s: ~1e-11 rad; the floor 1e-8 bounds it
    assert err is not None and 0 <= err < 1e-8
    from reference.continuum.beck import flutter_coefficient
    html = report_chain.section(res)
    assert 'id="chain"' in html and html.count("<img") == 2          # convergence + cost figures
    assert f"{flutter_coefficient():.12f}" in html and ">n4<" in html
    md = "\n".join(report_chain.summary_md(res))
    assert "| 160 |" in md and "| 64 |" in md


def test_law_tolerances_are_the_propagated_bounds():
    """The error-law figures' tolerances are not chosen: each is the coefficients' and Beck's
    tolerances propagated through the log-log fit (chain_golden.law_tolerance), floored at
    1e-6. Recomputed from this build's coefficients, the bound must match the stored one to
    the propagation's own first-order accuracy (the coefficients move by ~1e-11 relative
    between builds, so the bound moves by far less than 10 %)."""
    golden = _golden()
    fresh = chain_golden.golden_figures(slow=False)
    for key in [k for k in fresh if "/law/" in k]:
        assert golden[key].rel == pytest.approx(fresh[key]["rel"], rel=0.1), key
