"""Checks: every check of the suite on every case it targets, with its result and reason."""

from __future__ import annotations

from crossval.report.data import checks
from crossval.report.markup import details, esc, num_td, scroll
from crossval.results import Results


def render(res: Results) -> str:
    cs = checks(res)
    if not cs:
        return '<p class="note">The suite declares no checks.</p>'
    rows = "".join(
        f"<tr><td>{esc(c.get('case'))}</td><td>{esc(c.get('metric'))}</td>"
        f"<td>{esc(c.get('pair'))}</td>{num_td(c.get('value'))}<td>{esc(c.get('limit'))}</td>"
        f'<td class="{"pass" if c.get("passed") else "fail"}">'
        f'{"pass" if c.get("passed") else "FAIL"}</td>'
        f'<td style="text-align:left">{esc(c.get("reason", ""))}</td></tr>' for c in cs)
    n_fail = sum(1 for c in cs if not c.get("passed"))
    verdict = (f'<span class="pass">all {len(cs)} passed</span>' if not n_fail else
               f'<span class="fail">{n_fail} of {len(cs)} failed</span>')
    table = scroll('<table class="checks"><thead><tr><th>case</th><th>metric</th><th>pair</th>'
                   "<th>value</th><th>limit</th><th>result</th><th>reason</th></tr></thead>"
                   f"<tbody>{rows}</tbody></table>")
    return details(f"Every check of the suite on every case: {verdict}", table, cls="table")
