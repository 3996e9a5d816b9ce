"""Shared fixtures: one compiled scene and simulator per test session (compiling takes ~0.6 s)."""

from __future__ import annotations

import pytest

from talos_sts.scene import TalosScene, build_scene
from talos_sts.sim import Simulator


@pytest.fixture(scope="session")
def scene() -> TalosScene:
    return build_scene()


@pytest.fixture(scope="session")
def sim(scene: TalosScene) -> Simulator:
    return Simulator(scene)
