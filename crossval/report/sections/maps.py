"""Report section "Dynamic stability maps": the ``[map]`` study's stored result.

Renders ``res.studies["map"]`` (``crossval.studies.maps.MapStudy``) and the map tables it
names (``MapStudy.grid``: read from the results folder, checked against run.json's
manifest); computes nothing and reads nothing outside the results folder; shown only when
the suite asked for the ``map`` study.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np

from crossval.postflutter.maps import CLASS_NAMES, PLANES
from crossval.report.markup import counts_text, details, lazy_figure, settings_text, sig
from crossval.report.sections.postflutter import ladder_cells

MAPS_DIR = Path("maps")
TITLE = "Dynamic stability maps"

#: agreement colours of the engine marks on the exact map
GREEN, ORANGE, PURPLE, RED = "#1a9641", "#f08c00", "#7b3294", "#d7191c"
MARK_LEGEND = {GREEN: "class + amplitude agree", ORANGE: "amplitude outside bar",
               PURPLE: "class differs, within exact's rtol spread", RED: "class differs"}
_SHORT = {0: "near", 1: "post", 2: "escaped", 3: "unfinished", 4: "buckled"}


def mark_color(r) -> str:
    """Agreement colour of one engine row (``crossval.studies.maps.EngineCellRow``)."""
    if not r.class_agrees:
        return PURPLE if r.class_within_exact_spread else RED
    return ORANGE if r.amp_within_bar is False else GREEN


def engine_marks(cells, x) -> dict[str, tuple]:
    """engine -> (x, y, colours) of its cells (``EngineCells``), each engine shifted
    sideways by a fraction of a map cell so that the engines at one cell stay visible."""
    names = list(cells.comparison)
    dx = (float(np.max(x)) - float(np.min(x))) / max(len(x) - 1, 1)
    out = {}
    for k, name in enumerate(names):
        rows = [r for r in cells.rows if r.engine == name]
        shift = (k - (len(names) - 1) / 2) * 0.9 * dx
        out[name] = ([r.x + shift for r in rows], [r.y for r in rows],
                     [mark_color(r) for r in rows])
    return out


def _engine_meta(name: str) -> str:
    """Integrator and order of engine ``name`` as its class declares them."""
    try:
        from models.engines import get_engine
        c = get_engine(name)
    except (ImportError, KeyError, ValueError):
        return "–"
    integ = c.default_integrator
    order = c.integrators.get(integ) if integ else getattr(c, "order", None)
    return f"{integ or c.step_kind}, order {sig(order, 2)} ({c.step_kind} step)"


def _pos(v) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v) and v > 0


def _bounds(pm) -> dict[str, tuple]:
    """The stored linear boundaries as (x, y) arrays."""
    return {name: (np.asarray(xy[0], dtype=float), np.asarray(xy[1], dtype=float))
            for name, xy in pm.linear_boundaries.items()}


def _fractions(m) -> str:
    return ", ".join(f"{k} {v:.1%}" for k, v in m.fractions.items() if v)


def _disagreement(pair: str, dis, md: list[str], plane: str) -> str:
    amp = dis.amplitude
    per = "; ".join(f"{k}: {c.disagree} of {c.cells}" for k, c in dis.by_reference_class.items())
    reg = ("; ".join(f"{k}: {c.disagree} of {c.cells}" for k, c in dis.by_region.items())
           if dis.by_region else "")
    text = (f"<p><b>Disagreement {html.escape(pair)}</b>: {dis.cells} cells = "
            f"{dis.fraction:.2%} of the map, area {dis.area:.4g} ({html.escape(dis.area_units)})"
            + (f"; by class (model → exact): {html.escape(counts_text(dis.by_class, 'cells'))}"
               if dis.by_class else "")
            + f". Per class of exact's map (cells that differ of its cells): {html.escape(per)}"
            + (f"; per linear region: {html.escape(reg)}" if reg else "") + ".")
    if amp.cells_both_bounded:
        text += (f" Where both are bounded ({amp.cells_both_bounded} cells) the late-window "
                 f"max |q1| differs by {sig(amp.median_rel_diff_q1, 3)} (median) and "
                 f"{sig(amp.max_rel_diff_q1, 3)} (max), relative; above 5 % in "
                 f"{sig(100 * amp.fraction_rel_diff_q1_above_5pct, 3)} % of them.")
    md.append(f"- {plane}: disagreement {pair}: {dis.cells} cells = {dis.fraction:.2%}, area "
              f"{dis.area:.4g} ({dis.area_units}); per exact class: {per}; amplitude of q1 "
              f"median {sig(amp.median_rel_diff_q1, 3)}, max {sig(amp.max_rel_diff_q1, 3)}")
    return text + "</p>"


def _plane_part(res, study, plane: str, md: list[str], figures: bool) -> str:
    from crossval.postflutter import plots
    pm = study.planes[plane]
    parts = []
    bounds = _bounds(pm)
    for model, m in pm.maps.items():
        grid = study.grid(res, plane, model)
        marks = (engine_marks(pm.engine_cells, grid.x)
                 if pm.engine_cells is not None and model == "exact" else None)
        step = f", RK4 at dt = {m.dt:g} s" if m.dt is not None else ""
        title = f"{model}: {m.n}x{m.n} cells of {m.spec['t_end']:g} s{step}"
        caption = (f"{model}, {plane}: {_fractions(m)}. Classes: escaped = a bar beyond |q| = "
                   "pi or a non-finite state before t_end; post-buckling = q1 of one sign over "
                   "the late window; post-flutter = bounded with late-window max |q1| > "
                   f"{pm.near_ratio:g} a0; near = bounded within that."
                   + (" Markers: the engine runs at their cells, one marker shape per engine, "
                      "side by side (green: class and amplitude agree with exact within the "
                      "engine's error bar; orange: class agrees, amplitude outside the "
                      "engine's bar; purple: class differs within exact's own tolerance "
                      "spread; red: class differs)." if marks else ""))
        parts.append(lazy_figure(lambda g=grid, t=title, mk=marks: plots.stability_map(
            g.x, g.y, g.klass, g.amp, tuple(pm.labels), list(CLASS_NAMES.values()), t,
            plane == PLANES[0], bounds, mk, MARK_LEGEND), caption, figures))
        if m.status != "ok":
            parts.append(f"<p class='note'>{html.escape(model)}: not finished: "
                         f"{html.escape(m.message)}</p>")
        md.append(f"- {plane}, {model}: {_fractions(m)}" + (f" (status {m.status}: {m.message})"
                                                             if m.status != "ok" else ""))
    for pair, dis in pm.disagreement.items():
        parts.append(_disagreement(pair, dis, md, plane))
    if pm.engine_cells is not None:
        parts += _engine_cells_part(plane, pm.engine_cells, md)
    for lad in pm.ladders:
        parts.append(_ladder_table(lad, md))
    text = "; ".join(f"{m}: {d.computed} cells computed, {d.cached} cached, "
                     f"{sig(d.wall_time, 3)} s" + (", load average "
                                                   + ", ".join(sig(v, 3) for v in d.load_average)
                                                   if d.load_average else "")
                     for m, d in pm.maps.items())
    parts.append("<p class='note'>Map timings (wall time of the run that computed the cells, "
                 f"on a shared machine; compare within one map): {html.escape(text)}</p>")
    dis = pm.disagreement.get("paper vs exact")
    mj = pm.disagreement.get("mujoco vs exact")
    head = (f"<strong>Dynamic stability map, {plane} plane</strong>"
            + (f": Eq. (41) and exact disagree on {dis.fraction:.1%} of the cells" if dis else "")
            + (f"; MuJoCo and exact on {mj.fraction:.2%}" if mj else ""))
    return details(head, "".join(parts))


def _engine_cells_part(plane: str, cells, md: list[str]) -> list[str]:
    """Per engine: class and amplitude agreement with exact on the map cells, the numerical
    dissipation indicator, and every cell where an engine disagrees."""
    exact = {(r.i, r.j): r for r in cells.rows if r.engine == "exact"}
    sens = cells.sensitivity
    head = ("<tr><th>engine</th><th>integrator</th><th>steps (fine / coarse)</th><th>cells</th>"
            "<th>class agrees</th><th>both bounded</th><th>amplitude within the engine's bar"
            "</th><th>within engine + exact bar</th><th>class within exact's rtol spread</th>"
            "<th>amplitude within exact's rtol spread ± bar</th><th>median bar / A</th><th>median "
            "lower band edge, engine / exact</th></tr>")
    body, notes = [], []
    for n, c in cells.comparison.items():
        rows = [r for r in cells.rows if r.engine == n]
        lows = [r.low_q1 / exact[(r.i, r.j)].low_q1 for r in rows
                if _pos(r.low_q1) and _pos(exact[(r.i, r.j)].low_q1)]
        low = float(np.median(lows)) if lows else None
        se = sens.engines.get(n) if sens is not None else None
        spread_cls = "–" if se is None else str(se.class_within_exact_spread)
        spread_amp = ("–" if se is None else
                      f"{se.amp_q1_within_exact_spread} of {se.compared_amplitudes}")
        body.append(
            f"<tr><td>{html.escape(n)}</td><td>{html.escape(_engine_meta(n))}</td>"
            f"<td>{html.escape(settings_text(c.settings))}</td><td>{c.cells}</td>"
            f"<td>{c.class_agrees}</td><td>{c.both_bounded}</td>"
            f"<td>{c.amplitude_within_error_bar}</td><td>{c.amplitude_within_combined_bar}</td>"
            f"<td>{spread_cls}</td><td>{spread_amp}</td>"
            f"<td>{sig(c.median_rel_error_bar_q1, 3)}</td><td>{sig(low, 3)}</td></tr>")
        md.append(f"- {plane} engine cells, {n}: class agrees {c.class_agrees}/{c.cells}, "
                  f"amplitude within its error bar {c.amplitude_within_error_bar}/"
                  f"{c.both_bounded} (with exact's bar: {c.amplitude_within_combined_bar}), "
                  f"class within exact's rtol spread {spread_cls}/{c.cells}, median lower band "
                  f"edge engine/exact {sig(low, 3)}")
        for r in rows:
            if r.class_agrees and r.amp_within_bar is not False:
                continue
            e = exact[(r.i, r.j)]
            what = (f"class {CLASS_NAMES[r.map_class]} vs exact's {CLASS_NAMES[e.map_class]}"
                    if not r.class_agrees else "amplitude outside the bar")
            spread = "–"
            if sens is not None and f"{r.i},{r.j}" in sens.cells:
                sc = sens.cells[f"{r.i},{r.j}"]
                rng = sc.amp_q1_range
                spread = ("/".join(_SHORT.get(k, str(k)) for k in sc.classes)
                          + (f"; {rng[0]:.4g} … {rng[1]:.4g} rad" if rng else ""))
            notes.append(
                f"<tr><td>{html.escape(n)}</td><td>{sig(r.x)}</td><td>{sig(r.y)}</td>"
                f"<td>{html.escape(what)}</td><td>{sig(r.amp_q1)}</td><td>{sig(e.amp_q1)}</td>"
                f"<td>{sig(r.amp_err_q1, 2)}</td><td>{sig(r.err_bar_q1, 2)}</td>"
                f"<td>{sig(r.exact_bar_q1, 2)}</td><td>{sig(r.t_fail)}</td>"
                f"<td>{sig(e.t_fail)}</td><td>{html.escape(spread)}</td></tr>")
    ex = cells.exact
    parts = [f"<p>Engines on {len(cells.cells)} cells of the {plane} map (half on class "
             "boundaries, half inside regions), each against exact (DOP853 at rtol "
             f"{sig(ex['rtol'], 2)}, sampled on the engine's own output grid); the engine's "
             "error bar is |A(fine) − A(coarse)| of max |q1|, |q2| over the late window, exact's "
             f"own bar |A(rtol {sig(ex['rtol'], 2)}) − A(rtol {sig(ex['bar_rtol'], 2)})| (large "
             "only where the motion is chaotic). The lower band edge (lowest half-period peak of "
             "q1 over the window) is the dissipation indicator: a volume-preserving integrator "
             "keeps exact's (ratio ~1); numerical damping lifts it towards the top of the band. "
             f"{cells.reused} of {len(cells.rows)} runs reused from the study's cache; run at "
             f"commit {html.escape(str(cells.provenance['git_commit']))}.</p>",
             f"<table><thead>{head}</thead><tbody>{''.join(body)}</tbody></table>"]
    if sens is not None:
        parts.append(f"<p>exact's own sensitivity: at each cell exact was rerun at rtol "
                     f"{', '.join(sig(r, 2) for r in sens.rtols)}; its class moves with the "
                     f"tolerance at {sens.cells_where_exact_class_moves} of {len(sens.cells)} "
                     "cells (chaotic transients that swing over late, or not, by chance). An "
                     "engine's class is 'within exact's spread' when it is one of exact's classes "
                     "over those tolerances; its amplitude when it lies in exact's range of max "
                     "|q1| widened by the engine's bar.</p>")
        md.append(f"- {plane}: exact's class moves with its own rtol at "
                  f"{sens.cells_where_exact_class_moves} of {len(sens.cells)} engine cells")
    if notes:
        bad = {(r.i, r.j) for r in cells.rows if r.engine != "exact"
               and not (r.class_agrees and r.amp_within_bar is not False)}
        parts.append(f"<p>{len(notes)} engine runs on {len(bad)} cells disagree with exact "
                     "(class or amplitude outside the engine's bar).</p>")
        parts.append(details(f"Every engine run that disagrees with exact ({len(notes)} rows)",
                     "<table><thead><tr>"
                     "<th>engine</th><th>x</th><th>y</th><th>what</th><th>A_q1 engine</th>"
                     "<th>A_q1 exact</th><th>|difference|</th><th>engine bar</th><th>exact bar"
                     "</th><th>engine t_fail</th><th>exact t_fail</th><th>exact over its rtol "
                     "spread: classes, max |q1|</th></tr></thead><tbody>"
                     + "".join(notes) + "</tbody></table>", cls="table"))
    else:
        parts.append("<p>No engine disagrees with exact on any cell.</p>")
    return parts


def _ladder_table(lad, md: list[str]) -> str:
    """One step ladder (``crossval.studies.maps.Ladder``) and its line in ``md``."""
    where = f"{lad.cell['plane']} cell ({lad.cell['x']:.4g}, {lad.cell['y']:.4g})"
    body = "".join(f"<tr>{ladder_cells(r)}</tr>" for r in lad.rows)
    last = lad.rows[-1]
    md.append(f"- ladder {lad.engine} at {where}: finest step {last.step:g}: {last.status}, "
              f"relative error {sig(last.rel_err_q1, 3)}")
    return (f"<p>Step ladder of {html.escape(lad.engine)} at {html.escape(where)}, "
            f"{lad.t_end:g} s:</p><table><thead><tr>"
            f"<th>{'dt (s)' if lad.step_kind == 'fixed' else 'rtol'}</th><th>status</th>"
            "<th>t_fail (s)</th><th>A_q1</th><th>A_q1 exact</th><th>relative error</th>"
            "<th>observed order</th><th>lower band edge</th><th>exact's</th>"
            f"</tr></thead><tbody>{body}</tbody></table>")


def render_results(res, figures: bool = True) -> tuple[str, str]:
    """(HTML body, Markdown lines) of the ``[map]`` study stored in the results ``res``."""
    study = res.studies["map"]
    md: list[str] = []
    if study is None:
        return ("<p class='note'>The suite asked for the map study, but its result is not in "
                "this folder (map.json).</p>", "")
    parts = [_plane_part(res, study, plane, md, figures) for plane in study.planes]
    if study.status != "ok":
        parts.insert(0, f"<p class='note'>The map study did not finish (status "
                        f"{html.escape(study.status)}): {html.escape(study.message)}</p>")
        md.insert(0, f"- map study status {study.status}: {study.message}")
    return "\n".join(parts), "\n".join(md)


def render_dir(root, figures: bool = True) -> tuple[str, str]:
    """(HTML body, Markdown lines) from the results folder ``root`` of a suite with a
    ``[map]`` study (the standalone page); a note when ``root`` holds none."""
    from crossval.results import load_results
    root = Path(root)
    if not (root / "run.json").is_file():
        return (f"<p class='note'>No map results in {html.escape(root.name)} (run "
                "<code>crossval run maps</code>).</p>", "")
    res = load_results(root)
    if not res.asked("map"):
        return (f"<p class='note'>The suite of {html.escape(root.name)} has no map study.</p>",
                "")
    return render_results(res, figures)


def applies(res) -> bool:
    """Shown when the suite asked for the maps."""
    return res.asked("map")


def body(res) -> str:
    """The section's body (``crossval.report.sections`` wraps it with its id and title)."""
    return render_results(res)[0]


def markdown(res) -> list[str]:
    """The section's lines in summary.md, below its heading."""
    return render_results(res, figures=False)[1].splitlines()
