"""Rendered files: a pose as a PNG, a filmstrip of labelled frames, and a rollout as an MP4
(drawn by :class:`~talos_sts.report.render.FrameRenderer`, written atomically)."""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from talos_sts.errors import ConfigError, RenderError, TrajectoryError

if TYPE_CHECKING:
    import mujoco
    from PIL import Image as PILImage

from talos_sts.report.render import _MACRO_BLOCK, DEFAULT_CAMERA, Camera, FrameRenderer, _check_size

log = logging.getLogger(__name__)


# -- files ------------------------------------------------------------------------------------


@contextmanager
def _atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path next to ``path`` (same suffix); fsync-ed, given the usual file mode and
    renamed onto ``path`` on success, removed on an error (:func:`talos_sts.io.atomic_path`)."""
    from talos_sts.io import atomic_path

    with atomic_path(path) as tmp:
        yield tmp


def _pil_image(rgb: NDArray[np.uint8]) -> PILImage.Image:
    from PIL import Image

    return Image.fromarray(np.ascontiguousarray(rgb), mode="RGB")


def _save_png(rgb: NDArray[np.uint8], path: Path) -> Path:
    with _atomic_path(path) as tmp:
        _pil_image(rgb).save(tmp, format="PNG")
    log.info("wrote %s (%dx%d)", path, rgb.shape[1], rgb.shape[0])
    return path


def _as_sequence(qpos_seq: NDArray[np.float64], nq: int) -> NDArray[np.float64]:
    q = np.asarray(qpos_seq, dtype=float)
    if q.ndim != 2 or q.shape[1] != nq or q.shape[0] < 1:
        hint = " (for a RolloutResult pass result.qpos[i])" if q.ndim == 3 else ""
        raise TrajectoryError(f"qpos_seq has shape {q.shape}; expected (T, {nq}) with T >= 1{hint}")
    return q


def render_pose_png(
    scene_model: mujoco.MjModel,
    qpos: NDArray[np.float64],
    path: str | os.PathLike[str],
    width: int = 640,
    height: int = 480,
    camera: Camera | str = DEFAULT_CAMERA,
    shadows: bool = True,
) -> Path:
    """Render one configuration ``qpos`` (nq,) to a ``width`` x ``height`` [px] PNG at ``path``.

    Returns the path written. Raises :class:`RenderError` when rendering is unavailable.
    """
    with FrameRenderer(scene_model, width, height, camera, shadows) as fr:
        rgb = fr.render(qpos)
    return _save_png(rgb, Path(path))


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has one bitmap size only
        return ImageFont.load_default()


def _label(tile: NDArray[np.uint8], text: str) -> NDArray[np.uint8]:
    """``tile`` with ``text`` in white on a dark box in its top-left corner."""
    from PIL import ImageDraw

    img = _pil_image(tile)
    draw = ImageDraw.Draw(img)
    size = max(10, tile.shape[0] // 20)
    font = _font(size)
    pad = max(2, size // 4)
    x0, y0, x1, y1 = draw.textbbox((2 * pad, 2 * pad), text, font=font)
    draw.rectangle((x0 - pad, y0 - pad, x1 + pad, y1 + pad), fill=(20, 20, 20))
    draw.text((2 * pad, 2 * pad), text, fill=(255, 255, 255), font=font)
    return np.asarray(img, dtype=np.uint8)


def render_filmstrip(
    model: mujoco.MjModel,
    qpos_seq: NDArray[np.float64],
    path: str | os.PathLike[str],
    n_frames: int = 6,
    width: int = 240,
    height: int = 360,
    times: NDArray[np.float64] | Sequence[float] | None = None,
    camera: Camera | str = DEFAULT_CAMERA,
    gap: int = 4,
    shadows: bool = True,
    arrows: NDArray[np.float64] | None = None,
) -> Path:
    """Render ``n_frames`` evenly spaced states of ``qpos_seq`` (T, nq) side by side to a PNG.

    ``arrows`` (T, K, 2, 3): per state, K arrows (start, vector [m], world frame) to draw, e.g.
    the helper's pull at each hand.

    Each tile is ``width`` x ``height`` [px]; tiles are separated by ``gap`` [px] of white, so
    the strip is ``n_frames * width + (n_frames - 1) * gap`` px wide and ``height`` px high.
    With ``times`` (T,) [s] each tile is labelled ``t = 1.23 s``. When T < ``n_frames`` every
    state is drawn once. Returns the path written.
    """
    q = _as_sequence(qpos_seq, model.nq)
    if not isinstance(n_frames, (int, np.integer)) or n_frames < 1:
        raise ConfigError(f"n_frames {n_frames!r} must be an integer >= 1")
    if not isinstance(gap, (int, np.integer)) or gap < 0:
        raise ConfigError(f"gap {gap!r} must be an integer >= 0 pixels")
    t: NDArray[np.float64] | None = None
    if times is not None:
        t = np.asarray(times, dtype=float)
        if t.shape != (q.shape[0],):
            raise TrajectoryError(f"times has shape {t.shape}; expected ({q.shape[0]},)")
    if arrows is not None and (np.ndim(arrows) != 4 or np.shape(arrows)[0] != q.shape[0]):
        raise TrajectoryError(f"arrows must have shape ({q.shape[0]}, K, 2, 3)")
    n = min(int(n_frames), q.shape[0])
    idx = np.unique(np.round(np.linspace(0, q.shape[0] - 1, n)).astype(int))
    tiles: list[NDArray[np.uint8]] = []
    with FrameRenderer(model, width, height, camera, shadows) as fr:
        for i in idx:
            tile = fr.render(q[i], None if arrows is None else arrows[i])
            if t is not None:
                tile = _label(tile, f"t = {t[i]:.2f} s")
            tiles.append(tile)
    strip = np.full((height, len(tiles) * width + (len(tiles) - 1) * gap, 3), 255, np.uint8)
    for k, tile in enumerate(tiles):
        x = k * (width + gap)
        strip[:, x : x + width] = tile
    return _save_png(strip, Path(path))


def frame_indices(times: NDArray[np.float64], fps: float) -> NDArray[np.int64]:
    """Indices into ``times`` (T,) [s, increasing] of the states shown at ``fps`` [1/s].

    Frame k shows the state nearest to ``times[0] + k / fps``; there are
    ``floor((times[-1] - times[0]) * fps) + 1`` frames.
    """
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or t.size < 1 or not np.all(np.isfinite(t)):
        raise TrajectoryError(f"times must be a finite 1-D array; got shape {t.shape}")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise TrajectoryError("times must be strictly increasing")
    if not (fps > 0 and math.isfinite(fps)):
        raise ConfigError(f"fps {fps} must be a finite number > 0")
    n = math.floor((t[-1] - t[0]) * fps + 1e-9) + 1
    if t.size == 1:
        return np.zeros(n, dtype=np.int64)
    want = t[0] + np.arange(n) / fps
    hi = np.clip(np.searchsorted(t, want), 1, t.size - 1)
    lo = hi - 1
    nearest = np.where(np.abs(t[hi] - want) < np.abs(want - t[lo]), hi, lo)
    return nearest.astype(np.int64)


def _round_to_block(v: int) -> int:
    return max(_MACRO_BLOCK, (int(v) // _MACRO_BLOCK) * _MACRO_BLOCK)


def write_mp4(
    model: mujoco.MjModel,
    qpos_seq: NDArray[np.float64],
    times: NDArray[np.float64] | Sequence[float],
    path: str | os.PathLike[str],
    fps: float = 30.0,
    width: int = 640,
    height: int = 360,
    camera: Camera | str = DEFAULT_CAMERA,
    shadows: bool = True,
    quality: float = 7.0,
) -> Path:
    """Write the motion ``qpos_seq`` (T, nq) at ``times`` (T,) [s] as an H.264 MP4 at ``path``.

    States are subsampled to ``fps`` [frames/s] (see :func:`frame_indices`), so the video plays
    in real time: ``floor(duration * fps) + 1`` frames. ``width`` and ``height`` [px] are
    rounded down to multiples of 8 (what the encoder needs). The encoder is imageio's ffmpeg
    writer with the ffmpeg binary bundled in ``imageio-ffmpeg``; ``quality`` is imageio's
    0..10 scale. Returns the path written.
    """
    q = _as_sequence(qpos_seq, model.nq)
    t = np.asarray(times, dtype=float)
    if t.shape != (q.shape[0],):
        raise TrajectoryError(f"times has shape {t.shape}; expected ({q.shape[0]},)")
    idx = frame_indices(t, fps)
    _check_size(width, height)
    w, h = _round_to_block(width), _round_to_block(height)
    if (w, h) != (width, height):
        log.info("video size %dx%d rounded to %dx%d for the encoder", width, height, w, h)
    try:
        import imageio.v2 as imageio
    except ImportError as exc:
        raise RenderError("writing MP4 needs 'imageio' and 'imageio-ffmpeg' (pip install)") from exc

    path = Path(path)
    with FrameRenderer(model, w, h, camera, shadows) as fr, _atomic_path(path) as tmp:
        writer = imageio.get_writer(
            str(tmp),
            format="FFMPEG",
            mode="I",
            fps=float(fps),
            codec="libx264",
            pixelformat="yuv420p",
            quality=quality,
            macro_block_size=_MACRO_BLOCK,
            ffmpeg_log_level="error",
        )
        try:
            for i in idx:
                writer.append_data(fr.render(q[i]))
        finally:
            writer.close()
    log.info("wrote %s (%d frames, %dx%d, %.1f fps)", path, idx.size, w, h, fps)
    return path
