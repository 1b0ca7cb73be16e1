"""ERRATA.md: the disagreements of the printed equations with the derivation
(``reference.paper_equations.compare_with_paper``), each with its measured effect
(``reference.effects.measure_effects``). Written by ``crossval errata --write [PATH]``
(``crossval errata --check`` compares the file with the derivation).
"""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from reference.derivation import (F, characteristic_polynomial, derive, fmt, g, k, m,
                                  stability_closed_forms)
from reference.effects import measure_effects
from reference.paper_equations import compare_with_paper

ERRATA_PATH = Path(__file__).with_name("ERRATA.md")


# -- ERRATA.md ----------------------------------------------------------------------------
ERRATA_TITLES = {
    "E1": "Frame: the sign of j in Eqs. (2)-(3) and the destabilising self-weight",
    "E2": "Eq. (10): -2 q1^2 q2 for -2 q1 q2 in the strain energy",
    "E3": "Eqs. (11), (12), (22), (26), (41): the cubic self-weight terms are missing",
    "E4": "Eqs. (31), (36): [C] is called symmetric and dissipative; it is neither",
    "E5": "Sec. 3.3 / Eq. (8): the text truncates at third order, Eq. (8) (rightly) keeps fourth",
}

ERRATA_PROSE = {
    "E1": "With the basis of Hyp. 5 drawn as usual (j up), Eqs. (2)-(3) put B and C below A: a "
          "hanging double pendulum, for which the self-weight is stabilising. The paper's W (11), "
          "the -3mgL, -mgL of (22), (26) and K_W (40) are those of a STANDING column (the rocket on "
          "its pad, Hyp. 7), so the paper's j points along gravity. The code uses y up: "
          "x = x_paper, y = -y_paper, same q1, q2. Eqs. (5), (6), (28) follow consistently from "
          "(2)-(3) in either reading; only the sign of the self-weight depends on it.",
    "E2": "Eq. (10) prints U = k/2 (2q1^2 + q2^2 - 2 q1^2 q2). The springs store "
          "U = k/2 [q1^2 + (q2 - q1)^2] = k/2 (2q1^2 + q2^2 - 2 q1 q2), which is what Eqs. (12), "
          "(21), (25) and (37)-(39) use: a typo with no effect on the paper's Eq. (41). Taken "
          "literally it would drop the coupling -k of K_U and add quadratic stiffness terms.",
    "E3": "The exact self-weight forces are 3 m g L sin q1 and m g L sin q2. Eq. (11) keeps W to "
          "second order only, so (22), (26), (40) and Eq. (41) carry the linear parts 3mgL q1, "
          "mgL q2; the cubic parts -mgL q1^3/2 and -mgL q2^3/6 of a third-order model are missing, "
          "although the abstract and Sec. 4 claim cubic stiffness terms. The consistent truncation "
          "(D9, model `consistent`) keeps them. Consequence: `paper` converges to `exact` only as "
          "a^3 when g > 0 (as a^5 when g = 0, where paper = consistent), and with the default "
          "self-weight its error is of the size of the `linear` model's (the 'for scale' lines).",
    "E4": "[C] of Eq. (36) has C12 = q2'(q1 - q2), C21 = -q1'(q1 - q2): not symmetric. It is the "
          "Christoffel (centripetal/Coriolis) matrix of M(q): q'^T C q' = q'^T M' q'/2, M' - 2C is "
          "skew, so C does no net work and dissipates nothing; Eq. (31)'s 'dissipative forces' is "
          "wrong. The formula itself agrees with the derivation.",
    "E5": "Sec. 3.3 says 'we neglect terms of higher order than third', but Eq. (8) keeps the "
          "fourth-order terms of T, and must: they give the cubic inertia terms (M_q, C) of "
          "Eq. (41). Following the sentence literally would lose them.",
}

_BEGIN, _END = "<!-- disagreements:begin -->", "<!-- disagreements:end -->"


def _cell(text: str) -> str:
    return "`" + text.replace("|", "\\|").replace("`", "'") + "`"


def render_errata(findings=None, effects=None) -> str:
    """The text of ERRATA.md from ``compare_with_paper()`` and ``measure_effects()``."""
    findings = list(compare_with_paper() if findings is None else findings)
    effects = measure_effects() if effects is None else effects
    bad = [f for f in findings if not f.agrees]
    good = [f for f in findings if f.agrees]
    lines = [
        "# Errata of the paper's equations (1)-(43)",
        "",
        "Written by `crossval errata --write` from the SymPy derivation",
        "(`reference/derivation.py`, `reference/DERIVATION.md`): `compare_with_paper()` compares",
        "every printed equation with the derivation term by term; `measure_effects()` measures",
        "what each disagreement does to the dynamics. Do not edit by hand; "
        "`tests/test_derivation.py` checks that the table below lists exactly the disagreements found.",
        "",
        "Frame of the derivation: x right, y up, gravity -y; the paper's (i, j) map to (x, -y) (E1).",
        "Orders: energies are compared to fourth order in (q, q'), forces and EOM rows to third,",
        "M and C to second (what a cubic EOM needs); `printed - derived` is shown where they differ.",
        "",
        "## Set-up of the measurements",
        "",
    ]
    for what, val in effects.get("_setup", []):
        lines.append(f"- {what}: {val}")
    lines.append("")
    for eid, title in ERRATA_TITLES.items():
        rows = [f for f in bad if f.erratum == eid]
        if not rows:
            continue
        lines += [f"## {eid}. {title}", "", ERRATA_PROSE[eid], ""]
        for f in rows:
            lines.append(f"- Eq. {f.equation}, {f.part}: printed {_cell(f.printed)}; derived "
                         f"{_cell(f.derived)}" + (f"; printed - derived = {_cell(f.difference)}"
                                                  if f.difference else "")
                         + (f". {f.note}" if f.note else ""))
        lines += ["", "Effect on the dynamics (measured):", ""]
        for what, val in effects.get(eid, []):
            lines.append(f"- {what}: {val}")
        lines.append("")
    unassigned = [f for f in bad if f.erratum not in ERRATA_TITLES]
    if unassigned:
        lines += ["## Unclassified disagreements", ""]
        lines += [f"- Eq. {f.equation}, {f.part}: printed {_cell(f.printed)}; derived {_cell(f.derived)}"
                  for f in unassigned]
        lines.append("")
    lines += ["## All disagreements", "", _BEGIN, "",
              "| erratum | equation | part | printed - derived |", "|---|---|---|---|"]
    for f in bad:
        lines.append(f"| {f.erratum} | {f.equation} | {f.part} | "
                     f"{_cell(f.difference) if f.difference else 'claim: ' + f.derived.replace('|', '/')} |")
    lines += ["", _END, "", "## Checked and agreeing", ""]
    for f in good:
        lines.append(f"- Eq. {f.equation}, {f.part}" + (f": {f.note}" if f.note else ""))
    lines.append("")
    return "\n".join(lines)


def parse_errata_table(text: str) -> set[tuple[str, str]]:
    """(equation, part) of every row of ERRATA.md's disagreement table."""
    body = text.split(_BEGIN, 1)[1].split(_END, 1)[0]
    rows = set()
    for line in body.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        if len(cells) >= 3 and cells[1].startswith("("):
            rows.add((cells[1], cells[2]))
    return rows


def write_errata(path: Path = ERRATA_PATH) -> str:
    from models.trajectory import atomic_write
    text = render_errata()
    atomic_write(Path(path), lambda fh: fh.write(text))
    return text


def print_equations() -> None:
    """Print the derived equations D3-D10, the characteristic polynomial D11 and the
    stability boundaries D12."""
    dv = derive()
    for name, val in (("T (D3)", dv.T), ("U (D4)", dv.U), ("W (D5)", dv.W), ("Q (D6)", dv.Q_follower),
                      ("E exact (D7) row 1", dv.eom_exact[0]), ("E exact (D7) row 2", dv.eom_exact[1]),
                      ("E consistent (D9) row 1", sp.collect(dv.eom_consistent[0], (m, k, g, F))),
                      ("E consistent (D9) row 2", sp.collect(dv.eom_consistent[1], (m, k, g, F))),
                      ("M0 (D10)", dv.M0), ("K (D10)", dv.K), ("K_F (D10)", dv.K_F),
                      ("characteristic polynomial (D11)", characteristic_polynomial(dv.eom_exact))):
        print(f"{name}: {fmt(val)}")
    cf = stability_closed_forms(dv.eom_exact)
    print(f"flutter boundaries (D12): {[fmt(r) for r in cf['flutter_boundaries']]}")
    print(f"divergence boundary (D12): {[fmt(r) for r in cf['divergence_boundaries']]}")
