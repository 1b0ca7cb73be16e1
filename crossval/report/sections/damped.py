"""Report section of the damped column, from a results directory of ``crossval run``.

Reads the cases whose column has joint dampers (c1 or c2 > 0, from run.json's resolved
parameters) and measures, from each simulator's stored trajectory (``crossval.damping_study``):

* ``decay_*`` cases (F = 0): both modes' eigenvalues (one-step fit), logarithmic decrement and
  frequency against the linear eigenvalues;
* ``paradox_*`` cases: the growth rate of the least stable mode against the linear one;
* ``cycle_*_in`` / ``cycle_*_out`` cases: the late-window limit-cycle amplitude and period,
  inside vs outside start, and Eq. (41)'s amplitude error against ``exact``.

Plus the figure of the damped flutter load over (beta, zeta) with Ziegler's load and the
paradox limit, which needs no results. ``section(res)`` returns the HTML (empty string when
the results hold no damped case); ``summary_md(res)`` the Markdown lines.
"""

from __future__ import annotations

import base64
import html
import math

import numpy as np

from crossval import damping_study as S
from models.column import ColumnParams
from reference import damped_stability as ds


def _img(fig, caption: str) -> str:
    from crossval.plots import figure_to_png
    data = base64.b64encode(figure_to_png(fig)).decode("ascii")
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def damped_cases(res) -> list[tuple[str, ColumnParams, dict]]:
    """(case name, its ColumnParams, its run.json record) of every damped case."""
    out = []
    for rec in res.run.get("cases", []):
        p = (rec.get("resolved") or {}).get("params") or {}
        if p.get("c1", 0.0) > 0 or p.get("c2", 0.0) > 0:
            out.append((rec["case"], ColumnParams(**p), rec))
    return out


def _grid(traj):
    """(t, y) on the stored grid (uniform dt_out, the last sample dropped if off-grid)."""
    t, y = traj.t, traj.y
    if len(t) > 2 and not math.isclose(t[-1] - t[-2], t[1] - t[0], rel_tol=1e-6):
        t, y = t[:-1], y[:-1]
    return t, y


def decay_rows(res) -> list[dict]:
    rows = []
    for name, params, _ in damped_cases(res):
        if not name.startswith("decay"):
            continue
        lin = S.linear_upper_eigenvalues(params)
        for sim, tr in res.trajectories(name).items():
            if tr.status != "ok":
                rows.append({"case": name, "simulator": sim, "status": tr.status, "modes": []})
                continue
            t, y = _grid(tr)
            fit = S.fit_modes(t, y)
            modes = [{"s": s_fit, "s_linear": s_lin, "error": abs(s_fit - s_lin),
                      "decrement": S.logarithmic_decrement(s_fit),
                      "decrement_linear": S.logarithmic_decrement(s_lin)}
                     for s_fit, s_lin in S.match_modes(fit.s, lin)]
            rows.append({"case": name, "simulator": sim, "status": "ok", "modes": modes,
                         "zeta": (params.zeta1, params.zeta2)})
    return rows


def paradox_rows(res) -> list[dict]:
    rows = []
    for name, params, _ in damped_cases(res):
        if not name.startswith("paradox"):
            continue
        Fc = ds.flutter_load(params)
        Fz = ds.flutter_load(params.with_(c1=0.0, c2=0.0))
        s_lin = max(S.linear_upper_eigenvalues(params), key=lambda z: z.real)
        lab = f"F/F_c = {params.F / Fc:.3f}\nF/F_Z = {params.F / Fz:.3f}"
        for sim, tr in res.trajectories(name).items():
            row = {"case": name, "simulator": sim, "status": tr.status, "label": lab,
                   "zeta": (params.zeta1, params.zeta2),
                   "F": params.F, "ratio_to_damped": params.F / Fc, "ratio_to_ziegler": params.F / Fz,
                   "sigma_linear": s_lin.real, "sigma": None}
            if tr.status == "ok":
                t, y = _grid(tr)
                fit = S.fit_modes(t, y)
                row["sigma"] = min(fit.s, key=lambda z: abs(z - s_lin)).real
            rows.append(row)
    return rows


def cycle_rows(res) -> list[dict]:
    """One row per (simulator, dF): inside and outside amplitude of q2, period."""
    found: dict[tuple[str, float], dict] = {}
    for name, params, rec in damped_cases(res):
        if not name.startswith("cycle"):
            continue
        start = "inside" if name.endswith("_in") else "outside" if name.endswith("_out") else None
        if start is None:
            continue
        dF = round(params.F / ds.flutter_load(params) - 1.0, 10)
        t_end = rec["resolved"]["t_end"]
        for sim, tr in res.trajectories(name).items():
            row = found.setdefault((sim, dF), {"simulator": sim, "dF": dF, "inside": math.nan,
                                               "outside": math.nan, "period": math.nan,
                                               "status": {}})
            row["status"][start] = tr.status
            if tr.status == "ok":
                m = S.cycle_measure(tr.t, tr.q, t_end)
                row[start] = m["amplitude"][1]
                row[f"{start}_q1"] = m["amplitude"][0]
                row[f"{start}_stationarity"] = m["stationarity_q2"]
                if start == "inside" and m["period"] is not None:
                    row["period"] = m["period"]
    rows = sorted(found.values(), key=lambda r: (r["simulator"], r["dF"]))
    exact = {r["dF"]: r for r in rows if r["simulator"] == "exact"}
    for r in rows:
        ref = exact.get(r["dF"])
        r["error_vs_exact"] = (r["inside"] / ref["inside"] - 1.0) if ref else math.nan
    return rows


def _td(x, fmt="{:.6g}") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "<td>–</td>"
    return f"<td>{html.escape(fmt.format(x))}</td>"


def stability_figure() -> str:
    betas = np.geomspace(1e-2, 1e2, 121)
    zetas = (0.005, 0.02, 0.05, 0.1, 0.2)
    fmap = ds.flutter_load_map(betas, zetas)
    limit = [ds.vanishing_damping_limit(b) for b in betas]
    from crossval.plots_damped import flutter_load_over_damping
    fig = flutter_load_over_damping(betas, zetas, fmap, limit, 3.5 - math.sqrt(2.0),
                                    ds.BETA_NO_PARADOX_G0, ds.vanishing_damping_limit(1.0))
    return _img(fig, "Damped flutter load f = FL/k of the weightless column over β = c2/c1 for "
                "several ζ = c1/sqrt(kmL²) (closed form D1), the vanishing-damping limit (D2), "
                "Ziegler's undamped load and 41/28 at β = 1.")


TITLE = "Joint damping: free decay, paradox, limit cycle"


def applies(res) -> bool:
    """Whether the results hold a damped case (the section is shown only then)."""
    return bool(damped_cases(res))


def section(res) -> str:
    """HTML of the damped section (empty if the results hold no damped case)."""
    if not applies(res):
        return ""
    return f'<section id="damped"><h2>{TITLE}</h2>{body(res)}</section>'


def body(res) -> str:
    """The section's body (``crossval.report.sections`` wraps it with its id and title)."""
    parts = ['<p class="note">Dampers c1 at A (on q1) and c2 at B (on q2 − q1); ζ = c/sqrt(k m L²). '
             "Growth rates and decrements are fitted from the stored trajectories (one-step map "
             "of the 4-state, crossval/damping_study.py).</p>", stability_figure()]
    dec = decay_rows(res)
    if dec:
        parts.append("<h3>Free decay at F = 0</h3><table><tr><th>simulator</th><th>ζ1, ζ2</th><th>mode</th>"
                     "<th>ω (rad/s)</th><th>linear</th><th>decrement</th><th>linear</th>"
                     "<th>|Δs| (1/s)</th></tr>")
        for r in dec:
            for i, m in enumerate(r["modes"]):
                parts.append(f"<tr><td>{html.escape(r['simulator'])}</td>"
                             f"<td>{r['zeta'][0]:g}, {r['zeta'][1]:g}</td><td>{i + 1}</td>"
                             + _td(m["s"].imag, "{:.9f}") + _td(m["s_linear"].imag, "{:.9f}")
                             + _td(m["decrement"], "{:.7f}") + _td(m["decrement_linear"], "{:.7f}")
                             + _td(m["error"], "{:.2e}") + "</tr>")
        parts.append("</table>")
    par = paradox_rows(res)
    if par:
        from crossval.plots_damped import paradox_growth
        loads = list(dict.fromkeys(r["case"] for r in par))
        parts.append("<h3>The destabilization paradox</h3>")
        parts.append(_img(paradox_growth(par, loads), "Growth rate of the least stable mode per "
                          "simulator (markers) and the linear eigenvalue (bars) at 0.98 and 1.02 x "
                          "the damped flutter load and 0.99 x Ziegler's load."))
        parts.append("<table><tr><th>case</th><th>ζ1, ζ2</th><th>F/F_c</th>"
                     "<th>F/F_Ziegler</th><th>simulator</th>"
                     "<th>σ (1/s)</th><th>σ linear</th></tr>")
        for r in par:
            parts.append(f"<tr><td>{html.escape(r['case'])}</td><td>{r['zeta'][0]:g}, {r['zeta'][1]:g}</td>"
                         + _td(r["ratio_to_damped"], "{:.3f}")
                         + _td(r["ratio_to_ziegler"], "{:.3f}")
                         + f"<td>{html.escape(r['simulator'])}</td>" + _td(r["sigma"], "{:+.5e}")
                         + _td(r["sigma_linear"], "{:+.5e}") + "</tr>")
        parts.append("</table>")
    cyc = cycle_rows(res)
    if cyc:
        from crossval.plots_damped import cycle_amplitudes
        parts.append("<h3>Damped post-flutter limit cycle</h3>")
        parts.append(_img(cycle_amplitudes(cyc), "Cycle amplitude of q2 vs dF per simulator, "
                          "inside (filled) and outside (open) starts."))
        parts.append("<table><tr><th>simulator</th><th>dF</th><th>A(q2) inside</th>"
                     "<th>A(q2) outside</th><th>period (s)</th><th>vs exact</th></tr>")
        for r in cyc:
            parts.append(f"<tr><td>{html.escape(r['simulator'])}</td>" + _td(r["dF"], "{:g}")
                         + _td(r["inside"], "{:.6f}") + _td(r["outside"], "{:.6f}")
                         + _td(r["period"], "{:.5f}") + _td(r["error_vs_exact"], "{:+.2%}") + "</tr>")
        parts.append("</table>")
    return "".join(parts)


def summary_md(res) -> list[str]:
    """Markdown lines of the damped section (empty if no damped case)."""
    if not applies(res):
        return []
    return ["## Joint damping", ""] + markdown(res)


def markdown(res) -> list[str]:
    """The section's lines in summary.md, below its heading."""
    md: list[str] = []
    par = paradox_rows(res)
    if par:
        md += ["| case | zeta1, zeta2 | F/F_c | F/F_Z | simulator | sigma (1/s) | linear (1/s) |",
               "|---|---|---|---|---|---|---|"]
        md += [f"| {r['case']} | {r['zeta'][0]:g}, {r['zeta'][1]:g} | {r['ratio_to_damped']:.3f} | "
               f"{r['ratio_to_ziegler']:.3f} | "
               f"{r['simulator']} | {r['sigma'] if r['sigma'] is not None else float('nan'):+.5e} | "
               f"{r['sigma_linear']:+.5e} |" for r in par]
        md.append("")
    cyc = cycle_rows(res)
    if cyc:
        md += ["| simulator | dF | A(q2) inside | A(q2) outside | period (s) | vs exact |",
               "|---|---|---|---|---|---|"]
        md += [f"| {r['simulator']} | {r['dF']:g} | {r['inside']:.6f} | {r['outside']:.6f} | "
               f"{r['period']:.5f} | {r['error_vs_exact']:+.2%} |" for r in cyc]
        md.append("")
    return md
