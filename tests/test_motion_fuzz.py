"""Property tests: every reader gives a valid object or the package's own error, whatever the bytes.

Inputs are arbitrary bytes and valid files mutated (bytes replaced, cut, inserted, Latin-1
text), so that a damaged export, a wrong file or an encoding accident never surfaces as a
UnicodeDecodeError, IndexError, numpy error or crash.
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from talos_sts.errors import TalosStsError
from talos_sts.motion import JointAngles, LandmarkMap, Motion, load_landmark_map
from talos_sts.motion.angles_csv import read_angles_csv
from talos_sts.motion.bvh import read_bvh
from talos_sts.motion.c3d import read_c3d, write_c3d
from talos_sts.motion.motive_csv import read_motive_csv, write_motive_csv
from talos_sts.motion.trc import read_trc, write_trc
from talos_sts.problem.trajectory import (
    ForceProfile,
    JointTrajectory,
    read_force_csv,
    read_trajectory_csv,
)

FUZZ = settings(
    max_examples=40,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    database=None,
)


def _motion() -> Motion:
    time = np.arange(6) / 100.0
    knee = np.column_stack([time, 0.5 + time, np.zeros(6)])
    return Motion(
        time=time,
        frame_rate=100.0,
        points={"LKNE": knee, "C7": knee + np.array([0.0, 1.0, 0.0])},
        kinds={},
    )


def _valid(name: str, writer: Callable[[Path, Motion], Path]) -> bytes:
    with tempfile.TemporaryDirectory() as folder:
        return writer(Path(folder) / name, _motion()).read_bytes()


VALID_TRC = _valid("a.trc", write_trc)
VALID_MOTIVE = _valid("a.csv", write_motive_csv)
VALID_C3D = _valid("a.c3d", write_c3d)
VALID_BVH = (
    b"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 90 0\n"
    b"  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    b"  JOINT Spine\n  {\n    OFFSET 0 20 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
    b"    End Site\n    {\n      OFFSET 0 30 0\n    }\n  }\n}\n"
    b"MOTION\nFrames: 2\nFrame Time: 0.01\n0 0 0 0 0 0 0 10 0\n0 1 0 0 0 0 0 20 0\n"
)
VALID_ANGLES = (
    b"time,ankle,knee,hip,trunk,shoulder,elbow\n"
    b"0.0,10,90,80,5,70,20\n0.01,11,89,81,6,71,21\n0.02,12,88,82,7,72,22\n"
)
VALID_TOML = b'mode = "extend"\n[landmarks]\nknee = ["{S}_KneeLat"]\nc7 = ["Neck7"]\n'
VALID_TRAJECTORY = b"time,leg_left_4_joint\n0.0,1.5\n0.1,1.4\n"
VALID_FORCE = b"time,force_left,force_right\n0.0,10,12\n0.5,20,22\n"


@st.composite
def mutated(draw: st.DrawFn, valid: bytes) -> bytes:
    """``valid`` with a few bytes replaced, cut or inserted, or re-encoded as Latin-1 text."""
    data = bytearray(valid)
    for _ in range(draw(st.integers(1, 5))):
        where = draw(st.integers(0, max(len(data) - 1, 0)))
        action = draw(st.sampled_from(("replace", "cut", "insert", "latin1")))
        if action == "replace" and data:
            data[where] = draw(st.integers(0, 255))
        elif action == "cut":
            del data[where:]
        elif action == "insert":
            data[where:where] = draw(st.binary(min_size=1, max_size=8))
        else:
            data[where:where] = draw(st.sampled_from(("é", "°", "µ", "ü"))).encode("latin-1")
    return bytes(data)


def inputs(valid: bytes) -> st.SearchStrategy[bytes]:
    return st.one_of(st.binary(max_size=600), mutated(valid))


def _check(
    read: Callable[[Path], object], suffix: str, data: bytes, kinds: tuple[type, ...]
) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"fuzz{suffix}"
        path.write_bytes(data)
        try:
            result = read(path)
        except TalosStsError:
            return
        assert isinstance(result, kinds)


@pytest.fixture(autouse=True)
def _quiet() -> object:
    # The readers warn about most fuzzed inputs; hundreds of log records only slow the run.
    logging.disable(logging.WARNING)
    yield
    logging.disable(logging.NOTSET)


@FUZZ
@given(inputs(VALID_MOTIVE))
def test_motive_csv_reader_never_fails_with_a_foreign_exception(data: bytes) -> None:
    _check(read_motive_csv, ".csv", data, (Motion,))


@FUZZ
@given(inputs(VALID_TRC))
def test_trc_reader_never_fails_with_a_foreign_exception(data: bytes) -> None:
    _check(read_trc, ".trc", data, (Motion,))


@FUZZ
@given(st.one_of(st.binary(max_size=2048), mutated(VALID_C3D)))
def test_c3d_reader_never_fails_with_a_foreign_exception(data: bytes) -> None:
    _check(read_c3d, ".c3d", data, (Motion,))


@FUZZ
@given(inputs(VALID_BVH))
def test_bvh_reader_never_fails_with_a_foreign_exception(data: bytes) -> None:
    _check(read_bvh, ".bvh", data, (Motion,))


@FUZZ
@given(inputs(VALID_ANGLES), st.booleans())
def test_angles_csv_reader_never_fails_with_a_foreign_exception(data: bytes, radians: bool) -> None:
    _check(lambda path: read_angles_csv(path, radians=radians), ".csv", data, (JointAngles,))


@FUZZ
@given(inputs(VALID_TOML))
def test_marker_map_toml_never_fails_with_a_foreign_exception(data: bytes) -> None:
    _check(load_landmark_map, ".toml", data, (LandmarkMap,))


@FUZZ
@given(inputs(VALID_TRAJECTORY))
def test_trajectory_csv_never_fails_with_a_foreign_exception(data: bytes) -> None:
    _check(read_trajectory_csv, ".csv", data, (JointTrajectory,))


@FUZZ
@given(inputs(VALID_FORCE))
def test_force_csv_never_fails_with_a_foreign_exception(data: bytes) -> None:
    _check(read_force_csv, ".csv", data, (ForceProfile,))


@pytest.mark.parametrize(
    ("valid", "read"),
    [
        (VALID_MOTIVE, read_motive_csv),
        (VALID_TRC, read_trc),
        (VALID_C3D, read_c3d),
        (VALID_BVH, read_bvh),
        (VALID_ANGLES, read_angles_csv),
        (VALID_TOML, load_landmark_map),
        (VALID_TRAJECTORY, read_trajectory_csv),
        (VALID_FORCE, read_force_csv),
    ],
)
def test_the_unmutated_seeds_read(
    tmp_path: Path, valid: bytes, read: Callable[[Path], object]
) -> None:
    path = tmp_path / "seed.bin"
    path.write_bytes(valid)
    read(path)
