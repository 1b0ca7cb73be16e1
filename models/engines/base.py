"""One small abstract base for the multibody-engine builds of the column.

An engine builds the column from its own bodies, joints, springs and loads (it is
never fed the paper's generalized forces or any analytic equation), simulates it,
and returns a ``Trajectory`` in the paper's absolute angles q1, q2: joint
coordinates are converted at this boundary.
"""

from __future__ import annotations

import abc
from typing import ClassVar

from models.column import ColumnParams, ColumnState, ParameterError
from models.settings import RunSettings
from models.trajectory import Trajectory


class Engine(abc.ABC):
    """A multibody engine build of the column."""

    #: CLI / suite name ("exudyn", "exudyn-tree", "pybullet")
    name: ClassVar[str]
    description: ClassVar[str]
    #: "fixed": accuracy set by the step ``dt``; "adaptive": by the tolerance ``rtol``
    step_kind: ClassVar[str]
    #: declared order of convergence of the error in dt (fixed) or in rtol (adaptive)
    order: ClassVar[float]
    #: default step (s) or tolerance, chosen from the engine's convergence study
    default_dt: ClassVar[float | None] = None
    default_rtol: ClassVar[float | None] = None
    #: load model of the tip force: "follower" (the physics) or "dead" (fixed direction,
    #: used only by tests to show that the follower version is the one that matches)
    tip_load: str = "follower"

    def __init__(self, tip_load: str = "follower"):
        if tip_load not in ("follower", "dead"):
            raise ParameterError("tip_load", tip_load, "must be 'follower' or 'dead'")
        self.tip_load = tip_load

    def resolve(self, settings: RunSettings) -> RunSettings:
        """Fill the engine's defaults into ``settings`` (step or tolerance)."""
        from dataclasses import replace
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
