"""Report section "Beyond flutter: long runs": the ``[postflutter]`` study as stored.

Renders ``res.studies["postflutter"]`` (``crossval.studies.postflutter.PostflutterStudy``)
and the portraits' arrays of its side file ``postflutter/portraits.npz`` (read through the
results folder, sha256-checked); computes nothing, reads nothing outside the results
folder; shown only when the suite asked for the ``postflutter`` study.
"""

from __future__ import annotations

import html

import numpy as np

from crossval.report.markup import details, lazy_figure, settings_text, sig

STUDY = "postflutter"
TITLE = "Beyond flutter: long runs"

THEORY = ("<p>Theory: the column is undamped and the follower force depends on the angles "
          "only, so every model is reversible and preserves phase volume (tested in "
          "tests/test_postflutter_runs.py); such a flow has no attractor. Beyond flutter the "
          "motion is bounded, amplitude-modulated and recurrent: it keeps returning near its "
          "initial state.</p>")


def _curves(study, g: float) -> dict[str, tuple]:
    """simulator -> (dF (k,), A_q1 (k,), error bar (k,) or None) of the finished runs at g:
    the models at the grid's smallest a0, the engines at theirs."""
    out = {}
    for sim in dict.fromkeys(r.simulator for r in study.runs):
        sel = [r for r in study.runs if r.simulator == sim and r.g == g and r.ok]
        if not sel:
            continue
        a0 = min(r.a0 for r in sel) if sel[0].kind == "model" else sel[0].a0
        sel = sorted((r for r in sel if r.a0 == a0), key=lambda r: r.dF)
        err = [r.err_bar_q1 or 0.0 for r in sel]
        out[sim] = (np.array([r.dF for r in sel]), np.array([r.amp_q1 for r in sel]),
                    np.array(err) if any(err) else None)
    return out


def _yes(v: bool | None) -> str:
    """A stored verdict: yes, no, or – when it was not made (the run did not finish)."""
    return "–" if v is None else ("yes" if v else "no")


def _window(grid) -> str:
    return f"[{grid.window[0]:g}, {grid.window[1]:g}] s"


def _engines_vs_exact(study, md: list[str]) -> list[str]:
    """Every engine against exact at every load, g on and off (stored errors and bars)."""
    from crossval.postflutter.engine_cells import EXACT_REFINE, EXACT_RTOL
    eb = study.engine_error_bars
    if not eb:
        return []
    grid = study.grid
    head = ("<tr><th>engine</th><th>steps (fine / coarse)</th><th>runs</th><th>compared</th>"
            "<th>within the engine's bar</th><th>within engine + exact bar</th><th>median "
            "bar / A</th><th>max bar / A</th><th>median |error| / A</th><th>max |error| / A"
            "</th></tr>")
    body = "".join(
        f"<tr><td>{html.escape(n)}</td><td>{html.escape(settings_text(c.settings))}</td>"
        f"<td>{c.runs}</td><td>{c.compared}</td><td>{c.within_bar}</td>"
        f"<td>{c.within_combined_bar}</td>"
        f"<td>{sig(c.rel_error_bar_q1.median, 2)}</td><td>{sig(c.rel_error_bar_q1.max, 2)}</td>"
        f"<td>{sig(c.rel_error_q1.median, 2)}</td><td>{sig(c.rel_error_q1.max, 2)}</td></tr>"
        for n, c in eb.items())
    for n, c in eb.items():
        md.append(f"- engine {n} vs exact over loads and g: compared {c.compared} of "
                  f"{c.runs} runs" + (" (the others did not finish)" if c.compared < c.runs
                                      else "") + f", within its bar {c.within_bar}, within "
                  f"its bar + exact's {c.within_combined_bar}, median |error|/A "
                  f"{sig(c.rel_error_q1.median, 2)}")
    eng = [r for r in study.runs if r.kind == "engine"]
    names = list(dict.fromkeys(r.simulator for r in eng))
    cases = sorted({(r.g, r.load_ratio) for r in eng}, key=lambda c: (-c[0], c[1]))
    rows = []
    for g, ratio in cases:
        sel = {r.simulator: r for r in eng if r.g == g and r.load_ratio == ratio}
        ref = next((r for r in sel.values() if r.exact_amp_q1), None)
        cells = []
        for n in names:
            r = sel.get(n)
            if r is None:
                cells.append("<td>not run</td>")
            elif not r.ok:
                cells.append(f"<td>{html.escape(r.status)} at t = {sig(r.t_fail)} s</td>")
            else:
                cells.append(f"<td>{sig(r.rel_err_q1, 2)} ± {sig(r.rel_err_bar_q1, 2)}</td>")
        rows.append(f"<tr><td>{g:g}</td><td>{ratio:g}</td>"
                    f"<td>{sig(ref.exact_amp_q1 if ref else None, 6)}</td>"
                    f"<td>{sig(ref.exact_err_bar_q1 if ref else None, 2)}</td>"
                    + "".join(cells) + "</tr>")
    return [f"<p>Every engine at every load ratio, self-weight g = "
            f"{', '.join(f'{g:g}' for g in grid.g)} m/s², a0 = {grid.engine_a0:g} rad, "
            f"{grid.t_end:g} s, against exact on the engine's own output grid (amplitude of "
            "q1; the verdict 'within' uses q1 and q2):</p>"
            f"<table><thead>{head}</thead><tbody>{body}</tbody></table>",
            "<p>Relative error of each engine's late-window max |q1| against exact, ± its error "
            f"bar / A. exact's own bar (rtol {EXACT_RTOL:g} vs {EXACT_REFINE * EXACT_RTOL:g}) is "
            "tiny where the motion lies on a torus and large where it is chaotic: there one "
            "run's window maximum is one sample of a spread, and only agreement within both "
            "bars is expected.</p>"
            "<table><thead><tr><th>g (m/s²)</th><th>F/F_fl</th><th>A_q1 exact (rad)</th><th>exact's"
            " bar (rad)</th>" + "".join(f"<th>{html.escape(n)}</th>" for n in names)
            + f"</tr></thead><tbody>{''.join(rows)}</tbody></table>"]


def _default_steps(study, md: list[str]) -> list[str]:
    """The engines at their suite-default steps (``default_steps``), against exact."""
    d = study.default_steps
    if d is None:
        return []
    body = []
    for r in d.rows:
        wall = d.walls[f"{r.simulator} g={r.g:g} F/F_fl={r.load_ratio:g}"]
        body.append(f"<tr><td>{html.escape(r.simulator)}</td><td>{r.load_ratio:g}</td>"
                    f"<td>{html.escape(settings_text(r.settings))}</td>"
                    f"<td>{html.escape(r.status)}</td><td>{sig(r.amp_q1, 6)}</td>"
                    f"<td>{sig(r.err_bar_q1, 2)}</td><td>{sig(r.exact_amp_q1, 6)}</td>"
                    f"<td>{sig(r.rel_err_q1, 2)}</td><td>{_yes(r.within_bar)}</td>"
                    f"<td>{sig(wall, 3)}</td></tr>")
        md.append(f"- engine {r.simulator} at its default steps, F = {r.load_ratio:g} F_fl: "
                  f"{r.status}, relative error {sig(r.rel_err_q1, 2)} ± "
                  f"{sig(r.rel_err_bar_q1, 2)}, within its bar {_yes(r.within_bar)}")
    return [f"<p>The engines at their suite-default steps and that refinement's coarse step, "
            f"g = {d.g:g} m/s², a0 = {d.a0:g} rad (what the coarser map steps above save "
            "costs; wall time of the two runs, compare within this table):</p><table><thead>"
            "<tr><th>engine</th><th>F/F_fl</th><th>steps (fine / coarse)</th><th>status</th>"
            "<th>A_q1 (rad)</th><th>bar (rad)</th><th>A_q1 exact</th><th>relative error</th>"
            "<th>within its bar</th><th>wall (s)</th></tr></thead><tbody>"
            + "".join(body) + "</tbody></table>"]


def _fits_and_tests(study, md: list[str]) -> list[str]:
    grid, parts = study.grid, []
    loads = f"{min(grid.load_ratios) - 1:g} … {max(grid.load_ratios) - 1:g}"
    if study.exponents:
        body = "".join(f"<tr><td>{html.escape(k)}</td><td>{sig(v.slope)}</td>"
                       f"<td>{sig(v.slope_stderr, 2)}</td><td>{v.points}</td></tr>"
                       for k, v in study.exponents.items())
        parts.append(f"<p>Fitted amplitude exponents p of A = C dF^p over dF = {loads} "
                     "(the local slope grows with dF; it tends to 1/2 as dF → 0, "
                     "tests/test_postflutter_runs.py):</p><table><thead><tr><th>run</th><th>p"
                     f"</th><th>std err</th><th>points</th></tr></thead><tbody>{body}</tbody></table>")
        for k, v in study.exponents.items():
            md.append(f"- exponent {k}: {v.slope:.3f}")
    att = study.attracting
    if att:
        n_att = sum(v.attracting for v in att.values())
        tol = next(iter(att.values())).tol
        parts.append(f"<p>Attracting test (runs from a0 = {min(grid.amplitudes):g} … "
                     f"{max(grid.amplitudes):g} rad at one load end in one band within "
                     f"{tol:.0%}?): {n_att} of {len(att)} (model, g, load) sets attracting. "
                     "The lower band edges keep each run's a0: the motion is recurrent, not "
                     "attracted.</p>")
        md.append(f"- attracting sets: {n_att} of {len(att)}")
    paper = {k: v for k, v in study.amplitude_errors.items() if k.startswith("paper ")}
    if paper:
        worst = max(paper.items(), key=lambda kv: abs(kv[1].rel_err_q1))
        parts.append(f"<p>Paper model's error on the post-flutter amplitude of q1: worst "
                     f"{worst[1].rel_err_q1:+.2%} ({html.escape(worst[0])}); every run in "
                     "postflutter/runs.csv.</p>")
        md.append(f"- paper amplitude error worst: {worst[1].rel_err_q1:+.2%} ({worst[0]})")
    if study.not_finished:
        by = {}
        for k in study.not_finished:
            by.setdefault(k.split(" ", 1)[0], []).append(k)
        parts.append("<p>Runs that did not reach t_end (|q| beyond π or a failure, reported "
                     "with their time): " + html.escape("; ".join(
                         f"{sim}: {len(ks)}" for sim, ks in by.items())) + ".</p>")
        md.append(f"- runs not finished: {len(study.not_finished)}")
    return parts


def _portraits(study, npz: bytes | None, figures: bool) -> list[str]:
    from crossval.postflutter import plots
    from crossval.studies.postflutter import portrait_arrays
    if not study.portraits or not figures:
        return []
    tags = list(dict.fromkeys((p.load_ratio, p.a0) for p in study.portraits))
    parts = []
    for ratio, a0 in tags:
        runs = {}
        for p in study.portraits:
            if (p.load_ratio, p.a0) == (ratio, a0):
                t, y, sec = portrait_arrays(npz, p)
                runs[p.model] = (p.model, t, y, sec)
        parts.append(lazy_figure(
            lambda: plots.portraits(runs, f"F = {ratio:g} F_fl, a0 = {a0:g} rad"),
            f"Late window {_window(study.grid)} at F = {ratio:g} F_fl, a0 = {a0:g} rad: phase "
            "portraits and Poincaré sections.", figures))
    return parts


def _timing(study) -> str:
    t = study.timing
    la = " → ".join(", ".join(f"{v:g}" for v in x) for x in (t.load_average_start,
                                                           t.load_average_end) if x)
    text = (f"models {sig(t.models_s, 3)} s, engine runs {sig(sum(t.engines_s.values()), 3)} s "
            f"({len(t.engines_s)} run pairs), default steps "
            f"{sig(sum(t.default_steps_s.values()), 3)} s, ladders {sig(t.ladders_s, 3)} s, "
            f"golden figures {sig(t.golden_s, 3)} s, total {sig(t.total_s, 3)} s; load "
            f"average {la or '–'}")
    return ("<p class='note'>Study timings (wall time of the run that computed it, on a "
            f"shared machine; compare within one run): {html.escape(text)}</p>")


def study_parts(study, npz: bytes | None, md: list[str], figures: bool = True) -> list[str]:
    """The HTML blocks of the study (and its lines in ``md``)."""
    from crossval.postflutter import plots
    grid, parts = study.grid, []
    for g in grid.g:
        curves = _curves(study, g)
        if curves:
            parts.append(lazy_figure(lambda: plots.amplitude_vs_load(
                curves, f"late-window amplitude vs load, g = {g:g} m/s^2 (models a0 = "
                f"{min(grid.amplitudes):g}, engines a0 = {grid.engine_a0:g} rad with error "
                "bars)"),
                f"Amplitude of q1 over {_window(grid)} against dF = F/F_fl − 1; dotted: slope "
                "1/2, the prediction of the reversible 1:1 resonance normal form as dF → 0. "
                "A model whose runs leave |q| ≤ π is not drawn (the linear model: every run).",
                figures))
    parts += _engines_vs_exact(study, md)
    parts += _default_steps(study, md)
    parts += _fits_and_tests(study, md)
    parts += _portraits(study, npz, figures)
    parts.append(_timing(study))
    return parts


def ladder_cells(r) -> str:
    """The table cells of one ladder row (``crossval.studies.map_result.LadderRow``, the
    post-flutter and map studies' ladders): step, status, t_fail, A_q1 and exact's, relative
    error, observed order, lower band edge and exact's."""
    return (f"<td>{sig(r.step, 3)}</td><td>{html.escape(r.status)}</td><td>{sig(r.t_fail)}</td>"
            f"<td>{sig(r.amp_q1, 6)}</td><td>{sig(r.exact_amp_q1, 6)}</td>"
            f"<td>{sig(r.rel_err_q1, 3)}</td><td>{sig(r.observed_order, 3)}</td>"
            f"<td>{sig(r.low_q1, 4)}</td><td>{sig(r.exact_low_q1, 4)}</td>")


def ladder_table(lad, md: list[str]) -> str:
    """One stored step ladder (``crossval.studies.postflutter.Ladder``): how one engine's
    amplitude, band and outcome converge with its step at one load; its line in ``md``."""
    where = f"F = {lad.load_ratio:g} F_fl, g = {lad.g:g} m/s²"
    body = "".join(f"<tr>{ladder_cells(r)}<td>{sig(r.wall_s, 3)}</td></tr>" for r in lad.rows)
    last = lad.rows[-1]
    md.append(f"- ladder {lad.engine} at {where}: finest step {last.step:g}: "
              f"{last.status}, relative error {sig(last.rel_err_q1, 3)}")
    return (f"<p>Step ladder of {html.escape(lad.engine)} at {html.escape(where)}, a0 = "
            f"{lad.a0:g} rad, {lad.t_end:g} s, against exact on the same output grid (wall "
            "times of runs sharing the machine: compare within the table):</p><table><thead><tr>"
            f"<th>{'dt (s)' if lad.step_kind == 'fixed' else 'rtol'}</th><th>status"
            "</th><th>t_fail (s)</th><th>A_q1</th><th>A_q1 exact</th><th>relative "
            "error</th><th>observed order</th><th>lower band edge</th><th>exact's</th>"
            f"<th>wall (s)</th></tr></thead><tbody>{body}</tbody></table>")


def ladders_block(tables: list[str]) -> str:
    """The step ladders' tables in one closed block ("" when there is none)."""
    if not tables:
        return ""
    return details(f"<strong>Step ladders</strong> ({len(tables)}): how an engine's "
                   "amplitude and outcome converge with its step", "".join(tables))


def render_study(study, npz: bytes | None, figures: bool = True) -> tuple[str, str]:
    """(HTML body, Markdown lines) of the stored study ``study`` (a ``PostflutterStudy``)
    with the bytes ``npz`` of its portraits.npz."""
    md: list[str] = []
    parts = study_parts(study, npz, md, figures)
    out = [THEORY, details("<strong>Long runs beyond flutter</strong>: amplitude against "
                           "load, every engine against exact, fitted exponents, phase "
                           "portraits", "".join(parts))]
    out.append(ladders_block([ladder_table(lad, md) for lad in study.ladders]))
    return "\n".join(p for p in out if p), "\n".join(md)


def _render(res, figures: bool) -> tuple[str, str]:
    from crossval.studies.postflutter import PORTRAITS_FILE
    study = res.studies[STUDY]
    if study is None:   # asked for, not stored: the report names it missing
        return ('<p class="note">The post-flutter study is missing from this results folder '
                "(run <code>crossval run SUITE</code> again).</p>", "- post-flutter study missing")
    npz = res.study_file(STUDY, PORTRAITS_FILE) if study.portraits and figures else None
    return render_study(study, npz, figures)


def applies(res) -> bool:
    """Shown when the suite asked for the post-flutter study."""
    return res.asked(STUDY)


def body(res) -> str:
    """The section's body (``crossval.report.sections`` wraps it with its id and title)."""
    return _render(res, True)[0]


def markdown(res) -> list[str]:
    """The section's lines in summary.md, below its heading."""
    return _render(res, False)[1].splitlines()
