"""Cross-validation suites: a TOML file of cases, checks and study sections, validated.

A suite file (``crossval/suites/*.toml``) reads::

    name = "default"                      # optional; default: the file's stem
    description = "..."

    [defaults]                            # every key a case may set, except name
    simulators = ["exact", "paper", "consistent", "linear", "exudyn", "exudyn-tree", "pybullet"]
    t_end = 10.0                          # s
    dt_out = 0.01                         # s, output grid of the analytic models and of the metrics
    max_angle = 1.5                       # rad, a run beyond it is stopped as diverged
    params = { m = 1.0, L = 1.0, k = 100.0, g = 9.81 }
    qdot0 = [0.0, 0.0]
    [defaults.settings.exact]             # per simulator: dt, rtol, atol (+ method for models),
                                          # max_steps (step budget), max_wall_time (s)
    rtol = 1e-12

    [[case]]
    name = "a010_f050_g"                  # [A-Za-z0-9_.-], unique; used as a file name
    description = "..."
    params = { load_ratio = 0.5 }         # F in N, or load_ratio = F / flutter load of this column
    q0 = [0.1, 0.1]                       # rad
    growth_window = [0.002, 0.1]          # optional, rad: |q| envelope range of the growth fit
    expect_error = false                  # optional: true if the case is meant to end in
                                          # status "error" (else such a case fails the suite)

    [[checks]]                            # a tolerance on a metric for a pair, all or named cases
    metric = "max_err"
    a = "exudyn"                          # the simulator judged
    b = "exact"                           # its reference
    max = 1e-4
    cases = ["a*"]                        # optional: names or glob patterns; default every case

    [truncation]                          # passed to crossval.truncation.run_truncation_study
    [workprecision]                       # passed to crossval.workprecision.run_workprecision

Case values override ``[defaults]``; ``params`` and ``settings`` merge key by key, and a case
that sets ``F`` or ``load_ratio`` replaces the default's load. A ``q0`` / ``qdot0`` taken from
``[defaults]`` is broadcast to the case's N links when its entries are equal
(``crossval.suite_cases._link_vector``). Everything is validated here,
before any engine starts or any file is written: a bad file raises ``SuiteError`` naming the
file, the case and the field (and the allowed range, from ``ParameterError``).
"""

from __future__ import annotations

import fnmatch
import hashlib
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from models.column import ColumnParams, ColumnState
from models.engines import ENGINES
from models.settings import RunSettings
from reference.models import MODELS

#: the shipped suites
SUITES_DIR = Path(__file__).with_name("suites")
DEFAULT_SUITE = "default"
#: the most cases a suite may hold: each is a task and a pair of files in its results folder
#: (trajectories + cache record); beyond this a run is hours long and a folder unwieldy
MAX_CASES = 10_000

#: every simulator a suite may name: the analytic models, then the engine builds
SIMULATOR_NAMES: tuple[str, ...] = tuple(MODELS) + tuple(ENGINES)
#: names a suite's ``simulators`` may hold that stand for engine lists, resolved when the
#: suite loads (``expand_simulators``): so a suite that runs every engine needs no edit when
#: an engine is added
ENGINE_KEYWORDS = {
    "required-engines": "every built-in engine every installation has (not the optional "
                        "ones), in registry order: the same cases on every machine",
    "installed-engines": "every engine usable here (required, installed optional, plug-ins), "
                         "in registry order",
}


def expand_simulators(sims) -> list:
    """``sims`` with each keyword of ``ENGINE_KEYWORDS`` replaced by its engines (read from
    the engine registry when called)."""
    from models import engines as reg
    out = []
    for s in sims:
        if s == "required-engines":
            out += [e for e in reg.REQUIRED if e in reg.ENGINES]
        elif s == "installed-engines":
            out += list(reg.ENGINES)
        else:
            out.append(s)
    return out


def simulator_names() -> tuple[str, ...]:
    """Every simulator a suite may name here, now (the models, then the registry's engines)."""
    from models import engines as reg
    return tuple(MODELS) + tuple(reg.ENGINES)


_CASE_KEYS = {"name", "description", "simulators", "t_end", "dt_out", "max_angle", "params",
              "q0", "qdot0", "settings", "growth_window", "expect_error"}
_DEFAULT_KEYS = _CASE_KEYS - {"name", "description"}
# the study tables (re-exported: STUDIES, study_config_class, study_result_class)
from crossval.studies.tables import (STUDIES, build_study as _build_study, check_study_cases,  # noqa: E402,F401
                                     study_config_class, study_result_class)

#: the top-level keys besides the study tables (every registered study, ``crossval.studies``)
_TOP_KEYS = {"name", "description", "defaults", "case", "checks"}
_PARAM_KEYS = set(ColumnParams.field_names()) | {"load_ratio"}
_MODEL_SETTING_KEYS = {"dt", "rtol", "atol", "method", "max_steps", "max_wall_time"}
_ENGINE_SETTING_KEYS = {"dt", "rtol", "atol", "max_steps", "max_wall_time"}
_CHECK_KEYS = {"metric", "a", "b", "max", "min", "cases"}
#: a plain file name: letters, digits, '_', '.', '-', starting with a letter, digit or '_'
#: (so never "." or "..", never a hidden file, never an option), at most NAME_MAX characters
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
NAME_MAX = 100
NAME_RULE = (f"must be a plain file name of at most {NAME_MAX} characters: letters, digits, "
             "'_', '.', '-', starting with a letter, digit or '_'")


def is_plain_name(name) -> bool:
    """True if ``name`` can name a folder or file of the results without leaving it."""
    return isinstance(name, str) and len(name) <= NAME_MAX and bool(_NAME_RE.match(name))


class SuiteError(ValueError):
    """A bad suite file: names the file, the case (or section) and the field."""

    def __init__(self, file, case: str, field: str, detail: str):
        self.file, self.case, self.field, self.detail = str(file), case, field, detail
        super().__init__(f"{file}: {case}: field '{field}': {detail}")


# -- the validated objects ----------------------------------------------------
@dataclass(frozen=True)
class CaseSpec:
    """One case, fully resolved: parameters (F in N), initial state, grid and, per simulator,
    its ``RunSettings``: analytic models output on ``dt_out``; an engine gets ``dt`` only when
    the suite sets it (for a fixed-step engine it is the step; without it, the engine's own
    default step; an adaptive engine without it outputs on ``dt_out``, see the runner)."""

    name: str
    description: str
    params: ColumnParams
    flutter_load: float | None      # N, of this column (g included), None if there is none
    load_ratio: float | None        # F / flutter_load
    state0: ColumnState
    t_end: float                    # s
    dt_out: float                   # s
    max_angle: float                # rad
    simulators: tuple[str, ...]
    settings: dict[str, RunSettings] = field(hash=False)
    #: rad, |q| envelope range of the growth-rate fit (supercritical cases); None: the
    #: runner's rule (``crossval.cases.measure_growth``)
    growth_window: tuple[float, float] | None = None
    #: the case is meant to end in status "error" (a budget or failure demonstration): it
    #: does not fail the suite; any other case in status "error" does
    expect_error: bool = False

    def content(self) -> dict[str, Any]:
        """Plain-data description of everything that determines the case's results."""
        return {
            "name": self.name, "params": self.params.as_dict(),
            "q0": list(self.state0.q), "qdot0": list(self.state0.qdot),
            "t_end": self.t_end, "dt_out": self.dt_out, "max_angle": self.max_angle,
            "simulators": list(self.simulators),
            "settings": {s: self.settings[s].as_dict() for s in self.simulators},
            "growth_window": None if self.growth_window is None else list(self.growth_window),
        }


@dataclass(frozen=True)
class Check:
    """A tolerance: ``min <= metric(a vs b) <= max`` in every case whose name matches ``cases``."""

    metric: str
    a: str
    b: str
    max: float | None = None
    min: float | None = None
    cases: tuple[str, ...] | None = None   # glob patterns; None: every case
    index: int = 0                         # position in the file, for messages

    def applies_to(self, case_name: str) -> bool:
        return self.cases is None or any(fnmatch.fnmatchcase(case_name, p) for p in self.cases)

    @property
    def pair(self) -> str:
        return f"{self.a} vs {self.b}"

    def limit_text(self) -> str:
        parts = []
        if self.min is not None:
            parts.append(f">= {self.min:.3g}")
        if self.max is not None:
            parts.append(f"<= {self.max:.3g}")
        return " and ".join(parts)

    def passes(self, value: float) -> bool:
        return ((self.max is None or value <= self.max)
                and (self.min is None or value >= self.min))


@dataclass(frozen=True)
class StudySpec:
    """A study table of the suite (``[truncation]``, ``[chain]``, ... : every study of
    ``crossval.studies.registry``): the column and the study's own config (as written)."""

    kind: str
    params: ColumnParams
    config: dict = field(hash=False)
    #: the study's budget (``crossval.study_budget.StudyBudget``: its table's max_wall_time,
    #: max_steps) or None; not part of its config, result or cache key
    budget: object = field(default=None, hash=False, compare=False)


@dataclass(frozen=True)
class Suite:
    name: str
    description: str
    path: Path
    sha256: str
    cases: tuple[CaseSpec, ...]
    checks: tuple[Check, ...]
    #: kind -> StudySpec of every study table the suite declares, in registry order
    studies: dict = field(default_factory=dict, hash=False)

    @property
    def truncation(self) -> StudySpec | None:
        return self.studies.get("truncation")

    @property
    def workprecision(self) -> StudySpec | None:
        return self.studies.get("workprecision")

    def case(self, name: str) -> CaseSpec:
        return next(c for c in self.cases if c.name == name)


# -- helpers --------------------------------------------------------------------
def metric_pairs(simulators) -> list[tuple[str, str]]:
    """Every (judged, reference) pair that matters, in report order:
    each engine vs exact (its error bar), engine vs engine, then every other analytic model
    (paper, consistent, linear) vs exact and vs each engine (truncation errors)."""
    sims = list(simulators)
    engines = [s for s in sims if s in ENGINES]
    models = [s for s in sims if s in MODELS and s != "exact"]
    has_exact = "exact" in sims
    pairs: list[tuple[str, str]] = []
    if has_exact:
        pairs += [(e, "exact") for e in engines]
    pairs += [(e2, e1) for i, e1 in enumerate(engines) for e2 in engines[i + 1:]]
    for m in models:
        if has_exact:
            pairs.append((m, "exact"))
        pairs += [(m, e) for e in engines]
    return pairs


def resolve_suite_path(suite: str | Path | None) -> Path:
    """A shipped suite name ("default", "smoke") or a path to a TOML file."""
    if suite is None:
        suite = DEFAULT_SUITE
    p = Path(suite)
    if p.suffix != ".toml" and not p.exists():
        shipped = SUITES_DIR / f"{suite}.toml"
        if shipped.exists():
            return shipped
        names = ", ".join(sorted(x.stem for x in SUITES_DIR.glob("*.toml")))
        raise SuiteError(suite, "suite", "SUITE", f"no such file and no shipped suite of that "
                         f"name; shipped: {names}")
    if not p.is_file():
        from crossval.paths import file_kind
        what = (f"is {file_kind(p.stat().st_mode)}, not a regular file" if p.exists()
                else "no such file")
        raise SuiteError(p, "suite", "SUITE", what)
    return p


def _syntax_location(text: str, lineno: int | None, colno: int | None = None) -> tuple[str, str]:
    """(case, field) around line ``lineno`` of a TOML text that failed to parse.

    The field is the key assigned on that line; when the error sits at the start of a line
    and the statement before it leaves a bracket open (``q0 = [0.1, 0.1`` on the line
    before), it is that statement's key."""
    if not lineno:
        return "suite", "?"
    lines = text.splitlines()

    def key_of(line: str) -> str:
        return line.split("=", 1)[0].strip() if "=" in line else line.strip()

    line = lines[lineno - 1] if 0 < lineno <= len(lines) else ""
    key = key_of(line)
    if colno == 1:
        prev = next((ln for ln in reversed(lines[:lineno - 1])
                     if ln.strip() and not ln.strip().startswith("#")), "")
        body = prev.split("#", 1)[0]
        if body.count("[") > body.count("]") or body.count("{") > body.count("}"):
            key = key_of(prev)
    section, case = "suite", None
    for raw in lines[:lineno - 1]:
        s = raw.strip()
        if s.startswith("["):
            section, case = s, None
        m = re.match(r'^name\s*=\s*"([^"]*)"', s)
        if m and section == "[[case]]":
            case = m.group(1)
    if section == "[[case]]":
        where = f"case '{case}'" if case else "a [[case]] (before its name)"
    else:
        where = section
    return where, key or "?"


# -- loading --------------------------------------------------------------------------
def load_suite(suite: str | Path | None = None) -> Suite:
    """Read, parse and validate a suite (a shipped name or a path). Raises SuiteError."""
    path = resolve_suite_path(suite)
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
        raw = tomllib.loads(text)
    except UnicodeDecodeError as exc:
        raise SuiteError(path, "suite", "?", f"not UTF-8 text: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+), column (\d+)", str(exc))
        shown = None
        if m:
            lineno, colno = int(m.group(1)), int(m.group(2))
            shown = lineno
        elif "end of document" in str(exc):   # the last statement is left open: name it
            lines = text.splitlines()
            lineno, colno = len(lines) + 1, 1
            shown = next((i + 1 for i in range(len(lines) - 1, -1, -1)
                          if lines[i].strip() and not lines[i].strip().startswith("#")), None)
        else:
            lineno = colno = None
        where, key = _syntax_location(text, lineno, colno)
        at = f" (line {shown})" if shown else ""
        raise SuiteError(path, where, key, f"TOML syntax error{at}: {exc}") from None
    except RecursionError:
        raise SuiteError(path, "suite", "?", "TOML nested too deeply to be a suite") from None
    n_cases = len(raw["case"]) if isinstance(raw.get("case"), list) else 0
    if n_cases > MAX_CASES:
        raise SuiteError(path, "suite", "case", f"{len(raw['case'])} cases: at most {MAX_CASES} "
                         "per suite (each case is a file pair of its results folder and a task; "
                         "split the suite)")
    return build_suite(raw, path, hashlib.sha256(data).hexdigest())


def build_suite(raw: dict, path: Path, sha256: str = "") -> Suite:
    """Validate a parsed suite; see the module docstring for the schema (one case and one
    check at a time: ``crossval.suite_cases``)."""
    from crossval.suite_cases import _build_case, _build_check, _check_keys, _type_error
    file = path
    _check_keys(file, "suite", raw, _TOP_KEYS | set(STUDIES))
    name = raw.get("name", Path(path).stem)
    if not is_plain_name(name):
        raise SuiteError(file, "suite", "name", f"{name!r}: {NAME_RULE} (it names the results "
                         "folder reports/<name>)")
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        raise _type_error(file, "suite", "description", desc, "a string")
    defaults = raw.get("defaults", {})
    _check_keys(file, "[defaults]", defaults, _DEFAULT_KEYS)
    raw_cases = raw.get("case")
    if not raw_cases:
        raise SuiteError(file, "suite", "case", "missing field: a suite needs at least one [[case]]")
    if not isinstance(raw_cases, list):
        raise _type_error(file, "suite", "case", raw_cases, "an array of tables [[case]]")
    cases, seen = [], set()
    for i, rc in enumerate(raw_cases):
        if not isinstance(rc, dict):
            raise _type_error(file, f"case #{i + 1}", "case", rc, "a table")
        c = _build_case(file, rc, defaults, i)
        if c.name in seen:
            raise SuiteError(file, f"case '{c.name}'", "name", "duplicate case name")
        seen.add(c.name)
        cases.append(c)
    cases = tuple(cases)
    raw_checks = raw.get("checks", [])
    if not isinstance(raw_checks, list):
        raise _type_error(file, "suite", "checks", raw_checks, "an array of tables [[checks]]")
    checks = tuple(_build_check(file, rc, i, cases) for i, rc in enumerate(raw_checks))
    studies = {k: _build_study(file, k, raw[k], defaults) for k in STUDIES if k in raw}
    check_study_cases(file, studies, cases)
    return Suite(name=name, description=desc, path=Path(path), sha256=sha256, cases=cases,
                 checks=checks, studies=studies)
