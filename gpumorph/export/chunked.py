"""Chunked parallel MP4 encoding: the frames, in order from the render loop, are cut into
segments of consecutive frames; each segment is encoded by its own ffmpeg process (x264 or
NVENC, the settings of a one-process MP4), at most ``jobs`` of them at once, and the segments
are then joined without re-encoding (ffmpeg's concat demuxer, ``-c copy``) into one MP4,
written atomically like every other output.

Segments: ``ceil(frames / jobs)`` consecutive frames each (the last one may be shorter), fewer
where ``jobs`` segments of frames would not fit in ``memory`` bytes (CHUNK_MEMORY_BYTES,
2 GiB: 120 frames of 4K YUV 4:2:0 fit). Each segment is a stream of its own, so it starts with
a keyframe (IDR): the file is slightly larger than a one-process encode. A segment's frames
wait in its own queue for its encoder, so at most ``jobs`` segments of frames are held in
memory; the render loop waits only when all ``jobs`` encoders are busy, and then for the
oldest to finish. The concat list gives every segment its exact duration, so frame k of the
joined video is shown at k / fps.

An encoder that fails, a discarded video (a failed or interrupted run) and any error while
joining kill the encoders that still run and remove every temporary file: segments, the list
and the joined file. A process killed outright (SIGKILL) leaves temporary files named for its
process id, which the next run writing the same video removes; its encoders end with their
input.
"""
from __future__ import annotations

import contextlib
import math
import os
import queue
import subprocess
import tempfile
import threading

import numpy as np

from gpumorph.errors import RenderError, UsageError
from gpumorph.export.encoders import encoder_command, ffmpeg_executable, require_encoder
from gpumorph.export.files import mark_written, open_temporary, remove_quietly, remove_stale_temporaries
from gpumorph.export.mp4boxes import avc_configuration
from gpumorph.export.video import DEFAULT_PRESET, DEFAULT_QUALITY, VideoWriter, check_fps
from gpumorph.signals import held_signals

__all__ = ["CHUNK_MEMORY_BYTES", "ChunkedVideoWriter", "auto_jobs", "encode_settings", "open_video_writer",
           "segment_bounds", "segment_length", "usable_cores"]

CHUNK_MEMORY_BYTES = 2 * 2**30


def usable_cores() -> int:
    """The CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def auto_jobs() -> int:
    """``--encode-jobs auto``: half the usable cores, 1 to 16 (8 on 16 cores; 1, a single
    encoder, on 2 or 3 cores), so that each encoder has two threads."""
    return max(1, min(16, usable_cores() // 2))


def segment_length(frames: int, jobs: int, frame_bytes: int, memory: int = CHUNK_MEMORY_BYTES) -> int:
    """Frames per segment: ``ceil(frames / jobs)``, fewer where ``jobs`` segments of
    ``frame_bytes`` frames would need more than ``memory`` bytes (at least 1); one segment of
    every frame for one job."""
    frames = max(1, int(frames))
    if jobs <= 1:
        return frames
    return max(1, min(math.ceil(frames / jobs), int(memory) // (int(jobs) * max(1, int(frame_bytes)))))


def segment_bounds(frames: int, length: int) -> list[tuple[int, int]]:
    """(first, end) frame positions of each segment, ``length`` frames each, the last shorter."""
    return [(start, min(start + length, frames)) for start in range(0, frames, length)]


def encode_settings(output, encode_jobs=1, encoder: str = "x264") -> dict:
    """{"encode_jobs", "encoder"} checked (UsageError): jobs a whole number >= 1 or "auto"
    (:func:`auto_jobs`); more than one job or NVENC only for an MP4; NVENC only where it works."""
    from gpumorph.export.frames import output_kind

    kind = output_kind(output)
    if encode_jobs == "auto":
        jobs = auto_jobs() if kind == "mp4" else 1
    else:
        if isinstance(encode_jobs, bool) or not isinstance(encode_jobs, (int, np.integer)) or encode_jobs < 1:
            raise UsageError(f"encode jobs {encode_jobs!r} must be a whole number of at least 1, or auto")
        jobs = int(encode_jobs)
    if kind != "mp4" and (jobs != 1 or encoder != "x264"):
        what = f"{jobs} encode jobs" if jobs != 1 else f"encoder {encoder}"
        raise UsageError(f"{what}: chunked and NVENC encoding write MP4s only, not {kind.upper()} output")
    return {"encode_jobs": jobs, "encoder": require_encoder(encoder)}


def open_video_writer(output, kind: str, settings: dict, frames: int, yuv420_size=None):
    """The writer of a video of ``frames`` frames with these settings: today's one-process
    :class:`VideoWriter` for one x264 job (and GIFs), else a :class:`ChunkedVideoWriter`."""
    jobs, encoder = settings.get("encode_jobs", 1), settings.get("encoder", "x264")
    preset = settings.get("preset", DEFAULT_PRESET)
    if kind != "mp4" or (jobs == 1 and encoder == "x264"):
        return VideoWriter(output, kind, settings["fps"], settings["quality"],
                           transparent=settings["background"] is None, preset=preset, yuv420_size=yuv420_size)
    return ChunkedVideoWriter(output, settings["fps"], settings["quality"], frames=frames, jobs=jobs, preset=preset,
                              encoder=encoder, yuv420_size=yuv420_size)


class _Segment:
    """One segment's frames, encoder process, feeder thread and outcome."""

    def __init__(self, start: int, end: int, path: str, capacity: int):
        self.start, self.end, self.path = start, end, path
        self.frames = queue.Queue(maxsize=capacity)
        self.process = self.thread = self.error = self.code = None
        self.log = tempfile.TemporaryFile()

    def message(self) -> str:
        """The last line its ffmpeg wrote to stderr ('' for none)."""
        return _last_line(self.log)


class ChunkedVideoWriter:
    """An MP4 of ``frames`` frames encoded in segments by up to ``jobs`` ffmpeg processes at
    once and joined without re-encoding (see the module); the face of :class:`VideoWriter`:
    ``write(index, image)`` in order, ``close()`` or ``close(discard=True)``.

    Frames are RGB(A) images (padded to even sizes), or with ``yuv420_size`` = (width, height)
    planar YUV 4:2:0 bytes. ``threads``: x264 threads per process (None: the usable cores
    shared among the jobs). ``memory``: the most bytes of frames held (see segment_length).
    """

    kind = "mp4"

    def __init__(self, path, fps: float, quality: int | None, *, frames: int, jobs: int,
                 preset: str = DEFAULT_PRESET, encoder: str = "x264", yuv420_size=None, threads: int | None = None,
                 memory: int = CHUNK_MEMORY_BYTES):
        if int(frames) < 1:
            raise UsageError(f"a video needs at least one frame, got {frames}")
        self._final = os.fspath(path)
        self._fps = check_fps("mp4", fps)
        self._quality = quality if quality is not None else DEFAULT_QUALITY
        self._preset, self._encoder = preset, encoder
        self._count, self._jobs = int(frames), max(1, int(jobs))
        self._threads = threads if threads is not None else max(1, usable_cores() // self._jobs)
        self._memory = memory
        self._slots = threading.BoundedSemaphore(self._jobs)
        self._segments: list[_Segment] = []
        self._bounds = None
        self._size = self._format = None
        self._written = 0
        self._temporaries: list[str] = []
        remove_stale_temporaries([self._final])
        if yuv420_size is not None:
            width, height = (int(v) for v in yuv420_size)
            self._plan((width, height), "yuv420p", (3 * width * height) // 2)

    @property
    def segments(self) -> list[tuple[int, int]]:
        """(first, end) frame positions of the segments (known once the frame size is)."""
        return list(self._bounds or [])

    def _plan(self, size, pixel_format: str, frame_bytes: int) -> None:
        self._size, self._format, self._frame_bytes = size, pixel_format, frame_bytes
        length = segment_length(self._count, self._jobs, frame_bytes, self._memory)
        self._bounds = segment_bounds(self._count, length)

    def write(self, index: int, image: np.ndarray) -> None:
        """Append the next frame (``index`` is its frame number, for messages)."""
        image = self._frame(index, image)
        if self._written >= self._count:
            raise RenderError(f"writing {self._final}: more than the {self._count} frames it was opened for")
        position = self._written
        if not self._segments or position == self._segments[-1].end:
            self._start_segment(*self._bounds[len(self._segments)])
        for started in self._segments:  # a failed encoder stops the run at once
            self._check(started)
        segment = self._segments[-1]
        self._put(segment, image)
        self._written += 1
        if self._written == segment.end:
            self._put_end(segment)

    def _frame(self, index, image):
        image = np.asarray(image)
        if self._format == "yuv420p":
            if image.size != self._frame_bytes:
                raise RenderError(f"writing {self._final}: frame {index} has {image.size} bytes, not the "
                                  f"{self._frame_bytes} of a {self._size[0]}x{self._size[1]} YUV 4:2:0 frame")
            return np.ascontiguousarray(image)
        image = np.ascontiguousarray(_pad_to_even(image))
        height, width, channels = image.shape
        if self._size is None:
            self._plan((width, height), "rgba" if channels == 4 else "rgb24", image.nbytes)
        elif (width, height) != self._size or image.nbytes != self._frame_bytes:
            raise RenderError(f"writing {self._final}: frame {index} is {width}x{height}x{channels}, unlike the first")
        return image

    def _start_segment(self, start: int, end: int) -> None:
        # Waits for one of the jobs to be free: the only wait of the render loop here.
        self._slots.acquire()
        try:
            handle, path = open_temporary(self._final, "mp4")  # with one segment, it is the video
            self._temporaries.append(path)  # first: a signal raised once close returns must not leave it
            handle.close()
            capacity = end - start if self._jobs > 1 else 2
            segment = _Segment(start, end, path, capacity)
            self._segments.append(segment)
            command = encoder_command(path, self._size, self._format, self._fps, self._quality, self._preset,
                                      self._encoder, self._threads if self._encoder == "x264" else None)
            # a session of its own: a Ctrl-C at the terminal reaches us, and we stop the encoders;
            # an interruption waits until it is ours to stop (raised inside Popen, after the
            # fork, it left ffmpeg running, to write the segment after its removal)
            with held_signals():
                segment.process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                                   stderr=segment.log, start_new_session=True)
        except OSError as error:
            self._slots.release()
            raise RenderError(f"writing {self._final}: cannot start ffmpeg: {error.strerror or error}") from None
        except BaseException:
            self._slots.release()
            raise
        segment.thread = threading.Thread(target=self._feed, args=(segment,), daemon=True,
                                          name=f"gpumorph-encode-{start}")
        segment.thread.start()

    def _feed(self, segment: _Segment) -> None:
        """The feeder thread: a segment's frames into its encoder, then its exit status."""
        try:
            while True:
                frame = segment.frames.get()
                if frame is None:
                    break
                if segment.error is None:
                    try:
                        segment.process.stdin.write(memoryview(frame).cast("B"))
                    except (OSError, ValueError) as error:  # ffmpeg is gone: its log says why
                        segment.error = error
            with contextlib.suppress(OSError, ValueError):
                segment.process.stdin.close()
            segment.code = segment.process.wait()
        except BaseException as error:  # noqa: BLE001 - reported by the main thread
            segment.error = segment.error or error
        finally:
            self._slots.release()

    def _put_end(self, segment: _Segment) -> None:
        self._put(segment, None)

    def _put(self, segment: _Segment, item) -> None:
        """Queue ``item`` (a frame, or None: the end) for ``segment``'s feeder, checking its
        encoder while the queue is full."""
        while True:
            try:
                with held_signals():  # the queue's locks: an interruption waits for them
                    segment.frames.put(item, timeout=0.5)
                return
            except queue.Full:
                self._check(segment)

    def _check(self, segment: _Segment) -> None:
        if segment.error is not None or (segment.thread is not None and not segment.thread.is_alive()
                                         and segment.code is None):
            raise self._failure(segment)
        if segment.code not in (None, 0):
            raise self._failure(segment)

    def _failure(self, segment: _Segment) -> RenderError:
        last = segment.end - 1
        frames = f"frames {segment.start}-{last}" if last > segment.start else f"frame {segment.start}"
        message = segment.message()
        if segment.code not in (None, 0):
            reason = f"ffmpeg failed (exit status {segment.code})"
        elif segment.error is not None:
            reason = getattr(segment.error, "strerror", None) or str(segment.error) or type(segment.error).__name__
        else:
            reason = "its encoder stopped"
        return RenderError(f"writing {self._final}: the segment of {frames}: {reason}"
                           + (f": {message}" if message else ""))

    def close(self, discard: bool = False) -> None:
        """Wait for the encoders, join the segments and give the video its final name; or with
        ``discard`` stop at once, leaving nothing (never raising)."""
        if discard:
            self._stop()
            return
        try:
            if self._written != self._count:
                raise RenderError(f"writing {self._final}: {self._written} of its {self._count} frames arrived")
            for segment in self._segments:
                segment.thread.join()
                if segment.error is not None or segment.code != 0:
                    raise self._failure(segment)
            if len(self._segments) == 1:
                with held_signals():  # the video in place and known to be so, or neither
                    os.replace(self._segments[0].path, self._final)
                    mark_written(self._final)
            else:
                self._join()
        except OSError as error:
            self._stop()
            raise RenderError(f"writing {self._final}: {error.strerror or error}") from None
        except BaseException:
            self._stop()
            raise
        self._stop()  # the segments and the list: nothing of them stays

    def _join(self) -> None:
        # a join without re-encoding plays only if every segment has the same decoder
        # configuration (profile, level, SPS, PPS): the same settings give it, and this checks
        configurations = [avc_configuration(segment.path) for segment in self._segments]
        if len(set(configurations)) > 1:
            first = next(i for i, c in enumerate(configurations) if c != configurations[0])
            segment = self._segments[first]
            raise RenderError(f"writing {self._final}: the segment of frames {segment.start}-{segment.end - 1} was "
                              f"encoded with other H.264 parameters than the first, so the segments cannot be "
                              f"joined without re-encoding; use --encode-jobs 1")
        handle, listing = open_temporary(self._final)
        self._temporaries.append(listing)
        with handle:
            handle.write(b"ffconcat version 1.0\n")
            for segment in self._segments:
                # exact durations: segment i starts at frame start / fps (rounded to the microsecond)
                duration = round(segment.end / self._fps * 1e6) - round(segment.start / self._fps * 1e6)
                name = os.path.basename(segment.path).replace("'", "'\\''")
                handle.write(f"file '{name}'\nduration {duration}us\n".encode())
        out_handle, joined = open_temporary(self._final, "mp4")
        self._temporaries.append(joined)
        out_handle.close()
        with tempfile.TemporaryFile() as log:
            command = [ffmpeg_executable(), "-y", "-v", "error", "-f", "concat", "-safe", "0", "-i", listing,
                       "-map", "0:v", "-c", "copy", joined]
            process = None
            try:
                with held_signals():  # as for the segments' encoders: ffmpeg is ours to stop first
                    process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                               stderr=log, start_new_session=True)
                code = process.wait()
            finally:
                if process is not None and process.poll() is None:
                    process.kill()
                    process.wait()
            if code != 0:
                message = _last_line(log)
                raise RenderError(f"writing {self._final}: joining its {len(self._segments)} segments failed "
                                  f"(ffmpeg exit status {code})" + (f": {message}" if message else ""))
        with held_signals():
            os.replace(joined, self._final)
            mark_written(self._final)

    def _stop(self) -> None:
        """Kill the encoders that still run, end the feeder threads, remove the temporaries."""
        for segment in self._segments:
            process = segment.process
            if process is not None and process.poll() is None:
                with contextlib.suppress(OSError):
                    process.kill()
        for segment in self._segments:
            if segment.thread is not None and segment.thread.is_alive():
                with contextlib.suppress(queue.Empty):
                    while True:
                        segment.frames.get_nowait()
                with contextlib.suppress(queue.Full):
                    segment.frames.put_nowait(None)
                segment.thread.join()
            if segment.process is not None:
                with contextlib.suppress(Exception):
                    segment.process.wait()
            segment.log.close()
        self._segments = []
        for path in self._temporaries:
            remove_quietly(path)
        self._temporaries = []


def _last_line(log) -> str:
    log.seek(0)
    lines = [line.strip() for line in log.read().decode(errors="replace").splitlines() if line.strip()]
    return lines[-1] if lines else ""


def _pad_to_even(image: np.ndarray) -> np.ndarray:
    # H.264 in yuv420p needs even sizes: the last row / column repeated, as VideoWriter does.
    height, width = image.shape[:2]
    if not (height % 2 or width % 2):
        return image
    return np.pad(image, ((0, height % 2), (0, width % 2), (0, 0)), mode="edge")
