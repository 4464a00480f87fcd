"""Video outputs: MP4 (H.264 through imageio-ffmpeg) and looping GIF (Pillow), fed from one
thread and written atomically like PNG frames. An encoder that fails (a full disk, ffmpeg
exiting with an error) is a RenderError of one line that says why; a discarded video stops its
encoder at once."""
from __future__ import annotations

import concurrent.futures
import contextlib
import logging
import os
import sys
import tempfile
import warnings
from collections import deque

import numpy as np

from gpumorph.errors import RenderError, UsageError
from gpumorph.export.encoders import crf_of
from gpumorph.export.files import mark_written, open_temporary, remove_quietly, remove_stale_temporaries
from gpumorph.signals import held_signals, result_of

__all__ = ["DEFAULT_PRESET", "DEFAULT_QUALITY", "FPS_RANGES", "PRESETS", "VideoWriter", "check_fps"]

DEFAULT_QUALITY = 8
PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow")
DEFAULT_PRESET = "medium"  # x264's own default
# The frame rates a video can hold, (lowest, highest): a GIF's frame delay is a whole number of
# 1/100 s from 1 to 65535; MP4 rates beyond these make ffmpeg fail or write no frames.
FPS_RANGES = {"mp4": (0.001, 1000.0), "gif": (100.0 / 65535, 100.0)}


def check_fps(kind: str, fps) -> float:
    """``fps`` as a float, checked: finite and > 0, and for a video kind within FPS_RANGES."""
    fps = float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise UsageError(f"fps {fps:g} must be a finite number > 0")
    if kind in FPS_RANGES:
        lowest, highest = FPS_RANGES[kind]
        if not lowest <= fps <= highest:
            why = " (its frame delays are whole 1/100 s, at most 655.35 s)" if kind == "gif" else ""
            article = "a" if kind == "gif" else "an"
            raise UsageError(f"fps {fps:g} is outside {lowest:.4g}-{highest:g}, the frame rates "
                             f"{article} {kind.upper()} can hold{why}")
    return fps


@contextlib.contextmanager
def _stderr_into(log):
    """While inside, file descriptor 2 is ``log``'s: the ffmpeg started here writes its errors
    there, to be part of our one-line failure instead of lines of their own on stderr."""
    try:
        saved = os.dup(2)
    except OSError:  # no stderr: nothing to keep apart
        yield
        return
    sys.stderr.flush()
    os.dup2(log.fileno(), 2)
    try:
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


class VideoWriter:
    """MP4 (H.264, yuv420p, through imageio-ffmpeg) or looping GIF (Pillow), fed from one thread.

    Written atomically, like PNG frames: into a temporary file beside ``path``, renamed to it
    by ``close()``; ``close(discard=True)`` (a failed or interrupted run) stops the encoder and
    removes the file instead, so a video under its final name is always complete and an older
    one survives a failed run. Failures to write are RenderErrors naming the video.
    kind: "mp4" or "gif"; quality: MP4 quality 0-10 (None: DEFAULT_QUALITY); transparent: a GIF
    that clears each frame; preset: x264's speed/size trade; yuv420_size: (width, height) when
    MP4 frames arrive as planar YUV 4:2:0 bytes instead of RGB images.
    """

    def __init__(self, path: str, kind: str, fps: float, quality: int | None, transparent: bool,
                 preset: str = DEFAULT_PRESET, yuv420_size=None):
        self.kind = kind
        self._final = os.fspath(path)
        self._fps = check_fps(kind, fps)
        self._quality = quality if quality is not None else DEFAULT_QUALITY
        self._transparent = bool(transparent)
        self._preset = preset
        self._yuv420 = kind == "mp4" and yuv420_size is not None
        self._frames = []  # a GIF's frames (Pillow writes a GIF whole)
        self._encoder = self._process = None  # MP4: imageio-ffmpeg's generator and its ffmpeg
        self._log = None
        self._temporary = None
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
        self._pending = deque()
        try:
            remove_stale_temporaries([self._final])
            handle, self._temporary = open_temporary(self._final, kind)
            handle.close()
            if self._yuv420:
                # Frames arrive as planar YUV 4:2:0 bytes converted on the GPU: half the bytes of
                # RGB through the pipe, and no colour conversion in ffmpeg.
                self._start_encoder(tuple(yuv420_size), "yuv420p")
        except BaseException as error:
            self._stop()
            if isinstance(error, OSError):
                raise self._failure(error) from None
            raise

    def _start_encoder(self, size, pixel_format: str) -> None:
        # From the main thread: a fork from a worker thread with preexec_fn breaks the child's
        # threading state.
        import imageio_ffmpeg

        self._log = tempfile.TemporaryFile()
        self._encoder = imageio_ffmpeg.write_frames(
            self._temporary, size, pix_fmt_in=pixel_format, pix_fmt_out="yuv420p", fps=self._fps, codec="libx264",
            # crf by our own map (crf_of): imageio-ffmpeg's quality refuses 0, which the chunked
            # route and the documented range 0-10 allow
            quality=None, macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-crf", str(crf_of(self._quality)), "-preset", self._preset],
        )
        # An interruption waits until ffmpeg has started and is ours to stop: raised inside
        # subprocess.Popen after the fork, it left ffmpeg running, unknown to _stop, to write the
        # temporary file again after its removal; raised in the at-fork callbacks that Popen
        # runs (logging has some), Python printed it and dropped it.
        with held_signals():
            with _stderr_into(self._log):
                self._encoder.send(None)  # starts ffmpeg
            # imageio-ffmpeg keeps its process in the generator: we need it to check ffmpeg's
            # exit status (imageio-ffmpeg does not) and to stop it when a video is discarded.
            frame = getattr(self._encoder, "gi_frame", None)
            self._process = frame.f_locals.get("p") if frame is not None else None

    def write(self, index: int, image: np.ndarray):
        """Append frame ``index`` (an RGB(A) image, or YUV 4:2:0 bytes for a yuv420 MP4)."""
        try:
            if self.kind == "gif":
                from PIL import Image

                self._frames.append(Image.fromarray(image))
                return
            if not self._yuv420:
                image = np.ascontiguousarray(_pad_to_even(image))
                if self._encoder is None:
                    self._start_encoder((image.shape[1], image.shape[0]), "rgba" if image.shape[2] == 4 else "rgb24")
            while len(self._pending) >= 2:
                result_of(self._pending.popleft())
            with held_signals():  # the pool's locks: an interruption waits for them
                self._pending.append(self._pool.submit(self._encoder.send, image))
        except OSError as error:
            raise self._failure(error) from None

    def close(self, discard: bool = False):
        """Finish the file and give it its final name, or with ``discard`` stop the encoder and
        remove the file (never raising: the run's own error is the one to report)."""
        if discard:
            self._stop()
            return
        try:
            while self._pending:
                result_of(self._pending.popleft())
            with held_signals():
                self._pool.shutdown(wait=True)
            self._finish()
            with held_signals():  # the video in place and known to be so, or neither
                os.replace(self._temporary, self._final)
                mark_written(self._final)
        except OSError as error:
            self._stop()
            raise self._failure(error) from None
        except BaseException:
            self._stop()
            raise
        self._close_log()

    def _finish(self) -> None:
        if self.kind == "gif":
            if not self._frames:
                raise RenderError(f"writing {self._final}: no frames")
            first, *rest = self._frames
            # GIF keeps time in 1/100 s; disposal 2 clears each frame so that a transparent
            # background does not show the previous frame through.
            options = {"format": "GIF", "duration": 1000.0 / self._fps, "loop": 0}
            if self._transparent:
                options["disposal"] = 2
            if rest:
                options.update(save_all=True, append_images=rest)
            with open(self._temporary, "wb") as handle:
                first.save(handle, **options)
            self._frames = []
            return
        if self._encoder is None:
            raise RenderError(f"writing {self._final}: no frames")
        self._encoder.close()  # ffmpeg gets the end of its input, finishes the file and exits
        self._encoder = None
        code = self._process.wait() if self._process is not None else 0
        message = self._encoder_message()
        if code != 0:
            raise RenderError(f"writing {self._final}: ffmpeg failed (exit status {code})"
                              + (f": {message}" if message else ""))
        if message:
            warnings.warn(f"ffmpeg: {message}", RuntimeWarning, stacklevel=3)

    def _stop(self) -> None:
        """Stop at once: ffmpeg killed (nothing of it stays behind), the frames dropped, the
        temporary file removed."""
        process = self._process
        if process is not None and process.poll() is None:
            with contextlib.suppress(OSError):
                process.kill()
        for future in self._pending:
            future.cancel()
        for future in self._pending:  # a send in progress fails once ffmpeg is gone
            with contextlib.suppress(Exception):
                future.result()
        self._pending.clear()
        self._pool.shutdown(wait=True)
        if self._encoder is not None:
            # imageio-ffmpeg logs "No frames have been written; the written video is invalid."
            # when its writer closes before a frame: true, and the reason to discard it, but a
            # second line beside the run's own error (and no JSON line in a JSON log).
            with contextlib.suppress(Exception), _quiet_logger("imageio_ffmpeg"):
                self._encoder.close()
            self._encoder = None
        if process is not None:
            with contextlib.suppress(Exception):
                process.wait()
        self._frames = []
        if self._temporary is not None:
            remove_quietly(self._temporary)
        self._close_log()

    def _close_log(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None

    def _encoder_message(self) -> str:
        """The last line ffmpeg wrote to its stderr ('' for none)."""
        if self._log is None:
            return ""
        self._log.seek(0)
        lines = [line.strip() for line in self._log.read().decode(errors="replace").splitlines() if line.strip()]
        return lines[-1] if lines else ""

    def _failure(self, error: OSError) -> RenderError:
        """The one-line RenderError of a failure to write the video."""
        # imageio-ffmpeg raises OSError(text) with ffmpeg's command when its pipe breaks: ffmpeg's
        # own last line says why.
        reason = error.strerror or (str(error).strip().splitlines() or [type(error).__name__])[0]
        message = self._encoder_message()
        if message and message not in reason:
            reason = f"{reason} (ffmpeg: {message})"
        return RenderError(f"writing {self._final}: {reason}")


def _pad_to_even(image: np.ndarray) -> np.ndarray:
    # H.264 in yuv420p needs even sizes: repeat the last row / column, invisible in the video.
    height, width = image.shape[:2]
    pad_rows, pad_cols = height % 2, width % 2
    if not (pad_rows or pad_cols):
        return image
    return np.pad(image, ((0, pad_rows), (0, pad_cols), (0, 0)), mode="edge")


@contextlib.contextmanager
def _quiet_logger(name: str):
    """While inside, the logger ``name`` drops its records."""
    logger = logging.getLogger(name)
    before, logger.disabled = logger.disabled, True
    try:
        yield
    finally:
        logger.disabled = before
