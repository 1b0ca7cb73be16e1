"""Report section "Beyond flutter": reads stored results, renders HTML + Markdown.

Inputs, in the reports folder (each optional; a missing one is named, never invented):
  postflutter/study.json, runs.csv, portraits.npz  (``crossval.postflutter.study``)
  maps/<plane>/map.json, <model>.csv, engine_cells.json  (``crossval map`` and
  ``crossval.postflutter.engine_cells``)
  postflutter/ladder_*.json, maps/<plane>/ladder_*.json  (``crossval.postflutter.study --ladder``)

``render(reports_dir)`` -> (html, markdown); ``TITLE``, ``applies``, ``body``, ``markdown``
for the report's section list (shown only when the suite asked for the ``postflutter`` or
``map`` study, from files inside the suite's own results folder, never from elsewhere);
``python -m crossval.postflutter.section [--reports DIR] [--out FILE.html]`` writes the
section as a standalone page.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import math
from pathlib import Path

import numpy as np

from crossval.postflutter.maps import CLASS_NAMES, PLANES
from models.trajectory import atomic_write

STUDY_DIR = Path("postflutter")
MAPS_DIR = Path("maps")


def _img(make, caption: str, figures: bool = True) -> str:
    """An embedded PNG of the Figure ``make()`` (not drawn at all when ``figures`` is off)."""
    if not figures:
        return ""
    from crossval.plots import figure_to_png
    fig = make()
    data = base64.b64encode(figure_to_png(fig)).decode()
    return (f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _f(v, digits=4) -> str:
    if v is None or v == "" or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    try:
        return f"{float(v):.{digits}g}"
    except (TypeError, ValueError):
        return html.escape(str(v))


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _num(v):
    return None if v in ("", None) else float(v)


def _map_grid(rows: list[dict]):
    n = max(int(r["i"]) for r in rows) + 1
    x = np.zeros(n)
    y = np.zeros(n)
    klass = np.zeros((n, n), dtype=int)
    amp = np.full((n, n, 2), np.nan)
    for r in rows:
        i, j = int(r["i"]), int(r["j"])
        x[i], y[j] = float(r["x"]), float(r["y"])
        klass[i, j] = int(r["class"])
        if r["amp_q1"] != "":
            amp[i, j] = float(r["amp_q1"]), float(r["amp_q2"])
    return x, y, klass, amp


def _linear_boundaries(x, y) -> dict[str, tuple]:
    """Flutter (lower and upper) and divergence boundaries of the linearized column in the
    (f, gamma) plane (``reference.stability``)."""
    from models.column import DEFAULT_COLUMN
    from reference.stability import divergence_boundaries, flutter_boundaries

    b = DEFAULT_COLUMN
    lower, upper, div = [], [], []
    for g in np.linspace(y.min(), y.max(), 200):
        p = b.with_(g=g * b.k / (b.m * b.L))
        fl = flutter_boundaries(p)
        if len(fl) >= 1:
            lower.append((fl[0] * b.L / b.k, g))
        if len(fl) >= 2:
            upper.append((fl[-1] * b.L / b.k, g))
        for F in divergence_boundaries(p):
            div.append((F * b.L / b.k, g))
    out = {}
    for name, pts in (("linear flutter boundary", lower),
                      ("upper flutter boundary (divergence beyond)", upper),
                      ("linear divergence boundary (det K = 0)", div)):
        if pts:
            a = np.array(sorted(pts, key=lambda pt: pt[1]))
            out[name] = (a[:, 0], a[:, 1])
    return out


def _maps_part(root: Path, md: list[str], figures: bool = True) -> list[str]:
    """``root``: the folder holding one sub-folder per plane."""
    from crossval.report.markup import counts_text, details
    from crossval.postflutter import plots

    parts = []
    for plane in PLANES:
        d = root / plane
        summ = d / "map.json"
        if not summ.is_file():
            parts.append(f'<p class="note">No {plane} map in {html.escape("/".join(d.parts[-2:]))} '
                         f"(run <code>crossval map --plane {plane}</code>).</p>")
            continue
        s = json.loads(summ.read_text())
        cells = None
        if (d / "engine_cells.json").is_file():
            cells = json.loads((d / "engine_cells.json").read_text())
        start = len(parts)
        for model, m in s["maps"].items():
            if not (d / f"{model}.csv").is_file():
                continue
            x, y, klass, amp = _map_grid(_rows(d / f"{model}.csv"))
            bounds = _linear_boundaries(x, y) if plane == "load-gamma" else {
                "linear flutter load": (np.array([1.0, 1.0]), np.array([y.min(), y.max()]))}
            marks = engine_marks(cells, x, plane == PLANES[0]) if cells and model == "exact" else None
            labels = ((r"F / F_fl", "initial amplitude a0 (rad)") if plane == PLANES[0]
                      else ("f = FL/k", "gamma = mgL/k (a0 = 0.05 rad)"))
            fr = ", ".join(f"{k} {v:.1%}" for k, v in m["fractions"].items())
            parts.append(_img(lambda: plots.stability_map(
                x, y, klass, amp, labels, list(CLASS_NAMES.values()),
                f"{model}: {m['n']}x{m['n']} cells of {m['spec']['t_end']:g} s", plane == PLANES[0],
                bounds, marks, MARK_LEGEND),
                f"{model}, {plane}: {fr}. Classes: escaped = a bar beyond |q| = pi or a "
                f"non-finite state before t_end; post-flutter = bounded with late-window "
                f"max |q1| > {s['near_ratio']:g} a0; near = bounded within that."
                + (" Markers: the engine runs at their cells, one marker shape per engine, "
                   "side by side (green: class and amplitude agree with exact within the "
                   "engine's error bar; orange: class agrees, amplitude outside the engine's "
                   "bar; red: class differs)." if marks else ""), figures))
            md.append(f"- {plane}, {model}: {fr}")
        for pair, dis in s.get("disagreement", {}).items():
            parts.append(f"<p><b>Disagreement {html.escape(pair)}</b>: {dis['cells']} cells = "
                         f"{dis['fraction']:.2%} of the map, area {dis['area']:.4g} "
                         f"({html.escape(dis['area_units'])}); by class (model → exact): "
                         f"{html.escape(counts_text(dis['by_class'], 'cells'))}." + (
                             f" Where both are bounded ({amp['cells_both_bounded']} cells) the "
                             f"amplitude of q1 differs by {_f(amp['median_rel_diff_q1'], 3)} "
                             f"(median) and {_f(amp['max_rel_diff_q1'], 3)} (max), relative."
                             if (amp := dis.get("amplitude")) else "") + "</p>")
            md.append(f"- {plane}: disagreement {pair}: {dis['cells']} cells = "
                      f"{dis['fraction']:.2%}, area {dis['area']:.4g} ({dis['area_units']})")
        if cells:
            parts += _engine_cells_part(plane, cells, md)
        timed = [(m, d) for m, d in s["maps"].items() if "wall_time" in d]
        if timed:  # as stored in map.json by the run (wall times beside the load average)
            text = "; ".join(f"{m}: {d['computed']} cells computed, {d['cached']} cached, "
                             f"{_f(d['wall_time'], 3)} s, load average "
                             + ", ".join(_f(x, 3) for x in d["load_average"])
                             for m, d in timed)
            parts.append("<p class='note'>Map timings (wall time of the run that computed the "
                         f"cells; compare within one map): {html.escape(text)}</p>")
        dis = s.get("disagreement", {}).get("paper vs exact")
        head = (f"<strong>Dynamic stability map, {plane} plane</strong>"
                + (f": Eq. (41) and exact disagree on {dis['fraction']:.1%} of the cells"
                   if dis else ""))
        parts[start:] = [details(head, "".join(parts[start:]))]
    return parts


#: agreement colours of the engine marks on the exact map
GREEN, ORANGE, PURPLE, RED = "#1a9641", "#f08c00", "#7b3294", "#d7191c"
MARK_LEGEND = {GREEN: "class + amplitude agree", ORANGE: "amplitude outside bar",
               PURPLE: "class differs, within exact's rtol spread", RED: "class differs"}


def mark_color(r: dict) -> str:
    """Agreement colour of one engine row of engine_cells.json (after ``compare`` and, when
    present, ``exact_sensitivity``)."""
    if not r.get("class_agrees"):
        return PURPLE if r.get("class_within_exact_spread") else RED
    return ORANGE if r.get("amp_within_bar") is False else GREEN


def engine_marks(cells: dict, x, log_y: bool) -> dict[str, tuple]:
    """engine -> (x, y, colours) of its cells, each engine shifted sideways by a fraction
    of a map cell so that the engines at one cell stay visible side by side."""
    names = [n for n in cells["comparison"]]
    dx = (float(np.max(x)) - float(np.min(x))) / max(len(x) - 1, 1)
    out = {}
    for k, name in enumerate(names):
        rows = [r for r in cells["rows"] if r["engine"] == name]
        shift = (k - (len(names) - 1) / 2) * 0.9 * dx
        out[name] = ([r["x"] + shift for r in rows], [r["y"] for r in rows],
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
    return f"{integ or c.step_kind}, order {_f(order, 2)} ({c.step_kind} step)"


def _pos(v) -> bool:
    """A finite positive number (a band edge that was measured)."""
    return isinstance(v, (int, float)) and math.isfinite(v) and v > 0


def _spread(sens: dict, r: dict) -> str:
    """exact's classes and amplitude range over its rtol spread at the cell of row r."""
    c = (sens.get("cells") or {}).get(f"{r['i']},{r['j']}")
    if not c:
        return "–"
    short = {0: "near", 1: "post", 2: "escaped", 3: "unfinished"}
    rng = c.get("amp_q1_range")
    return ("/".join(short.get(k, str(k)) for k in c["classes"])
            + (f"; {rng[0]:.4g} … {rng[1]:.4g} rad" if rng else ""))


def _engine_cells_part(plane: str, cells: dict, md: list[str]) -> list[str]:
    """Per engine: class and amplitude agreement with exact on the map cells, the numerical
    dissipation indicator, and every cell where an engine disagrees."""
    from crossval.report.markup import details, settings_text
    exact = {(r["i"], r["j"]): r for r in cells["rows"] if r["engine"] == "exact"}
    head = ("<tr><th>engine</th><th>integrator</th><th>steps (fine / coarse)</th><th>cells</th>"
            "<th>class agrees</th><th>both bounded</th><th>amplitude within the engine's bar"
            "</th><th>within engine + exact bar</th><th>class within exact's rtol spread</th>"
            "<th>amplitude within exact's rtol spread ± bar</th><th>median bar / A</th><th>median "
            "lower band edge, engine / exact</th></tr>")
    sens = cells.get("sensitivity") or {}
    sens_e = sens.get("engines", {})
    body, notes = [], []
    for n, c in cells["comparison"].items():
        rows = [r for r in cells["rows"] if r["engine"] == n]
        lows = [r["low_q1"] / exact[(r["i"], r["j"])]["low_q1"] for r in rows
                if _pos(r.get("low_q1")) and _pos(exact[(r["i"], r["j"])].get("low_q1"))]
        low = float(np.median(lows)) if lows else None
        body.append(
            f"<tr><td>{html.escape(n)}</td><td>{html.escape(_engine_meta(n))}</td>"
            f"<td>{html.escape(settings_text(c['settings']))}</td><td>{c['cells']}</td>"
            f"<td>{c['class_agrees']}</td><td>{c['both_bounded']}</td>"
            f"<td>{c['amplitude_within_error_bar']}</td>"
            f"<td>{c.get('amplitude_within_combined_bar', '–')}</td>"
            f"<td>{sens_e.get(n, {}).get('class_within_exact_spread', '–')}</td>"
            f"<td>{sens_e.get(n, {}).get('amp_q1_within_exact_spread', '–')} of "
            f"{sens_e.get(n, {}).get('compared_amplitudes', '–')}</td>"
            f"<td>{_f(c['median_rel_error_bar_q1'], 3)}</td><td>{_f(low, 3)}</td></tr>")
        md.append(f"- {plane} engine cells, {n}: class agrees {c['class_agrees']}/{c['cells']}, "
                  f"amplitude within its error bar {c['amplitude_within_error_bar']}/"
                  f"{c['both_bounded']} (with exact's bar: "
                  f"{c.get('amplitude_within_combined_bar', '–')}), class within exact's rtol "
                  f"spread {sens_e.get(n, {}).get('class_within_exact_spread', '–')}/{c['cells']}, "
                  f"median lower band edge engine/exact {_f(low, 3)}")
        for r in rows:
            if r.get("class_agrees") and r.get("amp_within_bar") is not False:
                continue
            e = exact[(r["i"], r["j"])]
            what = ("class " + html.escape(CLASS_NAMES.get(r["class"], str(r["class"]))) +
                    " vs exact's " + html.escape(CLASS_NAMES.get(e["class"], str(e["class"])))
                    if not r.get("class_agrees") else "amplitude outside the bar")
            notes.append(
                f"<tr><td>{html.escape(n)}</td><td>{_f(r['x'])}</td><td>{_f(r['y'])}</td>"
                f"<td>{what}</td><td>{_f(r.get('amp_q1'))}</td><td>{_f(e.get('amp_q1'))}</td>"
                f"<td>{_f(r.get('amp_err_q1'), 2)}</td><td>{_f(r.get('err_bar_q1'), 2)}</td>"
                f"<td>{_f(r.get('exact_bar_q1'), 2)}</td><td>{_f(r.get('t_fail'))}</td>"
                f"<td>{_f(e.get('t_fail'))}</td><td>{html.escape(_spread(sens, r))}</td></tr>")
    ex = cells.get("exact", {})
    parts = [f"<p>Engines on {len(cells['cells'])} cells of the {plane} map (half on class "
             "boundaries, half inside regions), each against exact (DOP853 at rtol "
             f"{_f(ex.get('rtol', 1e-11), 2)}, sampled on the engine's own output grid); the "
             "engine's error bar is |A(fine) − A(coarse)| of max |q1|, |q2| over the late window, "
             f"exact's own bar |A(rtol {_f(ex.get('rtol', 1e-11), 2)}) − A(rtol "
             f"{_f(ex.get('bar_rtol'), 2)})| (large only where the motion is chaotic). The lower "
             "band edge (lowest half-period peak of q1 over the window) is the dissipation "
             "indicator: a volume-preserving integrator keeps exact's (ratio ~1); numerical "
             "damping lifts it towards the top of the band. "
             f"Run at commit {html.escape(str(cells.get('provenance', {}).get('git_commit')))}.</p>",
             f"<table><thead>{head}</thead><tbody>{''.join(body)}</tbody></table>"]
    if sens:
        parts.append(f"<p>exact's own sensitivity: at each cell exact was rerun at rtol "
                     f"{', '.join(_f(r, 2) for r in sens['rtols'])}; its class moves with the "
                     f"tolerance at {sens['cells_where_exact_class_moves']} of "
                     f"{len(sens['cells'])} cells (chaotic transients that swing over late, or "
                     "not, by chance). An engine's class is 'within exact's spread' when it is "
                     "one of exact's classes over those tolerances; its amplitude when it lies in "
                     "exact's range of max |q1| widened by the engine's bar.</p>")
        md.append(f"- {plane}: exact's class moves with its own rtol at "
                  f"{sens['cells_where_exact_class_moves']} of {len(sens['cells'])} engine cells")
    if notes:
        n_cells = len({(r["i"], r["j"]) for r in cells["rows"] if r["engine"] != "exact"
                       and not (r.get("class_agrees") and r.get("amp_within_bar") is not False)})
        parts.append(f"<p>{len(notes)} engine runs on {n_cells} cells disagree with exact (class "
                     "or amplitude outside the engine's bar).</p>")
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


def _engines_vs_exact(s: dict, rows: list[dict], md: list[str]) -> list[str]:
    """The study's engines against exact at every load, g on and off (study.json, runs.csv)."""
    from crossval.report.markup import settings_text
    eb = s.get("engine_error_bars") or {}
    if not eb:
        return []
    head = ("<tr><th>engine</th><th>steps (fine / coarse)</th><th>runs</th><th>compared</th>"
            "<th>within the engine's bar</th><th>within engine + exact bar</th><th>median "
            "bar / A</th><th>max bar / A</th><th>median |error| / A</th><th>max |error| / A"
            "</th></tr>")
    body = "".join(
        f"<tr><td>{html.escape(n)}</td><td>{html.escape(settings_text(c['settings']))}</td>"
        f"<td>{c['runs']}</td><td>{c['compared']}</td><td>{c['within_bar']}</td>"
        f"<td>{c.get('within_combined_bar', '–')}</td>"
        f"<td>{_f(c['rel_error_bar_q1']['median'], 2)}</td>"
        f"<td>{_f(c['rel_error_bar_q1']['max'], 2)}</td>"
        f"<td>{_f(c['rel_error_q1']['median'], 2)}</td><td>{_f(c['rel_error_q1']['max'], 2)}</td></tr>"
        for n, c in eb.items())
    for n, c in eb.items():
        md.append(f"- engine {n} vs exact over loads and g: compared {c['compared']} of "
                  f"{c['runs']} runs" + (" (the others did not finish)" if c["compared"] < c["runs"]
                                         else "") + f", within its bar "
                  f"{c['within_bar']}, within its bar + exact's "
                  f"{c.get('within_combined_bar', '–')}, median |error|/A "
                  f"{_f(c['rel_error_q1']['median'], 2)}")
    eng = [r for r in rows if r["kind"] == "engine"]
    names = list(dict.fromkeys(r["simulator"] for r in eng))
    cases = sorted({(float(r["g"]), float(r["load_ratio"])) for r in eng}, key=lambda c: (-c[0], c[1]))
    grid = []
    for g, ratio in cases:
        sel = {r["simulator"]: r for r in eng if float(r["g"]) == g and float(r["load_ratio"]) == ratio}
        ref = next((r for r in sel.values() if _num(r.get("exact_amp_q1"))), None)
        cells = []
        for n in names:
            r = sel.get(n)
            if r is None or r["status"] != "ok":
                cells.append(f"<td>{html.escape(r['status'] if r else '–')} at t = "
                             f"{_f(r['t_fail'] if r else None)} s</td>")
                continue
            ea, bar = _num(r.get("exact_amp_q1")), _num(r.get("err_bar_q1"))
            err = (float(r["amp_q1"]) - ea) / ea if ea else None
            cells.append(f"<td>{_f(err, 2)} ± {_f(bar / ea if bar is not None and ea else None, 2)}"
                         "</td>")
        grid.append(f"<tr><td>{g:g}</td><td>{ratio:g}</td><td>{_f(_num(ref and ref['exact_amp_q1']), 6)}"
                    f"</td><td>{_f(_num(ref and ref.get('exact_err_bar_q1')), 2)}</td>"
                    + "".join(cells) + "</tr>")
    return ["<p>Every engine at every load ratio, self-weight on and off, a0 = 1e-2 rad, 200 s, "
            "against exact on the engine's own output grid (amplitude of q1; the verdict "
            "'within' uses q1 and q2):</p>"
            f"<table><thead>{head}</thead><tbody>{body}</tbody></table>",
            "<p>Relative error of each engine's late-window max |q1| against exact, ± its error "
            "bar / A. exact's own bar (rtol 1e-11 vs 1e-9) is ~1e-8 rad where the motion lies on "
            "a torus and jumps to ~1e-3 rad where it is chaotic: there one run's window maximum "
            "is one sample of a spread, and only agreement within both bars is expected.</p>"
            "<table><thead><tr><th>g (m/s²)</th><th>F/F_fl</th><th>A_q1 exact (rad)</th><th>exact's"
            " bar (rad)</th>" + "".join(f"<th>{html.escape(n)}</th>" for n in names)
            + f"</tr></thead><tbody>{''.join(grid)}</tbody></table>"]


def _study_part(d: Path, md: list[str], figures: bool = True) -> list[str]:
    """``d``: the folder holding study.json, runs.csv and portraits.npz."""
    from crossval.postflutter import plots

    if not (d / "study.json").is_file():
        return [f'<p class="note">No post-flutter study in {html.escape("/".join(d.parts[-2:]))} (run '
                "<code>python -m crossval.postflutter.study</code>).</p>"]
    s = json.loads((d / "study.json").read_text())
    rows = _rows(d / "runs.csv")
    parts = []
    for g in (9.81, 0.0):
        curves = {}
        for sim in dict.fromkeys(r["simulator"] for r in rows):
            sel = [r for r in rows if r["simulator"] == sim and float(r["g"]) == g
                   and r["status"] == "ok"]
            a0s = sorted({float(r["a0"]) for r in sel})
            if not sel:
                continue
            a0 = a0s[0] if sel[0]["kind"] == "model" else float(sel[0]["a0"])
            sel = sorted((r for r in sel if float(r["a0"]) == a0), key=lambda r: float(r["dF"]))
            err = [_num(r["err_bar_q1"]) or 0.0 for r in sel]
            curves[sim] = (np.array([float(r["dF"]) for r in sel]),
                           np.array([float(r["amp_q1"]) for r in sel]),
                           np.array(err) if any(err) else None)
        if curves:
            parts.append(_img(lambda: plots.amplitude_vs_load(
                curves, f"late-window amplitude vs load, g = {g:g} m/s^2 (models a0 = 1e-3, "
                "engines a0 = 1e-2 rad with error bars)"),
                "Amplitude of q1 over [100, 200] s against dF = F/F_fl − 1; dotted: slope 1/2, "
                "the prediction of the reversible 1:1 resonance normal form as dF → 0. The "
                "linear model leaves |q| ≤ π in every case (not shown).", figures))
    parts += _engines_vs_exact(s, rows, md)
    fits = s.get("exponents", {})
    if fits:
        body = "".join(f"<tr><td>{html.escape(k)}</td><td>{_f(v['slope'])}</td>"
                       f"<td>{_f(v['slope_stderr'], 2)}</td><td>{v['points']}</td></tr>"
                       for k, v in fits.items())
        parts.append("<p>Fitted amplitude exponents p of A = C dF^p over dF = 0.01 … 0.2 "
                     "(the local slope grows with dF; it tends to 1/2 as dF → 0, "
                     "tests/test_postflutter_runs.py):</p><table><thead><tr><th>run</th><th>p"
                     f"</th><th>std err</th><th>points</th></tr></thead><tbody>{body}</tbody></table>")
        for k, v in fits.items():
            md.append(f"- exponent {k}: {v['slope']:.3f}")
    att = s.get("attracting", {})
    if att:
        n_att = sum(v["attracting"] for v in att.values())
        parts.append(f"<p>Attracting test (runs from a0 = 1e-3 … 0.2 rad at one load end in one "
                     f"band within 5 %?): {n_att} of {len(att)} (model, g, load) sets attracting. "
                     "The lower band edges keep each run's a0: the motion is recurrent, not "
                     "attracted.</p>")
        md.append(f"- attracting sets: {n_att} of {len(att)}")
    errs = s.get("amplitude_errors", {})
    paper = {k: v for k, v in errs.items() if k.startswith("paper ")}
    if paper:
        worst = max(paper.items(), key=lambda kv: abs(kv[1]["rel_err_q1"]))
        parts.append(f"<p>Paper model's error on the post-flutter amplitude of q1: worst "
                     f"{worst[1]['rel_err_q1']:+.2%} ({html.escape(worst[0])}); all cells in "
                     "runs.csv.</p>")
        md.append(f"- paper amplitude error worst: {worst[1]['rel_err_q1']:+.2%} ({worst[0]})")
    if (d / "portraits.npz").is_file():
        from crossval.postflutter.measures import poincare_section
        z = np.load(d / "portraits.npz")
        keys = sorted(k for k in z.files if not k.endswith("_t"))
        for tag in sorted({k.split("_", 1)[1] for k in keys}):
            runs = {}
            for k in keys:
                name, rest = k.split("_", 1)
                if rest == tag and name in ("exact", "paper", "consistent"):
                    t, y = z[k + "_t"], z[k]
                    runs[name] = (name, t, y, poincare_section(t, y).y)
            if runs:
                ratio, a0 = tag.split("_")
                parts.append(_img(lambda: plots.portraits(runs, f"F = {ratio} F_fl, a0 = {a0} rad"),
                                  f"Late window [100, 200] s at F = {ratio} F_fl, a0 = {a0} rad: "
                                  "phase portraits and Poincaré sections.", figures))
    return parts


def _ladders_part(study_dir: Path | None, maps_dir: Path | None, md: list[str]) -> list[str]:
    """Every stored step ladder (``python -m crossval.postflutter.study --ladder``): how one
    engine's amplitude, band and outcome converge with its step at one load or map cell."""
    paths = (sorted(study_dir.glob("ladder_*.json")) if study_dir is not None else []) + (sorted(
        p for plane in PLANES for p in (maps_dir / plane).glob("ladder_*.json"))
        if maps_dir is not None else [])
    parts = []
    for path in paths:
        d = json.loads(path.read_text())
        where = (f"F = {d['load_ratio']:g} F_fl, g = {d['g']:g} m/s²" if "load_ratio" in d else
                 f"{d['cell']['plane']} cell ({d['cell']['x']:.4g}, {d['cell']['y']:.4g})")
        body = "".join(
            f"<tr><td>{_f(r['step'], 3)}</td><td>{html.escape(r['status'])}</td>"
            f"<td>{_f(r['t_fail'])}</td><td>{_f(r.get('amp_q1'), 6)}</td>"
            f"<td>{_f(r['exact_amp_q1'], 6)}</td><td>{_f(r.get('rel_err_q1'), 3)}</td>"
            f"<td>{_f(r.get('observed_order'), 3)}</td><td>{_f(r.get('low_q1'), 4)}</td>"
            f"<td>{_f(r['exact_low_q1'], 4)}</td></tr>" for r in d["rows"])
        parts.append(f"<p>Step ladder of {html.escape(d['engine'])} at {html.escape(where)}, "
                     f"{d['t_end']:g} s ({html.escape(path.name)}):</p><table><thead><tr>"
                     f"<th>{'dt (s)' if d['step_kind'] == 'fixed' else 'rtol'}</th><th>status"
                     "</th><th>t_fail (s)</th><th>A_q1</th><th>A_q1 exact</th><th>relative "
                     "error</th><th>observed order</th><th>lower band edge</th><th>exact's</th>"
                     f"</tr></thead><tbody>{body}</tbody></table>")
        last = d["rows"][-1]
        md.append(f"- ladder {d['engine']} at {where}: finest step {last['step']:g}: "
                  f"{last['status']}, relative error {_f(last.get('rel_err_q1'), 3)}")
    return parts


TITLE = "Beyond flutter: long runs and dynamic stability maps"


def render(root: str | Path = "reports", figures: bool = True) -> tuple[str, str]:
    """(HTML body, Markdown lines) of the section from the reports folder ``root`` (its
    ``postflutter/`` and ``maps/<plane>/`` sub-folders)."""
    root = Path(root)
    return render_parts(root / STUDY_DIR, root / MAPS_DIR, figures)


def render_parts(study_dir: Path | None, maps_dir: Path | None,
                 figures: bool = True) -> tuple[str, str]:
    """(HTML body, Markdown lines) from the post-flutter study's folder ``study_dir`` and the
    maps' folder ``maps_dir`` (one sub-folder per plane); a part whose folder is None is left
    out (its study was not asked for)."""
    from crossval.report.markup import details
    md: list[str] = []
    parts = ["<p>Theory: the column is undamped and the follower force depends on the angles "
             "only, so every model is reversible and preserves phase volume (tested in "
             "tests/test_postflutter_runs.py); such a flow has no attractor. Beyond flutter the "
             "motion is bounded, amplitude-modulated and recurrent: it keeps returning near its "
             "initial state.</p>"]
    if study_dir is not None:
        study = _study_part(Path(study_dir), md, figures)
        parts.append(details("<strong>Long runs beyond flutter</strong>: amplitude against load, "
                             "every engine against exact, fitted exponents, phase portraits",
                             "".join(study)) if len(study) > 1 else "".join(study))
    if maps_dir is not None:
        parts += _maps_part(Path(maps_dir), md, figures)
    ladders = _ladders_part(study_dir and Path(study_dir), maps_dir and Path(maps_dir), md)
    if ladders:
        parts.append(details(f"<strong>Step ladders</strong> ({len(ladders)}): how an engine's "
                             "amplitude and outcome converge with its step", "".join(ladders)))
    return "\n".join(parts), "\n".join(md)


#: the study kinds of a suite whose results this section shows (files in the results folder)
STUDY_KINDS = ("postflutter", "map")


def _dirs(res) -> tuple[Path | None, Path | None]:
    """The folders of the suite's own results folder this section reads: the post-flutter
    study's files in ``res.root/postflutter``, the maps in ``res.root/maps/<plane>``, each
    only when the suite asked for that study. Nothing outside the results folder is read."""
    root = Path(res.root)
    return (root / STUDY_DIR if res.asked("postflutter") else None,
            root / MAPS_DIR if res.asked("map") else None)


def applies(res) -> bool:
    """Shown when the suite asked for the post-flutter study or the maps."""
    return any(res.asked(k) for k in STUDY_KINDS)


def body(res) -> str:
    """The section's body (``crossval.report.sections`` wraps it with its id and title)."""
    return render_parts(*_dirs(res))[0]


def markdown(res) -> list[str]:
    """The section's lines in summary.md, below its heading."""
    return render_parts(*_dirs(res), figures=False)[1].splitlines()


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="python -m crossval.postflutter.section")
    ap.add_argument("--reports", default="reports")
    ap.add_argument("--out", default=str(Path("reports") / STUDY_DIR / "postflutter.html"))
    a = ap.parse_args(argv)
    html_body, _ = render(a.reports)
    page = ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>Beyond "
            f"flutter</title></head><body><h2>{TITLE}</h2>" + html_body + "</body></html>\n")
    atomic_write(Path(a.out), lambda fh: fh.write(page))
    print(a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
