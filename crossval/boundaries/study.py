"""The boundaries study: every engine's own flutter and divergence loads.

``run_boundaries_study(parts=...)`` returns a frozen ``BoundariesStudy`` (``as_dict`` /
``from_dict``, ``crossval.records``):

* ``validation``: the method on ``exact`` (its flow map at DOP853 rtol 1e-12) against the
  eigenvalue analysis, undamped and damped;
* ``ladders``: each fixed-step engine and integrator over >= 4 steps, undamped (the default
  column, g = 9.81) and damped (zeta1 = zeta2 = 0.01, g = 0), measured beside the claimed
  scheme's prediction (``crossval.boundaries.ladder``);
* ``defaults``: one row per engine and integrator at its default step (or tolerance): flutter
  and divergence loads, shift from exact, fitted order and sign (from its ladder);
* ``paradox``: per engine at its default setting, the damped flutter load along beta = c2/c1 = 1
  at g = 0 for zeta = 1e-2, 1e-3, 1e-4, against (D1) and the vanishing-damping limit 41/28 k/L;
* ``chains``: per engine at its default setting, the flutter coefficient P L_total^2 / EI of the
  N = 4 and N = 8 chains (g = 0) against the linear chain.

It runs as the ``[boundaries]`` table of a suite (``crossval run boundaries``: the result
stored sealed as ``boundaries.json`` in the results folder; ``crossval report`` draws the
figure and the table from it).
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from crossval.boundaries.ladder import Ladder, run_ladder
from crossval.boundaries.measured import DIVERGENCE, FLUTTER, boundary, exact_load
from crossval.boundaries.step_map import Stepper
from crossval.records import Record, optional
from models.column import ColumnParams

#: the undamped case: the default column; the damped case: zeta = 0.01 at A and B, g = 0
#: (the damping study's paradox case: exact damped flutter load 146.43 N)
UNDAMPED = ColumnParams()
ZETA = 0.01
DAMPED = ColumnParams(g=0.0, c1=ZETA * ColumnParams().damping_scale,
                      c2=ZETA * ColumnParams().damping_scale)
#: (engine, integrator) -> (undamped steps, damped steps), s. RK4's undamped shift is
#: O(dt^10): resolved above round-off only at the coarse end (MuJoCo accepts dt <= 0.05 s)
LADDERS = {
    ("mujoco", "RK4"): ((0.05, 0.04, 0.03, 0.02), (0.02, 0.01, 0.005, 0.0025)),
    ("mujoco", "Euler"): ((4e-3, 2e-3, 1e-3, 5e-4),) * 2,
    ("mujoco", "implicit"): ((4e-3, 2e-3, 1e-3, 5e-4),) * 2,
    ("mujoco", "implicitfast"): ((4e-3, 2e-3, 1e-3, 5e-4),) * 2,
    ("pybullet", None): ((1e-3, 5e-4, 2.5e-4, 1e-4),) * 2,
    ("exudyn", None): ((1e-3, 5e-4, 2.5e-4, 1e-4),) * 2,
    ("pinocchio", "RK4"): ((0.05, 0.04, 0.03, 0.02), (0.02, 0.01, 0.005, 0.0025)),
}
#: every engine at its default setting (engine, integrator); drake where installed
DEFAULTS = (("exudyn", None), ("exudyn-tree", None), ("pybullet", None), ("mujoco", "RK4"),
            ("mujoco", "Euler"), ("mujoco", "implicit"), ("mujoco", "implicitfast"),
            ("pinocchio", "DOP853"), ("pinocchio", "RK4"))
PARADOX_ZETAS = (1e-2, 1e-3, 1e-4)
CHAIN_LINKS = (4, 8)
PARTS = ("validation", "ladders", "defaults", "paradox", "chains")


class Point(Record):
    """One engine's load at one setting."""

    engine: str
    integrator: str | None
    dt: float | None                    # s (fixed step) or None (adaptive)
    rtol: float | None
    kind: str                           # "flutter" or "divergence"
    params: dict
    load: float                         # N
    exact_load: float                   # N, the linear analysis
    shift: float                        # (load - exact) / exact
    criterion: str
    evaluations: int
    coefficient: float | None = optional()      # P L_total^2 / EI at ``load`` (chains)
    exact_coefficient: float | None = optional()


class DefaultRow(Record):
    """The table row of one engine and integrator at its default step."""

    engine: str
    integrator: str | None
    setting: str                        # "dt" or "rtol"
    value: float
    flutter_load: float
    flutter_shift: float
    damped_flutter_load: float
    damped_flutter_shift: float
    divergence_load: float
    divergence_shift: float
    order: float | None                 # fitted on its undamped ladder (None: no shift)
    damped_order: float | None
    sign: int                           # of the undamped shift (0: not resolved)
    damped_sign: int
    predicted_order: float | None
    damped_predicted_order: float | None


class ParadoxRow(Record):
    engine: str
    integrator: str | None
    dt: float | None
    rtol: float | None
    zetas: list                         # (n_z,)
    loads: list                         # (n_z,) N
    exact_loads: list                   # (n_z,) N, (D1)
    shifts: list                        # (n_z,) (load - exact) / exact
    limit: float                        # Richardson in zeta^2 over the last two, N
    exact_limit: float                  # (D2): 41/28 k/L at beta = 1, g = 0
    limit_shift: float


class BoundariesStudy(Record):
    validation: tuple[Point, ...]
    ladders: tuple[Ladder, ...]
    defaults: tuple[DefaultRow, ...]
    paradox: tuple[ParadoxRow, ...]
    chains: tuple[Point, ...]
    skipped: dict                       # engine -> why (not installed)
    provenance: dict


def _stepper(engine, integrator, dt=None):
    return Stepper(engine, integrator, dt)


def point(engine, integrator, params, kind=FLUTTER, dt=None) -> Point:
    st = _stepper(engine, integrator, dt)
    b = boundary(st, params, kind)
    F0 = exact_load(params, kind)
    extra = {}
    if params.N != 2:
        extra = {"coefficient": params.with_(F=b.load).load_coefficient,
                 "exact_coefficient": params.with_(F=F0).load_coefficient}
    return Point(engine=engine, integrator=integrator, dt=st.resolved_dt(),
                 rtol=st.resolved_rtol(), kind=kind, params=params.as_dict(), load=b.load,
                 exact_load=F0, shift=b.load / F0 - 1.0, criterion=b.criterion,
                 evaluations=b.evaluations, **extra)


def validation() -> tuple[Point, ...]:
    return (point("exact", None, UNDAMPED), point("exact", None, DAMPED),
            point("exact", None, UNDAMPED, DIVERGENCE))


def ladders(only=None) -> tuple[Ladder, ...]:
    out = []
    for (eng, integ), (und, dam) in LADDERS.items():
        if only and eng not in only:
            continue
        out.append(run_ladder(eng, integ, UNDAMPED, und, "undamped"))
        out.append(run_ladder(eng, integ, DAMPED, dam, "damped"))
    return tuple(out)


def defaults(ladder_results, only=None) -> tuple[DefaultRow, ...]:
    from crossval.boundaries.predictions import claimed_scheme
    by = {(L.engine, L.integrator, L.case): L for L in ladder_results}
    rows = []
    for eng, integ in DEFAULTS:
        if only and eng not in only:
            continue
        lu, ld = by.get((eng, integ, "undamped")), by.get((eng, integ, "damped"))
        # the default step's loads: its ladder rung where the ladder has it, else measured
        pu = _rung_point(lu, eng, integ) or point(eng, integ, UNDAMPED)
        pd = _rung_point(ld, eng, integ) or point(eng, integ, DAMPED)
        pv = point(eng, integ, UNDAMPED, DIVERGENCE)
        scheme = claimed_scheme(eng, integ)
        rows.append(DefaultRow(
            engine=eng, integrator=integ, setting="dt" if pu.dt is not None else "rtol",
            value=pu.dt if pu.dt is not None else pu.rtol,
            flutter_load=pu.load, flutter_shift=pu.shift, damped_flutter_load=pd.load,
            damped_flutter_shift=pd.shift, divergence_load=pv.load, divergence_shift=pv.shift,
            order=lu.fitted_order if lu else None, damped_order=ld.fitted_order if ld else None,
            sign=lu.sign if lu else 0, damped_sign=ld.sign if ld else 0,
            predicted_order=scheme.predicted_order(False),
            damped_predicted_order=scheme.predicted_order(True)))
    return tuple(rows)


def _rung_point(ladder, engine, integrator) -> Point | None:
    """The ladder's rung at the engine's default step as a Point (None if it has none)."""
    if ladder is None or ladder.default_dt is None:
        return None
    for r in ladder.rungs:
        if abs(r.dt - ladder.default_dt) <= 1e-12 * ladder.default_dt:
            return Point(engine=engine, integrator=integrator, dt=r.dt, rtol=None,
                         kind=FLUTTER, params=ladder.params, load=r.load,
                         exact_load=ladder.exact_load, shift=r.shift, criterion=r.criterion,
                         evaluations=r.evaluations)
    return None


def paradox(only=None) -> tuple[ParadoxRow, ...]:
    from reference.damped_stability import vanishing_damping_limit
    rows = []
    base = ColumnParams(g=0.0)
    for eng, integ in (("exact", None),) + tuple(d for d in DEFAULTS if d[1] in (None, "RK4", "DOP853")
                                                  and d != ("pinocchio", "RK4")):
        if only and eng not in only and eng != "exact":
            continue
        pts = [point(eng, integ, base.with_(c1=z * base.damping_scale, c2=z * base.damping_scale))
               for z in PARADOX_ZETAS]
        # D1 -> D2 as zeta -> 0 with an O(zeta^2) error: Richardson in zeta^2 over the last two
        z1, z2 = PARADOX_ZETAS[-2:]
        lim = (z1**2 * pts[-1].load - z2**2 * pts[-2].load) / (z1**2 - z2**2)
        F_lim = vanishing_damping_limit(1.0, 0.0) * base.k / base.L
        rows.append(ParadoxRow(engine=eng, integrator=integ, dt=pts[0].dt, rtol=pts[0].rtol,
                               zetas=list(PARADOX_ZETAS), loads=[p.load for p in pts],
                               exact_loads=[p.exact_load for p in pts],
                               shifts=[p.shift for p in pts], limit=lim, exact_limit=F_lim,
                               limit_shift=lim / F_lim - 1.0))
    return tuple(rows)


def chains(only=None) -> tuple[Point, ...]:
    out = []
    for eng, integ in (("exudyn", None), ("exudyn-tree", None), ("pybullet", None),
                       ("mujoco", "RK4"), ("pinocchio", "DOP853")):
        if only and eng not in only:
            continue
        for n in CHAIN_LINKS:
            out.append(point(eng, integ, ColumnParams(g=0.0, N=n)))
    return tuple(out)


def provenance() -> dict:
    versions = {}
    for dist in ("numpy", "scipy", "exudyn", "pybullet", "mujoco", "pin"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    import subprocess
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).resolve().parent, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return {"versions": versions, "python": platform.python_version(),
            "commit": commit or None, "command": "crossval run SUITE (its [boundaries] table)"}


def run_boundaries_study(parts=PARTS, engines=None) -> BoundariesStudy:
    """The study (``parts`` a subset of PARTS; ``engines`` restricts the engines)."""
    from crossval import progress
    from models.engines import unavailable_engines
    t0 = time.perf_counter()
    with progress.steps(len(parts), "part") as step:
        def part(name, fn):
            if name not in parts:
                return ()
            out = fn()
            step()
            return out
        val = part("validation", validation)
        lad = part("ladders", lambda: ladders(engines))
        dfl = part("defaults", lambda: defaults(lad, engines))
        par = part("paradox", lambda: paradox(engines))
        chn = part("chains", lambda: chains(engines))
    prov = provenance()
    prov["wall_time_s"] = time.perf_counter() - t0
    prov["parts"] = list(parts)
    return BoundariesStudy(validation=val, ladders=lad, defaults=dfl, paradox=par, chains=chn,
                           skipped=unavailable_engines(), provenance=prov)


# -- the suite study ``[boundaries]`` (crossval.studies.registry) --------------------------
@dataclass(frozen=True)
class BoundariesConfig:
    """The ``[boundaries]`` suite table (every key optional)::

        [boundaries]
        parts = ["validation", "ladders", "defaults", "paradox", "chains"]
        engines = ["mujoco", "pybullet"]      # default: every engine

    The study's columns are its own (the default column undamped, zeta = 0.01 at g = 0
    damped, the N = 4, 8 chains at g = 0), so the suite's params are not used."""

    parts: tuple = PARTS
    engines: tuple | None = None

    def __post_init__(self):
        from models.column import ParameterError
        from models.engines import ENGINES
        parts = tuple(self.parts) if isinstance(self.parts, (list, tuple)) else None
        if not parts or any(p not in PARTS for p in parts):
            raise ParameterError("parts", self.parts, f"must be a non-empty list of {', '.join(PARTS)}")
        object.__setattr__(self, "parts", parts)
        if self.engines is not None:
            eng = tuple(self.engines) if isinstance(self.engines, (list, tuple)) else None
            if not eng or any(e not in ENGINES for e in eng):
                raise ParameterError("engines", self.engines,
                                     f"must be a non-empty list of {', '.join(ENGINES)}")
            object.__setattr__(self, "engines", eng)


def run(params: ColumnParams, config: BoundariesConfig) -> BoundariesStudy:
    """The registry's entry: ``run_boundaries_study(config.parts, config.engines)``."""
    return run_boundaries_study(config.parts, config.engines)
