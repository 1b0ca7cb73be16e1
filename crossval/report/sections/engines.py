"""Engine accuracy and cost: convergence and work-precision (the typed ``WorkPrecisionStudy``)."""

from __future__ import annotations

from crossval import plots
from crossval.report.markup import details, esc, figure, fmt, num_td, order_text, scroll
from crossval.results import Results


def rows(series) -> str:
    rows = []
    for s in series:
        if not s.available:
            rows.append(f"<tr><td>{esc(s.name)}</td><td colspan=\"7\" class=\"warn\" "
                        f"style=\"text-align:left;white-space:normal\">unavailable: "
                        f"{esc(s.reason)}</td></tr>")
            continue
        for p in s.points:
            rows.append(
                f"<tr><td>{esc(s.name)}</td><td>{esc(s.setting_name)} = "
                f"{fmt(p.setting)}</td>{num_td(p.mean_step)}{num_td(p.max_err)}"
                f"{num_td(p.wall_time)}<td>{esc(p.status)}</td>"
                f"<td>{order_text(s.fitted_order)}</td><td>{order_text(s.declared_order)}</td>"
                "</tr>")
    return "".join(rows)


def render(res: Results) -> str:
    wp = res.workprecision
    if not wp:
        return ('<p class="warn">workprecision.json is missing from this results directory: '
                "no engine convergence or work-precision data to show (a "
                "<code>[workprecision]</code> section in the suite makes <code>crossval run</code> "
                "write it).</p>")
    ref, case = wp.reference, wp.case
    title = f"{case.description}; f = {fmt(case.f)}, γ = {fmt(case.gamma)}"
    figs = [figure(plots.convergence(wp.series, ref.error_floor, title),
                    "Convergence: max angle error against the exact equations vs step size (left) "
                    "and vs tolerance (right); observed and declared orders in the legend."),
            figure(plots.work_precision(wp.series, ref.error_floor, title),
                    "Work-precision: max angle error vs wall-clock time for each engine and "
                    "integrator at several settings (lower left is better).")]
    table = scroll('<table class="wp"><thead><tr><th>engine / integrator</th><th>setting</th>'
                    "<th>mean step (s)</th><th>max error (rad)</th><th>wall time (s)</th>"
                    "<th>status</th><th>fitted order</th><th>declared order</th></tr></thead>"
                    f"<tbody>{rows(wp.series)}</tbody></table>")
    note = (f"Reference: exact equations, {ref.method} at rtol "
            f"{fmt(ref.rtol)}; its error floor (distance to the same run at 10x the "
            f"tolerance) {fmt(ref.error_floor)} rad. Error = {wp.error_definition}. "
            f"Orders fitted over finished runs above {fmt(ref.floor_factor)} x that floor, "
            f"against dt (fixed-step), the mean step (DOP853, Radau) or rtol (adaptive engines). "
            f"Wall times are single runs (best of {wp.config['repeats']}) "
            "on the machine that ran the suite, possibly beside other tasks: compare them "
            f"within one report. Study wall time {fmt(wp.wall_time)} s.")
    n_pts = sum(len(s.points) for s in wp.series if s.available)
    return (f'<p class="note">{len(wp.series)} engine and integrator series, {n_pts} runs on '
            f"one case ({esc(case.description)}).</p>"
            + details("Convergence and work-precision figures, with how they were measured",
                      f'<p class="note">{esc(note)}</p><div class="figs">{"".join(figs)}</div>')
            + details(f"Every run: setting, mean step, error, wall time, orders ({n_pts} rows)",
                      table, cls="table"))
