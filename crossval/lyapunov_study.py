"""Chaos beyond flutter, measured: the largest Lyapunov exponent of the undamped column over
loads 1.0 - 1.3 F_fl (``reference.lyapunov``, L1) for exact and the two cubic models, and
Poincare sections (q1 = 0 upwards) at a torus load and a chaotic one.

Prediction (README, post-flutter): the motion lies on a torus up to ~1.05 F_fl (lambda_max
-> 0 as ln(t)/t) and is chaotic from ~1.1 F_fl (lambda_max > 0, independent of t_end).

    python -m crossval.lyapunov_study run --out DIR [--t-end 1000]

writes lyapunov.json (``LyapunovStudy.as_dict``) and the figures lyapunov_vs_load.png,
lyapunov_convergence.png, poincare.png.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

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

    def as_dict(self) -> dict:
        return {"load_ratios": list(self.load_ratios), "models": list(self.models), "g": self.g,
                "a0": self.a0, "t_end": self.t_end, "renorm": self.renorm}

    @classmethod
    def from_dict(cls, d: dict, where: str = "") -> "LyapunovConfig":
        return cls(**{**d, "load_ratios": tuple(d["load_ratios"]), "models": tuple(d["models"])})


@dataclass(frozen=True)
class LyapunovStudy:
    config: LyapunovConfig
    estimates: tuple = field(default_factory=tuple)

    def as_dict(self) -> dict:
        return {"config": self.config.as_dict(), "estimates": [e.as_dict() for e in self.estimates],
                "units": {"lambda_max": "1/s", "error": "1/s, max |lambda(t) - lambda(t_end)| "
                          "over t >= t_end/2"}}

    @classmethod
    def from_dict(cls, d: dict, where: str = "") -> "LyapunovStudy":
        return cls(config=LyapunovConfig.from_dict(d["config"]),
                   estimates=tuple(LyapunovEstimate.from_dict(e) for e in d["estimates"]))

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
    from reference.stability import flutter_load
    col = (DEFAULT_COLUMN if base is None else base).with_(g=g, F=0.0)
    return col.with_(F=ratio * flutter_load(col))


def run_lyapunov(config: LyapunovConfig = LyapunovConfig(), base=None) -> LyapunovStudy:
    members = [(m, r) for r in config.load_ratios for m in config.models]
    runs = largest_exponents([m for m, _ in members],
                             [column_at(config.g, r, base) for _, r in members],
                             [[config.a0, config.a0, 0.0, 0.0]] * len(members),
                             config.t_end, config.renorm)
    return LyapunovStudy(config, tuple(estimate(m, r, run, config.t_end, config.renorm)
                                       for (m, r), run in zip(members, runs)))


def sections(config: LyapunovConfig, t_end: float = 600.0, model: str = "exact") -> dict:
    """{load ratio: (k, 2) Poincare points} at ``SECTION_LOADS``."""
    from reference.lyapunov import poincare_section
    return {r: poincare_section(model, column_at(config.g, r), [config.a0, config.a0, 0, 0], t_end)
            for r in SECTION_LOADS}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m crossval.lyapunov_study")
    ap.add_argument("what", choices=["run"])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--t-end", type=float, default=LyapunovConfig.t_end)
    args = ap.parse_args(argv)
    from crossval.plots_lyapunov import plot_exponents, plot_sections
    from crossval.results import write_json
    cfg = LyapunovConfig(t_end=args.t_end)
    res = run_lyapunov(cfg)
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "lyapunov.json", res.as_dict())
    print(res.table())
    secs = sections(cfg)
    np.savez(args.out / "poincare.npz", **{f"load_{r:g}": v for r, v in secs.items()})
    for p in plot_exponents(res, args.out) + plot_sections(secs, args.out):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
