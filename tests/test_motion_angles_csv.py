"""Angles CSV: the ``JointAngles.to_csv`` round trip, header forms, radians and bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from talos_sts.errors import MotionFileError
from talos_sts.motion import ANGLE_NAMES, JointAngles, read_motion
from talos_sts.motion.angles_csv import read_angles_csv


def sample_angles(n: int = 40) -> JointAngles:
    time = np.arange(n) / 50.0
    values = np.column_stack(
        [np.radians(10.0 * (k + 1)) * np.sin(2 * np.pi * 0.5 * time + k) for k in range(6)]
    )
    return JointAngles.from_array(time, values)


def write(tmp_path: Path, text: str, name: str = "angles.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_to_csv_writes_seconds_and_degrees_in_the_fixed_column_order(tmp_path: Path) -> None:
    angles = sample_angles()
    path = angles.to_csv(tmp_path / "out.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == "time,ankle,knee,hip,trunk,shoulder,elbow"
    first = [float(cell) for cell in lines[1].split(",")]
    np.testing.assert_allclose(first[1:], np.degrees(angles.as_array()[0]), atol=1e-5)


def test_angles_csv_round_trip_gives_back_time_and_radians(tmp_path: Path) -> None:
    angles = sample_angles()
    back = read_motion(angles.to_csv(tmp_path / "round.csv"))
    assert isinstance(back, JointAngles)
    np.testing.assert_allclose(back.time, angles.time, atol=1e-6)
    np.testing.assert_allclose(back.as_array(), angles.as_array(), atol=1e-7)


def test_angles_csv_columns_may_come_in_any_order_case_and_with_units(tmp_path: Path) -> None:
    text = "Knee [deg];TIME;hip (deg);ankle;trunk;elbow;shoulder;note\n0;0.0;10;1;2;4;3;x\n5;0.1;20;2;3;5;4;y\n"
    angles = read_angles_csv(write(tmp_path, text))
    np.testing.assert_allclose(angles.time, [0.0, 0.1])
    np.testing.assert_allclose(np.degrees(angles.knee), [0.0, 5.0])
    np.testing.assert_allclose(np.degrees(angles.shoulder), [3.0, 4.0])


def test_angles_csv_in_radians_is_read_as_radians(tmp_path: Path) -> None:
    text = "time,ankle,knee,hip,trunk,shoulder,elbow\n0,0.1,0.2,0.3,0.4,0.5,0.6\n0.01,0,0,0,0,0,0\n"
    angles = read_angles_csv(write(tmp_path, text), radians=True)
    np.testing.assert_allclose(angles.as_array()[0], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])


def test_angles_csv_empty_cells_are_gaps(tmp_path: Path) -> None:
    text = "time,ankle,knee,hip,trunk,shoulder,elbow\n0,1,2,3,4,5,6\n0.01,1,,3,4,5,6\n0.02,1,2,3,4,5,6\n"
    angles = read_angles_csv(write(tmp_path, text))
    assert np.isnan(angles.knee[1]) and np.isfinite(angles.knee[[0, 2]]).all()


def test_angles_csv_missing_a_column_lists_what_is_needed_and_found(tmp_path: Path) -> None:
    text = "time,ankle,knee,hip,trunk,shoulder\n0,1,2,3,4,5\n"
    with pytest.raises(MotionFileError, match=r"angles\.csv: the header lacks column\(s\) elbow"):
        read_angles_csv(write(tmp_path, text))


def test_angles_csv_with_a_nan_only_column_is_rejected(tmp_path: Path) -> None:
    text = "time,ankle,knee,hip,trunk,shoulder,elbow\n0,1,2,3,4,5,\n0.01,1,2,3,4,5,nan\n"
    with pytest.raises(MotionFileError, match="column 'elbow' has no value"):
        read_angles_csv(write(tmp_path, text))


def test_angles_csv_with_a_header_and_no_rows_reports_no_rows(tmp_path: Path) -> None:
    with pytest.raises(MotionFileError, match="no rows"):
        read_angles_csv(write(tmp_path, ",".join(("time", *ANGLE_NAMES)) + "\n"))


def test_empty_angles_csv_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(MotionFileError, match="the file is empty"):
        read_angles_csv(write(tmp_path, ""))


def test_truncated_angles_csv_is_rejected(tmp_path: Path) -> None:
    text = "time,ankle,knee,hip,trunk,shoulder,elbow\n0,1,2,3,4,5,6\n0.01,1,2,3"
    with pytest.raises(MotionFileError, match="truncated"):
        read_angles_csv(write(tmp_path, text))


def test_angles_csv_whose_time_goes_back_is_rejected(tmp_path: Path) -> None:
    text = "time,ankle,knee,hip,trunk,shoulder,elbow\n0.1,1,2,3,4,5,6\n0.05,1,2,3,4,5,6\n"
    with pytest.raises(MotionFileError, match="time does not increase"):
        read_angles_csv(write(tmp_path, text))


def test_angles_csv_with_text_in_a_cell_names_row_and_column(tmp_path: Path) -> None:
    text = "time,ankle,knee,hip,trunk,shoulder,elbow\n0,1,2,3,4,5,6\n0.01,1,two,3,4,5,6\n"
    with pytest.raises(MotionFileError, match="row 3, column 'knee': 'two' is not a number"):
        read_angles_csv(write(tmp_path, text))


def test_read_motion_detects_an_angles_csv_and_rejects_other_csv(tmp_path: Path) -> None:
    angles = sample_angles()
    assert isinstance(read_motion(angles.to_csv(tmp_path / "a.csv")), JointAngles)
    other = write(tmp_path, "a,b\n1,2\n", "other.csv")
    with pytest.raises(MotionFileError, match=r"cannot tell the format.*auto, motive-csv, c3d"):
        read_motion(other)


def test_read_motion_with_an_unknown_format_lists_the_valid_choices(tmp_path: Path) -> None:
    path = sample_angles().to_csv(tmp_path / "a.csv")
    with pytest.raises(
        MotionFileError, match=r"unknown format 'xls'.*auto, motive-csv, c3d, trc, bvh, angles-csv"
    ):
        read_motion(path, format="xls")


def test_joint_angles_degrees_helper_gives_every_angle_in_degrees() -> None:
    angles = sample_angles()
    degrees = angles.degrees()
    assert tuple(degrees) == ANGLE_NAMES
    np.testing.assert_allclose(degrees["hip"], np.degrees(angles.hip))
