import math

import mujoco
import numpy as np
import pytest

from talos_sts.robot.kinematics import aim_arms, arm_points, feet_fixed_qpos


def test_feet_fixed_placement_puts_the_soles_flat_on_the_floor_with_the_ankles_at_the_origin(scene):
    m, d = scene.model, mujoco.MjData(scene.model)
    targets = {"leg_left_3_joint": -1.2, "leg_left_4_joint": 1.6, "leg_left_5_joint": -0.3}
    targets |= {k.replace("left", "right"): v for k, v in targets.items()}
    d.qpos[:] = feet_fixed_qpos(m, targets)
    mujoco.mj_kinematics(m, d)
    for side in ("left", "right"):
        sole = d.site(f"sole_{side}")
        assert sole.xpos[2] == pytest.approx(0.0, abs=1e-9)
        assert sole.xmat.reshape(3, 3)[:, 2] == pytest.approx([0, 0, 1], abs=1e-9)  # flat
    ankles = [d.xpos[m.body(f"leg_{s}_5_link").id][:2] for s in ("left", "right")]
    assert np.mean(ankles, axis=0) == pytest.approx([0.0, 0.0], abs=1e-9)


@pytest.mark.parametrize("point", [(0.9, 1.0), (1.2, 1.6), (0.6, 0.5)])
def test_aimed_arms_point_from_the_shoulder_at_the_point(scene, point):
    m, d = scene.model, mujoco.MjData(scene.model)
    seated = dict(zip(scene.joint_names, scene.targets_of(scene.seated_qpos), strict=True))
    targets = aim_arms(m, seated, point)
    d.qpos[:] = feet_fixed_qpos(m, targets)
    mujoco.mj_kinematics(m, d)
    for side in ("left", "right"):
        shoulder, hand = arm_points(m, d, side)
        have = math.atan2(hand[2] - shoulder[2], hand[0] - shoulder[0])
        want = math.atan2(point[1] - shoulder[2], point[0] - shoulder[0])
        assert have == pytest.approx(want, abs=1e-5)
