"""The study registry: every study a suite can declare, by the name of its suite table.

A study is a module with

* a config dataclass (frozen; its fields are the keys the suite table may hold -- any other
  key is an error naming file, table and key; ``__post_init__`` raises
  ``models.column.ParameterError`` naming the field and its allowed range), or, for the
  older dict-configured truncation study, a ``DEFAULT_CONFIG`` dict;
* a run function ``run(params: ColumnParams, config) -> result``, the result a typed record
  (a ``crossval.records.Record``: frozen, ``as_dict()`` / ``from_dict()``);
* the result class, named here (or the module's ``RESULT_CLASS``).

``crossval run SUITE`` runs each study the suite declares as one task, stores its result as
``<name>.json`` in the suite's results folder, sealed like the case records (its sha256 in
``cache/studies/<name>.json`` and in run.json's file manifest, provenance in run.json), and
the readers (``crossval.results.load_results``) give it back typed, validated on read.

A study that measures the suite's own cases declares ``needs_cases=True``: it runs after
every case of the suite has finished and been stored (in the parent process), and its run
function is ``run(params, config, cases)``: the keyword ``cases`` of the task's context
(``crossval.executor``) is a ``crossval.results.CaseResults`` (the suite's
resolved ``CaseSpec`` by name, and ``cases.trajectories(name)`` -> {simulator: Trajectory}
as stored in the results folder). Its cache key contains the cache keys of all the suite's
cases, so a case that reruns reruns the study; a study whose cases are all reused is reused.
Which cases it measures is declared in its config (by name, never by a name pattern); a
config that names cases gives ``case_names() -> [(field, name)]`` and optionally
``check_cases(specs)`` (raising ``ParameterError``), both checked when the suite is read.

Adding a study = its module + ONE line in ``REGISTRY`` below, e.g.::

    StudyType("hopf", "crossval.studies.hopf", config="HopfConfig", result="HopfResult"),

and a suite then declares ``[hopf]`` with the config's fields (plus an optional ``params``
table merged over ``[defaults].params``). Its report section (if any) is one module in
``crossval/report/sections/`` + one line in ``crossval.report.sections.SECTIONS`` with
``applies=lambda res: res.asked("hopf")``, reading ``res.studies["hopf"]``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class StudyType:
    """One registered study.

    name   : the suite table ``[name]`` and the stored file ``<name>.json``
    module : the module holding the run function, the config and the result class
    run    : the run function's name in ``module``: ``run(params, config) -> result``
    config : the config dataclass's name in ``module`` (None: a dict-configured study
             checked against the module's ``DEFAULT_CONFIG``)
    result : the typed result class's name in ``module`` (None: the module's
             ``RESULT_CLASS``)
    depends: further crossval modules its result depends on (dotted names), for the cache
             key's source fingerprint (models/ and reference/ are always in it)
    needs_cases: the study measures the suite's cases: it runs after them and gets them
             (``run(params, config, cases)``, see the module docstring)
    budget_replaced: keys of the generic ``[name.budget]`` table (``crossval.study_budget``)
             that the study's own table replaces, each as (budget key, the study's key):
             refused when the suite is read, naming the key to use instead
             (``crossval.studies.tables.build_study``)
    """

    name: str
    module: str
    run: str = "run"
    config: str | None = None
    result: str | None = None
    depends: tuple[str, ...] = ()
    needs_cases: bool = False
    budget_replaced: tuple[tuple[str, str], ...] = ()

    @property
    def sources(self) -> tuple[str, ...]:
        """The crossval modules of the fingerprint, as paths under crossval/ without .py."""
        return tuple(m.removeprefix("crossval.").replace(".", "/")
                     for m in (self.module, *self.depends))

    @property
    def result_file(self) -> str:
        return f"{self.name}.json"

    def _attr(self, attr: str | None):
        if attr is None:
            return None
        try:
            return getattr(importlib.import_module(self.module), attr, None)
        except ImportError:
            return None

    def run_function(self):
        return getattr(importlib.import_module(self.module), self.run)

    def config_class(self):
        """The config dataclass, or None (dict-configured, or the module not importable)."""
        return self._attr(self.config)

    def result_class(self):
        """The typed result class, or None (the module not importable or none declared)."""
        return self._attr(self.result or "RESULT_CLASS")

    def module_attr(self, attr: str):
        return self._attr(attr)


#: every study, in the order a suite's studies run and are listed
REGISTRY: dict[str, StudyType] = {t.name: t for t in (
    StudyType("truncation", "crossval.truncation", run="run_truncation_study",
              depends=("crossval.truncation_config", "crossval.truncation_limits")),
    StudyType("workprecision", "crossval.workprecision", run="run_workprecision",
              config="WorkPrecisionConfig"),
    StudyType("chain", "crossval.studies.chain", config="ChainConfig", result="ChainStudy",
              depends=("crossval.chain_study", "crossval.records")),
    StudyType("boundaries", "crossval.boundaries.study", config="BoundariesConfig",
              result="BoundariesStudy",
              depends=("crossval.boundaries.step_map", "crossval.boundaries.loads",
                       "crossval.boundaries.measured", "crossval.boundaries.predictions",
                       "crossval.boundaries.ladder", "crossval.records")),
    StudyType("hopf_maps", "crossval.studies.hopf", run="run_hopf_maps", config="HopfMapsConfig",
              result="HopfMaps", depends=("crossval.hopf_study",)),
    StudyType("bistability", "crossval.bistability_study", run="run_bistability",
              config="BistabilityConfig", result="BistabilityStudy"),
    StudyType("damping", "crossval.studies.damping", config="DampingConfig",
              result="DampingStudy",
              depends=("crossval.damping_study", "crossval.records",
                       "crossval.postflutter.measures", "crossval.results"),
              needs_cases=True),
    StudyType("postflutter", "crossval.studies.postflutter", config="PostflutterConfig",
              result="PostflutterStudy",
              depends=("crossval.postflutter.study", "crossval.postflutter.runs",
                       "crossval.postflutter.measures", "crossval.postflutter.engine_cells",
                       "crossval.postflutter.golden", "crossval.metrics", "crossval.records")),
    StudyType("lyapunov", "crossval.studies.hopf", run="run_lyapunov_study",
              config="LyapunovConfig", result="LyapunovStudy",
              depends=("crossval.lyapunov_study",)),
    StudyType("map", "crossval.studies.maps", config="MapConfig", result="MapStudy",
              depends=("crossval.postflutter.maps", "crossval.postflutter.engine_map",
                       "crossval.postflutter.engine_rollout", "crossval.postflutter.engine_cells",
                       "crossval.postflutter.cells", "crossval.postflutter.measures",
                       "crossval.postflutter.runs", "crossval.postflutter.study",
                       "crossval.studies.map_result", "crossval.records"),
              # [map] max_wall_time keeps the cells computed by then ("not finished" the
              # others, status budget); [map.budget] max_wall_time would keep none
              budget_replaced=(("max_wall_time", "max_wall_time"),)),
)}


def study_type(name: str) -> StudyType:
    """The registered study ``name``; KeyError naming the known ones otherwise."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown study {name!r}; registered: {', '.join(REGISTRY)}") from None
