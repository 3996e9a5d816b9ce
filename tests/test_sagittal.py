"""talos_sts.robot.sagittal: the human -> TALOS mapping and its inverse."""

from __future__ import annotations

import math

import numpy as np
import pytest

from talos_sts.robot.sagittal import (
    SAGITTAL_ANGLES,
    sagittal_from_talos_targets,
    talos_targets_from_sagittal,
)


@pytest.mark.parametrize("ankle_offset", [0.0, 0.1286, -0.05])
def test_sagittal_angles_survive_the_round_trip_through_talos_targets(ankle_offset: float) -> None:
    rng = np.random.default_rng(14)
    n = 50
    human = {
        "ankle": rng.uniform(-0.3, 0.5, n),
        "knee": rng.uniform(0.0, 2.0, n),  # straight to well past 90 deg (offset 1 .. 0)
        "hip": rng.uniform(-0.2, 2.0, n),
        "trunk": rng.uniform(-0.2, 1.2, n),
        "shoulder": rng.uniform(-0.5, 1.5, n),
        "elbow": rng.uniform(0.0, 2.0, n),
    }
    targets = talos_targets_from_sagittal(**human, ankle_offset=ankle_offset)
    back = sagittal_from_talos_targets(targets, ankle_offset)
    assert tuple(back) == SAGITTAL_ANGLES
    for name in SAGITTAL_ANGLES:
        np.testing.assert_allclose(back[name], human[name], rtol=0, atol=1e-12, err_msg=name)


def test_the_inverse_counts_the_pelvis_pitch_in_the_trunk_and_removes_the_ankle_offset() -> None:
    upright = talos_targets_from_sagittal(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, ankle_offset=0.1)
    assert float(upright["leg_left_5_joint"]) == pytest.approx(0.1)  # TALOS leans back
    back = sagittal_from_talos_targets(upright, 0.1)
    assert all(float(back[n]) == pytest.approx(0.0, abs=1e-15) for n in SAGITTAL_ANGLES)
    # Seated, hips flexed 0.3 rad past the knees, trunk upright: the pelvis pitches 0.3 rad
    # forward and the torso joint takes it back; the inverse reads the trunk as upright again,
    # not as the torso joint alone.
    seated = talos_targets_from_sagittal(0.0, math.pi / 2, math.pi / 2 + 0.3, 0.0, 0.0, 0.0)
    assert float(seated["torso_2_joint"]) == pytest.approx(-0.3)
    assert float(sagittal_from_talos_targets(seated)["trunk"]) == pytest.approx(0.0)
