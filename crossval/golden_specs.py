"""The golden figures: which they are (``FigureSpec``, ``golden_specs``), and the suite and
truncation-study set-up they are taken from. See ``crossval.golden`` for the file and the
comparison, ``crossval.golden_compute`` for computing them, ``crossval.golden_tolerances``
for their tolerances."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

from models.column import ParameterError
from models.engines import BUILTIN_ENGINES, OPTIONAL_ENGINES

#: the suite whose cases and truncation study the figures are taken from
SUITE = "default"
#: the canonical case: q0 = (0.1, 0.1), F = 0.5 x flutter load, g on, 10 s
CANONICAL_CASE = "a010_f050_g"
#: cases of the default suite whose paper / consistent max_err vs exact are figures. Chosen to
#: span amplitude (0.01..0.5 rad), load (0..0.95 x flutter), g on/off and initial rates; at
#: g = 0 paper and consistent are the same cubic equations (their figures coincide), and
#: consistent at 0.01 rad (1.3e-11 rad) is left out: it is at the level of the suite's own
#: integration error (paper/consistent run at rtol 1e-10) and could not tell a change apart.
MODEL_CASES: dict[str, tuple[str, ...]] = {
    "paper": ("a001_f050_g", "a010_f050_g", "a030_f050_g", "a050_f000_g", "a050_f050_g0",
              "a010_f075_g", "a010_f095_g0", "a020_f095_g", "a010_f000_g0_v"),
    "consistent": ("a010_f050_g", "a030_f050_g", "a050_f000_g", "a050_f050_g0",
                   "a010_f075_g", "a010_f095_g0", "a020_f095_g", "a010_f000_g0_v"),
}
#: the engines whose error bars are figures (canonical case, default settings): every built-in
#: engine of the registry whose dependency is not optional (every installation has them) --
#: the engines the default suite's ``required-engines`` runs. A new one is taken up by
#: ``golden_specs`` (read from the registry when called); its figures are then new to the
#: golden file: ``crossval golden truncation --update`` writes them (``REGENERATE_NEW_ENGINE``)
ENGINES_CHECKED: tuple[str, ...] = tuple(n for n in BUILTIN_ENGINES if n not in OPTIONAL_ENGINES)
#: what to rerun after adding a built-in engine (nothing is edited by hand)
REGENERATE_NEW_ENGINE = "crossval run default --report, then crossval golden truncation --update"


def engines_checked() -> tuple[str, ...]:
    """``ENGINES_CHECKED`` as the registry holds it now (the required built-ins)."""
    from models import engines as reg
    return tuple(n for n in reg.REQUIRED if n in reg.ENGINES)

GROUPS = ("suite", "sweep", "budget", "validity", "stability")




# -- the figures ------------------------------------------------------------------------
@dataclass(frozen=True)
class FigureSpec:
    """One regression figure.

    id        : unique, "<group>/<case or variant>/..." (the golden file's key)
    group     : suite | sweep | budget | validity | stability
    figure    : what it is, for humans ("max_err paper vs exact", "fitted order of paper")
    case      : suite case name, truncation variant ("g_F0.5", "g0_F0.5") or column ("g", "g0")
    unit      : rad, -, decades, N
    simulators: the models / engines whose change can move it (what must run to compute it)
    key       : group-specific selector (suite: (metric, a, b); sweep: (model, field); ...)
    """

    id: str
    group: str
    figure: str
    case: str
    unit: str
    simulators: tuple[str, ...]
    key: tuple = ()


def study_setup():
    """(suite, study params, study config) of the suite's ``[truncation]`` section."""
    from crossval import truncation as tr
    from crossval.suite import load_suite
    suite = load_suite(SUITE)
    if suite.truncation is None:
        raise ParameterError("suite", SUITE, "must have a [truncation] section (the golden "
                             "sweep, budget and validity figures are those of its study)")
    return suite, suite.truncation.params, tr.resolve_config(suite.truncation.config)


def study_variants(params, cfg) -> list[tuple[str, object]]:
    """(name, params) of each column variant, exactly as ``run_truncation_study`` builds them:
    g = params.g or 0, F = fraction x flutter load of that column."""
    from reference.stability import flutter_load
    out = []
    for grav in cfg["gravity"]:
        base = params if grav else params.with_(g=0.0)
        F_fl = flutter_load(base.with_(F=0.0))
        for frac in cfg["load_fractions"]:
            out.append((f"{'g' if grav else 'g0'}_F{frac:g}", base.with_(F=float(frac) * F_fl)))
    return out


def golden_specs() -> list[FigureSpec]:
    """Every figure of the golden file, in file order."""
    from crossval import truncation as tr
    _, params, cfg = study_setup()
    specs: list[FigureSpec] = []
    for model, cases in MODEL_CASES.items():
        for case in cases:
            specs.append(FigureSpec(f"suite/{case}/max_err/{model}~exact", "suite",
                                    f"max_err {model} vs exact", case, "rad",
                                    (model, "exact"), ("max_err", model, "exact")))
    for eng in engines_checked():
        specs.append(FigureSpec(f"suite/{CANONICAL_CASE}/max_err/{eng}~exact", "suite",
                                f"max_err {eng} vs exact (engine error bar)", CANONICAL_CASE,
                                "rad", (eng, "exact"), ("max_err", eng, "exact")))
        specs.append(FigureSpec(f"suite/{CANONICAL_CASE}/max_err/paper~{eng}", "suite",
                                f"max_err paper vs {eng}", CANONICAL_CASE, "rad",
                                ("paper", eng), ("max_err", "paper", eng)))
    variants = [name for name, _ in study_variants(params, cfg)]
    for var in variants:
        for model in cfg["models"]:
            for fld, unit in (("fitted_order", "-"), ("intercept_log10", "decades")):
                what = "fitted order p of max_err ~ a^p" if fld == "fitted_order" else \
                    "intercept log10(max_err / rad) at a = 1 rad of the fit"
                specs.append(FigureSpec(f"sweep/{var}/{model}/{fld}", "sweep",
                                        f"{what}, {model} vs exact", var, unit,
                                        (model, "exact"), (model, fld)))
    a_b = float(cfg["budget_amplitude"])
    for var in variants:
        for term in tr.TERMS:
            specs.append(FigureSpec(f"budget/{var}/a{a_b:g}/share/{term}", "budget",
                                    f"error-budget share of the {term} term (paper)", var, "-",
                                    ("paper", "exact"), ("share", term)))
        specs.append(FigureSpec(f"budget/{var}/a{a_b:g}/remainder_share", "budget",
                                "error-budget remainder share (term interaction, paper)", var,
                                "-", ("paper", "exact"), ("remainder_share",)))
        specs.append(FigureSpec(f"budget/{var}/a{a_b:g}/paper_max_err", "budget",
                                "max_err paper vs exact of the budget run", var, "rad",
                                ("paper", "exact"), ("paper_max_err",)))
    for var in variants:
        for thr in cfg["validity_thresholds"]:
            specs.append(FigureSpec(f"validity/{var}/rel{100 * float(thr):g}%", "validity",
                                    f"amplitude where paper's rel_max_err reaches "
                                    f"{100 * float(thr):g} %", var, "rad",
                                    ("paper", "exact"), (float(thr),)))
    for col in ("g", "g0"):
        for fld, what in (("flutter_load", "flutter load (lowest F of frequency coalescence)"),
                          ("flutter_upper_load", "upper flutter boundary (divergence beyond)"),
                          ("divergence_load", "divergence load (entry into the divergence regime)")):
            specs.append(FigureSpec(f"stability/{col}/{fld}", "stability", what, col, "N",
                                    ("linear",), (fld,)))
    return specs


def select_specs(specs: Sequence[FigureSpec] | None = None, *, groups: Iterable[str] | None = None,
                 allowed: Iterable[str] | None = None,
                 touching: Iterable[str] | None = None) -> list[FigureSpec]:
    """The specs of ``groups`` whose simulators are all in ``allowed`` and include at least one
    of ``touching`` (each filter skipped when None)."""
    specs = golden_specs() if specs is None else list(specs)
    g = None if groups is None else set(groups)
    al = None if allowed is None else set(allowed)
    to = None if touching is None else set(touching)
    return [s for s in specs if (g is None or s.group in g)
            and (al is None or set(s.simulators) <= al)
            and (to is None or set(s.simulators) & to)]
