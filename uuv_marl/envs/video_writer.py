"""Frame sinks for episode videos: :class:`VideoWriter` (MP4 / GIF / PNG).

MP4 needs the ``video`` extra (``pip install 'uuv-marl[video]'``: ``imageio`` and
``imageio-ffmpeg``, which ships its own ffmpeg); GIF and PNG use Pillow.  Used by
:func:`uuv_marl.envs.viewer.save_episode_gif` and by ``uuv-marl render``
(:mod:`uuv_marl.video`).
"""

from __future__ import annotations

import math
import os

import numpy as np

__all__ = ["VideoWriter", "mp4_available", "SUFFIXES", "MAX_FPS"]

SUFFIXES = (".mp4", ".gif", ".png")
MAX_FPS = 60


def mp4_available() -> bool:
    """True if ``imageio`` and ``imageio-ffmpeg`` are importable (the ``video`` extra)."""
    try:
        import imageio  # noqa: F401
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


class VideoWriter:
    """Streams (H, W, 3) uint8 frames to ``path``: ``.mp4`` (H.264 via imageio-ffmpeg),
    ``.gif`` (Pillow, looping) or ``.png`` (the last frame only).

    Without the ``video`` extra, a ``.mp4`` path becomes ``.gif`` if ``fallback`` (and
    :attr:`message` says so), else ImportError.  Use as a context manager; :attr:`path` is
    the file written, :attr:`n_frames` the number of frames appended.
    """

    def __init__(self, path: str | os.PathLike, fps: float = 20, fallback: bool = True):
        path = os.fspath(path)
        ext = os.path.splitext(path)[1].lower()
        if ext not in SUFFIXES:
            raise ValueError(f"out: must end in {', '.join(SUFFIXES)}, got {path!r}")
        fps = float(fps)
        if not (math.isfinite(fps) and 0 < fps <= MAX_FPS):
            raise ValueError(f"fps: must be in (0, {MAX_FPS}], got {fps:g}")
        self.fps = fps
        self.message = ""
        if ext == ".mp4" and not mp4_available():
            hint = "writing .mp4 needs the video extra: pip install 'uuv-marl[video]'"
            if not fallback:
                raise ImportError(f"{hint} (imageio, imageio-ffmpeg); or write a .gif")
            path = os.path.splitext(path)[0] + ".gif"
            ext = ".gif"
            self.message = f"{hint}; writing a GIF instead: {path}"
        self.path, self.ext = path, ext
        self.n_frames = 0
        self._gif: list = []
        self._last = None
        self._mp4 = None
        d = os.path.dirname(os.path.abspath(path))
        os.makedirs(d, exist_ok=True)

    def append(self, frame: np.ndarray) -> None:
        f = np.asarray(frame, dtype=np.uint8)
        if f.ndim != 3 or f.shape[2] != 3:
            raise ValueError(f"frame: expected an (H, W, 3) uint8 array, got shape {f.shape}")
        if self.ext == ".mp4":
            if self._mp4 is None:
                import imageio.v2 as imageio

                self._mp4 = imageio.get_writer(
                    self.path,
                    fps=self.fps,
                    codec="libx264",
                    macro_block_size=1,
                    ffmpeg_log_level="error",
                    output_params=["-preset", "veryfast", "-crf", "23"],
                )
            self._mp4.append_data(f)
        elif self.ext == ".gif":
            from PIL import Image

            # palette images (1 byte / pixel) keep a long GIF's memory down
            self._gif.append(
                Image.fromarray(f).quantize(colors=255, method=Image.Quantize.FASTOCTREE)
            )
        else:
            self._last = f
        self.n_frames += 1

    def close(self) -> None:
        if self._mp4 is not None:
            self._mp4.close()
            self._mp4 = None
        elif self.ext == ".gif" and self._gif:
            imgs, self._gif = self._gif, []
            imgs[0].save(
                self.path,
                save_all=True,
                append_images=imgs[1:],
                duration=int(round(1000.0 / self.fps)),
                loop=0,
                optimize=False,
            )
        elif self.ext == ".png" and self._last is not None:
            from PIL import Image

            Image.fromarray(self._last).save(self.path)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
