"""The boundaries table: engine, integrator, default step, flutter load, shift from exact,
order, sign (markdown; the report section renders the same rows as HTML)."""

from __future__ import annotations

HEADER = ("engine", "integrator", "default step", "flutter load (N)", "shift from exact",
          "order (predicted)", "sign", "damped load (N)", "damped shift", "damped order (pred.)",
          "divergence load (N)")


def _order(fitted, predicted) -> str:
    f = "-" if fitted is None else f"{fitted:.2f}"
    p = "0 shift" if predicted is None else f"{predicted:g}"
    return f"{f} ({p})"


def _sign(s: int) -> str:
    return {1: "stabilising", -1: "destabilising", 0: "none resolved"}[s]


def rows(study) -> list[tuple[str, ...]]:
    from crossval.boundaries.ladder import DEPARTURE_CAUSES
    out = []
    for r in study.defaults:
        departs = (r.engine, r.integrator, "damped") in DEPARTURE_CAUSES
        step = f"dt {r.value:g} s" if r.setting == "dt" else f"rtol {r.value:g}"
        out.append((r.engine, r.integrator or "-", step, f"{r.flutter_load:.10g}",
                    f"{r.flutter_shift:+.2e}", _order(r.order, r.predicted_order), _sign(r.sign),
                    f"{r.damped_flutter_load:.10g}", f"{r.damped_flutter_shift:+.2e}",
                    "departs (below)" if departs else
                    _order(r.damped_order, r.damped_predicted_order),
                    f"{r.divergence_load:.10g}"))
    return out


def departures(study) -> list[str]:
    """One line per ladder whose measurement departs from its prediction, with its cause."""
    from crossval.boundaries.ladder import DEPARTURE_CAUSES
    out = []
    for L in study.ladders:
        cause = DEPARTURE_CAUSES.get((L.engine, L.integrator, L.case))
        if cause:
            worst = max(L.rungs, key=lambda r: abs(r.departure))
            out.append(f"{L.engine} {L.integrator or ''} ({L.case}): departs from "
                       f"{L.scheme} by {worst.departure:+.2e} at dt {worst.dt:g} s. Cause: {cause}")
    return out


def table_markdown(study) -> str:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += ["| " + " | ".join(r) + " |" for r in rows(study)]
    dep = departures(study)
    if dep:
        lines += [""] + [f"- {d}" for d in dep]
    if study.skipped:
        lines.append("")
        lines += [f"- {name}: skipped ({why})" for name, why in study.skipped.items()]
    return "\n".join(lines) + "\n"
