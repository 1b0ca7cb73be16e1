"""The model: the column drawn undeformed and in snapshots of one period, and its equations of
motion typeset (MathML): the exact ones of the derivation (D7) and the paper's Eq. (41) with
the matrices it is built from, each with its number."""

from __future__ import annotations

import functools
import math

import numpy as np

from crossval import plots
from crossval.report.data import case_params
from crossval.report.sections.cases import case_words
from crossval.report.markup import details, figure, fmt
from crossval.results import Results, to_float


def _row_eqs(rows, number: str) -> str:
    from crossval.report import mathml
    return "".join(mathml.equation(mathml.body(r) + "<mo>=</mo><mn>0</mn>", f"{number}, row {i + 1}")
                   for i, r in enumerate(rows))


#: the modules the typeset equations are made from (their source keys the disk cache)
EQUATION_MODULES = ("reference.derivation", "reference.paper_equations",
                    "crossval.report.mathml", "crossval.report.sections.model")


@functools.lru_cache(maxsize=1)
def equations_html() -> str:
    """The exact equations (D7) and the paper's Eq. (41) with its matrices, typeset: the
    same for every report, so typeset once per machine (``crossval.report.html_cache``,
    keyed on the source of ``EQUATION_MODULES`` and SymPy's version) and read once per
    process."""
    from crossval.report import html_cache
    return html_cache.cached("model-equations", EQUATION_MODULES, typeset_equations)


def typeset_equations() -> str:
    """``equations_html()`` made from the derivation (SymPy; a few seconds)."""
    import sympy as sp

    from crossval.report import mathml
    from reference.derivation import QD, QDD, Q, exact_equations
    from reference.paper_equations import printed_equations
    ef, eom_exact = exact_equations()
    pr = printed_equations()
    vec = lambda syms: mathml.body(sp.Matrix(syms))  # noqa: E731
    q, qd, qdd = vec(Q), vec(QD), vec(QDD)
    eq41 = (f"<mi>M</mi>{qdd}<mo>+</mo><mi>C</mi>{qd}<mo>+</mo><mi>K</mi>{q}<mo>=</mo>"
            f"{mathml.body(sp.Matrix([pr['(29)'], 0]))}")
    parts = ['<p>The exact equations of motion, from Lagrange\'s equations of the '
             "untruncated energies (DERIVATION.md, D7; E_i = 0):</p>",
             _row_eqs(list(eom_exact), "(D7)"),
             "<p>with the self-weight forces and the follower force's generalized forces "
             "(D5, D6):</p>",
             mathml.equation("<msub><mi>Q</mi><mi>g</mi></msub><mo>=</mo>"
                             + mathml.body(ef["Q_gravity"]), "(D5)"),
             mathml.equation("<msub><mi>Q</mi><mi>F</mi></msub><mo>=</mo>"
                             + mathml.body(ef["Q_follower"]), "(D6)"),
             "<p>The paper's model as printed, Eq. (41), with the matrices (32), (36), (37) "
             "and the follower term (29):</p>",
             mathml.equation(eq41, "(41)"),
             mathml.equation("<mi>M</mi><mo>=</mo>" + mathml.body(pr["(32)"]), "(32)"),
             mathml.equation("<mi>C</mi><mo>=</mo>" + mathml.body(pr["(36)"]), "(36)"),
             mathml.equation("<mi>K</mi><mo>=</mo>" + mathml.body(pr["(37)"]), "(37)"),
             "<p>K keeps the self-weight only linearly (3mgL q1, mgL q2 where the exact forces "
             "(D5) have 3mgL sin q1, mgL sin q2): the errata below measure what that does.</p>"]
    return "".join(parts)


def render(res: Results) -> str:
    """The model drawn undeformed and in deformed snapshots over one period of the lower
    linear mode of the largest-amplitude loaded case (F > 0) that finished."""
    from models.column import DEFAULT_COLUMN, follower_direction, node_positions
    from reference.stability import natural_frequencies

    def amplitude(c):
        return max(abs(to_float(c.get("q1_0"))), abs(to_float(c.get("q2_0"))))

    # the drawing is of the two-bar column: chains (N != 2) are not drawn from their motion
    finished = [c for c in res.cases if c.get("status") == "ok" and math.isfinite(amplitude(c))
                and res.n_links(c["case"]) == 2]
    loaded = [c for c in finished if to_float(c.get("F")) > 0]
    best = max(loaded or finished, key=amplitude, default=None)
    L = DEFAULT_COLUMN.L
    snaps, scale, last_q2 = [], 1.0, 0.35
    cap = "the column in an illustrative deformed configuration (no trajectory stored)"
    if best is not None:
        params = case_params(best)
        L = params.L if params else L
        trajs = res.trajectories(best["case"])
        tr = trajs.get("exact") or next(iter(trajs.values()), None)
        if tr is not None and params is not None:
            qmax = float(np.max(np.abs(tr.q)))
            scale = 1.0 if qmax >= 0.25 or qmax == 0 else float(np.ceil(0.3 / qmax))
            period = 2 * math.pi / natural_frequencies(params)[0]
            times = [k * period / 6 for k in range(6) if k * period / 6 <= tr.t[-1]]
            idx = sorted({int(np.argmin(np.abs(tr.t - t))) for t in times})
            for i in idx:
                A, B, C = node_positions(scale * tr.q[i, 0], scale * tr.q[i, 1], L)
                snaps.append((float(tr.t[i]), A, B, C))
            last_q2 = scale * tr.q[idx[-1], 1]
            cap = (f"the column undeformed (dashed) and at six instants over one period "
                   f"({fmt(period)} s) of the lower linear mode at {case_words(best)} "
                   f"(exact equations, F = {fmt(to_float(best.get('F')))} N)")
    if not snaps:
        A, B, C = node_positions(0.2, last_q2, L)
        snaps = [(0.0, A, B, C)]
    fig = plots.column_drawing(L, snaps, follower_direction(last_q2), scale,
                               "two-bar Beck's column")
    drawing = figure(fig, cap[0].upper() + cap[1:] + ". Masses 2m at B and m at C; torsional "
                     "springs k at A and B; the follower force F acts at C along C→B.")
    return (f'<div class="figs one">{drawing}</div>'
            + details("The equations of motion, typeset: exact (D7) and the paper's Eq. (41)",
                      equations_html()))
