"""The report's sections: ONE list drives the table of contents, the body and summary.md.

Each entry is ``Section(id, title, render, markdown, applies)``: ``render(res) -> str``
gives the section's HTML body (``res``: ``crossval.results.Results``), the optional
``markdown(res) -> list[str]`` its lines in ``summary.md``, the optional
``applies(res) -> bool`` whether the results have anything for it (a section that does not
apply is left out of the body AND the contents). The page lists the sections in this order,
each as ``<section id=ID><h2>TITLE</h2>BODY</section>`` with a link in the contents; the
contents are built from this same list, so they cannot drift from the body.

To add a section: write a module with a ``render(res)`` function (conventionally
``crossval/report/sections/<name>.py``; numbers through ``crossval.report.markup.fmt``,
figures through ``markup.figure``, plotting in ``crossval.plots``), and add ONE line to
``SECTIONS``.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

from crossval.report.sections import (answer, cases, checks, engines, errata, model, motion,
                                      provenance, stability, summary, truncation)
from crossval.report.sections import boundaries as report_boundaries
from crossval.report.sections import hopf as report_hopf
from crossval.report.sections import chain as report_chain
from crossval.report.sections import damped as report_damped
from crossval.report.sections import maps as report_maps
from crossval.report.sections import postflutter as report_postflutter


class Section(NamedTuple):
    id: str
    title: str
    render: Callable
    markdown: Callable | None = None
    applies: Callable | None = None

    def shown(self, res) -> bool:
        return self.applies is None or bool(self.applies(res))


SECTIONS: list[Section] = [
    Section("answer", "In short", answer.render, answer.markdown),
    Section("motion", "The motion", motion.render, None, motion.applies),
    Section("summary", "Summary of all cases", summary.render, summary.markdown),
    Section("model", "The model", model.render),
    Section("truncation", "Truncation study", truncation.render,
            applies=lambda res: res.asked("truncation")),
    Section("engines", "Engine accuracy and cost", engines.render,
            applies=lambda res: res.asked("workprecision")),
    Section("stability", "Linear stability", stability.render),
    Section("damped", report_damped.TITLE, report_damped.body, report_damped.markdown,
            report_damped.applies),
    Section("chain", report_chain.TITLE, report_chain.body, report_chain.markdown,
            report_chain.applies),
    Section("postflutter", report_postflutter.TITLE, report_postflutter.body,
            report_postflutter.markdown, applies=lambda res: res.asked("postflutter")),
    Section("maps", report_maps.TITLE, report_maps.body, report_maps.markdown,
            applies=lambda res: res.asked("map")),
    Section("boundaries", report_boundaries.TITLE, report_boundaries.body,
            report_boundaries.markdown, report_boundaries.applies),
    Section("hopf_maps", report_hopf.TITLE_MAPS, report_hopf.body_maps,
            report_hopf.markdown_maps, report_hopf.applies_maps),
    Section("lyapunov", report_hopf.TITLE_LYAPUNOV, report_hopf.body_lyapunov,
            report_hopf.markdown_lyapunov, report_hopf.applies_lyapunov),
    Section("cases", "Cases", cases.render),
    Section("checks", "Checks", checks.render),
    Section("errata", "Errata of the printed equations", errata.render),
    Section("provenance", "Provenance", provenance.render),
]
