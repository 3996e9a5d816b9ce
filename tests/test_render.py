"""Tests of off-screen rendering: real MuJoCo renders of the TALOS scene, no mocks.

They skip only where :func:`rendering_available` says off-screen OpenGL is missing. Images are
small to keep the module fast (a TALOS frame with shadows takes 0.1-0.4 s on Mesa's llvmpipe).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from talos_sts.errors import ConfigError, RenderError, TrajectoryError
from talos_sts.report.render import INSTALL_HINT, Camera, FrameRenderer, rendering_available
from talos_sts.report.render_files import (
    frame_indices,
    render_filmstrip,
    render_pose_png,
    write_mp4,
)
from talos_sts.robot.scene import TalosScene
from talos_sts.robot.scene_build import build_scene

W, H = 160, 120


def _needs_rendering() -> None:
    ok, why = rendering_available()
    if not ok:
        pytest.skip(why)


@pytest.fixture(scope="module")
def scene() -> TalosScene:
    return build_scene()


@pytest.fixture(scope="module")
def motion(scene: TalosScene) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A 1 s stand-up made by interpolating seated -> standing (T = 101 states at 100 Hz)."""
    a = np.linspace(0.0, 1.0, 101)[:, None]
    q = (1 - a) * scene.seated_qpos + a * scene.standing_qpos
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    return q, np.linspace(0.0, 1.0, 101)


@pytest.fixture(scope="module")
def frames(scene: TalosScene) -> dict[str, NDArray[np.uint8]]:
    _needs_rendering()
    with FrameRenderer(scene.model, W, H) as fr:
        return {"seated": fr.render(scene.seated_qpos), "standing": fr.render(scene.standing_qpos)}


def _run_probe(env: dict[str, str]) -> dict[str, object]:
    code = (
        "import json, os\n"
        "from talos_sts.report.render import rendering_available\n"
        "ok, msg = rendering_available()\n"
        "print(json.dumps({'ok': ok, 'msg': msg, 'gl': os.environ.get('MUJOCO_GL')}))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    result: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def test_a_render_of_the_seated_pose_is_an_rgb_image_with_content(
    frames: dict[str, NDArray[np.uint8]],
) -> None:
    img = frames["seated"]
    assert img.shape == (H, W, 3)
    assert img.dtype == np.uint8
    assert img.std() > 20.0  # a blank or single-colour frame has std ~0
    # the floor is lit: plenty of bright pixels, and the background is not everything
    assert (img.mean(axis=2) > 100).mean() > 0.1


def test_seated_and_standing_images_differ_substantially(
    frames: dict[str, NDArray[np.uint8]],
) -> None:
    diff = np.abs(frames["seated"].astype(int) - frames["standing"].astype(int)).mean(axis=2)
    assert (diff > 30).mean() > 0.03


def test_the_same_pose_renders_the_same_image(
    scene: TalosScene, frames: dict[str, NDArray[np.uint8]]
) -> None:
    with FrameRenderer(scene.model, W, H) as fr:
        again = fr.render(scene.seated_qpos)
    assert np.abs(again.astype(int) - frames["seated"].astype(int)).mean() < 1.0


def test_a_pose_png_is_written_atomically_with_the_requested_size(
    scene: TalosScene, tmp_path: Path
) -> None:
    _needs_rendering()
    out = render_pose_png(scene.model, scene.seated_qpos, tmp_path / "pose.png", W, H)
    assert out == tmp_path / "pose.png"
    with Image.open(out) as im:
        assert im.size == (W, H)
        assert im.mode == "RGB"
    assert [p.name for p in tmp_path.iterdir()] == ["pose.png"]  # no temporary left behind


def test_a_camera_of_the_model_can_be_named_and_an_unknown_one_is_refused(
    scene: TalosScene,
) -> None:
    _needs_rendering()
    with FrameRenderer(scene.model, W, H, camera="side") as fr:
        assert fr.render(scene.seated_qpos).std() > 20.0
    with pytest.raises(ConfigError, match="no camera 'front'"):
        FrameRenderer(scene.model, W, H, camera="front")


def test_the_tracking_camera_keeps_a_robot_that_walked_away_in_frame(scene: TalosScene) -> None:
    _needs_rendering()
    far = scene.standing_qpos.copy()
    far[0] += 3.0  # 3 m forward: out of the frame of a camera that does not follow
    with FrameRenderer(scene.model, W, H) as tracking:
        near_img, far_img = tracking.render(scene.standing_qpos), tracking.render(far)
    fixed_cam = Camera(track=False)
    with FrameRenderer(scene.model, W, H, camera=fixed_cam) as fixed:
        lost = fixed.render(far)

    def robot_pixels(img: NDArray[np.uint8]) -> float:
        """Share of lit pixels in the top 40 %: above the floor's horizon only the robot is."""
        return float((img[: int(0.4 * H)].max(axis=2) > 40).mean())

    assert robot_pixels(near_img) > 0.03
    assert robot_pixels(far_img) > 0.6 * robot_pixels(near_img)
    assert robot_pixels(lost) < 0.1 * robot_pixels(near_img)


def test_an_image_larger_than_the_models_framebuffer_renders_without_changing_the_model(
    scene: TalosScene,
) -> None:
    _needs_rendering()
    before = scene.model.vis.global_.offwidth
    shadow_map = scene.model.vis.quality.shadowsize
    with FrameRenderer(scene.model, before + 16, 32, shadow_size=512) as fr:
        assert fr.render(scene.seated_qpos).shape == (32, before + 16, 3)
    assert scene.model.vis.global_.offwidth == before
    assert scene.model.vis.quality.shadowsize == shadow_map


def test_bad_poses_and_a_closed_renderer_raise_clear_errors(scene: TalosScene) -> None:
    _needs_rendering()
    fr = FrameRenderer(scene.model, 32, 32, shadows=False)
    with pytest.raises(TrajectoryError, match="shape"):
        fr.render(scene.seated_qpos[:-1])
    bad = scene.seated_qpos.copy()
    bad[7] = np.nan
    with pytest.raises(TrajectoryError, match="NaN"):
        fr.render(bad)
    fr.close()
    fr.close()  # idempotent
    with pytest.raises(RenderError, match="closed"):
        fr.render(scene.seated_qpos)
    with pytest.raises(ConfigError, match="width"):
        FrameRenderer(scene.model, 0, 32)
    with pytest.raises(ConfigError, match="shadow_size"):
        FrameRenderer(scene.model, 32, 32, shadow_size=10)


def test_a_filmstrip_puts_the_frames_side_by_side_with_time_labels(
    scene: TalosScene,
    motion: tuple[NDArray[np.float64], NDArray[np.float64]],
    tmp_path: Path,
) -> None:
    _needs_rendering()
    q, t = motion
    out = render_filmstrip(
        scene.model, q, tmp_path / "strip.png", n_frames=3, width=80, height=120, times=t, gap=4
    )
    with Image.open(out) as im:
        assert im.size == (3 * 80 + 2 * 4, 120)
        strip = np.asarray(im.convert("RGB"))
    assert (strip[:, 80:84] == 255).all()  # the white gap between tiles
    first, last = strip[:, :80].astype(int), strip[:, -80:].astype(int)
    assert np.abs(first - last).mean() > 5.0  # seated and standing tiles differ
    # the label box (near-black with white text) sits in the top-left corner of a tile
    corner = strip[2:14, 2:40]
    assert corner.max() > 200 and np.median(corner) < 60


def test_a_filmstrip_of_fewer_states_than_frames_shows_each_state_once(
    scene: TalosScene, motion: tuple[NDArray[np.float64], NDArray[np.float64]], tmp_path: Path
) -> None:
    _needs_rendering()
    q, _ = motion
    out = render_filmstrip(scene.model, q[:2], tmp_path / "s.png", n_frames=6, width=40, height=60)
    with Image.open(out) as im:
        assert im.size == (2 * 40 + 4, 60)


def test_frames_are_picked_at_the_video_rate() -> None:
    t = np.arange(0.0, 1.0 + 1e-9, 0.002)  # 501 states, 1 s
    idx = frame_indices(t, 30.0)
    assert idx.size == 31
    assert idx[0] == 0 and idx[-1] == 500
    np.testing.assert_allclose(t[idx], np.arange(31) / 30.0, atol=0.001)
    assert frame_indices(np.array([0.0]), 30.0).tolist() == [0]
    with pytest.raises(TrajectoryError, match="increasing"):
        frame_indices(np.array([0.0, 0.1, 0.1]), 30.0)
    with pytest.raises(ConfigError, match="fps"):
        frame_indices(t, 0.0)


def test_an_mp4_is_written_and_reads_back_with_one_frame_per_tick(
    scene: TalosScene, motion: tuple[NDArray[np.float64], NDArray[np.float64]], tmp_path: Path
) -> None:
    _needs_rendering()
    import imageio.v2 as imageio

    q, t = motion
    fps = 10.0
    out = write_mp4(
        scene.model, q, t, tmp_path / "motion.mp4", fps=fps, width=W, height=100, shadows=False
    )
    assert out == tmp_path / "motion.mp4"
    assert out.stat().st_size > 5_000
    assert [p.name for p in tmp_path.iterdir()] == ["motion.mp4"]
    reader = imageio.get_reader(str(out), format="FFMPEG")
    try:
        assert reader.get_meta_data()["fps"] == pytest.approx(fps)
        video = [np.asarray(frame) for frame in reader.iter_data()]
    finally:
        reader.close()
    n, first = len(video), video[0]
    duration = float(t[-1] - t[0])
    assert abs(n - (duration * fps + 1)) <= 1
    assert first.shape == (96, W, 3)  # 100 px rounded down to the encoder's 8-px blocks
    assert first.std() > 20.0


def test_an_mp4_refuses_a_batch_of_rollouts_and_mismatched_times(
    scene: TalosScene, motion: tuple[NDArray[np.float64], NDArray[np.float64]], tmp_path: Path
) -> None:
    q, t = motion
    with pytest.raises(TrajectoryError, match=r"result\.qpos\[i\]"):
        write_mp4(scene.model, q[None], t, tmp_path / "x.mp4")
    with pytest.raises(TrajectoryError, match="times"):
        write_mp4(scene.model, q, t[:-1], tmp_path / "x.mp4")
    assert not list(tmp_path.iterdir())


def test_rendering_available_caches_its_answer() -> None:
    assert rendering_available() is rendering_available()


def test_a_bad_opengl_backend_is_reported_with_the_install_hint_not_a_crash() -> None:
    env = {**os.environ, "MUJOCO_GL": "nonexistent-backend"}
    result = _run_probe(env)
    assert result["ok"] is False
    msg = str(result["msg"])
    assert "nonexistent-backend" in msg
    assert "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri" in msg
    assert "MUJOCO_GL=egl" in msg
    assert INSTALL_HINT in msg


def test_mujoco_gl_defaults_to_egl_when_unset() -> None:
    if not sys.platform.startswith("linux"):
        pytest.skip("MuJoCo accepts MUJOCO_GL=egl on Linux only")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    result = _run_probe(env)
    assert result["gl"] == "egl"
    if os.environ.get("MUJOCO_GL") == "egl" and rendering_available()[0]:
        assert result["ok"] is True, result["msg"]
