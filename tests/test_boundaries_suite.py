"""The [boundaries] study through the pipeline: a suite declares it, the runner stores the
typed result, the report's section renders it (and computes nothing)."""

from __future__ import annotations


def test_a_boundaries_suite_runs_stores_and_reports(tmp_path, run_suite_in):
    from crossval.report.sections import boundaries as section
    from crossval.results import load_results
    out = run_suite_in(tmp_path, """
        name = "mini_boundaries"
        [defaults]
        simulators = ["exact"]
        t_end = 0.2
        dt_out = 0.01
        q0 = [0.01, 0.01]
        [[case]]
        name = "upright"
        [boundaries]
        parts = ["validation"]
        """)
    res = load_results(out)
    assert res.asked("boundaries")
    st = res.studies["boundaries"]
    assert [p.kind for p in st.validation] == ["flutter", "flutter", "divergence"]
    # exact against the eigenvalue analysis (test_boundaries_fast: <= 1e-6, measured ~1e-15)
    assert all(abs(p.shift) <= 1e-6 for p in st.validation)
    html = section.body(res)
    assert "stability boundary" in html.lower() or "numerical flutter load" in html
    assert (out / "boundaries.json").is_file()
