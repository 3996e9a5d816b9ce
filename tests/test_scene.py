import re
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from talos_sts.errors import ConfigError
from talos_sts.scene import SceneConfig, build_scene, scene_summary, talos_data_dir


def _urdf():
    return ET.parse(talos_data_dir() / "talos_data" / "robots" / "talos_reduced.urdf").getroot()


def test_model_mass_equals_the_urdf_mass(scene):
    urdf_mass = sum(float(m.get("value")) for m in _urdf().iter("mass"))
    assert scene.robot_mass == pytest.approx(urdf_mass, abs=0.1)


def test_every_urdf_joint_is_present_with_its_range_and_effort(scene):
    joints = [j for j in _urdf().iter("joint") if j.get("type") == "revolute"]
    assert len(joints) == 32
    for j in joints:
        i = scene.joint_index(j.get("name"))
        lim = j.find("limit")
        assert scene.joint_ranges[i] == pytest.approx(
            [float(lim.get("lower")), float(lim.get("upper"))]
        )
        assert scene.torque_limits[i] == pytest.approx(float(lim.get("effort")))


def test_knee_hip_torso_limits_are_the_urdf_values(scene):
    limits = dict(zip(scene.joint_names, scene.torque_limits, strict=True))
    assert limits["leg_left_3_joint"] == 160
    assert limits["leg_left_4_joint"] == 300
    assert limits["torso_2_joint"] == 78


def test_seated_pose_rests_on_the_seat_with_feet_on_the_floor(scene):
    d = mujoco.MjData(scene.model)
    d.qpos[:] = scene.seated_qpos
    mujoco.mj_forward(scene.model, d)
    for side in ("left", "right"):
        assert d.site(f"sole_{side}").xpos[2] == pytest.approx(0.0, abs=1e-6)
    thigh = scene.model.geom("thigh_left_col")
    # thigh capsule bottom touches the seat top: horizontal thighs on the default seat
    zs = d.geom_xpos[thigh.id][2] - scene.model.geom_size[thigh.id][0]
    assert zs == pytest.approx(scene.config.seat_height, abs=0.01)
    assert scene.seated_head_height < scene.standing_head_height - 0.3


def test_pull_site_points_along_the_forearm_at_any_elbow_angle(scene):
    m = scene.model
    d = mujoco.MjData(m)
    for elbow in (-0.2, -1.0, -1.8):
        d.qpos[:] = scene.seated_qpos
        d.qpos[m.jnt_qposadr[m.joint("arm_left_4_joint").id]] = elbow
        mujoco.mj_forward(m, d)
        elbow_pos = d.xpos[m.body("arm_left_4_link").id]
        wrist = d.xpos[m.body("arm_left_5_link").id]
        forearm = (wrist - elbow_pos) / np.linalg.norm(wrist - elbow_pos)
        assert d.site("pull_left").xmat.reshape(3, 3)[:, 2] == pytest.approx(forearm, abs=1e-6)


def test_unknown_variant_and_bad_seat_raise_config_errors_listing_choices():
    with pytest.raises(ConfigError, match="talos_reduced, talos_full_v2"):
        SceneConfig(urdf_variant="talos_mini")
    with pytest.raises(ConfigError, match="primitives, mesh"):
        SceneConfig(collision="spheres")
    with pytest.raises(ConfigError, match="seat_height"):
        SceneConfig(seat_height=1.0)


def test_mesh_collision_model_compiles_with_the_urdf_meshes():
    sc = build_scene(SceneConfig(collision="mesh"))
    mesh_col = (sc.model.geom_type == mujoco.mjtGeom.mjGEOM_MESH) & (sc.model.geom_contype != 0)
    assert mesh_col.sum() > 20


def test_exported_mjcf_loads_with_keyframes_and_urdf_joint_names(scene, tmp_path):
    path = scene.export_mjcf(tmp_path)
    m = mujoco.MjModel.from_xml_path(str(path))
    assert {m.key(i).name for i in range(m.nkey)} == {"seated", "standing"}
    assert m.joint("leg_left_4_joint").id >= 0
    assert not re.search(r'file="/', path.read_text()), "mesh paths must be relative"
    key = m.key("seated")
    # MJCF stores 6 significant digits
    assert key.ctrl[: scene.n_joints] == pytest.approx(
        scene.targets_of(scene.seated_qpos), abs=1e-5
    )


def test_summary_reports_variant_version_and_head_heights(scene):
    info = scene_summary(scene)
    assert info["urdf_variant"] == "talos_reduced"
    assert info["n_actuated_joints"] == 32
    assert float(info["standing_head_height_m"]) > float(info["seated_head_height_m"])  # type: ignore[arg-type]


def test_hand_touch_sensors_see_a_hand_pressed_on_the_floor_and_nothing_when_seated(scene):
    import mujoco

    m, d = scene.model, mujoco.MjData(scene.model)
    d.qpos[:] = scene.seated_qpos
    mujoco.mj_forward(m, d)
    assert all(scene.sensor(d.sensordata, f"hand_{s}_touch")[0] == 0.0 for s in ("left", "right"))
    d.qpos[:] = scene.standing_qpos
    mujoco.mj_kinematics(m, d)
    hand_bottom = d.site("hand_left").xpos[2] - 0.05  # the hand's 5 cm collision sphere
    d.qpos[2] -= hand_bottom + 0.005  # sink the whole robot until the hands dip 5 mm
    mujoco.mj_forward(m, d)
    assert all(scene.sensor(d.sensordata, f"hand_{s}_touch")[0] > 0.0 for s in ("left", "right"))
