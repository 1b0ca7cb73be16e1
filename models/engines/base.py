"""The engine base class: the public contract of an engine build of the column.

An engine builds the column from its own bodies, joints, springs and loads (it is never fed
the paper's generalized forces or any analytic equation), simulates it, and returns a
``Trajectory`` in the paper's absolute angles q1, q2: joint coordinates are converted at this
boundary.

Everything the rest of the project needs to know about an engine is class data on its
subclass (one place per engine): the registry (``models.engines``), the common engine tests,
the work-precision study, the report and plots, the golden figures, the runner's summary and
cache keys all read it from here. A third-party engine is a subclass registered through the
``crossval.engines`` entry-point group (see README, "Bring your own engine").

Contract of a subclass
----------------------
Class data (``ClassVar``; every one is required unless a default is shown):

name          : str, CLI / suite / registry name, [a-z0-9-]+ ("mujoco")
label         : str, legend label in plots and reports ("MuJoCo (RK4)")
style         : dict of matplotlib line keywords (color, ls, marker, lw) for its curves
description   : str, one line for humans (what is built and how it is stepped)
distribution  : str | None, the installed distribution (PyPI name) whose version goes into
                provenance and cache keys ("mujoco"); None: nothing beyond this project
step_kind     : "fixed" (accuracy set by the step ``dt``) or "adaptive" (by ``rtol``)
order         : float, declared order of the error in dt (fixed) or in rtol (adaptive) of
                the default integrator; measured against it by the common tests
integrators   : dict name -> order of the integrators it offers ({} = one scheme only);
                ``integrator=`` chooses one, ``default_integrator`` is used otherwise
default_dt / default_rtol : the default step (s) / tolerance, from its convergence study
floor         : ``Floor``, the accuracy it must reach on the canonical run, and why
ladder        : tuple of settings (dt or rtol) of the common convergence test: errors well
                above the reference's ~1e-12 rad and inside the asymptotic range
study_ladder  : tuple, the longer ladder of the work-precision study (default: ``ladder``)
golden_tolerance : (rel, abs, reason) of its golden error-bar figure, or None (5 %)

Methods: ``simulate(params, state0, settings) -> Trajectory`` (output on the ``settings.dt``
grid; fixed-step engines also step with dt; a failure is a Trajectory with status
"failed"/"diverged" and the samples before it, never NaN and never an exception for a
numerical failure; bad input raises ``ParameterError`` naming the field before the engine
starts) and ``tip_force(params, state) -> (C, force)`` (the tip load as the engine itself
applies it, read back from the engine). ``resolve`` fills in the defaults.

The canonical run: default column (m = 1, L = 1, k = 100, g = 9.81), F = half the flutter
load, q0 = (0.1, 0.1) rad, 10 s; error = max |q - q_exact| over both angles and all samples.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, replace
from typing import ClassVar

from models.column import ColumnParams, ColumnState, ParameterError
from models.settings import RunSettings
from models.trajectory import Trajectory


@dataclass(frozen=True)
class Floor:
    """The accuracy an engine must reach on the canonical run, and why.

    setting: "dt" or "rtol"; value: the setting (s or 1); bound: rad, max |q - q_exact|;
    reason: where the error at that setting comes from and why the bound is what it is.
    """

    setting: str
    value: float
    bound: float
    reason: str


class Engine(abc.ABC):
    """A multibody engine build of the column (see the module docstring: the contract)."""

    name: ClassVar[str]
    label: ClassVar[str]
    style: ClassVar[dict] = {}
    description: ClassVar[str]
    distribution: ClassVar[str | None] = None
    step_kind: ClassVar[str]
    order: ClassVar[float]
    integrators: ClassVar[dict[str, float]] = {}
    default_integrator: ClassVar[str | None] = None
    default_dt: ClassVar[float | None] = None
    default_rtol: ClassVar[float | None] = None
    floor: ClassVar[Floor]
    ladder: ClassVar[tuple[float, ...]] = ()
    study_ladder: ClassVar[tuple[float, ...] | None] = None
    #: golden-figure tolerance of its error bar (rel, abs, reason); None: 5 % of the value
    #: with the reason built by crossval.golden (integrator, order, default setting)
    golden_tolerance: ClassVar[tuple[float, float, str] | None] = None
    #: load model of the tip force: "follower" (the physics) or "dead" (fixed direction,
    #: used only by tests to show that the follower version is the one that matches)
    tip_load: str = "follower"
    #: the largest chain the engine builds (2: the two-bar column only)
    max_links: ClassVar[int] = 2
    #: settings for runs of small amplitude (~1e-3 rad: the damping study's paradox and decay
    #: runs) where the defaults are too coarse for the amplitude; {}: the defaults are fine
    small_amplitude_settings: ClassVar[dict] = {}

    def check_links(self, params: ColumnParams) -> None:
        """ParameterError naming N before anything is built if the engine cannot build it."""
        if params.N > self.max_links or params.N < 2:
            allowed = ("must be 2 (this engine builds the two-bar column only)" if self.max_links == 2
                       else f"must be an integer in 2..{self.max_links} for engine {self.name!r}")
            raise ParameterError("N", params.N, allowed)

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        # an engine with several integrators: its class-level order is its default one's
        if cls.integrators and cls.default_integrator in cls.integrators:
            cls.order = cls.integrators[cls.default_integrator]

    def __init__(self, tip_load: str = "follower", integrator: str | None = None):
        if tip_load not in ("follower", "dead"):
            raise ParameterError("tip_load", tip_load, "must be 'follower' or 'dead'")
        self.tip_load = tip_load
        if integrator is not None and integrator not in self.integrators:
            allowed = ", ".join(self.integrators) or "none (this engine has one scheme)"
            raise ParameterError("integrator", integrator, f"must be one of {allowed}")
        self.integrator = integrator or self.default_integrator
        if self.integrator is not None:
            self.order = self.integrators[self.integrator]  # instance value shadows the class's

    @property
    def setting(self) -> str:
        """The knob that sets the accuracy: "dt" (fixed step) or "rtol" (adaptive)."""
        return "dt" if self.step_kind == "fixed" else "rtol"

    @classmethod
    def ladder_for(cls, integrator: str | None = None) -> tuple[float, ...]:
        """The convergence ladder of ``integrator`` (None: the default one)."""
        ladders = getattr(cls, "ladders", None) or {}
        return tuple(ladders.get(integrator or cls.default_integrator, cls.ladder))

    #: largest accepted fixed step as a fraction of the time scale sqrt(m L^2/k) (None: no
    #: limit); checked by ``validated``
    max_dt_over_time_scale: ClassVar[float | None] = None

    def validated(self, params, state0, settings) -> RunSettings:
        """Check the inputs' types (ParameterError naming the field), the number of links
        (``check_links``), fill in the defaults, and check a fixed step against
        ``max_dt_over_time_scale``; the resolved settings."""
        if not isinstance(params, ColumnParams):
            raise ParameterError("params", params, "must be a ColumnParams")
        if not isinstance(state0, ColumnState):
            raise ParameterError("state0", state0, "must be a ColumnState")
        if not isinstance(settings, RunSettings):
            raise ParameterError("settings", settings, "must be a RunSettings")
        self.check_links(params)
        settings = self.resolve(settings)
        limit = self.max_dt_over_time_scale
        if self.step_kind == "fixed" and limit is not None:
            dt_max = limit * params.time_scale
            if settings.dt > dt_max:
                raise ParameterError("dt", settings.dt, f"must be > 0 and <= {limit:g} sqrt(m L^2/k) "
                                     f"= {dt_max:g} s for {self.name} (explicit steps are unstable "
                                     f"beyond ~1 sqrt(m L^2/k))")
        return settings

    def resolve(self, settings: RunSettings) -> RunSettings:
        """Fill the engine's defaults into ``settings`` (step or tolerance)."""
        if self.step_kind == "fixed" and settings.dt is None:
            return replace(settings, dt=min(self.default_dt, settings.t_end))
        if self.step_kind == "adaptive" and settings.rtol is None:
            return replace(settings, rtol=self.default_rtol)
        return settings

    @abc.abstractmethod
    def simulate(self, params: ColumnParams, state0: ColumnState,
                 settings: RunSettings) -> Trajectory:
        """Run from ``state0`` over [0, settings.t_end]; output on the ``settings.dt`` grid
        (fixed-step engines: dt is also the step) and angles as the paper's q1, q2."""

    @abc.abstractmethod
    def tip_force(self, params: ColumnParams, state: ColumnState):
        """The tip load as the engine itself applies it in configuration ``state``.

        Builds the engine model in ``state`` and reads back, from the engine (its load
        evaluation, or the exact vector handed to its force call after converting the
        engine's own link pose), the application point C and the force vector, both as
        2-vectors in the paper's plane (x right, y up, SI). Used by tests to show that the
        load follows C->B of the current configuration.
        """
