"""Report section "Dynamic stability maps": the maps' stored results.

Reads the maps' files in the suite's own results folder (``maps/<plane>/map.json``,
``<model>.csv``, ``engine_cells.json``, ``ladder_*.json``), nothing else; shown only when
the suite asked for the ``map`` study.
"""

from __future__ import annotations

import csv
import html
import json
import math
from pathlib import Path

import numpy as np

from crossval.postflutter.maps import CLASS_NAMES, PLANES
from crossval.report.markup import counts_text, details, lazy_figure, settings_text, sig
from crossval.report.sections.postflutter import ladder_table, ladders_block

MAPS_DIR = Path("maps")
TITLE = "Dynamic stability maps"


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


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
            parts.append(lazy_figure(lambda: plots.stability_map(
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
                             f"amplitude of q1 differs by {sig(amp['median_rel_diff_q1'], 3)} "
                             f"(median) and {sig(amp['max_rel_diff_q1'], 3)} (max), relative."
                             if (amp := dis.get("amplitude")) else "") + "</p>")
            md.append(f"- {plane}: disagreement {pair}: {dis['cells']} cells = "
                      f"{dis['fraction']:.2%}, area {dis['area']:.4g} ({dis['area_units']})")
        if cells:
            parts += _engine_cells_part(plane, cells, md)
        timed = [(m, d) for m, d in s["maps"].items() if "wall_time" in d]
        if timed:  # as stored in map.json by the run (wall times beside the load average)
            text = "; ".join(f"{m}: {d['computed']} cells computed, {d['cached']} cached, "
                             f"{sig(d['wall_time'], 3)} s, load average "
                             + ", ".join(sig(x, 3) for x in d["load_average"])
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
    return f"{integ or c.step_kind}, order {sig(order, 2)} ({c.step_kind} step)"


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
            f"<td>{sig(c['median_rel_error_bar_q1'], 3)}</td><td>{sig(low, 3)}</td></tr>")
        md.append(f"- {plane} engine cells, {n}: class agrees {c['class_agrees']}/{c['cells']}, "
                  f"amplitude within its error bar {c['amplitude_within_error_bar']}/"
                  f"{c['both_bounded']} (with exact's bar: "
                  f"{c.get('amplitude_within_combined_bar', '–')}), class within exact's rtol "
                  f"spread {sens_e.get(n, {}).get('class_within_exact_spread', '–')}/{c['cells']}, "
                  f"median lower band edge engine/exact {sig(low, 3)}")
        for r in rows:
            if r.get("class_agrees") and r.get("amp_within_bar") is not False:
                continue
            e = exact[(r["i"], r["j"])]
            what = ("class " + html.escape(CLASS_NAMES.get(r["class"], str(r["class"]))) +
                    " vs exact's " + html.escape(CLASS_NAMES.get(e["class"], str(e["class"])))
                    if not r.get("class_agrees") else "amplitude outside the bar")
            notes.append(
                f"<tr><td>{html.escape(n)}</td><td>{sig(r['x'])}</td><td>{sig(r['y'])}</td>"
                f"<td>{what}</td><td>{sig(r.get('amp_q1'))}</td><td>{sig(e.get('amp_q1'))}</td>"
                f"<td>{sig(r.get('amp_err_q1'), 2)}</td><td>{sig(r.get('err_bar_q1'), 2)}</td>"
                f"<td>{sig(r.get('exact_bar_q1'), 2)}</td><td>{sig(r.get('t_fail'))}</td>"
                f"<td>{sig(e.get('t_fail'))}</td><td>{html.escape(_spread(sens, r))}</td></tr>")
    ex = cells.get("exact", {})
    parts = [f"<p>Engines on {len(cells['cells'])} cells of the {plane} map (half on class "
             "boundaries, half inside regions), each against exact (DOP853 at rtol "
             f"{sig(ex.get('rtol', 1e-11), 2)}, sampled on the engine's own output grid); the "
             "engine's error bar is |A(fine) − A(coarse)| of max |q1|, |q2| over the late window, "
             f"exact's own bar |A(rtol {sig(ex.get('rtol', 1e-11), 2)}) − A(rtol "
             f"{sig(ex.get('bar_rtol'), 2)})| (large only where the motion is chaotic). The lower "
             "band edge (lowest half-period peak of q1 over the window) is the dissipation "
             "indicator: a volume-preserving integrator keeps exact's (ratio ~1); numerical "
             "damping lifts it towards the top of the band. "
             f"Run at commit {html.escape(str(cells.get('provenance', {}).get('git_commit')))}.</p>",
             f"<table><thead>{head}</thead><tbody>{''.join(body)}</tbody></table>"]
    if sens:
        parts.append(f"<p>exact's own sensitivity: at each cell exact was rerun at rtol "
                     f"{', '.join(sig(r, 2) for r in sens['rtols'])}; its class moves with the "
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


def render_dir(root: Path, figures: bool = True) -> tuple[str, str]:
    """(HTML body, Markdown lines) from the maps' folder ``root`` (one sub-folder per plane)."""
    md: list[str] = []
    root = Path(root)
    parts = _maps_part(root, md, figures)
    parts.append(ladders_block([ladder_table(json.loads(p.read_text()), p.name, md)
                                for plane in PLANES
                                for p in sorted((root / plane).glob("ladder_*.json"))]))
    return "\n".join(p for p in parts if p), "\n".join(md)


def applies(res) -> bool:
    """Shown when the suite asked for the maps."""
    return res.asked("map")


def body(res) -> str:
    """The section's body (``crossval.report.sections`` wraps it with its id and title)."""
    return render_dir(Path(res.root) / MAPS_DIR)[0]


def markdown(res) -> list[str]:
    """The section's lines in summary.md, below its heading."""
    return render_dir(Path(res.root) / MAPS_DIR, figures=False)[1].splitlines()
