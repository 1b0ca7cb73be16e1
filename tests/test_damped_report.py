"""The damped suite, its ``[damping]`` study and the report section that renders it.

A small damped suite (one decay, one paradox, one limit-cycle pair; exact, linear, MuJoCo;
short runs) runs end to end through ``crossval run``: the study measures the stored cases, its
result is stored, sealed and read back typed, the report renders it without computing.
"""

from __future__ import annotations

import json
import math

import pytest

from crossval.report import build_report, load_results
from crossval.report.sections import damped as R
from crossval.suite import load_suite

SUITE = """
name = "damped_small"
description = "short damped cases"
[defaults]
simulators = ["exact", "linear", "mujoco"]
dt_out = 0.01
max_angle = 3.0
params = { m = 1.0, L = 1.0, k = 100.0, g = 9.81 }
[defaults.settings.exact]
rtol = 1e-12
atol = 1e-14
[defaults.settings.linear]
rtol = 1e-12
atol = 1e-14
[damping]
decay = ["free"]
paradox = ["above"]
cycles = [["ring_in", "ring_out"]]
late_fraction = 0.2
error_bars = true
jobs = 1
map_betas = 5
map_zetas = [0.01, 0.1]
[[case]]
name = "free"
description = "free decay at F = 0"
params = { c1 = 0.5, c2 = 0.5, load_ratio = 0.0 }
q0 = [1e-3, 0.0]
t_end = 4.0
[[case]]
name = "above"
description = "weightless, 1.02 x the damped flutter load, on its least stable mode"
params = { g = 0.0, c1 = 0.1, c2 = 0.1, load_ratio = 1.02 }
q0 = [0.0005485135140457537, 0.001]
qdot0 = [-1.0300606908828018e-05, 7.197679614738339e-07]
t_end = 4.0
[[case]]
name = "ring_in"
description = "1.2 x the damped flutter load, inside the cycle"
simulators = ["exact", "mujoco"]
params = { c1 = 1.0, c2 = 1.0, load_ratio = 1.2 }
q0 = [0.343, 0.585]
t_end = 20.0
[[case]]
name = "ring_out"
description = "1.2 x the damped flutter load, outside the cycle"
simulators = ["exact", "mujoco"]
params = { c1 = 1.0, c2 = 1.0, load_ratio = 1.2 }
q0 = [1.030, 1.756]
t_end = 20.0
"""


@pytest.fixture(scope="module")
def small_run(tmp_path_factory, run_suite_in):
    return run_suite_in(tmp_path_factory.mktemp("damped"), SUITE)


def test_shipped_damped_suite_declares_its_cases():
    """The study's case lists name the suite's cases (no name patterns); every case is in
    one of them; the paradox cases start on their least stable linear mode."""
    from crossval import damping_study as S
    from crossval.studies.damping import DampingConfig
    suite = load_suite("damped")
    cfg = DampingConfig(**suite.studies["damping"].config)
    named = [n for _, n in cfg.case_names()]
    assert sorted(named) == sorted(c.name for c in suite.cases)
    # load_ratio is relative to the DAMPED flutter load of the case's column
    case = suite.case("paradox_102_fc")
    assert case.params.F == pytest.approx(1.02 * 146.4335714285714, rel=1e-12)
    for name in cfg.paradox:
        c = suite.case(name)
        mode = S.flutter_mode_state(c.params, 1e-3)
        # printed with repr (17 digits): equal to round-off of the eigenvector (~1e-16 rad
        # relative to the 1e-3 rad amplitude)
        for a, b in zip(c.state0.q + c.state0.qdot, mode.q + mode.qdot):
            assert a == pytest.approx(b, rel=1e-12, abs=1e-18), name


def test_study_measures_the_stored_cases(small_run):
    """What theory predicts: the linear model's fitted eigenvalues are its linear ones to
    round-off (its one-step map is exp(A h)); the exact model's and MuJoCo's differ by the
    cubic terms at 1e-3 rad (~2e-6 1/s, measured 2.1e-6); above the damped flutter load the
    least stable mode grows (sigma > 0) at the linear rate within the amplitude effect; the
    limit cycle at 1.2 F_c: MuJoCo (RK4, dt 1e-3, error ~1e-8 rad) equals exact in amplitude
    to ~1e-7."""
    res = load_results(small_run)
    st = res.studies["damping"]
    assert (small_run / "damping.json").is_file() and "damping.json" in res.run["files"]
    (dec,) = st.decay
    runs = {r.simulator: r for r in dec.runs}
    assert set(runs) == {"exact", "linear", "mujoco"}
    for m in runs["linear"].modes:
        # the one-step fit of a linear run: round-off of lstsq + log(eig) over 400 steps
        assert m.error < 1e-10
    for sim in ("exact", "mujoco"):
        for m in runs[sim].modes:
            # the cubic terms at 1e-3 rad: O(a^2) relative, ~2e-6 1/s on the upper mode
            assert 1e-9 < m.error < 1e-5, (sim, m)
    (par,) = st.paradox
    assert par.ratio_to_damped == pytest.approx(1.02, rel=1e-12)   # load_ratio, round-off
    for r in par.runs:
        # started on the mode: the fit sees the linear rate up to the amplitude effect
        # (~3e-8 1/s of 7.2e-4 measured over 4 s: rel 1e-3 leaves margin)
        assert r.sigma > 0 and abs(r.sigma / par.sigma_linear - 1) < 1e-3, r
    # error bars: the refined rerun from the engine's class data (MuJoCo: RK4, half its step,
    # the difference scaled by 1/(2^p - 1)); the models at a tenth of the tolerance, unscaled
    from models.engines import get_engine
    mj = get_engine("mujoco")()
    runs = {r.simulator: r for r in par.runs}
    assert runs["mujoco"].refined["dt"] == mj.default_dt / 2
    assert runs["mujoco"].factor == 1.0 / (2.0 ** mj.order - 1.0)
    assert runs["exact"].refined["rtol"] == pytest.approx(1e-13, rel=1e-12) and runs["exact"].factor == 1
    assert par.amplitude_effect == abs(runs["exact"].sigma - par.sigma_linear)
    for r in par.runs:
        assert r.error_bar == abs(r.sigma - r.sigma_refined) * r.factor + par.amplitude_effect
    rows = {r.simulator: r for r in st.cycles}
    assert set(rows) == {"exact", "mujoco"}
    ex, mj = rows["exact"], rows["mujoco"]
    assert ex.dF == pytest.approx(0.2, abs=1e-10) and ex.error_vs_exact == 0.0
    # MuJoCo RK4 at dt 1e-3: its trajectory error ~1e-8 rad (decay check of the damped suite)
    assert abs(mj.error_vs_exact) < 1e-6
    # after 20 s the two starts have not met (the approach goes as exp(-2 sigma t), sigma 0.14)
    assert ex.attracting is False and ex.inside.amplitude_q2 < ex.outside.amplitude_q2


def test_study_result_round_trip(small_run):
    from crossval.studies.damping import DampingStudy
    st = load_results(small_run).studies["damping"]
    assert isinstance(st, DampingStudy)
    assert DampingStudy.from_dict(json.loads(json.dumps(st.as_dict()))) == st
    doc = st.as_dict()
    doc["paradox"][0]["runs"][0]["sigma"] = "fast"
    from crossval.records import RecordError
    with pytest.raises(RecordError, match=r"paradox\[0\]\.runs\[0\]\.sigma"):
        DampingStudy.from_dict(doc, "damping.json")


def test_section_renders_without_computing(small_run, monkeypatch):
    """Rendering fits nothing: every measuring function raises while the section renders,
    and the numbers it shows are the stored ones."""
    from crossval import damping_study as S
    from crossval.studies import damping as D
    from reference import damped_stability as ds
    res = load_results(small_run)
    st = res.studies["damping"]

    def boom(*a, **k):
        raise AssertionError("the report computed")
    patched = ((S, ("fit_modes", "match_modes", "logarithmic_decrement", "cycle_measure",
                    "linear_upper_eigenvalues")),
               (D, ("measure_decay", "measure_paradox", "measure_cycles", "stability_map")),
               (ds, ("flutter_load", "flutter_load_map", "eigenvalues",
                     "vanishing_damping_limit")))
    with monkeypatch.context() as m:
        for mod, names in patched:
            for n in names:
                m.setattr(mod, n, boom)
        html = R.section(res)
        md = "\n".join(R.summary_md(res))
    assert "destabilization paradox" in html and "Free decay" in html and "limit cycle" in html
    sigma = st.paradox[0].runs[0].sigma
    assert f"{sigma:+.5e}" in html and f"{sigma:+.5e}" in md
    assert f"{st.cycles[0].inside.amplitude_q2:.6f}" in md
    from crossval.report.sections import SECTIONS
    assert "damped" in [s.id for s in SECTIONS if s.shown(res)]


@pytest.mark.slow
def test_report_page_holds_the_damped_section(small_run):
    """The whole page (every section's figures: ~1 min on a loaded 2-core box)."""
    page = build_report(small_run).read_text()
    assert 'id="damped"' in page and "destabilization paradox" in page


def test_section_only_when_asked(tmp_path, run_suite_in):
    """Damped cases without a [damping] table: no damped section (nothing is 'missing')."""
    text = SUITE.split("[damping]")[0] + "[[case]]" + SUITE.split("[[case]]", 2)[1]
    out = run_suite_in(tmp_path, text.replace("t_end = 4.0", "t_end = 0.5"))
    res = load_results(out)
    from crossval.report.sections import SECTIONS
    assert not R.applies(res) and R.section(res) == "" and res.missing == []
    assert "damped" not in [s.id for s in SECTIONS if s.shown(res)]


@pytest.mark.parametrize("line, field", [
    ("late_fraction = 0.9", "late_fraction"),
    ("attracting_tol = 0", "attracting_tol"),
    ("map_betaz = 5", "map_betaz"),
    ('paradox = ["nowhere"]', "paradox"),
    ('cycles = [["ring_in", "free"]]', "cycles"),
    ('cycles = [["ring_in"]]', "cycles"),
    ("map_beta_range = [10.0, 1.0]", "map_beta_range"),
    ("error_bars = 1", "error_bars"),
    ("jobs = -1", "jobs"),
])
def test_bad_damping_table_is_one_line_exit_2(tmp_path, line, field, capsys):
    """Refused when the suite is read (before any engine starts), one line naming the
    table and the field (and the allowed range or the suite's cases), exit 2."""
    from crossval.cli import main
    key = line.split(" =")[0]
    text = "\n".join(ln for ln in SUITE.splitlines() if not ln.startswith(key + " ="))
    text = text.replace("[damping]\n", f"[damping]\n{line}\n")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[damping]" in err[0] and field in err[0], err
    assert not (tmp_path / "out" / "trajectories").exists()


def test_study_reruns_when_a_case_changes(tmp_path, run_suite_in):
    """The study's cache key holds its cases' keys: a changed case reruns it, an unchanged
    suite reuses everything."""
    from crossval.runner import run_suite
    text = SUITE.replace("t_end = 20.0", "t_end = 2.0")
    out = run_suite_in(tmp_path, text)
    path = tmp_path / "again.toml"
    path.write_text(text)
    again = run_suite(load_suite(path), out, jobs=1, progress=False, executor="serial")
    assert "[damping]" in again.cached
    path.write_text(text.replace("t_end = 4.0", "t_end = 3.0", 1))
    changed = run_suite(load_suite(path), out, jobs=1, progress=False, executor="serial")
    assert "[damping]" not in changed.cached and "free" not in changed.cached
    st = load_results(out).studies["damping"]
    assert math.isfinite(st.decay[0].runs[0].modes[0].frequency)
