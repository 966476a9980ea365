"""Frames to files: side-by-side panels with labels and a caption, MP4 (the ffmpeg of the imageio-ffmpeg wheel),
GIF (Pillow) and snapshot strips (PNG, like the paper's Fig. 4)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from centauro_payload_walk.errors import RenderError

VIDEO_SUFFIXES = (".mp4", ".gif")
CAPTION_HEIGHT_PX = 24
_BLOCK_PX = 16  # H.264 wants frame sizes in multiples of 16; frames are padded to that
_BACKGROUND = (24, 24, 24)


def frame_times_s(duration_s: float, fps: float, speed: float) -> np.ndarray:
    """Sim times (from the run start) of the frames: one every speed / fps seconds, from 0 to the end."""
    if fps <= 0.0 or speed <= 0.0:
        raise RenderError(f"fps and speed must be positive, got fps {fps}, speed {speed}")
    step_s = speed / fps
    return step_s * np.arange(int(np.floor(max(duration_s, 0.0) / step_s + 1e-9)) + 1)


def _font(size: int) -> Any:
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        return ImageFont.load_default()


def compose(panels: Sequence[np.ndarray], labels: Sequence[str], time_s: float, caption: str | None) -> np.ndarray:
    """Panels side by side, each labelled with its run and the time; the caption in a bar below."""
    row = np.concatenate(list(panels), axis=1)
    height = row.shape[0] + (CAPTION_HEIGHT_PX if caption else 0)
    image = Image.new("RGB", (_padded(row.shape[1]), _padded(height)), _BACKGROUND)
    image.paste(Image.fromarray(row), (0, 0))
    draw = ImageDraw.Draw(image)
    font = _font(15)
    x = 0
    for panel, label in zip(panels, labels):
        _label(draw, (x + 6, 4), f"{label}   t = {time_s:5.1f} s", font)
        x += panel.shape[1]
    if caption:
        draw.text((6, row.shape[0] + 4), caption, fill=(230, 230, 230), font=_font(13))
    return np.asarray(image)


def _label(draw: ImageDraw.ImageDraw, position: tuple[int, int], text: str, font: Any) -> None:
    box = draw.textbbox(position, text, font=font)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(0, 0, 0))
    draw.text(position, text, fill=(255, 255, 255), font=font)


def _padded(size: int) -> int:
    return -(-size // _BLOCK_PX) * _BLOCK_PX


class VideoWriter:
    """`with VideoWriter(path, fps) as video: video.write(frame)`; the format follows the suffix (.mp4, .gif)."""

    def __init__(self, path: Path, fps: float) -> None:
        if path.suffix.lower() not in VIDEO_SUFFIXES:
            raise RenderError(f"{path}: the output must end in {' or '.join(VIDEO_SUFFIXES)} (or use --snapshots)")
        self.path, self.fps = path, fps
        self.frames_written = 0
        self._gif: list[Image.Image] = []
        self._encoder: Any = None

    def __enter__(self) -> VideoWriter:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        return self

    def write(self, frame: np.ndarray) -> None:
        if self.path.suffix.lower() == ".gif":
            # one palette for the whole film (from the first frame): no flicker, and small files
            image = Image.fromarray(frame)
            palette = self._gif[0] if self._gif else image.quantize(colors=64, method=Image.Quantize.MEDIANCUT)
            self._gif.append(palette if not self._gif else image.quantize(palette=palette, dither=Image.Dither.NONE))
        else:
            if self._encoder is None:
                self._encoder = _mp4_encoder(self.path, frame.shape[1], frame.shape[0], self.fps)
            self._encoder.send(np.ascontiguousarray(frame))
        self.frames_written += 1

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        if self._encoder is not None:
            self._encoder.close()
        if self._gif and kind is None:
            duration_ms = max(int(round(1000.0 / self.fps)), 20)  # browsers show GIF delays below 20 ms as 100 ms
            self._gif[0].save(self.path, save_all=True, append_images=self._gif[1:], duration=duration_ms, loop=0,
                              optimize=False)


def _mp4_encoder(path: Path, width: int, height: int, fps: float) -> Any:
    try:
        import imageio_ffmpeg
    except ImportError as err:
        raise RenderError("MP4 needs the imageio-ffmpeg wheel (requirements.txt); or write a .gif") from err
    encoder = imageio_ffmpeg.write_frames(str(path), (width, height), fps=fps, codec="libx264", quality=6,
                                          macro_block_size=_BLOCK_PX, ffmpeg_log_level="error")
    encoder.send(None)  # start ffmpeg
    return encoder


def write_snapshot_strip(rows: Sequence[Sequence[np.ndarray]], labels: Sequence[str], times_s: Sequence[float],
                         path: Path) -> None:
    """One row of snapshots per run (label at the left), each snapshot stamped with its time."""
    if path.suffix.lower() != ".png":
        raise RenderError(f"{path}: --snapshots writes a .png")
    font = _font(14)
    label_width = 110
    height, width = rows[0][0].shape[:2]
    image = Image.new("RGB", (label_width + width * len(times_s), height * len(rows)), _BACKGROUND)
    draw = ImageDraw.Draw(image)
    for r, (snapshots, label) in enumerate(zip(rows, labels)):
        draw.text((6, r * height + height // 2 - 8), label, fill=(255, 255, 255), font=font)
        for c, (snapshot, time_s) in enumerate(zip(snapshots, times_s)):
            x, y = label_width + c * width, r * height
            image.paste(Image.fromarray(snapshot), (x, y))
            _label(draw, (x + 6, y + 4), f"t = {time_s:.1f} s", font)
    path.parent.mkdir(parents=True, exist_ok=True)
    image.save(path, optimize=True)
