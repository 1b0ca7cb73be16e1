"""Golden files of the layouts before the common schema, brought into it without recomputing
(``crossval golden [GROUP ...] --reformat``).

Two layouts preceded ``crossval.golden_file`` (schema 2):

* figures as an object ``{id: {"value", "rel", "abs", "reason", "slow"?, ...}}`` (chain,
  damped: schema 1 with a top-level "command"; post-flutter: no schema, extra keys "kind",
  "measured", "grid_sensitivity", "standard_error" per figure);
* figures as an array ``[{"id", "value", "tolerance": {"rel", "abs"}, "reason", "group",
  "figure" (a description), "case", "unit", "simulators", "measured", "details"}]``
  (truncation, schema 1, with "provenance" and "sources").

Every value, tolerance and reason is carried over unchanged; a figure's other keys go to its
``details`` (the truncation's description, case, simulators and measured contributions
beside its own details). The title is the group's (``crossval.golden_groups``).
"""

from __future__ import annotations

from typing import Mapping

from crossval.golden_file import GoldenDoc, GoldenFigure, figure_from_fields


def _from_object(figures: Mapping) -> list[GoldenFigure]:
    return [figure_from_fields(fid, f) for fid, f in figures.items()]


def _from_array(figures: list) -> list[GoldenFigure]:
    out = []
    for f in figures:
        details = {"group": f.get("group"), "description": f.get("figure"),
                   "case": f.get("case"), "simulators": f.get("simulators"),
                   "measured": f.get("measured"), **dict(f.get("details") or {})}
        out.append(GoldenFigure(f["id"], None if f["value"] is None else float(f["value"]),
                                float(f["tolerance"]["rel"]), float(f["tolerance"]["abs"]),
                                f["reason"], bool(f.get("slow", False)), f.get("unit", ""),
                                {k: v for k, v in details.items() if v is not None}))
    return out


def legacy_document(doc: Mapping, group: str, title: str) -> GoldenDoc:
    """``doc`` (a parsed golden file of an older layout) in the common schema.
    KeyError/TypeError/ValueError if it is of neither older layout."""
    figures = doc["figures"]
    figs = _from_object(figures) if isinstance(figures, dict) else _from_array(figures)
    provenance = dict(doc.get("provenance") or {})
    if "command" in doc:
        provenance.setdefault("command", doc["command"])
    provenance["reformatted"] = "crossval golden --reformat (values, tolerances, reasons kept)"
    return GoldenDoc(group, title, tuple(figs), provenance, dict(doc.get("sources") or {}))
