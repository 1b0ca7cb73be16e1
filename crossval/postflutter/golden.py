"""Golden figures beyond flutter: recompute, compare with ``tests/golden/postflutter_golden.json``,
rewrite deliberately (``python -m crossval.postflutter.golden [--update]``).

Figures (default column, self-weight on, initial state at rest at (0.01, 0.01) rad, 200-s runs,
late window [100, 200] s, DOP853 through the batch path at rtol FIG_RTOL; its compiled
kernel is keyed on the model's coefficients, so an in-process change of one is seen):

  amp_q1/<model>, amp_q2/<model>   settled amplitude at 1.05 F_fl (exact, paper, consistent)
  rel_err_q1/<model>               (A_model - A_exact) / A_exact of q1 at 1.05 F_fl
  modulation/exact                 envelope frequency of q1 at 1.05 F_fl (rad/s)

No figure at 1.2 F_fl: the motion there is broadband (chaotic) and its window maximum moves
by ~2 % between rtol 1e-10 and 1e-12 (measured), so a figure would need a tolerance too wide
to catch anything.

Tolerance of each figure: SAFETY x its measured integration contribution (the figure
recomputed at PROBE_RTOL, stored under ``measured``), with a relative floor REL_FLOOR (the
parabola-refined sample maximum on the 0.01-s grid is deterministic, so the floor covers only
round-off and patch releases of numpy/scipy). The reason is stored beside every figure.
Rule: |new - golden| <= abs + rel |golden|.
"""

from __future__ import annotations

import json
from pathlib import Path

from models.column import DEFAULT_COLUMN
from models.trajectory import atomic_write

GOLDEN_FILE = Path(__file__).resolve().parents[2] / "tests" / "golden" / "postflutter_golden.json"
FIG_RTOL, FIG_ATOL = 1e-10, 1e-12
PROBE_RTOL, PROBE_ATOL = 1e-12, 1e-14
SAFETY = 10.0
REL_FLOOR = 1e-6
T_END = 200.0
A0 = 0.01
MODELS = ("exact", "paper", "consistent")


def compute(rtol: float = FIG_RTOL, atol: float = FIG_ATOL) -> dict[str, float]:
    """Every figure at the given tolerances."""
    from crossval.postflutter.runs import measure, run_long_batch
    from reference.stability import flutter_load

    F_fl = flutter_load(DEFAULT_COLUMN)
    out: dict[str, float] = {}
    for model in MODELS:
        tr = run_long_batch(model, DEFAULT_COLUMN.with_(F=1.05 * F_fl), [A0, A0, 0.0, 0.0],
                            T_END, rtol=rtol, atol=atol)[0]
        m = measure(tr)
        if not m.ok:
            raise RuntimeError(f"golden figure run {model} at 1.05 F_fl: {m.message}")
        out[f"amp_q1/{model}"] = float(m.amplitude[0])
        out[f"amp_q2/{model}"] = float(m.amplitude[1])
        if model == "exact":
            out["modulation/exact"] = float(m.modulation)
    for model in MODELS[1:]:
        out[f"rel_err_q1/{model}"] = out[f"amp_q1/{model}"] / out["amp_q1/exact"] - 1.0
    return out


def build(values: dict[str, float], probe: dict[str, float]) -> dict:
    figs = {}
    for name, v in values.items():
        contribution = abs(v - probe[name])
        figs[name] = {"value": v, "measured": contribution, "abs": SAFETY * contribution,
                      "rel": REL_FLOOR,
                      "reason": (f"{SAFETY:g} x the measured integration contribution (figure at "
                                 f"rtol {FIG_RTOL:g} vs {PROBE_RTOL:g}: {contribution:.2e}) plus "
                                 f"a relative floor {REL_FLOOR:g} for round-off and patch "
                                 "releases (the window maximum is deterministic on a fixed grid)")}
    return {"title": __doc__.splitlines()[0], "rule": "|new - golden| <= abs + rel |golden|",
            "figures": figs}


def compare(golden: dict, values: dict[str, float]) -> list[dict]:
    """One row per figure: name, golden, new, limit, passed."""
    rows = []
    for name, g in golden["figures"].items():
        new = values.get(name)
        limit = g["abs"] + g["rel"] * abs(g["value"])
        rows.append({"name": name, "golden": g["value"], "new": new, "limit": limit,
                     "passed": new is not None and abs(new - g["value"]) <= limit})
    return rows


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="python -m crossval.postflutter.golden")
    ap.add_argument("--update", action="store_true", help="rewrite the golden file")
    ap.add_argument("--golden", default=str(GOLDEN_FILE))
    a = ap.parse_args(argv)
    values = compute()
    if a.update:
        data = build(values, compute(PROBE_RTOL, PROBE_ATOL))
        text = json.dumps(data, indent=1)
        atomic_write(Path(a.golden), lambda fh: fh.write(text + "\n"))
        print(f"wrote {a.golden}")
        return 0
    rows = compare(json.loads(Path(a.golden).read_text()), values)
    for r in rows:
        print(f"{'ok  ' if r['passed'] else 'MOVED'} {r['name']:<22} {r['golden']:.10g} -> "
              f"{r['new']!r} (limit {r['limit']:.2e})")
    return 0 if all(r["passed"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
