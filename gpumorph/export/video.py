"""Video outputs: MP4 (H.264 through imageio-ffmpeg) and looping GIF, fed from one thread and
written atomically like PNG frames."""
from __future__ import annotations

import concurrent.futures
import os
from collections import deque

import numpy as np

from gpumorph.export.files import open_temporary, remove_quietly, remove_stale_temporaries

__all__ = ["DEFAULT_PRESET", "DEFAULT_QUALITY", "PRESETS", "VideoWriter"]

DEFAULT_QUALITY = 8
PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow")
DEFAULT_PRESET = "medium"  # x264's own default


class VideoWriter:
    """MP4 (H.264, yuv420p, through imageio-ffmpeg) or looping GIF, fed from one thread.

    Written atomically, like PNG frames: into a temporary file beside ``path``, renamed to it
    by ``close()``; ``close(discard=True)`` (a failed or interrupted run) removes it instead, so
    a video under its final name is always complete and an older one survives a failed run.
    kind: "mp4" or "gif"; quality: MP4 quality 0-10 (None: DEFAULT_QUALITY); transparent: a GIF
    that clears each frame; preset: x264's speed/size trade; yuv420_size: (width, height) when
    MP4 frames arrive as planar YUV 4:2:0 bytes instead of RGB images.
    """

    def __init__(self, path: str, kind: str, fps: float, quality: int | None, transparent: bool,
                 preset: str = DEFAULT_PRESET, yuv420_size=None):
        import imageio.v2 as imageio

        self.kind = kind
        self._raw = None
        self._final = path
        remove_stale_temporaries([path])
        handle, path = open_temporary(path, kind)
        handle.close()
        self._temporary = path
        try:
            self._open(imageio, path, kind, fps, quality, transparent, preset, yuv420_size)
        except BaseException:
            remove_quietly(self._temporary)
            raise
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
        self._pending = deque()
        self._started = False

    def _open(self, imageio, path, kind, fps, quality, transparent, preset, yuv420_size):
        if kind == "mp4" and yuv420_size is not None:
            # Frames arrive as planar YUV 4:2:0 bytes converted on the GPU: half the bytes of
            # RGB through the pipe, and no colour conversion in ffmpeg.
            import imageio_ffmpeg

            self._raw = imageio_ffmpeg.write_frames(
                path, tuple(yuv420_size), pix_fmt_in="yuv420p", pix_fmt_out="yuv420p", fps=fps, codec="libx264",
                quality=quality if quality is not None else DEFAULT_QUALITY, macro_block_size=1,
                ffmpeg_log_level="error", output_params=["-preset", preset],
            )
            self._raw.send(None)  # starts ffmpeg, from the main thread (see write)
            self._writer = None
        elif kind == "mp4":
            self._writer = imageio.get_writer(
                path,
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                quality=quality if quality is not None else DEFAULT_QUALITY,
                pixelformat="yuv420p",
                # Sizes are made even here (yuv420p needs it); imageio would rescale instead.
                macro_block_size=1,
                ffmpeg_log_level="error",
                output_params=["-preset", preset],
            )
        else:
            # GIF keeps time in 1/100 s; disposal 2 clears each frame so that a transparent
            # background does not show the previous frame through.
            options = {"disposal": 2} if transparent else {}
            self._writer = imageio.get_writer(path, format="GIF", mode="I", duration=1000.0 / fps, loop=0, **options)

    def write(self, index: int, image: np.ndarray):
        """Append frame ``index`` (an RGB(A) image, or YUV 4:2:0 bytes for a yuv420 MP4)."""
        if self._raw is not None:
            append = self._raw.send
        else:
            append = self._writer.append_data
            if self.kind == "mp4":
                image = _pad_to_even(image)
        if not self._started and self._raw is None:
            # The first frame starts ffmpeg: fork from the main thread (a fork from a worker
            # thread with preexec_fn breaks the child's threading state).
            self._writer.append_data(image)
            self._started = True
            return
        while len(self._pending) >= 2:
            self._pending.popleft().result()
        self._pending.append(self._pool.submit(append, image))

    def close(self, discard: bool = False):
        """Finish the file and give it its final name, or with ``discard`` remove it."""
        done = False
        try:
            try:
                while self._pending:
                    self._pending.popleft().result()
            finally:
                self._pool.shutdown(wait=True)
                if self._raw is not None:
                    self._raw.close()
                else:
                    self._writer.close()
            if not discard:
                os.replace(self._temporary, self._final)
                done = True
        finally:
            if not done:
                remove_quietly(self._temporary)


def _pad_to_even(image: np.ndarray) -> np.ndarray:
    # H.264 in yuv420p needs even sizes: repeat the last row / column, invisible in the video.
    height, width = image.shape[:2]
    pad_rows, pad_cols = height % 2, width % 2
    if not (pad_rows or pad_cols):
        return image
    return np.pad(image, ((0, pad_rows), (0, pad_cols), (0, 0)), mode="edge")
