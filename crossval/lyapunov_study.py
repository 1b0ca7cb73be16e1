"""Chaos beyond flutter, measured: the largest Lyapunov exponent of the undamped column over
loads 1.0 - 1.3 F_fl (``reference.lyapunov``, L1) for exact and the two cubic models, and
Poincare sections (q1 = 0 upwards) at a torus load and a chaotic one.

Prediction (README, post-flutter): the motion lies on a torus up to ~1.05 F_fl (lambda_max
-> 0 as ln(t)/t) and is chaotic from ~1.1 F_fl (lambda_max > 0, independent of t_end).

The study runs as the ``[lyapunov]`` table of a suite (``crossval.studies.hopf``;
``crossval run hopf``): the estimates and the sections are stored in its result
(``LyapunovStudy``) and the report draws lambda_max against the load, lambda(t) and the
sections from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from models.column import ParameterError
from reference.lyapunov import LyapunovEstimate, estimate, largest_exponents

LOAD_RATIOS = (1.0, 1.01, 1.02, 1.03, 1.05, 1.075, 1.1, 1.15, 1.2, 1.25, 1.3)
MODELS = ("exact", "consistent", "paper")
#: Poincare sections: a torus load and a chaotic one (README)
SECTION_LOADS = (1.03, 1.2)


@dataclass(frozen=True)
class LyapunovConfig:
    """Loads as F / F_fl (undamped flutter load of the column with self-weight g), initial
    state q = (a0, a0) at rest, run length t_end (s), renormalization interval renorm (s)."""

    load_ratios: tuple = LOAD_RATIOS
    models: tuple = MODELS
    g: float = 9.81
    a0: float = 0.01
    t_end: float = 1000.0
    renorm: float = 1.0
    section_loads: tuple = SECTION_LOADS
    section_t_end: float = 600.0

    def __post_init__(self):
        if not self.load_ratios or min(self.load_ratios) <= 0:
            raise ParameterError("load_ratios", self.load_ratios, "must be positive ratios F/F_fl")
        if not (0 < self.a0 <= 1.0):
            raise ParameterError("a0", self.a0, "must be > 0 and <= 1 rad")
        object.__setattr__(self, "load_ratios", tuple(self.load_ratios))
        object.__setattr__(self, "models", tuple(self.models))
        bad = [m for m in self.models if m not in MODELS]
        if bad or not self.models:
            raise ParameterError("models", list(self.models), f"must be some of {', '.join(MODELS)}")
        if not (self.t_end > 0 and self.renorm > 0 and self.t_end / self.renorm >= 4):
            raise ParameterError("t_end", self.t_end, f"must be >= 4 x renorm = {4 * self.renorm:g} s")
        loads = self.section_loads
        if (not isinstance(loads, (list, tuple)) or isinstance(loads, str)
                or not all(isinstance(r, (int, float)) and not isinstance(r, bool)
                           and math.isfinite(r) and r > 0 for r in loads)):
            raise ParameterError("section_loads", loads, "must be a list (possibly empty) of "
                                 "positive ratios F/F_fl")
        object.__setattr__(self, "section_loads", tuple(float(r) for r in loads))
        if not (isinstance(self.section_t_end, (int, float)) and not isinstance(self.section_t_end, bool)
                and 0 < self.section_t_end <= 1e5):
            raise ParameterError("section_t_end", self.section_t_end, "must be a number of "
                                 "seconds in (0, 1e5]")

    def as_dict(self) -> dict:
        return {"load_ratios": list(self.load_ratios), "models": list(self.models), "g": self.g,
                "a0": self.a0, "t_end": self.t_end, "renorm": self.renorm,
                "section_loads": list(self.section_loads), "section_t_end": self.section_t_end}

    @classmethod
    def from_dict(cls, d: dict, where: str = "") -> "LyapunovConfig":
        return cls(**{**d, "load_ratios": tuple(d["load_ratios"]), "models": tuple(d["models"]),
                      "section_loads": tuple(d["section_loads"])})


@dataclass(frozen=True)
class PoincareSection:
    """One orbit's Poincare section: (q2, q2') at its upward crossings q1 = 0, q1' > 0.

    model: the analytic model; load_ratio: F / F_fl; t_end: s of the orbit from
    q = (a0, a0) at rest; q2: (k,) rad; q2dot: (k,) rad/s (k crossings)."""

    model: str
    load_ratio: float
    t_end: float
    q2: tuple
    q2dot: tuple

    def points(self) -> np.ndarray:
        """(k, 2): the crossings (q2, q2')."""
        return np.column_stack([np.asarray(self.q2, float), np.asarray(self.q2dot, float)])

    def as_dict(self) -> dict:
        return {"model": self.model, "load_ratio": self.load_ratio, "t_end": self.t_end,
                "q2": list(self.q2), "q2dot": list(self.q2dot)}

    @classmethod
    def from_dict(cls, d: dict, where: str = "") -> "PoincareSection":
        if len(d["q2"]) != len(d["q2dot"]):
            raise ValueError(f"{where}: section at {d['load_ratio']}: q2 and q2dot differ in "
                             "length")
        return cls(model=d["model"], load_ratio=float(d["load_ratio"]), t_end=float(d["t_end"]),
                   q2=tuple(float(x) for x in d["q2"]), q2dot=tuple(float(x) for x in d["q2dot"]))


@dataclass(frozen=True)
class LyapunovStudy:
    config: LyapunovConfig
    estimates: tuple = field(default_factory=tuple)
    sections: tuple = field(default_factory=tuple)   # PoincareSection, one per section load

    def as_dict(self) -> dict:
        return {"config": self.config.as_dict(), "estimates": [e.as_dict() for e in self.estimates],
                "sections": [s.as_dict() for s in self.sections],
                "units": {"lambda_max": "1/s", "error": "1/s, max |lambda(t) - lambda(t_end)| "
                          "over t >= t_end/2", "q2": "rad", "q2dot": "rad/s"}}

    @classmethod
    def from_dict(cls, d: dict, where: str = "") -> "LyapunovStudy":
        return cls(config=LyapunovConfig.from_dict(d["config"]),
                   estimates=tuple(LyapunovEstimate.from_dict(e) for e in d["estimates"]),
                   sections=tuple(PoincareSection.from_dict(s, where) for s in d["sections"]))

    def table(self) -> str:
        lines = ["F/F_fl   " + "".join(f"{m:>26}" for m in self.config.models)]
        for r in self.config.load_ratios:
            cells = []
            for m in self.config.models:
                e = next(x for x in self.estimates if x.model == m and x.load_ratio == r)
                cells.append(f"{e.lambda_max:+.4f} +- {e.error:.4f} 1/s" if e.lambda_max is not None
                             else f"{e.status} at {e.t_fail}")
            lines.append(f"{r:<8.3f} " + "".join(f"{c:>26}" for c in cells))
        return "\n".join(lines)


def column_at(g: float, ratio: float, base=None):
    """``base`` (default: the project's default column) with self-weight g at F = ratio F_fl
    (undamped flutter load)."""
    from models.column import DEFAULT_COLUMN
    from reference.stability import undamped_flutter_load
    col = (DEFAULT_COLUMN if base is None else base).with_(g=g, F=0.0)
    return col.with_(F=ratio * undamped_flutter_load(col))


def run_lyapunov(config: LyapunovConfig = LyapunovConfig(), base=None) -> LyapunovStudy:
    from crossval import progress
    members = [(m, r) for r in config.load_ratios for m in config.models]
    # progress in orbits: the exponents' batch is one call, then one orbit per section
    with progress.steps(len(members) + len(config.section_loads), "orbit") as step:
        runs = largest_exponents([m for m, _ in members],
                                 [column_at(config.g, r, base) for _, r in members],
                                 [[config.a0, config.a0, 0.0, 0.0]] * len(members),
                                 config.t_end, config.renorm)
        step(len(members))
        return LyapunovStudy(config, tuple(estimate(m, r, run, config.t_end, config.renorm)
                                           for (m, r), run in zip(members, runs)),
                             sections(config, base, step=step))


def sections(config: LyapunovConfig, base=None, model: str = "exact", step=None) -> tuple:
    """The Poincare sections of ``model``'s orbit from q = (a0, a0) at rest over
    ``config.section_t_end`` at each of ``config.section_loads`` (``PoincareSection``)."""
    from reference.lyapunov import poincare_section
    out = []
    for r in config.section_loads:
        pts = poincare_section(model, column_at(config.g, r, base),
                               [config.a0, config.a0, 0.0, 0.0], config.section_t_end)
        out.append(PoincareSection(model, r, config.section_t_end, tuple(pts[:, 0].tolist()),
                                   tuple(pts[:, 1].tolist())))
        if step is not None:
            step()
    return tuple(out)
