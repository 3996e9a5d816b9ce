"""OpenSim TRC files: header, names row, gaps as empty cells, units and malformed files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from talos_sts.errors import MotionFileError
from talos_sts.motion import Motion, read_motion
from talos_sts.motion.trc import read_trc, write_trc

# As OpenSim writes it: tab separated, a blank line after the X1/Y1/Z1 row, mm.
TRC = (
    "PathFileType\t4\t(X/Y/Z)\tsts.trc\n"
    "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\t"
    "OrigNumFrames\n"
    "60.00\t60.00\t3\t2\tmm\t60.00\t1\t3\n"
    "Frame#\tTime\tr_knee_study\t\t\tC7_study\t\t\n"
    "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
    "\n"
    "1\t0.000000\t120.5\t480.0\t95.0\t-40.0\t1350.0\t0.0\n"
    "2\t0.016667\t\t\t\t-41.0\t1351.0\t1.0\n"
    "3\t0.033333\t122.5\t482.0\t97.0\t-42.0\t1352.0\t2.0\n"
)


def write(tmp_path: Path, text: str, name: str = "sts.trc") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_trc_reads_positions_in_metres_with_frame_rate_and_time(tmp_path: Path) -> None:
    motion = read_trc(write(tmp_path, TRC))
    assert motion.format == "trc"
    assert motion.frame_rate == pytest.approx(60.0)
    assert motion.names == ("r_knee_study", "C7_study")
    np.testing.assert_allclose(motion.time, [0.0, 0.016667, 0.033333])
    np.testing.assert_allclose(motion.points["r_knee_study"][0], [0.1205, 0.480, 0.095])
    np.testing.assert_allclose(motion.points["C7_study"][2], [-0.042, 1.352, 0.002])


def test_trc_empty_cells_are_gaps(tmp_path: Path) -> None:
    knee = read_trc(write(tmp_path, TRC)).points["r_knee_study"]
    assert np.all(np.isnan(knee[1])) and np.all(np.isfinite(knee[[0, 2]]))


def test_trc_writer_round_trips_positions_gaps_and_frame_rate(tmp_path: Path) -> None:
    rng = np.random.default_rng(11)
    points = {"LASI": rng.normal(size=(30, 3)), "RASI": rng.normal(size=(30, 3))}
    points["RASI"][5:9] = np.nan
    motion = Motion(time=np.arange(30) / 150.0, frame_rate=150.0, points=points)
    for units in ("mm", "m"):
        back = read_motion(write_trc(tmp_path / f"round_{units}.trc", motion, units=units))
        assert isinstance(back, Motion)
        assert back.frame_rate == pytest.approx(150.0)
        assert back.units == units
        for name, xyz in points.items():
            np.testing.assert_allclose(back.points[name], xyz, atol=1e-6, equal_nan=True)


def test_trc_in_metres_is_not_rescaled(tmp_path: Path) -> None:
    text = TRC.replace("\tmm\t", "\tm\t")
    motion = read_trc(write(tmp_path, text))
    np.testing.assert_allclose(motion.points["C7_study"][0], [-40.0, 1350.0, 0.0])


def test_trc_with_a_wrong_first_line_is_rejected_naming_the_file(tmp_path: Path) -> None:
    path = write(tmp_path, TRC.replace("PathFileType", "FileType"), "bad.trc")
    with pytest.raises(MotionFileError, match=r"bad\.trc.*'PathFileType'"):
        read_trc(path)


def test_trc_without_units_in_the_header_is_rejected(tmp_path: Path) -> None:
    text = TRC.replace("\tUnits\t", "\tUnitz\t")
    with pytest.raises(MotionFileError, match="lack Units"):
        read_trc(write(tmp_path, text))


def test_truncated_trc_with_fewer_frames_than_declared_is_rejected(tmp_path: Path) -> None:
    text = TRC.rsplit("3\t0.033333", 1)[0]
    with pytest.raises(MotionFileError, match="truncated: NumFrames is 3 but 2 frames"):
        read_trc(write(tmp_path, text))


def test_trc_cut_inside_the_last_row_is_rejected(tmp_path: Path) -> None:
    text = TRC.rstrip("\n")[:-12]
    with pytest.raises(MotionFileError, match="truncated: the last row has"):
        read_trc(write(tmp_path, text))


def test_trc_with_a_header_and_no_frames_reports_no_frames(tmp_path: Path) -> None:
    text = "".join(TRC.splitlines(keepends=True)[:6])
    with pytest.raises(MotionFileError, match="no frames"):
        read_trc(write(tmp_path, text))


def test_trc_whose_marker_columns_are_all_empty_is_rejected(tmp_path: Path) -> None:
    lines = TRC.splitlines()[:6] + [f"{k}\t{k / 60:.6f}\t\t\t\t\t\t" for k in range(1, 4)]
    with pytest.raises(MotionFileError, match="every marker column is empty"):
        read_trc(write(tmp_path, "\n".join(lines) + "\n"))


def test_trc_with_text_in_a_data_cell_names_the_cell(tmp_path: Path) -> None:
    with pytest.raises(MotionFileError, match="'oops' is not a number"):
        read_trc(write(tmp_path, TRC.replace("1351.0", "oops")))
