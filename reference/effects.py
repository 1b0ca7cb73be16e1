"""What each disagreement between the printed equations and the derivation does to the
dynamics, measured (the numbers of ERRATA.md): ``measure_effects()``.

Every number is an integration of a model built from equations of motion
(``reference.derivation.symbolic_model``) or of a registered analytic model, on the
default column at half its flutter load, against the exact equations.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from reference.derivation import (PARAMS, STATE, Q, derive, first_divergence_load,
                                  first_flutter_load, fmt, linear_frequencies, q1, q2,
                                  symbolic_model)
from reference.paper_equations import printed_equations, variant_equations


# -- what each disagreement does to the dynamics ---------------------------------------
EFFECT_AMPLITUDES = (0.1, 0.3)     # rad, q0 = (a, a)
EFFECT_T_END = 10.0                 # s
EFFECT_LOAD_FRACTION = 0.5          # F / flutter load of the default column
EFFECT_RTOL, EFFECT_ATOL = 1e-12, 1e-14


def _run(model, a):
    from models.column import ColumnState
    from models.settings import RunSettings
    from reference.integrate import integrate
    s = RunSettings(t_end=EFFECT_T_END, dt=0.01, rtol=EFFECT_RTOL, atol=EFFECT_ATOL)
    return integrate(model, ColumnState(q=(a, a)), s)


def _max_dq(tr_a, tr_b) -> str:
    """max |q_a - q_b| over the common samples, or the failure of a run."""
    for tr in (tr_a, tr_b):
        if not tr.ok:
            n = min(len(tr_a.t), len(tr_b.t))
            dq = np.max(np.abs(tr_a.q[:n] - tr_b.q[:n])) if n else float("nan")
            return f"{tr.source} {tr.status} at t = {tr.t_fail:.3g} s (max |dq| before: {dq:.3g} rad)"
    return f"{np.max(np.abs(tr_a.q - tr_b.q)):.3g} rad"


class _Context:
    """What every effect measurement shares: the column, the loaded column, the derivation,
    the registered models on it, and one cache of runs (each (key, a) integrated once)."""

    def __init__(self):
        from models.column import DEFAULT_COLUMN
        from reference.models import get_model
        from reference.stability import flutter_load
        self.base = DEFAULT_COLUMN
        self.p = self.base.with_(F=EFFECT_LOAD_FRACTION * flutter_load(self.base))
        self.dv = derive()
        self.models = tuple(get_model(n)(self.p) for n in ("exact", "paper", "consistent", "linear"))
        self._runs = {}

    def run(self, key, model, a):
        if (key, a) not in self._runs:
            self._runs[(key, a)] = _run(model, a)
        return self._runs[(key, a)]


def _effect_e1(ctx: _Context) -> list[tuple[str, str]]:
    """E1: the frame."""
    base, p, dv = ctx.base, ctx.p, ctx.dv
    run, exact = ctx.run, ctx.models[0]
    hang = variant_equations("hanging_exact")
    F_hang = first_flutter_load(hang, base)
    w_stand = linear_frequencies(dv.eom_exact, base.with_(F=0.0))
    w_hang = linear_frequencies(hang, base.with_(F=0.0))
    e1 = [("flutter load, standing column (derived) / printed Eqs. (2)-(3) read with j = +y",
           f"{first_flutter_load(dv.eom_exact, base):.6g} N / {F_hang:.6g} N"),
          ("linear frequencies at F = 0, standing / hanging",
           f"{w_stand[0]:.5g}, {w_stand[1]:.5g} rad/s / {w_hang[0]:.5g}, {w_hang[1]:.5g} rad/s")]
    m_hang = symbolic_model(hang, p, "exact-hanging")
    for a in EFFECT_AMPLITUDES:
        e1.append((f"max |q_hanging - q_exact|, q0 = ({a}, {a})",
                   _max_dq(run("hang", m_hang, a), run("exact", exact, a))))
    return e1


def _effect_e2(ctx: _Context) -> list[tuple[str, str]]:
    """E2: Eq. (10)."""
    base, p, dv = ctx.base, ctx.p, ctx.dv
    run, paper = ctx.run, ctx.models[1]
    lit = variant_equations("literal_U")
    pe = variant_equations("printed_energies")
    F_lit = first_flutter_load(lit, base)
    D_lit, D_pe = first_divergence_load(lit, base), first_divergence_load(pe, base)
    w_pe = linear_frequencies(pe, base.with_(F=0.0))
    w_lit = linear_frequencies(lit, base.with_(F=0.0))
    e2 = [("linear stiffness K_U from the printed / derived U",
           f"{fmt(sp.hessian(printed_equations()['(10)'], Q).subs({q1: 0, q2: 0}))} / {fmt(dv.K_U)}"),
          ("flutter load, printed / derived U",
           f"{'none' if F_lit is None else f'{F_lit:.6g} N'} / {first_flutter_load(pe, base):.6g} N"),
          ("divergence load (static loss of stability), printed / derived U",
           f"{'none' if D_lit is None else f'{D_lit:.6g} N'} / "
           f"{'none' if D_pe is None else f'{D_pe:.6g} N'}"),
          ("linear frequencies at F = 0, printed / derived U",
           f"{w_lit[0]:.5g}, {w_lit[1]:.5g} rad/s / {w_pe[0]:.5g}, {w_pe[1]:.5g} rad/s")]
    m_lit = symbolic_model(lit, p, "paper-literal-U")
    for a in EFFECT_AMPLITUDES:
        e2.append((f"max |q_(printed U) - q_paper|, q0 = ({a}, {a})",
                   _max_dq(run("lit", m_lit, a), run("paper", paper, a))))
    return e2


def _effect_e3(ctx: _Context) -> list[tuple[str, str]]:
    """E3: the cubic self-weight terms."""
    base = ctx.base
    run = ctx.run
    exact, paper, cons, linear = ctx.models
    from reference.models import get_model
    from reference.stability import flutter_load
    e3 = []
    for a in EFFECT_AMPLITUDES:
        e3.append((f"max |q_paper - q_consistent|, q0 = ({a}, {a})",
                   _max_dq(run("paper", paper, a), run("cons", cons, a))))
        e3.append((f"for scale, q0 = ({a}, {a}): max |q - q_exact| of paper / consistent / linear",
                   f"{_max_dq(run('paper', paper, a), run('exact', exact, a))} / "
                   f"{_max_dq(run('cons', cons, a), run('exact', exact, a))} / "
                   f"{_max_dq(run('linear', linear, a), run('exact', exact, a))}"))
    p0 = base.with_(g=0.0)
    p0 = p0.with_(F=EFFECT_LOAD_FRACTION * flutter_load(p0))
    a = EFFECT_AMPLITUDES[-1]
    e3.append((f"control, g = 0: max |q_paper - q_consistent|, q0 = ({a}, {a})",
               _max_dq(_run(get_model("paper")(p0), a), _run(get_model("consistent")(p0), a))))
    return e3


def _effect_e4(ctx: _Context) -> list[tuple[str, str]]:
    """E4: [C] is not damping: the paper's model conserves T + V at F = 0."""
    base = ctx.base
    from reference.models import get_model
    pr = printed_equations()
    E_fun = sp.lambdify(STATE + PARAMS, pr["(8)"] + pr["(12)"], "numpy")
    e4 = []
    pF0 = base.with_(F=0.0)
    for a in EFFECT_AMPLITUDES:
        tr = _run(get_model("paper")(pF0), a)
        E = E_fun(*tr.y.T, pF0.m, pF0.L, pF0.k, pF0.g, pF0.F)
        e4.append((f"F = 0, paper model: max |E(t) - E(0)| / E(0) of E = T(8) + V(12), q0 = ({a}, {a})",
                   f"{np.max(np.abs(E - E[0])) / abs(E[0]):.2g} (integration error; a damping C "
                   "would make it decay)"))
    return e4


def _effect_e5(ctx: _Context) -> list[tuple[str, str]]:
    """E5: the text of Sec. 3.3 taken literally for T."""
    p, run, paper = ctx.p, ctx.run, ctx.models[1]
    t2 = variant_equations("literal_text_T")
    m_t2 = symbolic_model(t2, p, "paper-T2")
    e5 = []
    for a in EFFECT_AMPLITUDES:
        e5.append((f"max |q_(T to 2nd order) - q_paper|, q0 = ({a}, {a})",
                   _max_dq(run("t2", m_t2, a), run("paper", paper, a))))
    return e5


def measure_effects() -> dict:
    """Numbers for ERRATA.md: per erratum, a list of (what, measured value) pairs.

    Default column (reference: models.column.DEFAULT_COLUMN), F = 0.5 x its flutter load,
    q0 = (a, a) for a in EFFECT_AMPLITUDES, 10 s, DOP853 at rtol 1e-12 (integration error
    ~1e-10 rad, far below every difference reported).
    """
    ctx = _Context()
    base, p = ctx.base, ctx.p  # for the set-up lines below
    eff: dict[str, list[tuple[str, str]]] = {
        f"E{i}": fn(ctx) for i, fn in enumerate((_effect_e1, _effect_e2, _effect_e3, _effect_e4,
                                                 _effect_e5), start=1)}
    eff["_setup"] = [("default column", f"m = {base.m:g} kg, L = {base.L:g} m, k = {base.k:g} N m/rad, "
                      f"g = {base.g:g} m/s^2 (gamma = {base.gamma:.4g})"),
                     ("load", f"F = {EFFECT_LOAD_FRACTION} x flutter load = {p.F:.6g} N"),
                     ("runs", f"{EFFECT_T_END:g} s, DOP853, rtol {EFFECT_RTOL:g}, atol {EFFECT_ATOL:g}, "
                      "output every 0.01 s")]
    return eff


