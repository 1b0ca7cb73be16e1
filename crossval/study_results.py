"""Typed results of the studies: the content of ``truncation.json`` and ``workprecision.json``.

Frozen ``Record`` dataclasses (``crossval.records``): the studies build them
(``crossval.truncation.run_truncation_study``, ``crossval.workprecision.run_workprecision``),
the runner writes their ``as_dict()``, and every reader (report, golden, bench) gets them
back through ``crossval.results`` with ``from_dict``: a typed value, or a ``RecordError``
naming the field -- never a guessed key. Numbers are None where the study found them
undefined (NaN in the computation).

Array-valued fields are plain lists, one entry per point of the named grid (shape in the
comment beside each: ``(n_a,)`` one per sweep amplitude, and so on).
"""

from __future__ import annotations

from crossval.records import Record, RecordError, optional

__all__ = ["RecordError", "SweepModel", "AmplitudeSweep", "BudgetTerm", "ErrorBudget",
           "ValidityResult", "Validity", "BackboneSeries", "Backbone", "TruncationVariant",
           "TruncationStudy", "WorkPrecisionPoint", "WorkPrecisionSeries", "WorkPrecisionCase",
           "WorkPrecisionReference", "WorkPrecisionStudy"]


# -- truncation study ---------------------------------------------------------------------
class SweepModel(Record):
    """One model of the amplitude sweep: its error vs amplitude and the fitted order."""

    predicted_order: float | None        # the model's error_order(): 3 or 5
    rule: str                            # the fit-range rule
    fitted_order: float | None           # p of max_err ~ a^p (None: fewer than 2 points)
    intercept_log10: float | None
    spread_decades: float | None
    slope_stderr: float | None
    n_points: int
    a_range: list | None                 # [a_min, a_max] of the fitted points, rad
    reason: str | None = optional()      # why there is no fit
    max_err: list                        # (n_a,) rad
    rel_err: list                        # (n_a,) -
    status: list                         # (n_a,) the model run's status
    metrics: dict                        # metric name -> (n_a,) values (crossval.metrics.compare)


class AmplitudeSweep(Record):
    params: dict
    amplitudes: list                     # (n_a,) rad, q0 = a * shape
    shape: list                          # (2,)
    qdot0: list                          # (2,) rad/s
    t_end: float
    rtol: float
    atol: str                            # "rtol * a"
    dt_out: float
    reference: str                       # "exact"
    exact_status: list                   # (n_a,)
    rel_err_definition: str
    models: dict[str, SweepModel]
    wall_time: float


class BudgetTerm(Record):
    """One truncated term of the error budget (``crossval.truncation.error_budget``)."""

    description: str
    model: str                           # the hybrid model's name
    share: float | None                  # <q_paper - q_hybrid, e> / <e, e>
    effect_max: float                    # rad
    max_err_restored: float              # rad
    reduction: float                     # rad
    reduction_share: float | None
    reduction_fraction_of_paper_error: float | None


class ErrorBudget(Record):
    params: dict
    amplitude: float                     # rad
    shape: list
    t_end: float
    rtol: float
    dt_out: float
    t_compared: float
    paper_max_err: float
    paper_rel_err: float | None
    all_restored_max_err: float
    terms: dict[str, BudgetTerm]
    remainder_share: float | None
    remainder_max: float
    all_restored_share: float | None
    sum_of_reductions: float
    reduction_remainder: float
    share_definition: str
    reduction_definition: str
    status: dict                         # run name -> status
    wall_time: float


class ValidityResult(Record):
    threshold: float                     # relative error
    amplitude: float | None              # rad (None: not found, see reason)
    bracket: list | None
    monotone_below: bool | None
    rel_err_at_amplitude: float | None
    reason: str | None = optional()
    below_sweep: bool | None = optional()


class Validity(Record):
    params: dict
    t_end: float
    rtol: float
    shape: list
    a_max: float
    sweep_source: str
    sweep_amplitudes: list               # (n_s,) rad
    sweep_rel_err: list                  # (n_s,)
    rel_err_definition: str
    results: tuple[ValidityResult, ...]
    brentq_evaluations: int
    wall_time: float


class BackboneSeries(Record):
    kind: str                            # "model" | "engine"
    amplitudes: list                     # (n_b,) rad, initial amplitude of q1
    frequency: list                      # (n_b,) rad/s (None where the run raised)
    method: list
    amplitude_measured: list             # (n_b,) rad
    status: list
    message: list
    wall_time: list


class Backbone(Record):
    params: dict
    shape: list
    shape_kind: str
    t_end: float
    rtol: float
    dt_out: float
    linear_frequency: float
    linear_frequencies: list
    frequency_definition: str
    simulators: dict[str, BackboneSeries]
    wall_time: float


class TruncationVariant(Record):
    """One column variant: self-weight on/off x load fraction."""

    name: str                            # "g_F0.5", "g0_F0.5"
    gravity: bool
    load_fraction: float
    flutter_load: float | None           # N
    params: dict
    dimensionless: dict                  # f, gamma, time_scale
    amplitude_sweep: AmplitudeSweep
    error_budget: ErrorBudget
    validity: Validity
    backbone: Backbone


class TruncationStudy(Record):
    """``truncation.json``."""

    config: dict
    base_params: dict
    integrator: str
    variants: tuple[TruncationVariant, ...]
    wall_time: float


# -- work-precision study -----------------------------------------------------------------
class WorkPrecisionPoint(Record):
    setting: float
    dt: float | None
    rtol: float | None
    mean_step: float
    n_samples: int
    max_err: float | None                # rad
    wall_time: float
    cpu_time: float | None = optional()  # s, CPU time of the process that ran it (same repeats)
    engine_wall_time: float | None
    status: str
    message: str
    t_fail: float | None


class WorkPrecisionSeries(Record):
    name: str
    kind: str                            # "engine" | "integrator"
    model: str | None = optional()
    available: bool
    reason: str
    step_kind: str | None = optional()
    axis: str | None = optional()
    setting_name: str | None = optional()
    declared_order: float | None = optional()
    description: str | None = optional()
    default_setting: float | None = optional()
    points: tuple[WorkPrecisionPoint, ...]
    fitted_order: float | None = optional()
    fit_points: int | None = optional()


class WorkPrecisionCase(Record):
    description: str
    params: dict
    f: float
    gamma: float
    load_ratio: float | None
    flutter_load: float | None
    q0: list
    qdot0: list
    t_end: float


class WorkPrecisionReference(Record):
    model: str
    method: str
    rtol: float
    atol: float
    n_steps: int
    wall_time: float
    error_floor: float
    floor_factor: float


class WorkPrecisionStudy(Record):
    """``workprecision.json``."""

    case: WorkPrecisionCase
    reference: WorkPrecisionReference
    error_definition: str
    config: dict
    series: tuple[WorkPrecisionSeries, ...]
    timing: dict | None = optional()     # how the runs were spread (workprecision.TIMING_RULE)
    wall_time: float
    units: dict
