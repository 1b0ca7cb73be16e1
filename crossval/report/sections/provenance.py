"""Provenance: run.json's suite, versions, commit, times, and the wall time per simulator."""

from __future__ import annotations

import datetime as _dt

from crossval.report.data import flatten, wall_times
from crossval.report.markup import details, esc, fmt, num_td, scroll
from crossval.results import Results
from crossval.simulators import ordered


def render(res: Results) -> str:
    run = res.run
    skip = {"checks", "cases"}
    kv = []
    for k, v in flatten({k: v for k, v in run.items() if k not in skip}):
        if isinstance(v, float):
            v = fmt(v)
        elif isinstance(v, list):
            v = ", ".join(str(x) for x in v)
        kv.append(f"<tr><td>{esc(k)}</td><td>{esc(v)}</td></tr>")
    kv.append(f"<tr><td>report generated</td><td>"
              f"{esc(_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds'))}</td></tr>")
    out = [details(f"The run: suite, versions, commit, settings ({len(kv)} entries)",
                   scroll(f'<table class="kv"><tbody>{"".join(kv)}</tbody></table>'))]
    wall = wall_times(run)
    if wall:
        sims = ordered({s for per in wall.values() for s in per})
        head = "".join(f"<th>{esc(s)}</th>" for s in sims)
        body = "".join(f"<tr><td>{esc(c)}</td>" + "".join(num_td(per.get(s)) for s in sims)
                       + "</tr>" for c, per in wall.items())
        out.append(details(f"Wall time per case and simulator, s ({len(wall)} cases)",
                           scroll(f"<table><thead><tr><th>case</th>{head}</tr></thead>"
                                  f"<tbody>{body}</tbody></table>")))
    return "".join(out)
