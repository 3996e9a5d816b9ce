import numpy as np
import pytest

from talos_sts.errors import TrajectoryError
from talos_sts.problem.trajectory import (
    DRIVEN_JOINTS,
    ForceProfile,
    JointTrajectory,
    builtin_standup,
    read_force_csv,
    read_trajectory_csv,
)


def test_builtin_standup_goes_from_seated_to_standing_targets(scene):
    tr = builtin_standup(scene)
    start = tr.targets_at(scene, np.array([0.0]))[0]
    end = tr.targets_at(scene, np.array([tr.duration + 0.5]))[0]
    np.testing.assert_allclose(start, scene.targets_of(scene.seated_qpos), atol=1e-9)
    np.testing.assert_allclose(end, scene.targets_of(scene.standing_qpos), atol=1e-9)


def test_trajectory_csv_round_trips(scene, tmp_path):
    tr = builtin_standup(scene)
    tr.to_csv(tmp_path / "t.csv")
    back = read_trajectory_csv(tmp_path / "t.csv")
    assert back.joint_names == tr.joint_names
    np.testing.assert_allclose(back.values, tr.values, rtol=1e-8)


def test_a_trajectory_missing_driven_joints_names_them(scene):
    names = DRIVEN_JOINTS[1:]
    tr = JointTrajectory(np.array([0.0, 1.0]), names, np.zeros((2, len(names))))
    with pytest.raises(TrajectoryError, match="missing joints leg_left_3_joint"):
        tr.targets_at(scene, np.array([0.5]))


def test_unknown_joint_names_are_listed_with_the_valid_ones(scene):
    names = (*DRIVEN_JOINTS, "tail_joint")
    tr = JointTrajectory(np.array([0.0, 1.0]), names, np.zeros((2, len(names))))
    with pytest.raises(TrajectoryError, match="unknown joints tail_joint; TALOS joints are"):
        tr.check_joints(scene)


def test_nan_and_wrong_shape_are_rejected():
    with pytest.raises(TrajectoryError, match="NaN or inf in b"):
        JointTrajectory(np.array([0.0, 1.0]), ("a", "b"), np.array([[0, 0], [0, np.nan]]))
    with pytest.raises(TrajectoryError, match="shape"):
        JointTrajectory(np.array([0.0, 1.0]), ("a", "b"), np.zeros((3, 2)))
    with pytest.raises(TrajectoryError, match="increasing"):
        JointTrajectory(np.array([1.0, 0.0]), ("a",), np.zeros((2, 1)))


def test_force_csv_with_wrong_columns_says_which(tmp_path):
    p = tmp_path / "f.csv"
    p.write_text("time,left,right\n0,1,2\n")
    with pytest.raises(TrajectoryError, match="missing \\['force_left', 'force_right'\\]"):
        read_force_csv(p)


def test_force_csv_round_trips_and_is_zero_outside_its_span(tmp_path):
    f = ForceProfile(np.array([0.0, 1.0]), np.array([[10.0, 20.0], [30.0, 40.0]]))
    f.to_csv(tmp_path / "f.csv")
    back = read_force_csv(tmp_path / "f.csv")
    np.testing.assert_allclose(back.at(np.array([0.5, 2.0])), [[20, 30], [0, 0]])


def test_negative_pull_is_rejected():
    with pytest.raises(TrajectoryError, match="negative"):
        ForceProfile(np.array([0.0]), np.array([[-1.0, 0.0]]))


def test_a_pull_above_the_actuator_range_or_outside_the_motion_is_refused_not_changed():
    from talos_sts.errors import TrajectoryError
    from talos_sts.problem.trajectory import ForceProfile

    times = (np.arange(1, 2001) * 0.002).astype(np.float64)  # 4 s
    big = ForceProfile(np.array([0.0, 1.0]), np.full((2, 2), 700.0), source="big.csv")
    with pytest.raises(TrajectoryError, match=r"peaks at 700 N.*0\.\.600 N"):
        big.check_applicable(times, 600.0)
    late = ForceProfile(np.array([50.0, 60.0]), np.full((2, 2), 100.0), source="late.csv")
    with pytest.raises(TrajectoryError, match="outside the simulated"):
        late.check_applicable(times, 600.0)
    ForceProfile(np.array([1.0, 9.0]), np.full((2, 2), 100.0)).check_applicable(times, 600.0)
