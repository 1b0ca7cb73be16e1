"""crossval.damping_study takes what it needs about an engine from the engine class."""

from __future__ import annotations

import pytest

from crossval import damping_study as S
from models.engines import get_engine


def test_small_amplitude_settings_are_engine_class_data(monkeypatch):
    """The paradox runs use the engine's declared settings, and the refined run of the error
    bar is a tenth of that tolerance (adaptive) or half that step (fixed) -- read from the
    classes, so a new engine needs no entry in the study."""
    tree = get_engine("exudyn-tree")
    assert S.PARADOX_SETTINGS.get("exudyn-tree") == tree.small_amplitude_settings
    assert S.refined_settings("exudyn-tree")[0] == {
        "rtol": tree.small_amplitude_settings["rtol"] / 10.0}
    mujoco = get_engine("mujoco")
    assert S.PARADOX_SETTINGS.get("mujoco") is None and not mujoco.small_amplitude_settings
    monkeypatch.setattr(mujoco, "small_amplitude_settings", {"dt": 2e-4})
    assert S.PARADOX_SETTINGS.get("mujoco") == {"dt": 2e-4}
    settings, factor = S.refined_settings("mujoco")
    assert settings == {"dt": 1e-4}
    assert factor == pytest.approx(1.0 / (2.0 ** mujoco().order - 1.0))
    assert S.PARADOX_SETTINGS.get("exact") is None   # analytic models: the study's own
