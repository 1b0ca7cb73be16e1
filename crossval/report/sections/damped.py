"""Report section of the damped column.

Shown when the suite asked for the ``[damping]`` study (``crossval.studies.damping``); renders
its stored, typed result (``res.studies["damping"]``, a ``DampingStudy``) and nothing else:

* the damped flutter load over (beta, zeta) with Ziegler's load and the paradox limit (the
  study's ``stability`` map);
* free decay: both modes' fitted eigenvalues, logarithmic decrements and frequencies against
  the linear eigenvalues;
* the destabilization paradox: the least stable mode's growth rate (one-step fit and peak fit)
  against the linear one, per simulator, with its error bar when the study measured it, and
  its figure;
* the damped post-flutter limit cycle: late-window amplitudes inside and outside, period, the
  attracting test and the amplitude's error against ``exact``, with its figure.

Nothing is fitted or measured here. ``section(res)`` returns the HTML (empty string when the
suite did not ask for the study); ``summary_md(res)`` the Markdown lines.
"""

from __future__ import annotations

import base64
import html
import math


def _img(fig, caption: str) -> str:
    from crossval.plots import figure_to_png
    data = base64.b64encode(figure_to_png(fig)).decode("ascii")
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _study(res):
    """The stored ``[damping]`` result (``crossval.studies.damping.DampingStudy``) or None."""
    return (getattr(res, "studies", None) or {}).get("damping")


def _nan(x):
    return math.nan if x is None else x


# -- the study's records as the plots' rows (a change of layout, no computation) --------------
def paradox_rows(study) -> list[dict]:
    """One dict per (paradox case, simulator) in the layout of ``plots_damped.paradox_growth``."""
    return [{"case": c.case, "simulator": r.simulator, "status": r.status,
             "label": f"F/F_c = {c.ratio_to_damped:.3f}\nF/F_Z = {c.ratio_to_ziegler:.3f}",
             "sigma": r.sigma, "sigma_linear": c.sigma_linear}
            for c in study.paradox for r in c.runs]


def cycle_rows(study) -> list[dict]:
    """One dict per (simulator, dF) in the layout of ``plots_damped.cycle_amplitudes``."""
    return [{"simulator": r.simulator, "dF": r.dF, "inside": _nan(r.inside.amplitude_q2),
             "outside": _nan(r.outside.amplitude_q2)} for r in study.cycles]


def _td(x, fmt="{:.6g}") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "<td>–</td>"
    return f"<td>{html.escape(fmt.format(x))}</td>"


def _md(x, fmt: str) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else fmt.format(x)


def stability_figure(study) -> str:
    import numpy as np

    from crossval.plots_damped import flutter_load_over_damping
    m = study.stability
    fig = flutter_load_over_damping(np.asarray(m.betas), m.zetas, np.asarray(m.flutter_load),
                                    list(m.limit), m.ziegler, m.beta_no_paradox, m.limit_beta1)
    return _img(fig, "Damped flutter load f = FL/k of the weightless column over β = c2/c1 for "
                "several ζ = c1/sqrt(kmL²) (closed form D1), the vanishing-damping limit (D2), "
                "Ziegler's undamped load and 41/28 at β = 1.")


TITLE = "Joint damping: free decay, paradox, limit cycle"


def applies(res) -> bool:
    """Whether the suite asked for the ``[damping]`` study (the section is shown only then)."""
    return res.asked("damping")


def section(res) -> str:
    """HTML of the damped section (empty if the suite did not ask for the study)."""
    if not applies(res):
        return ""
    return f'<section id="damped"><h2>{TITLE}</h2>{body(res)}</section>'


def _has_error_bars(study) -> bool:
    """Whether the study reran the paradox cases refined (``error_bars``)."""
    return any(r.error_bar is not None or r.refined_status is not None
               for c in study.paradox for r in c.runs)


def _status_cell(r) -> str:
    return "" if r.status == "ok" else f" ({html.escape(r.status)})"


def body(res) -> str:
    """The section's body (``crossval.report.sections`` wraps it with its id and title)."""
    st = _study(res)
    if st is None:
        return '<p class="warn">damping.json is missing: the [damping] study did not finish.</p>'
    parts = ['<p class="note">Dampers c1 at A (on q1) and c2 at B (on q2 − q1); ζ = c/sqrt(k m L²). '
             "Growth rates and decrements were fitted by the [damping] study from the stored "
             "trajectories (one-step map of the 4-state, crossval/studies/damping.py).</p>",
             stability_figure(st)]
    if st.decay:
        parts.append("<h3>Free decay</h3><table><tr><th>case</th><th>simulator</th>"
                     "<th>ζ1, ζ2</th><th>mode</th><th>ω (rad/s)</th><th>linear</th>"
                     "<th>decrement</th><th>linear</th><th>|Δs| (1/s)</th></tr>")
        for c in st.decay:
            for r in c.runs:
                if r.status != "ok":
                    parts.append(f"<tr><td>{html.escape(c.case)}</td><td>{html.escape(r.simulator)}"
                                 f"{_status_cell(r)}</td><td>{c.zeta1:g}, {c.zeta2:g}</td>"
                                 + "<td>–</td>" * 6 + "</tr>")
                for i, m in enumerate(r.modes):
                    parts.append(f"<tr><td>{html.escape(c.case)}</td><td>{html.escape(r.simulator)}</td>"
                                 f"<td>{c.zeta1:g}, {c.zeta2:g}</td><td>{i + 1}</td>"
                                 + _td(m.frequency, "{:.9f}") + _td(m.frequency_linear, "{:.9f}")
                                 + _td(m.decrement, "{:.7f}") + _td(m.decrement_linear, "{:.7f}")
                                 + _td(m.error, "{:.2e}") + "</tr>")
        parts.append("</table>")
    if st.paradox:
        from crossval.plots_damped import paradox_growth
        rows = paradox_rows(st)
        parts.append("<h3>The destabilization paradox</h3>")
        parts.append(_img(paradox_growth(rows, [c.case for c in st.paradox]),
                          "Growth rate of the least stable mode per simulator (markers) and the "
                          "linear eigenvalue (bars) at each paradox load."))
        bars = _has_error_bars(st)
        if bars:
            parts.append('<p class="note">Error bar: the difference to a refined rerun (a '
                         "fixed-step engine at half its step, scaled by 1/(2^p − 1); an adaptive "
                         "one and the models at a tenth of the tolerance, unscaled) plus the "
                         "amplitude effect |σ_exact − σ_linear| of the case.</p>")
        parts.append("<table><tr><th>case</th><th>ζ1, ζ2</th><th>F/F_c</th>"
                     "<th>F/F_Ziegler</th><th>simulator</th>"
                     "<th>σ (1/s)</th><th>σ linear</th><th>σ peaks</th>"
                     + ("<th>error bar</th>" if bars else "") + "</tr>")
        for c in st.paradox:
            for r in c.runs:
                parts.append(f"<tr><td>{html.escape(c.case)}</td><td>{c.zeta1:g}, {c.zeta2:g}</td>"
                             + _td(c.ratio_to_damped, "{:.3f}") + _td(c.ratio_to_ziegler, "{:.3f}")
                             + f"<td>{html.escape(r.simulator)}{_status_cell(r)}</td>"
                             + _td(r.sigma, "{:+.5e}") + _td(c.sigma_linear, "{:+.5e}")
                             + _td(r.sigma_peaks, "{:+.5e}")
                             + (_td(r.error_bar, "{:.2e}") if bars else "") + "</tr>")
        parts.append("</table>")
    if st.cycles:
        from crossval.plots_damped import cycle_amplitudes
        parts.append("<h3>Damped post-flutter limit cycle</h3>")
        parts.append(_img(cycle_amplitudes(cycle_rows(st)), "Cycle amplitude of q2 vs dF per "
                          "simulator, inside (filled) and outside (open) starts."))
        parts.append(f'<p class="note">Late window: the last {st.late_fraction:.0%} of each run; '
                     f"attracting: the two starts' q2 bands agree within {st.attracting_tol:g} "
                     "(relative).</p>")
        parts.append("<table><tr><th>simulator</th><th>dF</th><th>A(q1) inside</th>"
                     "<th>A(q1) outside</th><th>A(q2) inside</th><th>A(q2) outside</th>"
                     "<th>period (s)</th><th>attracting</th><th>vs exact</th></tr>")
        for r in st.cycles:
            bad = [x for x in (r.inside, r.outside) if x.status != "ok"]
            sim = html.escape(r.simulator) + "".join(
                f" ({html.escape(x.case)}: {html.escape(x.status)})" for x in bad)
            parts.append(f"<tr><td>{sim}</td>" + _td(r.dF, "{:g}")
                         + _td(r.inside.amplitude_q1, "{:.6f}") + _td(r.outside.amplitude_q1, "{:.6f}")
                         + _td(r.inside.amplitude_q2, "{:.6f}") + _td(r.outside.amplitude_q2, "{:.6f}")
                         + _td(r.inside.period, "{:.5f}")
                         + f"<td>{'–' if r.attracting is None else ('yes' if r.attracting else 'no')}</td>"
                         + _td(r.error_vs_exact, "{:+.2%}") + "</tr>")
        parts.append("</table>")
    return "".join(parts)


def summary_md(res) -> list[str]:
    """Markdown lines of the damped section (empty if the suite did not ask for the study)."""
    if not applies(res):
        return []
    return ["## Joint damping", ""] + markdown(res)


def markdown(res) -> list[str]:
    """The section's lines in summary.md, below its heading."""
    st = _study(res)
    if st is None:
        return ["damping.json is missing: the [damping] study did not finish.", ""]
    md: list[str] = []
    if st.decay:
        md += ["| case | simulator | zeta1, zeta2 | mode | omega (rad/s) | linear | decrement | "
               "linear | abs ds (1/s) |", "|---|---|---|---|---|---|---|---|---|"]
        for c in st.decay:
            for r in c.runs:
                if r.status != "ok":
                    md.append(f"| {c.case} | {r.simulator} ({r.status}) | {c.zeta1:g}, {c.zeta2:g} "
                              "| – | – | – | – | – | – |")
                md += [f"| {c.case} | {r.simulator} | {c.zeta1:g}, {c.zeta2:g} | {i + 1} | "
                       f"{m.frequency:.9f} | {m.frequency_linear:.9f} | {m.decrement:.7f} | "
                       f"{m.decrement_linear:.7f} | {m.error:.2e} |" for i, m in enumerate(r.modes)]
        md.append("")
    if st.paradox:
        bars = _has_error_bars(st)
        md += ["| case | zeta1, zeta2 | F/F_c | F/F_Z | simulator | sigma (1/s) | linear (1/s) | "
               "peaks (1/s) |" + (" error bar |" if bars else ""),
               "|---|---|---|---|---|---|---|---|" + ("---|" if bars else "")]
        md += [f"| {c.case} | {c.zeta1:g}, {c.zeta2:g} | {c.ratio_to_damped:.3f} | "
               f"{c.ratio_to_ziegler:.3f} | {r.simulator}{'' if r.status == 'ok' else f' ({r.status})'} | "
               f"{_md(r.sigma, '{:+.5e}')} | {c.sigma_linear:+.5e} | {_md(r.sigma_peaks, '{:+.5e}')} |"
               + (f" {_md(r.error_bar, '{:.2e}')} |" if bars else "")
               for c in st.paradox for r in c.runs]
        md.append("")
    if st.cycles:
        md += ["| simulator | dF | A(q1) in / out | A(q2) inside | A(q2) outside | period (s) | "
               "attracting | vs exact |", "|---|---|---|---|---|---|---|---|"]
        md += [f"| {r.simulator} | {r.dF:g} | {_md(r.inside.amplitude_q1, '{:.6f}')} / "
               f"{_md(r.outside.amplitude_q1, '{:.6f}')} | {_md(r.inside.amplitude_q2, '{:.6f}')} | "
               f"{_md(r.outside.amplitude_q2, '{:.6f}')} | {_md(r.inside.period, '{:.5f}')} | "
               f"{'–' if r.attracting is None else ('yes' if r.attracting else 'no')} | "
               f"{_md(r.error_vs_exact, '{:+.2%}')} |" for r in st.cycles]
        md.append("")
    return md
