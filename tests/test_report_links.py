"""The report of N-link suites: every link's q and q̇ in the figures is what the engines returned.

Theory: a case's ``trajectories/<case>.npz`` stores, per simulator, y of shape (n, 2N) =
[q1..qN, q1dot..qNdot] on the case's output grid (``crossval.cases.stored_samples`` of the
trajectory the simulator returned). The reader must give back q and qdot of shape (n, N), so
the time series panel of link j holds exactly q_j and the phase portrait of link j exactly
(q_j, q̇_j) of that grid: equality to the last bit (they are copies, no arithmetic), for
N = 3 (2N = 6 does not divide by 4: the old fixed 4-column reshape crashed) and N = 4 (it
divides: the old reshape scrambled q3 into "q̇1" without an error).
"""

from __future__ import annotations

import numpy as np
import pytest

SUITE = """\
name = "links{n}"
[defaults]
simulators = ["exact", "mujoco"]
t_end = 0.3
dt_out = 0.01
params = {{ m = 1.0, L = 1.0, k = 100.0, g = 0.0 }}
[defaults.settings.exact]
rtol = 1e-10
[[case]]
name = "n{n}"
params = {{ N = {n}, load_ratio = 0.5 }}
q0 = {q0}
"""


def _line_data(fig):
    """[(x, y)] of every plotted line in every visible axes of ``fig``, axes in order."""
    return [[(np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())) for ln in ax.get_lines()]
            for ax in fig.axes if ax.get_visible() and ax.get_lines()]


@pytest.mark.parametrize("n_links", [3, 4])
def test_report_figures_hold_every_link_as_returned(tmp_path, monkeypatch, run_suite_in,
                                                    n_links, full=False):
    from crossval import cases
    from crossval.report import build_report, load_results
    from crossval.report.sections import cases as cases_section

    returned = {}  # simulator -> the Trajectory its run returned (serial run: this process)
    orig_arrays = cases.case_arrays

    def capture(case, sims, trajs):
        returned.update(trajs)
        return orig_arrays(case, sims, trajs)
    monkeypatch.setattr(cases, "case_arrays", capture)

    q0 = [0.05 * (j + 1) for j in range(n_links)]  # distinct per link: a swap would show
    out = run_suite_in(tmp_path, SUITE.format(n=n_links, q0=q0))
    assert set(returned) == {"exact", "mujoco"}

    figs = []
    orig_figure = cases_section.figure
    monkeypatch.setattr(cases_section, "figure",
                        lambda fig, cap: (figs.append((cap, fig)), orig_figure(fig, cap))[1])
    if full:
        build_report(out)
    else:   # the figures are the cases section's: its own renderer on the stored results
        cases_section.render(load_results(out))
    by_cap = {cap.split(": ", 1)[1]: fig for cap, fig in figs}
    series = _line_data(by_cap["q1 and q2 vs time, every model and engine"])
    phase = _line_data(by_cap["phase portraits"])
    assert len(series) == n_links and len(phase) == n_links

    sims = ["exact", "mujoco"]  # plotted in the stored (registry) order
    for k, sim in enumerate(sims):
        t, y = cases.stored_samples(returned[sim], 0.01)
        assert y.shape == (len(t), 2 * n_links)
        for j in range(n_links):
            xt, yq = series[j][k]
            np.testing.assert_array_equal(xt, t, err_msg=f"{sim} link {j + 1}: t")
            np.testing.assert_array_equal(yq, y[:, j], err_msg=f"{sim} link {j + 1}: q")
            xq, yqd = phase[j][k]
            np.testing.assert_array_equal(xq, y[:, j], err_msg=f"{sim} link {j + 1}: q")
            np.testing.assert_array_equal(yqd, y[:, n_links + j],
                                          err_msg=f"{sim} link {j + 1}: qdot")


@pytest.mark.slow
@pytest.mark.parametrize("n_links", [3, 4])
def test_full_report_of_a_chain_suite(tmp_path, monkeypatch, run_suite_in, n_links):
    """As above with every section of the report (the stability map and the chain section
    too): the whole page is written for N = 3 and N = 4."""
    test_report_figures_hold_every_link_as_returned(tmp_path, monkeypatch, run_suite_in,
                                                    n_links, full=True)
    assert (tmp_path / "results" / "report.html").is_file()


def test_a_trajectory_of_another_shape_is_refused_naming_the_file(tmp_path, run_suite_in):
    """A run.json saying N = 3 over arrays of 2 links: one line naming the file and shapes."""
    import json

    from crossval.results import load_results
    from crossval.validate import StoredFileError
    out = run_suite_in(tmp_path, SUITE.format(n=3, q0=[0.05, 0.1, 0.15]))
    res = load_results(out)
    res.run["cases"][0]["resolved"]["params"]["N"] = 2  # what a mismatched reader would say
    with pytest.raises(StoredFileError) as exc:
        res.trajectories("n3")
    msg = str(exc.value)
    assert "n3.npz" in msg and "(31, 6)" in msg and "N = 2" in msg and "\n" not in msg
    json.dumps(res.run)  # the record stays plain data
