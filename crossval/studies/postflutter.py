"""The ``[postflutter]`` study: long runs of every model and engine beyond flutter, as one
typed, stored result (the computations: ``crossval.postflutter.study``).

The report's post-flutter section renders this result; it computes nothing itself.

Suite table (every key optional; the defaults are the committed study's grid)::

    [postflutter]
    load_ratios = [1.01, 1.02, 1.05, 1.1, 1.2]   # F / F_fl, each in (1, 2]
    g = [9.81, 0.0]                              # self-weight values (m/s^2), each in [0, 100]
    amplitudes = [1e-3, 1e-2, 0.05, 0.2]         # the models' a0 (rad), each in (0, 1]
    engine_a0 = 0.01                             # the engines' a0 (rad), in (0, 1]
    t_end = 200.0                                # s, in (0, 10000]
    window = [100.0, 200.0]                      # late window (s), 0 <= t0 < t1 <= t_end
                                                 # (default: the second half of the run)
    models = ["exact", "paper", "consistent", "linear"]   # analytic models (default: all)
    engines = ["mujoco", ...]                    # installed engines (default: none)
    portraits = [[1.05, 0.01], [1.2, 0.01]]      # (load ratio, a0) of the grid whose late
    portrait_g = 9.81                            #   windows are stored, at this g of the grid
    default_step_loads = [1.05]                  # the engines again at their suite-default
    default_step_g = 9.81                        #   steps at these loads and this g
    golden = true                                # the golden figures (crossval.postflutter.golden)
    jobs = 2                                     # processes of the engine runs (1..64; the
                                                 #   results do not depend on it)

    [[postflutter.ladders]]                      # one engine's step ladder at one load
    engine = "pybullet"                          # (a0 = engine_a0)
    load_ratio = 1.05
    g = 9.81
    steps = [1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5]     # fixed steps (s) or tolerances, each > 0

Stored: ``postflutter.json`` (``PostflutterStudy``) and, in the folder ``postflutter/`` of
the results folder, ``portraits.npz`` (the portraits' arrays, see ``Portrait``) and
``runs.csv`` (``runs`` as one tidy row per run, for other tools).
"""

from __future__ import annotations

import csv
import io
import math
import time
import zipfile
from dataclasses import dataclass, fields

import numpy as np

from crossval.records import Record, optional
from crossval.studies.map_result import LadderRow  # one ladder row for both studies
from models.column import ColumnParams, ParameterError

#: the stored side files (in the study's folder ``postflutter/`` of the results folder)
PORTRAITS_FILE, RUNS_FILE = "portraits.npz", "runs.csv"
#: the ranges of the config (checked before anything runs)
LOAD_RANGE, G_RANGE, A0_RANGE, T_END_MAX = (1.0, 2.0), (0.0, 100.0), (0.0, 1.0), 1e4


# -- the config ------------------------------------------------------------------------------
def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _numbers(field: str, values, lo: float, hi: float, lo_open: bool, what: str,
             empty: bool = False) -> tuple[float, ...]:
    """A list of distinct numbers in (lo, hi] (``lo_open``) or [lo, hi]."""
    rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
    if (not isinstance(values, (list, tuple)) or (not values and not empty)
            or not all(_number(v) and (v > lo if lo_open else v >= lo) and v <= hi
                       for v in values) or len(set(values)) != len(values)):
        raise ParameterError(field, values, f"must be a {'' if empty else 'non-empty '}list "
                             f"of distinct {what} in {rng}")
    return tuple(float(v) for v in values)


def _scalar(field: str, v, lo: float, hi: float, lo_open: bool, what: str) -> float:
    if not _number(v) or not ((v > lo if lo_open else v >= lo) and v <= hi):
        raise ParameterError(field, v, f"must be {what} in {'(' if lo_open else '['}{lo:g}, "
                             f"{hi:g}]")
    return float(v)


def _names(field: str, values, known, what: str, empty: bool) -> tuple[str, ...]:
    if (not isinstance(values, (list, tuple)) or (not values and not empty)
            or len(set(values)) != len(values)):
        raise ParameterError(field, values, f"must be a list of distinct {what}")
    for v in values:
        if v not in known:
            raise ParameterError(field, v, f"must be one of {', '.join(known)}")
    return tuple(values)


def _default_models() -> tuple[str, ...]:
    from reference.models import MODELS
    return tuple(MODELS)


@dataclass(frozen=True)
class LadderConfig:
    """One ``[[postflutter.ladders]]`` table: engine, load_ratio, g, steps."""

    engine: str
    load_ratio: float = 1.05
    g: float = 9.81
    steps: tuple = (1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5)

    def __post_init__(self):
        from models.engines import ENGINES
        if self.engine not in ENGINES:
            raise ParameterError("ladders.engine", self.engine,
                                 f"must be one of {', '.join(ENGINES)}")
        r = _scalar("ladders.load_ratio", self.load_ratio, *LOAD_RANGE, True, "a load ratio")
        g = _scalar("ladders.g", self.g, *G_RANGE, False, "a self-weight g (m/s^2)")
        s = _numbers("ladders.steps", self.steps, 0.0, 1.0, True, "steps (s) or tolerances")
        for k, v in (("load_ratio", r), ("g", g), ("steps", s)):
            object.__setattr__(self, k, v)


@dataclass(frozen=True)
class PostflutterConfig:
    """The ``[postflutter]`` table (see the module docstring); every field is checked here
    and a bad one raises ``ParameterError`` naming it and its range."""

    load_ratios: tuple = (1.01, 1.02, 1.05, 1.1, 1.2)
    g: tuple = (9.81, 0.0)
    amplitudes: tuple = (1e-3, 1e-2, 0.05, 0.2)
    engine_a0: float = 0.01
    t_end: float = 200.0
    window: tuple | None = None
    models: tuple | None = None
    engines: tuple = ()
    portraits: tuple = ((1.05, 1e-2), (1.2, 1e-2))
    portrait_g: float = 9.81
    default_step_loads: tuple = ()
    default_step_g: float = 9.81
    ladders: tuple = ()
    golden: bool = False
    jobs: int = 1

    def __post_init__(self):
        from models.engines import ENGINES
        from reference.models import MODELS
        s = object.__setattr__
        s(self, "load_ratios", _numbers("load_ratios", self.load_ratios, *LOAD_RANGE, True,
                                        "load ratios F/F_fl"))
        s(self, "g", _numbers("g", self.g, *G_RANGE, False, "self-weights g (m/s^2)"))
        s(self, "amplitudes", _numbers("amplitudes", self.amplitudes, *A0_RANGE, True,
                                       "initial angles a0 (rad)"))
        s(self, "engine_a0", _scalar("engine_a0", self.engine_a0, *A0_RANGE, True,
                                     "an initial angle (rad)"))
        t_end = _scalar("t_end", self.t_end, 0.0, T_END_MAX, True, "a run length (s)")
        s(self, "t_end", t_end)
        w = (t_end / 2.0, t_end) if self.window is None else self.window
        if (not isinstance(w, (list, tuple)) or len(w) != 2 or not all(map(_number, w))
                or not 0 <= w[0] < w[1] <= t_end):
            raise ParameterError("window", self.window, f"must be [t0, t1] (s) with 0 <= t0 "
                                 f"< t1 <= t_end = {t_end:g}")
        s(self, "window", (float(w[0]), float(w[1])))
        s(self, "models", _names("models", _default_models() if self.models is None
                                 else self.models, list(MODELS), "analytic models", False))
        s(self, "engines", _names("engines", self.engines, list(ENGINES),
                                  "installed engines", True))
        if "exact" not in self.models and self.engines:
            raise ParameterError("models", list(self.models), "must hold exact when engines "
                                 "are set (every engine is compared with it)")
        pts = self.portraits
        if not isinstance(pts, (list, tuple)) or not all(
                isinstance(p, (list, tuple)) and len(p) == 2 and p[0] in self.load_ratios
                and p[1] in self.amplitudes for p in pts):
            raise ParameterError("portraits", pts, "must be a list of [load ratio, a0] pairs "
                                 "of the grid (load_ratios x amplitudes)")
        s(self, "portraits", tuple((float(a), float(b)) for a, b in pts))
        pg = _scalar("portrait_g", self.portrait_g, *G_RANGE, False, "a self-weight (m/s^2)")
        if pts and pg not in self.g:
            raise ParameterError("portrait_g", pg, f"must be one of g = {list(self.g)}")
        s(self, "portrait_g", pg)
        s(self, "default_step_loads", _numbers("default_step_loads", self.default_step_loads,
                                               *LOAD_RANGE, True, "load ratios", empty=True))
        if self.default_step_loads and not self.engines:
            raise ParameterError("default_step_loads", list(self.default_step_loads),
                                 "needs engines (it reruns them at their default steps)")
        s(self, "default_step_g", _scalar("default_step_g", self.default_step_g, *G_RANGE,
                                          False, "a self-weight (m/s^2)"))
        if not isinstance(self.ladders, (list, tuple)):
            raise ParameterError("ladders", self.ladders, "must be a list of tables")
        ladders = []
        for lad in self.ladders:
            if isinstance(lad, LadderConfig):
                ladders.append(lad)
                continue
            if not isinstance(lad, dict) or "engine" not in lad:
                raise ParameterError("ladders", lad, "each must be a table with engine "
                                     "(and load_ratio, g, steps)")
            extra = set(lad) - {f.name for f in fields(LadderConfig)}
            if extra:
                raise ParameterError("ladders", sorted(extra)[0], "is not a key of a ladder "
                                     "(engine, load_ratio, g, steps)")
            ladders.append(LadderConfig(**lad))
        s(self, "ladders", tuple(ladders))
        if not isinstance(self.golden, bool):
            raise ParameterError("golden", self.golden, "must be true or false")
        if not isinstance(self.jobs, int) or isinstance(self.jobs, bool) or not 1 <= self.jobs <= 64:
            raise ParameterError("jobs", self.jobs, "must be an integer in 1..64")


# -- the typed result ------------------------------------------------------------------------
def _tuples(obj, names) -> None:
    """JSON lists back to tuples (a record read from its file equals the one written)."""
    for n in names:
        v = getattr(obj, n)
        if isinstance(v, list):
            object.__setattr__(obj, n, tuple(tuple(x) if isinstance(x, list) else x for x in v))


class GridRecord(Record):
    """The grid run: load ratios (k,), g values (m,), the models' a0 (n,) (rad), the
    engines' a0 (rad), t_end and the late window [t0, t1] (s), the models and engines."""

    load_ratios: tuple
    g: tuple
    amplitudes: tuple
    engine_a0: float
    t_end: float
    window: tuple
    models: tuple
    engines: tuple

    def __post_init__(self):
        _tuples(self, ("load_ratios", "g", "amplitudes", "window", "models", "engines"))


class RunRecord(Record):
    """One long run at F = load_ratio F_fl (dF = load_ratio - 1), self-weight g, at rest at
    (a0, a0): status (ok | diverged | failed) and t_fail (s, None when it reached t_end);
    measured over [window_t0, window_t1] (s) when ok: amp_q1/amp_q2 (rad, max |q|), the band
    of q1 (low_q1, high_q1, depth_q1), freq1 (rad/s, the strongest line of q1), spectrum,
    modulation (rad/s, envelope frequency; None: constant envelope), stationarity; engines:
    err_bar_q1/q2 (rad, |A(fine) - A(coarse)|, ``settings`` the two runs' steps), exact on the
    engine's own output grid (exact_amp_q1/q2, its own bar exact_err_bar_q1/q2), the relative
    error and bar of q1 (rel_err_q1, rel_err_bar_q1) and the verdicts within_bar (q1 and q2
    within the engine's bar) and within_combined_bar (within both bars)."""

    simulator: str
    kind: str
    g: float
    load_ratio: float
    dF: float
    a0: float
    status: str
    t_fail: float | None
    window_t0: float
    window_t1: float
    settings: dict
    amp_q1: float | None = optional()
    amp_q2: float | None = optional()
    low_q1: float | None = optional()
    high_q1: float | None = optional()
    depth_q1: float | None = optional()
    freq1: float | None = optional()
    spectrum: str | None = optional()
    modulation: float | None = optional()
    stationarity: float | None = optional()
    err_bar_q1: float | None = optional()
    err_bar_q2: float | None = optional()
    exact_amp_q1: float | None = optional()
    exact_amp_q2: float | None = optional()
    exact_err_bar_q1: float | None = optional()
    exact_err_bar_q2: float | None = optional()
    rel_err_q1: float | None = optional()
    rel_err_bar_q1: float | None = optional()
    within_bar: bool | None = optional()
    within_combined_bar: bool | None = optional()

    @property
    def ok(self) -> bool:
        return self.status == "ok"


class ExponentFit(Record):
    """A = C dF^slope fitted over the loads (``crossval.metrics.LogLogFit``) of one run set
    (a0, g): intercept log10 C, spread (decades), slope_stderr, n_points (= points)."""

    slope: float
    intercept: float
    spread: float
    slope_stderr: float
    n_points: int
    a0: float
    points: int


class AttractingRecord(Record):
    """``crossval.postflutter.measures.AttractingTest`` of one (model, g, load): the band
    edges lows, highs (n,) (rad) of the runs from each a0, their spreads, tol, the verdict."""

    lows: tuple
    highs: tuple
    spread_low: float
    spread_high: float
    tol: float
    attracting: bool
    message: str

    def __post_init__(self):
        _tuples(self, ("lows", "highs"))


class AmplitudeError(Record):
    """A model's or engine's relative amplitude error against exact (at the same load, g and
    a0; engines: exact on the engine's grid), with the engine's bars and verdicts."""

    rel_err_q1: float
    rel_err_q2: float
    err_bar_q1: float | None = optional()
    err_bar_q2: float | None = optional()
    within_bar: bool | None = optional()
    within_combined_bar: bool | None = optional()
    exact_err_bar_q1: float | None = optional()


class Spread(Record):
    """Median and maximum of a set of relative values (None: the set is empty)."""

    median: float | None
    max: float | None


class EngineErrorBars(Record):
    """One engine over every load and g: runs, compared (finished, with both bars), within
    its bar, within its bar + exact's, the relative bars and errors of q1, its settings."""

    runs: int
    compared: int
    within_bar: int
    within_combined_bar: int
    rel_error_bar_q1: Spread
    rel_error_q1: Spread
    settings: dict | None


class NotFinished(Record):
    """A run that did not reach t_end: its status and t_fail (s)."""

    status: str
    t_fail: float | None


class DefaultSteps(Record):
    """The engines at their suite-default steps and that refinement's coarse step, at the
    loads ``load_ratios`` (k,), self-weight g, a0 (rad): one run per engine and load, each
    against exact on its own grid; walls: engine/load -> s of the run pair."""

    load_ratios: tuple
    g: float
    a0: float
    rows: tuple[RunRecord, ...]
    walls: dict

    def __post_init__(self):
        _tuples(self, ("load_ratios",))


class Ladder(Record):
    """One engine's step ladder at F = load_ratio F_fl, self-weight g, at rest at (a0, a0):
    the column (params), y0 (4,), t_end (s), its step kind (fixed | adaptive), the rows,
    the load averages (1, 5, 15 min) before and after."""

    engine: str
    load_ratio: float
    g: float
    a0: float
    params: dict
    y0: tuple
    t_end: float
    step_kind: str
    rows: tuple[LadderRow, ...]
    load_average_start: list | None
    load_average_end: list | None

    def __post_init__(self):
        _tuples(self, ("y0",))


class Portrait(Record):
    """The late window of one run (model at F = load_ratio F_fl, at rest at (a0, a0), self-
    weight g). Its arrays are in ``portraits.npz`` under ``key``: ``<key>_t`` (n,) s,
    ``<key>`` (n, 4) [q1, q2, q1', q2'] (rad, rad/s), ``<key>_section`` (m, 4) the Poincare
    section q1 = 0, q1' > 0 (``measures.poincare_section``); n = samples, m =
    section_points."""

    model: str
    load_ratio: float
    a0: float
    g: float
    key: str
    samples: int
    section_points: int


class Timing(Record):
    """Wall times (s): the models' batch, each engine run pair (engine/g/load -> s), the
    default-step run pairs, the ladders' runs (sum), the pool that ran all engine runs over
    ``jobs`` processes, the golden figures, the whole study; load averages (1, 5, 15 min)
    before and after (the machine is shared, and the engine runs share it with each other:
    compare within one run)."""

    models_s: float
    engines_s: dict
    default_steps_s: dict
    ladders_s: float
    engine_pool_s: float
    jobs: int
    golden_s: float | None
    total_s: float
    load_average_start: list | None
    load_average_end: list | None


class PostflutterStudy(Record):
    """The study: its grid, every run, exponent fits (``<sim> g=<g>``), attracting tests and
    amplitude errors (``<sim> g=<g> F/F_fl=<r>[ a0=<a0>]``), the engines' error bars, the
    runs that did not finish, the engines at their default steps, the step ladders, the
    portraits (arrays in the side file ``portraits.npz``), the golden figures (id -> value,
    when asked for) and the timings."""

    grid: GridRecord
    runs: tuple[RunRecord, ...]
    exponents: dict[str, ExponentFit]
    attracting: dict[str, AttractingRecord]
    amplitude_errors: dict[str, AmplitudeError]
    engine_error_bars: dict[str, EngineErrorBars]
    not_finished: dict[str, NotFinished]
    ladders: tuple[Ladder, ...]
    portraits: tuple[Portrait, ...]
    timing: Timing
    default_steps: DefaultSteps | None = optional()
    golden: dict | None = optional()

    def files(self) -> dict[str, bytes]:
        """The side files of the study's folder: ``portraits.npz`` and ``runs.csv``."""
        return dict(getattr(self, "_files", {}))

    def with_files(self, files: dict[str, bytes]) -> "PostflutterStudy":
        object.__setattr__(self, "_files", dict(files))
        return self

    @classmethod
    def check_files(cls, folder) -> None:
        """The side files in ``folder`` (the study's folder of a results folder) have their
        schema: runs.csv its columns, portraits.npz every array ``postflutter.json``
        declares with its shape; ``StoredFileError`` naming the file otherwise."""
        import json
        from pathlib import Path

        from crossval.validate import StoredFileError
        folder = Path(folder)
        doc = folder.parent / f"{folder.name}.json"
        study = cls.from_dict(json.loads(doc.read_text()), doc.name)
        path = folder / RUNS_FILE
        if path.is_file():
            with path.open(newline="") as fh:
                head = next(csv.reader(fh), [])
            if tuple(head) != RUNS_COLUMNS:
                raise StoredFileError(path, f"columns {head[:3]}... are not {RUNS_COLUMNS[:3]}...")
        path = folder / PORTRAITS_FILE
        if study.portraits:
            if not path.is_file():
                raise StoredFileError(path, "missing (the study declares portraits)")
            blob = path.read_bytes()
            for p in study.portraits:
                try:
                    portrait_arrays(blob, p)
                except (KeyError, ValueError, OSError, zipfile.BadZipFile) as exc:
                    raise StoredFileError(path, str(exc)) from None


RESULT_CLASS = PostflutterStudy

#: runs.csv: one tidy row per run (the fields of RunRecord; settings as JSON text)
RUNS_COLUMNS = tuple(f.name for f in fields(RunRecord))


def runs_csv(runs) -> bytes:
    """``runs`` (RunRecord) as CSV bytes (floats as repr, None as empty)."""
    import json
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(RUNS_COLUMNS), lineterminator="\n")
    w.writeheader()
    for r in runs:
        d = {k: getattr(r, k) for k in RUNS_COLUMNS}
        d["settings"] = json.dumps(d["settings"], sort_keys=True)
        w.writerow({k: "" if v is None else (repr(v) if isinstance(v, float) else v)
                    for k, v in d.items()})
    return buf.getvalue().encode()


def portrait_arrays(npz_bytes: bytes, p: Portrait) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t (n,), y (n, 4), section (m, 4)) of portrait ``p`` from the bytes of portraits.npz;
    ``ValueError`` naming the array when a shape is not the one the record declares."""
    with np.load(io.BytesIO(npz_bytes), allow_pickle=False) as z:
        t, y, sec = (np.asarray(z[k]) for k in (f"{p.key}_t", p.key, f"{p.key}_section"))
    for name, a, shape in ((f"{p.key}_t", t, (p.samples,)), (p.key, y, (p.samples, 4)),
                           (f"{p.key}_section", sec, (p.section_points, 4))):
        if a.shape != shape:
            raise ValueError(f"{PORTRAITS_FILE}: {name!r} has shape {a.shape}; the study "
                             f"record declares {shape}")
    return t, y, sec


# -- the run -----------------------------------------------------------------------------------
def run(params: ColumnParams, config: PostflutterConfig) -> PostflutterStudy:
    """The study on the suite's column ``params`` (its g and F are the grid's)."""
    from crossval.integrity import npz_bytes
    from crossval.postflutter import study
    from crossval.postflutter.maps import load_average
    from crossval.postflutter.measures import poincare_section
    from crossval.serialize import jsonable

    cfg = config
    start = time.perf_counter()
    load0 = load_average()
    rows, raw = study.analytic_rows(cfg, params)
    t_models = time.perf_counter() - start
    # every engine run of the study in one pool of independent tasks: the map-step pairs,
    # the default-step pairs, the ladders' steps
    ekeys, eitems = study.engine_items(cfg, params) if cfg.engines else ([], [])
    dkeys, ditems = study.default_step_items(cfg, params) if cfg.default_step_loads else ([], [])
    heads = [study.ladder_items(lad.engine, lad.load_ratio, lad.g, lad.steps, cfg.t_end,
                                cfg.engine_a0, params, cfg.window) for lad in cfg.ladders]
    t0 = time.perf_counter()
    load1 = load_average()
    out = study.run_pool(eitems + ditems + [it for _, items in heads for it in items], cfg.jobs)
    t_pool = time.perf_counter() - t0
    load2 = load_average()
    walls, dwalls, default_steps = {}, {}, None
    if ekeys:
        erows, walls = study.engine_rows(cfg, params, ekeys, out[:len(ekeys)])
        rows += erows
    if dkeys:
        drows, dwalls = study.engine_rows(cfg, params, dkeys,
                                          out[len(ekeys):len(ekeys) + len(dkeys)])
        default_steps = {"load_ratios": cfg.default_step_loads, "g": cfg.default_step_g,
                         "a0": cfg.engine_a0, "rows": drows, "walls": dwalls}
    ladders, k = [], len(ekeys) + len(dkeys)
    for lad, (head, items) in zip(cfg.ladders, heads):
        ladders.append(study.ladder_doc(head, lad.steps, out[k:k + len(items)], load1, load2))
        k += len(items)
    t_ladders = sum(r["wall_s"] for lad in ladders for r in lad["rows"])
    golden, t_golden = None, None
    if cfg.golden:
        from crossval.postflutter.golden import compute
        t0 = time.perf_counter()
        golden = compute()
        t_golden = time.perf_counter() - t0
    arrays, portraits = {}, []
    for key, (t, y) in raw.items():
        model, ratio, a0 = key.rsplit("_", 2)
        sec = poincare_section(t, y).y
        arrays.update({key: y, f"{key}_t": t, f"{key}_section": sec})
        portraits.append({"model": model, "load_ratio": float(ratio), "a0": float(a0),
                          "g": cfg.portrait_g, "key": key, "samples": len(t),
                          "section_points": len(sec)})
    data = {"grid": {"load_ratios": cfg.load_ratios, "g": cfg.g, "amplitudes": cfg.amplitudes,
                     "engine_a0": cfg.engine_a0, "t_end": cfg.t_end, "window": cfg.window,
                     "models": cfg.models, "engines": cfg.engines},
            "runs": rows, **study.summarize(rows, cfg), "ladders": ladders,
            "portraits": portraits,
            "timing": {"models_s": t_models, "engines_s": walls, "default_steps_s": dwalls,
                       "ladders_s": t_ladders, "engine_pool_s": t_pool, "jobs": cfg.jobs,
                       "golden_s": t_golden,
                       "total_s": time.perf_counter() - start, "load_average_start": load0,
                       "load_average_end": load_average()},
            "default_steps": default_steps, "golden": golden}
    data = {k: v for k, v in jsonable(data).items() if v is not None}
    result = PostflutterStudy.from_dict(data, "postflutter")
    return result.with_files({PORTRAITS_FILE: npz_bytes(arrays), RUNS_FILE: runs_csv(result.runs)})
