"""The typed result of the ``[map]`` study (``crossval.studies.maps``): records with
``as_dict`` / ``from_dict`` (``crossval.records.Record``) for map.json, and the map tables
(``table_bytes`` writes one, ``read_grid`` reads it back as a ``MapGrid`` of arrays, checking
every value: a bad one is named with file, row and column)."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crossval.postflutter.maps import CLASS_NAMES, PLANES, REGIONS, TABLE_COLUMNS
from crossval.records import Record, optional
from models.trajectory import OK, STATUSES


# -- the typed result -----------------------------------------------------------------------
class Count(Record):
    """Cells of one class (or region) of the reference map, and how many of them differ."""

    cells: int
    disagree: int


class AmplitudeDiff(Record):
    """Over the cells bounded in both maps: relative difference of the late-window max |q1|
    (median, max, share above 5 %); None when no cell is bounded in both."""

    cells_both_bounded: int
    median_rel_diff_q1: float | None
    max_rel_diff_q1: float | None
    fraction_rel_diff_q1_above_5pct: float | None


class Disagreement(Record):
    """Two maps of one grid (``crossval.postflutter.maps.disagreement``): the cells whose
    class differs, as a number, a fraction and an area (``area_units``); per class and per
    linear region of the reference map; the class transitions (model -> reference)."""

    cells: int
    fraction: float
    area: float
    area_units: str
    amplitude: AmplitudeDiff
    by_reference_class: dict[str, Count]
    by_region: dict[str, Count] | None
    by_class: dict


class MapSummary(Record):
    """One map: its grid (``spec``: MapSpec.content()), its table (``file``, relative to the
    study's folder), cells computed and reused, timings (s, with the load average), class
    fractions, status ("ok" or "budget") and message. MuJoCo's map also gives its step."""

    model: str
    file: str
    spec: dict
    n: int
    computed: int
    cached: int
    wall_time: float
    compute_time: float
    time_per_computed_cell: float | None
    fractions: dict
    load_average: list | None
    status: str
    message: str
    dt: float | None = optional()
    integrator: str | None = optional()


class EngineComparison(Record):
    """One engine on the engine cells (``engine_cells.compare``)."""

    cells: int
    class_agrees: int
    both_bounded: int
    amplitude_within_error_bar: int
    amplitude_within_combined_bar: int
    median_rel_error_bar_q1: float | None
    settings: dict | None


class EngineCellRow(Record):
    """One run at one engine cell (``engine_cells._one`` with ``compare`` and
    ``exact_sensitivity``'s verdicts): exact's rows carry ``amp_by_grid`` / ``bar_by_grid``,
    the engines' rows their coarse run, error bars and verdicts. ``map_class``: the class."""

    engine: str
    i: int
    j: int
    x: float
    y: float
    a0: float
    status: str
    t_fail: float | None
    amp_q1: float | None
    amp_q2: float | None
    low_q1: float | None
    spectrum: str | None
    map_class: int
    dt_out: float
    wall: float
    amp_by_grid: dict | None = optional()
    bar_by_grid: dict | None = optional()
    coarse_status: str | None = optional()
    coarse_class: int | None = optional()
    err_bar_q1: float | None = optional()
    err_bar_q2: float | None = optional()
    settings: dict | None = optional()
    exact_class: int | None = optional()
    class_agrees: bool | None = optional()
    amp_err_q1: float | None = optional()
    amp_err_q2: float | None = optional()
    amp_within_bar: bool | None = optional()
    exact_bar_q1: float | None = optional()
    exact_bar_q2: float | None = optional()
    amp_within_combined_bar: bool | None = optional()
    class_within_exact_spread: bool | None = optional()
    amp_within_exact_spread: bool | None = optional()


class SpreadCell(Record):
    """exact at one engine cell at every tolerance of the sensitivity check."""

    classes: list
    t_fail: list
    amp_q1: list
    class_moves: bool
    amp_q1_range: list | None
    amp_q1_range_by_grid: dict


class SpreadEngine(Record):
    class_within_exact_spread: int
    compared_amplitudes: int
    amp_q1_within_exact_spread: int


class Sensitivity(Record):
    """exact's own tolerance spread at the engine cells (``engine_cells.exact_sensitivity``)."""

    rtols: list
    provenance: dict
    cells: dict[str, SpreadCell]
    cells_where_exact_class_moves: int
    engines: dict[str, SpreadEngine]


class EngineCells(Record):
    """The engines on ``cells`` ([i, j] of exact's map) against exact: ``rows`` one per engine
    and cell, ``comparison`` per engine, exact's settings (``exact``), ``reused``: rows taken
    from the study's cache; timings (s) with the load average."""

    cells: list
    comparison: dict[str, EngineComparison]
    rows: tuple[EngineCellRow, ...]
    exact: dict
    provenance: dict
    executor: dict
    reused: int
    wall_time: float
    load_average_start: list | None
    load_average_end: list | None
    sensitivity: Sensitivity | None = optional()


class LadderRow(Record):
    """One step of a ladder (the [map] and [postflutter] studies): step (s, or rtol of an
    adaptive engine), status, t_fail, wall time (s), exact's amplitude of q1 and lower band
    edge on the same grid (None where exact escaped at that cell); when ok: amp_q1, amp_q2,
    low_q1 (rad), spectrum, rel_err_q1, and observed_order against the step before."""

    step: float
    status: str
    t_fail: float | None
    wall_s: float
    exact_amp_q1: float | None
    exact_low_q1: float | None
    amp_q1: float | None = optional()
    amp_q2: float | None = optional()
    low_q1: float | None = optional()
    spectrum: str | None = optional()
    rel_err_q1: float | None = optional()
    observed_order: float | None = optional()


class Ladder(Record):
    """One engine's step ladder at one map cell (``crossval.postflutter.study.step_ladder``)."""

    engine: str
    cell: dict
    params: dict
    y0: list
    t_end: float
    step_kind: str
    rows: tuple[LadderRow, ...]
    provenance: dict
    load_average_start: list | None
    load_average_end: list | None


class PlaneMaps(Record):
    """Every map of one plane: axis labels, classes (code -> name), the NEAR threshold
    (``near_ratio`` x a0) and the bound (rad), the linear regions and boundaries (name ->
    [[x...], [y...]] in axis units), the maps by model, their disagreements ("<model> vs
    exact"), the engine cells and ladders."""

    plane: str
    labels: list
    classes: dict
    near_ratio: float
    swing_over: float
    regions: list
    linear_boundaries: dict
    maps: dict[str, MapSummary]
    disagreement: dict[str, Disagreement]
    ladders: tuple[Ladder, ...]
    executor: dict
    load_average_start: list | None
    engine_cells: EngineCells | None = optional()


@dataclass(frozen=True)
class MapGrid:
    """One map's table read back: model, plane; x (n,), y (n,) axis values; klass (n, n) int
    (``CLASS_NAMES``) indexed [i_x, i_y]; amp (n, n, 2) rad, late-window max |q1|, |q2| (NaN
    where not bounded); t_fail (n, n) s (NaN where none); a0 (n, n) rad; regions (n, n) int,
    index into ``REGIONS`` (-1 where the table has none)."""

    model: str
    plane: str
    x: np.ndarray
    y: np.ndarray
    klass: np.ndarray
    amp: np.ndarray
    t_fail: np.ndarray
    a0: np.ndarray
    regions: np.ndarray


class MapStudy(Record):
    """The study's result: the maps of every plane, status ("ok", or "budget" when its
    wall-time budget ran out: ``message`` says what is not finished), wall time (s)."""

    planes: dict[str, PlaneMaps]
    status: str
    message: str
    wall_time: float
    max_steps: int
    max_wall_time: float

    def files(self) -> dict[str, bytes]:
        """The side files (``map/<plane>/<model>.csv``) made by ``run``."""
        return dict(getattr(self, "_files", {}))

    @classmethod
    def check_files(cls, folder: Path) -> None:
        """Every table under ``folder`` (the study's folder of a results folder) parses as a
        map: ``StoredFileError`` naming file, row and column otherwise."""
        for path in sorted(Path(folder).rglob("*.csv")):
            read_grid(path.read_bytes(), path)

    def grid(self, res, plane: str, model: str) -> MapGrid:
        """The table of ``model``'s map of ``plane`` from the results ``res``
        (``crossval.results.Results``), checked against run.json's manifest and parsed."""
        rel = self.planes[plane].maps[model].file
        return read_grid(res.study_file("map", rel), Path(res.root) / "map" / rel)




# -- tables -------------------------------------------------------------------------------
def table_bytes(result) -> bytes:
    """A ``MapResult`` as its tidy CSV table (``TABLE_COLUMNS``, one row per cell)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(TABLE_COLUMNS), lineterminator="\n",
                       extrasaction="ignore")
    w.writeheader()
    for r in result.rows:
        w.writerow({k: ("" if r.get(k) is None else repr(r[k]) if isinstance(r[k], float)
                        else r[k]) for k in TABLE_COLUMNS})
    return buf.getvalue().encode()


def read_grid(data: bytes, path) -> MapGrid:
    """A map table (``table_bytes``) as a ``MapGrid``; ``StoredFileError`` naming the file,
    the row (1 = the header) and the column of the first value that is not what a map cell
    holds (each cell (i, j) of the n x n grid exactly once)."""
    from crossval.validate import StoredFileError
    try:
        rows = list(csv.DictReader(io.StringIO(data.decode("utf-8"))))
        header = list(rows[0].keys()) if rows else []
    except (UnicodeDecodeError, csv.Error) as exc:
        raise StoredFileError(path, f"not a CSV table ({type(exc).__name__})") from None
    if header != list(TABLE_COLUMNS):
        raise StoredFileError(path, f"columns {header} are not {list(TABLE_COLUMNS)}")
    n = math.isqrt(len(rows))
    if n < 2 or n * n != len(rows):
        raise StoredFileError(path, f"{len(rows)} rows are not the n x n cells of a map")

    def bad(k, col, what):
        raise StoredFileError(path, f"row {k + 2}, column '{col}': {rows[k][col]!r} {what}")

    def num(k, col, empty_ok):
        v = rows[k][col]
        if v == "" and empty_ok:
            return math.nan
        try:
            f = float(v)
        except (TypeError, ValueError):
            f = math.nan
        if not math.isfinite(f):
            bad(k, col, "is not a finite number")
        return f

    def integer(k, col, lo, hi):
        v = rows[k][col]
        if not (isinstance(v, str) and v.lstrip("-").isdigit() and lo <= int(v) <= hi):
            bad(k, col, f"is not an integer in {lo} .. {hi}")
        return int(v)

    x, y = np.full(n, np.nan), np.full(n, np.nan)
    klass = np.full((n, n), -1, dtype=int)
    amp = np.full((n, n, 2), np.nan)
    t_fail, a0 = np.full((n, n), np.nan), np.full((n, n), np.nan)
    regions = np.full((n, n), -1, dtype=int)
    model, plane = rows[0]["model"], rows[0]["plane"]
    for k, r in enumerate(rows):
        if r["model"] != model:
            bad(k, "model", f"differs from the first row's {model!r}")
        if r["plane"] != plane or plane not in PLANES:
            bad(k, "plane", f"is not the table's plane (one of {', '.join(PLANES)})")
        i, j = integer(k, "i", 0, n - 1), integer(k, "j", 0, n - 1)
        if klass[i, j] != -1:
            bad(k, "j", f"repeats cell ({i}, {j})")
        x[i], y[j] = num(k, "x", False), num(k, "y", False)
        if r["status"] not in STATUSES:
            bad(k, "status", f"is not one of {', '.join(STATUSES)}")
        c = integer(k, "class", 0, max(CLASS_NAMES))
        if r["class_name"] != CLASS_NAMES[c]:
            bad(k, "class_name", f"is not the name of class {c} ({CLASS_NAMES[c]!r})")
        klass[i, j] = c
        a0[i, j] = num(k, "a0", False)
        ok = r["status"] == OK
        for col, m in (("amp_q1", 0), ("amp_q2", 1)):
            v = num(k, col, not ok)
            if ok and v < 0:
                bad(k, col, "is negative")
            amp[i, j, m] = v if ok else math.nan
        t_fail[i, j] = num(k, "t_fail", True)
        if r["region"] not in REGIONS + ("",):
            bad(k, "region", f"is not one of {', '.join(REGIONS)} or empty")
        regions[i, j] = REGIONS.index(r["region"]) if r["region"] else -1
    return MapGrid(model, plane, x, y, klass, amp, t_fail, a0, regions)
