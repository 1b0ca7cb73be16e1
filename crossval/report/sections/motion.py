"""The motion: the column animated from the stored angles (``crossval.report.player``)."""

from __future__ import annotations

from crossval.report import player
from crossval.results import Results


def applies(res: Results) -> bool:
    return bool(player.motion_cases(res))


def render(res: Results) -> str:
    return player.render(player.motion_cases(res))
