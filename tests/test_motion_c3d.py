"""C3D files through ezc3d: round trip, units, residual gaps, model outputs and bad files."""

from __future__ import annotations

from pathlib import Path

import ezc3d
import numpy as np
import pytest

from talos_sts.errors import MotionFileError
from talos_sts.motion import Motion, read_motion
from talos_sts.motion.c3d import read_c3d, write_c3d


def small_motion(n: int = 50, rate: float = 200.0) -> Motion:
    rng = np.random.default_rng(7)
    points = {
        "LASI": rng.normal(size=(n, 3)),
        "RASI": rng.normal(size=(n, 3)) + 2.0,
        "LKNE": rng.normal(size=(n, 3)) - 1.0,
    }
    points["LKNE"][10:14] = np.nan
    return Motion(
        time=np.arange(n) / rate,
        frame_rate=rate,
        points=points,
        up_axis="+z",
        metadata={"take": "trial 3"},
    )


def ezc3d_file(
    path: Path, labels: list[str], xyz: np.ndarray, *, units: str, rate: float = 100.0
) -> ezc3d.c3d:
    """A C3D built with ezc3d directly; ``xyz`` is (T, N, 3) in ``units``."""
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [units]
    data = np.ones((4, len(labels), xyz.shape[0]))
    data[:3] = np.transpose(xyz, (2, 1, 0))
    c3d["data"]["points"] = data
    return c3d


def test_c3d_round_trip_keeps_positions_frame_rate_and_labels(tmp_path: Path) -> None:
    motion = small_motion()
    path = write_c3d(tmp_path / "trial.c3d", motion, units="mm")
    back = read_c3d(path)
    assert back.format == "c3d"
    assert back.frame_rate == pytest.approx(200.0)
    assert back.names == ("LASI", "RASI", "LKNE")
    assert back.units == "mm"
    for name, xyz in motion.points.items():
        # Float C3D: single precision millimetres.
        np.testing.assert_allclose(back.points[name], xyz, atol=1e-6, equal_nan=True)
    np.testing.assert_allclose(back.time, motion.time)


def test_c3d_gaps_are_written_as_negative_residuals_and_read_as_nan(tmp_path: Path) -> None:
    path = write_c3d(tmp_path / "gaps.c3d", small_motion())
    residuals = ezc3d.c3d(str(path))["data"]["meta_points"]["residuals"]
    assert np.all(residuals[0, 2, 10:14] < 0)
    assert np.all(residuals[0, 0] >= 0)
    knee = read_c3d(path).points["LKNE"]
    assert np.all(np.isnan(knee[10:14])) and np.all(np.isfinite(knee[14:]))


def test_c3d_samples_with_negative_residual_are_gaps_even_with_coordinates(tmp_path: Path) -> None:
    xyz = np.full((5, 1, 3), 100.0)
    c3d = ezc3d_file(tmp_path / "r.c3d", ["C7"], xyz, units="mm")
    residuals = np.zeros((1, 1, 5))
    residuals[0, 0, 2] = -1.0
    c3d["data"]["meta_points"] = {
        "residuals": residuals,
        "camera_masks": np.zeros((7, 1, 5), dtype=bool),
    }
    c3d.write(str(tmp_path / "r.c3d"))
    c7 = read_c3d(tmp_path / "r.c3d").points["C7"]
    assert np.all(np.isnan(c7[2]))
    np.testing.assert_allclose(c7[[0, 1, 3, 4]], 0.1)


@pytest.mark.parametrize(("units", "scale"), [("mm", 0.001), ("m", 1.0), ("cm", 0.01)])
def test_c3d_point_units_are_converted_to_metres(tmp_path: Path, units: str, scale: float) -> None:
    xyz = np.arange(12, dtype=float).reshape(4, 1, 3) + 1.0
    ezc3d_file(tmp_path / "u.c3d", ["LTOE"], xyz, units=units).write(str(tmp_path / "u.c3d"))
    back = read_c3d(tmp_path / "u.c3d")
    np.testing.assert_allclose(back.points["LTOE"], xyz[:, 0, :] * scale, rtol=1e-6)
    assert back.frame_rate == pytest.approx(100.0)


def test_c3d_model_outputs_listed_as_angles_are_not_read_as_positions(tmp_path: Path) -> None:
    xyz = np.ones((4, 2, 3))
    c3d = ezc3d_file(tmp_path / "a.c3d", ["LKNE", "LKneeAngles"], xyz, units="mm")
    c3d.add_parameter("POINT", "ANGLES", ["LKneeAngles"])
    c3d.write(str(tmp_path / "a.c3d"))
    assert read_c3d(tmp_path / "a.c3d").names == ("LKNE",)


def test_c3d_up_axis_and_metadata_survive_a_round_trip(tmp_path: Path) -> None:
    back = read_c3d(write_c3d(tmp_path / "m.c3d", small_motion()))
    assert back.up_axis == "+z"
    assert back.metadata["take"] == "trial 3"


def test_read_motion_picks_the_c3d_reader_from_the_extension(tmp_path: Path) -> None:
    path = write_c3d(tmp_path / "x.c3d", small_motion())
    assert isinstance(read_motion(path), Motion)


def test_truncated_c3d_is_rejected_naming_the_file(tmp_path: Path) -> None:
    path = write_c3d(tmp_path / "full.c3d", small_motion(n=400))
    cut = tmp_path / "cut.c3d"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) - 3000])
    with pytest.raises(MotionFileError, match=r"cut\.c3d: the file is truncated"):
        read_c3d(cut)


def test_a_file_that_is_not_c3d_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "fake.c3d"
    path.write_text("Format Version,1.23\n")
    with pytest.raises(MotionFileError, match=r"fake\.c3d: not a C3D file"):
        read_c3d(path)


def test_c3d_whose_points_are_all_gaps_is_rejected(tmp_path: Path) -> None:
    empty = Motion(
        time=np.arange(5) / 100.0, frame_rate=100.0, points={"LKNE": np.full((5, 3), np.nan)}
    )
    path = write_c3d(tmp_path / "empty.c3d", empty)
    with pytest.raises(MotionFileError, match="every point is empty"):
        read_c3d(path)


def test_c3d_with_an_unknown_unit_is_rejected(tmp_path: Path) -> None:
    xyz = np.ones((3, 1, 3))
    ezc3d_file(tmp_path / "f.c3d", ["LKNE"], xyz, units="furlong").write(str(tmp_path / "f.c3d"))
    with pytest.raises(MotionFileError, match="unknown length unit 'furlong'"):
        read_c3d(tmp_path / "f.c3d")


def test_missing_c3d_file_is_reported(tmp_path: Path) -> None:
    with pytest.raises(MotionFileError, match="no such file"):
        read_c3d(tmp_path / "nowhere.c3d")


def test_writing_a_motion_without_points_is_refused(tmp_path: Path) -> None:
    empty = Motion(time=np.arange(3) / 100.0, frame_rate=100.0, points={})
    with pytest.raises(MotionFileError, match="no points"):
        write_c3d(tmp_path / "none.c3d", empty)
