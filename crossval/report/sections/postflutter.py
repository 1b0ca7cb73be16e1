"""Report section "Beyond flutter: long runs": the post-flutter study's stored results.

Reads the study's files in the suite's own results folder (``postflutter/study.json``,
``runs.csv``, ``portraits.npz``, ``ladder_*.json``), nothing else; shown only when the suite
asked for the ``postflutter`` study.
"""

from __future__ import annotations

import csv
import html
import json
from pathlib import Path

import numpy as np

from crossval.report.markup import details, lazy_figure, settings_text, sig

STUDY_DIR = Path("postflutter")
TITLE = "Beyond flutter: long runs"

THEORY = ("<p>Theory: the column is undamped and the follower force depends on the angles "
          "only, so every model is reversible and preserves phase volume (tested in "
          "tests/test_postflutter_runs.py); such a flow has no attractor. Beyond flutter the "
          "motion is bounded, amplitude-modulated and recurrent: it keeps returning near its "
          "initial state.</p>")


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _num(v):
    return None if v in ("", None) else float(v)


def _engines_vs_exact(s: dict, rows: list[dict], md: list[str]) -> list[str]:
    """The study's engines against exact at every load, g on and off (study.json, runs.csv)."""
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
        f"<td>{sig(c['rel_error_bar_q1']['median'], 2)}</td>"
        f"<td>{sig(c['rel_error_bar_q1']['max'], 2)}</td>"
        f"<td>{sig(c['rel_error_q1']['median'], 2)}</td><td>{sig(c['rel_error_q1']['max'], 2)}</td></tr>"
        for n, c in eb.items())
    for n, c in eb.items():
        md.append(f"- engine {n} vs exact over loads and g: compared {c['compared']} of "
                  f"{c['runs']} runs" + (" (the others did not finish)" if c["compared"] < c["runs"]
                                         else "") + f", within its bar "
                  f"{c['within_bar']}, within its bar + exact's "
                  f"{c.get('within_combined_bar', '–')}, median |error|/A "
                  f"{sig(c['rel_error_q1']['median'], 2)}")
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
                             f"{sig(r['t_fail'] if r else None)} s</td>")
                continue
            ea, bar = _num(r.get("exact_amp_q1")), _num(r.get("err_bar_q1"))
            err = (float(r["amp_q1"]) - ea) / ea if ea else None
            cells.append(f"<td>{sig(err, 2)} ± {sig(bar / ea if bar is not None and ea else None, 2)}"
                         "</td>")
        grid.append(f"<tr><td>{g:g}</td><td>{ratio:g}</td><td>{sig(_num(ref and ref['exact_amp_q1']), 6)}"
                    f"</td><td>{sig(_num(ref and ref.get('exact_err_bar_q1')), 2)}</td>"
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
            parts.append(lazy_figure(lambda: plots.amplitude_vs_load(
                curves, f"late-window amplitude vs load, g = {g:g} m/s^2 (models a0 = 1e-3, "
                "engines a0 = 1e-2 rad with error bars)"),
                "Amplitude of q1 over [100, 200] s against dF = F/F_fl − 1; dotted: slope 1/2, "
                "the prediction of the reversible 1:1 resonance normal form as dF → 0. The "
                "linear model leaves |q| ≤ π in every case (not shown).", figures))
    parts += _engines_vs_exact(s, rows, md)
    fits = s.get("exponents", {})
    if fits:
        body = "".join(f"<tr><td>{html.escape(k)}</td><td>{sig(v['slope'])}</td>"
                       f"<td>{sig(v['slope_stderr'], 2)}</td><td>{v['points']}</td></tr>"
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
                parts.append(lazy_figure(lambda: plots.portraits(runs, f"F = {ratio} F_fl, a0 = {a0} rad"),
                                  f"Late window [100, 200] s at F = {ratio} F_fl, a0 = {a0} rad: "
                                  "phase portraits and Poincaré sections.", figures))
    return parts



def ladder_table(d: dict, name: str, md: list[str]) -> str:
    """One stored step ladder (the dict of a ``ladder_*.json``): how one engine's amplitude,
    band and outcome converge with its step at one load or map cell; its line in ``md``."""
    where = (f"F = {d['load_ratio']:g} F_fl, g = {d['g']:g} m/s²" if "load_ratio" in d else
             f"{d['cell']['plane']} cell ({d['cell']['x']:.4g}, {d['cell']['y']:.4g})")
    body = "".join(
        f"<tr><td>{sig(r['step'], 3)}</td><td>{html.escape(r['status'])}</td>"
        f"<td>{sig(r['t_fail'])}</td><td>{sig(r.get('amp_q1'), 6)}</td>"
        f"<td>{sig(r['exact_amp_q1'], 6)}</td><td>{sig(r.get('rel_err_q1'), 3)}</td>"
        f"<td>{sig(r.get('observed_order'), 3)}</td><td>{sig(r.get('low_q1'), 4)}</td>"
        f"<td>{sig(r['exact_low_q1'], 4)}</td></tr>" for r in d["rows"])
    last = d["rows"][-1]
    md.append(f"- ladder {d['engine']} at {where}: finest step {last['step']:g}: "
              f"{last['status']}, relative error {sig(last.get('rel_err_q1'), 3)}")
    return (f"<p>Step ladder of {html.escape(d['engine'])} at {html.escape(where)}, "
            f"{d['t_end']:g} s ({html.escape(name)}):</p><table><thead><tr>"
            f"<th>{'dt (s)' if d['step_kind'] == 'fixed' else 'rtol'}</th><th>status"
            "</th><th>t_fail (s)</th><th>A_q1</th><th>A_q1 exact</th><th>relative "
            "error</th><th>observed order</th><th>lower band edge</th><th>exact's</th>"
            f"</tr></thead><tbody>{body}</tbody></table>")


def ladders_block(tables: list[str]) -> str:
    """The step ladders' tables in one closed block ("" when there is none)."""
    if not tables:
        return ""
    return details(f"<strong>Step ladders</strong> ({len(tables)}): how an engine's "
                   "amplitude and outcome converge with its step", "".join(tables))


def render_dir(d: Path, figures: bool = True) -> tuple[str, str]:
    """(HTML body, Markdown lines) from the study's folder ``d``."""
    md: list[str] = []
    d = Path(d)
    study = _study_part(d, md, figures)
    parts = [THEORY, details("<strong>Long runs beyond flutter</strong>: amplitude against "
                             "load, every engine against exact, fitted exponents, phase "
                             "portraits", "".join(study)) if len(study) > 1 else "".join(study)]
    parts.append(ladders_block([ladder_table(json.loads(p.read_text()), p.name, md)
                                for p in sorted(d.glob("ladder_*.json"))]))
    return "\n".join(p for p in parts if p), "\n".join(md)


def applies(res) -> bool:
    """Shown when the suite asked for the post-flutter study."""
    return res.asked("postflutter")


def body(res) -> str:
    """The section's body (``crossval.report.sections`` wraps it with its id and title)."""
    return render_dir(Path(res.root) / STUDY_DIR)[0]


def markdown(res) -> list[str]:
    """The section's lines in summary.md, below its heading."""
    return render_dir(Path(res.root) / STUDY_DIR, figures=False)[1].splitlines()
