"""Shared fixtures: compiled scenes and simulators per test session (compiling takes ~1 s).

``scene`` is the default: TALOS v2 with the helper's pull. ``scene_v1`` is TALOS's first
version (``talos_reduced``) with the paper's pull along the forearm.
"""

from __future__ import annotations

import pytest

from talos_sts.robot.scene import SceneConfig, TalosScene
from talos_sts.robot.scene_build import build_scene
from talos_sts.robot.sim import Simulator

V1_CONFIG = SceneConfig(urdf_variant="talos_reduced", pull_direction="forearm")


@pytest.fixture(scope="session")
def scene() -> TalosScene:
    return build_scene()


@pytest.fixture(scope="session")
def sim(scene: TalosScene) -> Simulator:
    return Simulator(scene)


@pytest.fixture(scope="session")
def scene_v1() -> TalosScene:
    return build_scene(V1_CONFIG)


@pytest.fixture(scope="session", params=["v2", "v1"])
def any_scene(
    request: pytest.FixtureRequest, scene: TalosScene, scene_v1: TalosScene
) -> TalosScene:
    """Each robot version in turn."""
    return scene if request.param == "v2" else scene_v1


@pytest.fixture(scope="session")
def sim_v1(scene_v1: TalosScene) -> Simulator:
    return Simulator(scene_v1)
