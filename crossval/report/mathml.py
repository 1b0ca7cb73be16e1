"""Equations typeset as MathML (SymPy's presentation printer; no script, no network).

``inline(expr)`` and ``equation(expr, number)`` give ``<math>`` elements for SymPy
expressions (the angle rates ``q1dot``, ``q1ddot`` of ``reference.derivation`` printed with
dots); ``formula(text)`` reads a formula as the errata write it in code spans
(``L*g*m*(3*q1**2 + q2**2)/2``, ``q1''``, tuples, ``[[2*k, 0], [0, k]]``) and gives its
MathML, or None when the text is not a formula (a file name, a command).
"""

from __future__ import annotations

import html
import re

import sympy as sp
from sympy.parsing.sympy_parser import parse_expr
from sympy.printing.mathml import mathml

#: rate symbols (as reference.derivation names them) -> (base, accent)
_DOTS = {"dot": "˙", "ddot": "¨"}
_RATE = re.compile(r"<mi>(q)(\d)(ddot|dot)</mi>")
#: the symbols a formula of the errata may use, and its functions
_NAMES = {"q1", "q2", "m", "L", "k", "g", "F", "sin", "cos", "q1dot", "q2dot", "q1ddot", "q2ddot",
          "pi", "sqrt", "gamma", "f"}
_TOKEN = re.compile(r"[A-Za-z_]\w*")
_ALLOWED = re.compile(r"^[\w\s*+\-/().,\[\]']+$")


def _dots(ml: str) -> str:
    return _RATE.sub(lambda m: f"<msub><mover><mi>{m.group(1)}</mi><mo>{_DOTS[m.group(3)]}"
                               f"</mo></mover><mn>{m.group(2)}</mn></msub>", ml)


def _brackets(ml: str) -> str:
    """Matrix brackets drawn by the style sheet (``mtable.bmat``): a stretched ``[`` needs a
    math font with stretchy glyphs, which many machines lack."""
    return ml.replace("<mo>[</mo><mtable>", '<mtable class="bmat">').replace(
        "</mtable><mo>]</mo>", "</mtable>")


def _symbols() -> dict:
    real = {n: sp.Symbol(n, real=True) for n in ("q1", "q2", "q1dot", "q2dot", "q1ddot", "q2ddot")}
    pos = {n: sp.Symbol(n, positive=True) for n in ("m", "L", "k", "g", "F")}
    return {**real, **pos, "gamma": sp.Symbol("gamma"), "f": sp.Symbol("f")}


def body(expr) -> str:
    """The presentation MathML of ``expr`` without the ``<math>`` element."""
    if isinstance(expr, (list, tuple)):
        if expr and all(isinstance(r, (list, tuple)) for r in expr):
            expr = sp.Matrix(expr)
        else:
            return ("<mrow><mo>(</mo>" + "<mo>,</mo>".join(body(e) for e in expr)
                    + "<mo>)</mo></mrow>")
    return _brackets(_dots(mathml(expr, printer="presentation")))


def inline(expr) -> str:
    return f"<math>{body(expr)}</math>"


def equation(lhs_rhs: str, number: str) -> str:
    """A display equation (``lhs_rhs``: MathML body) with its number beside it."""
    return (f'<div class="eq"><math display="block">{lhs_rhs}</math>'
            f'<span class="eqno">{html.escape(number)}</span></div>')


def formula(text: str) -> str | None:
    """MathML of a formula written as the errata write them, or None if ``text`` is not one."""
    t = text.strip()
    if not t or not _ALLOWED.match(t) or not re.search(r"[*+/]|\*\*|\w\s*-", t):
        return None
    t = re.sub(r"\b(q[12])''", r"\1ddot", t)
    t = re.sub(r"\b(q[12])'", r"\1dot", t)
    if "'" in t or any(n not in _NAMES for n in _TOKEN.findall(t)):
        return None
    try:
        expr = parse_expr(t, local_dict=_symbols(), evaluate=False)
    except Exception:  # noqa: BLE001 - any parse failure means: not a formula, keep the code
        return None
    try:
        return inline(expr)
    except Exception:  # noqa: BLE001 - printer cannot print it: keep the code
        return None
