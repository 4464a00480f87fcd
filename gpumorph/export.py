"""Animation export: frame times, output paths with ``####``, atomic PNG frames, MP4 and GIF.

``render_animation(morph, "frames/frame_####.png", count=120)`` renders frame k of N at
``t = ease(k / (N - 1))`` and writes it; the view fits the union of every frame's bounding box,
so the animation does not jitter. Encoding, not drawing, bounds the speed of export: PNG frames
are encoded in a few threads while the next frame renders, and video frames go to ffmpeg from a
background thread.

PNG sequences are safe to interrupt and re-run, which is what render farms do: a frame is
written to a temporary file in its folder and renamed into place, so a frame file that exists is
complete; frames that exist are skipped unless ``overwrite``; temporary files of processes that
died (SIGKILL) are removed by the next run that renders those frames.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import json
import os
import re
import signal
import socket
import struct
import sys
import tempfile
import threading
import time
import zlib
from collections import deque

import numpy as np

from gpumorph.errors import RenderError, UsageError
from gpumorph.render import (
    BACKENDS,
    COLORMAPS,
    DEFAULT_BACKGROUND,
    Renderer,
    check_view,
    create_context,
    fit_view,
    as_color,
    as_size,
)

__all__ = [
    "EASES",
    "LOG_FORMATS",
    "Interrupted",
    "add_render_arguments",
    "encode_png",
    "frame_cache_bytes",
    "format_frames",
    "frame_path",
    "frame_times",
    "is_complete",
    "output_kind",
    "parse_frames",
    "plan_frames",
    "remove_stale_temporaries",
    "render_animation",
    "render_items",
    "run_dry_run",
    "run_render",
    "stop_on_signals",
    "summary_line",
    "write_png",
]

EASES = ("linear", "smoothstep")
LOG_FORMATS = ("human", "json")
OUTPUT_KINDS = {".png": "png", ".mp4": "mp4", ".gif": "gif"}
DEFAULT_QUALITY = 8
PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow")
DEFAULT_PRESET = "medium"  # x264's own default
# Frames of all N vertex sets are kept between the bounds pass and the render pass up to this
# many bytes; beyond it they are computed a second time.
FRAME_CACHE_BYTES = 256 * 2**20
_HASH_RUN = re.compile(r"#+")
_FRAME_PART = re.compile(r"([0-9]+)(?:\s*(?:-|\.\.)\s*([0-9]+)(?:\s*:\s*([0-9]+))?)?")
_FRAMES_FORMS = "a frame (7), a range (0-59 or 0..59, inclusive) or a range with a step (0-59:10)"
# mkstemp makes 0600 files; frames get the mode that open() would give them.
_UMASK = os.umask(0)
os.umask(_UMASK)


# ---------------------------------------------------------------------------------------------
# Times, frame specs and paths


def frame_times(count: int, ease: str = "linear") -> np.ndarray:
    """(count,) float64: frame k of N at s = k / (N - 1) (0 for a single frame), eased.

    ``smoothstep`` is 3 s^2 - 2 s^3: the morph starts and ends at rest.
    """
    count = int(count)
    if count < 1:
        raise UsageError(f"count {count} must be at least 1")
    if ease not in EASES:
        raise UsageError(f"ease {ease!r} is not one of {', '.join(EASES)}")
    s = np.linspace(0.0, 1.0, count) if count > 1 else np.zeros(1)
    if ease == "smoothstep":
        s = s * s * (3.0 - 2.0 * s)
    return s


def output_kind(output) -> str:
    """``"png"`` (a frame sequence), ``"mp4"`` or ``"gif"``, from the output's extension."""
    extension = os.path.splitext(os.fspath(output))[1].lower()
    if extension not in OUTPUT_KINDS:
        raise UsageError(f"output {os.fspath(output)!r} must end in .png (frames), .mp4 or .gif")
    return OUTPUT_KINDS[extension]


def _frame_template(output, count: int) -> str:
    output = os.fspath(output)
    if _HASH_RUN.search(output):
        return output
    stem, extension = os.path.splitext(output)
    return f"{stem}_{'#' * max(4, len(str(count - 1)))}{extension}"


def frame_path(template, index: int, count: int | None = None) -> str:
    """The path of frame ``index``: each run of ``#`` becomes the zero-padded number.

    ``frame_path("frames/frame_####.png", 7) == "frames/frame_0007.png"``; a ``.png`` path
    without ``#`` gets ``_####`` (wider where ``count`` needs it) before its extension.
    """
    template = _frame_template(template, count if count is not None else 1)
    return _HASH_RUN.sub(lambda match: f"{index:0{len(match.group(0))}d}", template)


def parse_frames(text, count: int) -> list[int]:
    """A frame spec -> the sorted, distinct frame indices it names, each in [0, count).

    text: comma-separated parts, each a frame ``7``, an inclusive range ``0-59`` or ``0..59``,
    or an inclusive range with a step ``0-59:10`` (0, 10, ..., 50); e.g. ``"0-9,20..29:3,40"``.
    An iterable of indices is checked against ``count``; None means every frame.
    """
    count = int(count)
    if text is None:
        return list(range(count))
    if not isinstance(text, str):
        indices = sorted({int(index) for index in text})
        if indices and (indices[0] < 0 or indices[-1] >= count):
            raise UsageError(f"frame indices must be in 0-{count - 1} (count {count})")
        return indices
    if not text.strip():
        raise UsageError(f"frames {text!r} is empty: give {_FRAMES_FORMS}, comma-separated")
    indices = set()
    for part in text.split(","):
        part = part.strip()
        match = _FRAME_PART.fullmatch(part)
        if not match:
            raise UsageError(f"frames {text!r}: {part!r} is not {_FRAMES_FORMS}")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) is not None else first
        step = int(match.group(3)) if match.group(3) is not None else 1
        if step < 1:
            raise UsageError(f"frame range {part!r}: the step must be at least 1")
        if last < first:
            raise UsageError(f"frame range {part!r} runs backwards")
        if last >= count:
            raise UsageError(f"frame {last} in {part!r} is past the last frame, {count - 1} (count {count})")
        indices.update(range(first, last + 1, step))
    return sorted(indices)


def format_frames(indices) -> str:
    """Frame indices -> the shortest spec of single frames and ranges: [0, 1, 2, 5] -> "0-2,5"."""
    indices = sorted({int(index) for index in indices})
    parts = []
    start = 0
    for position in range(1, len(indices) + 1):
        if position == len(indices) or indices[position] != indices[position - 1] + 1:
            first, last = indices[start], indices[position - 1]
            parts.append(str(first) if first == last else f"{first}-{last}")
            start = position
    return ",".join(parts)


def is_complete(path) -> bool:
    """A frame file that exists is complete (frames are renamed into place when written)."""
    try:
        return os.path.isfile(path) and os.path.getsize(path) > 0
    except OSError:
        return False


def plan_frames(output, count: int, frames=None, *, ease: str = "linear", overwrite: bool = False) -> list[dict]:
    """What a run writes: one ``{"frame", "t", "path", "action"}`` per requested frame, in order.

    action is ``"skip"`` for a PNG frame that is already there (unless ``overwrite``), else
    ``"render"``. Video outputs (MP4, GIF) hold every frame: ``frames`` must be None, and each
    entry's path is the video. Nothing is rendered or written.
    """
    kind = output_kind(output)
    times = frame_times(count, ease)
    count = len(times)
    if kind != "png" and frames is not None:
        raise UsageError(
            f"--frames picks frames of a PNG sequence; an {kind.upper()} holds every frame: "
            "drop --frames, or write frames/frame_####.png"
        )
    indices = parse_frames(frames, count)
    template = _frame_template(output, count) if kind == "png" else os.fspath(output)
    plan = []
    for k in indices:
        path = frame_path(template, k, count) if kind == "png" else template
        skip = kind == "png" and not overwrite and is_complete(path)
        plan.append({"frame": k, "t": float(times[k]), "path": path, "action": "skip" if skip else "render"})
    return plan


def frame_record(item: dict, status: str, seconds: float = 0.0, error=None) -> dict:
    """The log entry of a finished frame: frame, t, path, seconds, skipped, status (and error)."""
    record = {
        "frame": item["frame"],
        "t": item["t"],
        "path": item["path"],
        "seconds": round(float(seconds), 6),
        "skipped": status == "skipped",
        "status": status,
    }
    if error is not None:
        record["error"] = _describe(error)
    return record


def _describe(error) -> str:
    if isinstance(error, str):
        return error
    if isinstance(error, OSError) and error.strerror:
        # os.replace names the temporary file first; the frame's own path is the one to show.
        target = error.filename2 if error.filename2 is not None else error.filename
        where = f": {target}" if target is not None else ""
        return f"{error.strerror}{where}"
    text = str(error) or type(error).__name__
    return text if isinstance(error, (RenderError, UsageError)) else f"{type(error).__name__}: {text}"


# ---------------------------------------------------------------------------------------------
# Writers


def _host_tag() -> str:
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname()) or "host"


def _temporary_prefix(path: str) -> str:
    # .<frame name>.<host>.<pid>.<random>.tmp: a later run can tell whose it was, and whether
    # that process still lives.
    return f".{os.path.basename(path)}.{_host_tag()}.{os.getpid()}."


_PNG_COLOR_TYPES = {1: 0, 2: 4, 3: 2, 4: 6}  # channels -> PNG colour type (grey, grey+alpha, RGB, RGBA)


def encode_png(image: np.ndarray, compress_level: int | None = None) -> bytes:
    """An 8-bit PNG of ``image`` ((h, w), (h, w, 1..4) uint8) with only the IHDR, IDAT and IEND
    chunks: the bytes depend on the pixels alone.

    Every row gets PNG's "Up" filter (the byte difference to the row above) and the filtered
    rows are deflated with zlib's run-length strategy by default: about six times faster than an
    adaptive-filter encoder at level 4 on rendered frames, for files about 5% larger, so that a
    few cores keep up with 4K frames. ``compress_level`` 0-9 uses zlib's ordinary strategy at
    that level instead (smaller and slower files).
    """
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise UsageError(f"PNG frames must be uint8, got {image.dtype}")
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3 or image.shape[2] not in _PNG_COLOR_TYPES or 0 in image.shape[:2]:
        raise UsageError(f"a PNG needs an (h, w) or (h, w, 1-4) image, got shape {image.shape}")
    height, width, channels = image.shape
    rows = np.ascontiguousarray(image).reshape(height, width * channels)
    filtered = np.empty((height, width * channels + 1), dtype=np.uint8)
    filtered[:, 0] = 2  # filter type Up
    filtered[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=filtered[1:, 1:])  # modulo 256, as PNG defines it
    if compress_level is None:
        deflate = zlib.compressobj(6, zlib.DEFLATED, 15, 8, zlib.Z_RLE)
    else:
        if not 0 <= int(compress_level) <= 9:
            raise UsageError(f"PNG compression level {compress_level} is not in 0-9")
        deflate = zlib.compressobj(int(compress_level), zlib.DEFLATED, 15, 8, zlib.Z_DEFAULT_STRATEGY)
    data = deflate.compress(filtered) + deflate.flush()

    def chunk(kind: bytes, payload: bytes) -> bytes:
        return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", zlib.crc32(kind + payload))

    header = struct.pack(">IIBBBBB", width, height, 8, _PNG_COLOR_TYPES[channels], 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", data) + chunk(b"IEND", b"")


def write_png(path, image: np.ndarray, compress_level: int | None = None) -> None:
    """Write one PNG (see :func:`encode_png`) atomically: a temporary file in the same folder,
    then ``os.replace``.

    A crash or a kill mid-write never leaves a truncated frame under the final name. The bytes
    depend only on the image (no time stamps or other metadata: IHDR, IDAT, IEND).
    """
    path = os.fspath(path)
    folder = os.path.dirname(path) or "."
    data = encode_png(image, compress_level)
    descriptor, temporary = tempfile.mkstemp(prefix=_temporary_prefix(path), suffix=".tmp", dir=folder)
    try:
        os.fchmod(descriptor, 0o666 & ~_UMASK)
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(data)
        os.replace(temporary, path)
    except BaseException:
        try:
            os.unlink(temporary)
        except OSError:
            pass
        raise


def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_temporaries(paths) -> list[str]:
    """Remove the temporary files that dead processes of this host left for these frame paths.

    A run killed with SIGKILL cannot clean up; the next run that renders the same frames does.
    Temporary files of live processes (another farm task writing the same frame) and of other
    hosts are left alone. Returns the removed paths.
    """
    wanted: dict[str, set[str]] = {}
    for path in paths:
        path = os.fspath(path)
        wanted.setdefault(os.path.dirname(path) or ".", set()).add(os.path.basename(path))
    host = _host_tag()
    removed = []
    for folder, names in wanted.items():
        try:
            entries = os.listdir(folder)
        except OSError:
            continue
        for entry in entries:
            suffix = next((end for end in (".tmp", ".tmp.mp4", ".tmp.gif") if entry.endswith(end)), None)
            if not entry.startswith(".") or suffix is None:
                continue
            parts = entry[1 : -len(suffix)].rsplit(".", 3)
            if len(parts) != 4 or parts[0] not in names or parts[1] != host or not parts[2].isdigit():
                continue
            if _process_alive(int(parts[2])):
                continue
            try:
                os.unlink(os.path.join(folder, entry))
            except OSError:
                continue
            removed.append(os.path.join(folder, entry))
    return removed


class _PngSequence:
    """PNG frames encoded and written in a few threads; each finished frame is reported in order."""

    def __init__(self, workers: int, on_done):
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=workers)
        self._pending = deque()
        self._limit = workers + 2
        self._on_done = on_done

    def write(self, item: dict, image: np.ndarray, started: float):
        # At most a few frames wait for encoding, so memory stays bounded at 8K too.
        while len(self._pending) >= self._limit:
            self._finish(*self._pending.popleft())
        self._pending.append((item, started, self._pool.submit(write_png, item["path"], image)))

    def _finish(self, item, started, future):
        try:
            future.result()
        except Exception as error:  # reported with the frame; the other frames go on
            self._on_done(frame_record(item, "failed", time.perf_counter() - started, error))
            return
        self._on_done(frame_record(item, "rendered", time.perf_counter() - started))

    def close(self, cancel: bool = False):
        """Wait for the frames being written; with ``cancel``, drop those not started yet."""
        try:
            while self._pending:
                item, started, future = self._pending.popleft()
                if cancel and future.cancel():
                    continue
                self._finish(item, started, future)
        finally:
            self._pool.shutdown(wait=True, cancel_futures=cancel)


class _Video:
    """MP4 (H.264, yuv420p, through imageio-ffmpeg) or looping GIF, fed from one thread.

    Written atomically, like PNG frames: into a temporary file beside ``path``, renamed to it
    by ``close()``; ``close(discard=True)`` (a failed or interrupted run) removes it instead, so
    a video under its final name is always complete and an older one survives a failed run.
    """

    def __init__(self, path: str, kind: str, fps: float, quality: int | None, transparent: bool,
                 preset: str = "medium", yuv420_size=None):
        import imageio.v2 as imageio

        self.kind = kind
        self._raw = None
        self._final = path
        remove_stale_temporaries([path])
        descriptor, path = tempfile.mkstemp(prefix=_temporary_prefix(path), suffix=f".tmp.{kind}",
                                            dir=os.path.dirname(path) or ".")
        os.fchmod(descriptor, 0o666 & ~_UMASK)
        os.close(descriptor)
        self._temporary = path
        try:
            self._open(imageio, path, kind, fps, quality, transparent, preset, yuv420_size)
        except BaseException:
            self._remove_temporary()
            raise
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
        self._pending = deque()
        self._started = False

    def _remove_temporary(self):
        try:
            os.unlink(self._temporary)
        except OSError:
            pass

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
                # x264's speed/size trade: ultrafast encodes a 4K frame several times faster
                output_params=["-preset", preset],
            )
        else:
            # GIF keeps time in 1/100 s; disposal 2 clears each frame so that a transparent
            # background does not show the previous frame through.
            options = {"disposal": 2} if transparent else {}
            self._writer = imageio.get_writer(path, format="GIF", mode="I", duration=1000.0 / fps, loop=0, **options)

    def write(self, index: int, image: np.ndarray):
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
                self._remove_temporary()


def _pad_to_even(image: np.ndarray) -> np.ndarray:
    # H.264 in yuv420p needs even sizes: repeat the last row / column, invisible in the video.
    height, width = image.shape[:2]
    pad_rows, pad_cols = height % 2, width % 2
    if not (pad_rows or pad_cols):
        return image
    return np.pad(image, ((0, pad_rows), (0, pad_cols), (0, 0)), mode="edge")


# ---------------------------------------------------------------------------------------------
# The main entry


def _frame_vertices(morph, t: float, on_device: bool):
    return morph.vertices_device(t) if on_device else morph.vertices(t)


def frame_sequence(morph, times, indices, on_device: bool):
    """Yield (k, V) for the frame indices `indices` (ascending) of the sequence `times`.

    A Morph solves aligned blocks of frames together (Morph.frame_sequence), so a frame's bits
    do not depend on which other frames a run renders; other morph-like objects are asked frame
    by frame. V is valid until the next item.
    """
    if hasattr(morph, "frame_sequence"):
        for k, V in morph.frame_sequence(times, indices):
            yield k, (V if on_device else V.numpy())
        return
    for k in indices:
        yield k, _frame_vertices(morph, float(times[k]), on_device)


def _keep(V, on_device: bool):
    """A copy of a frame's vertices that outlives the solver's reused buffers."""
    if on_device:
        import warp as wp

        return wp.clone(V)
    return np.array(V, copy=True)


def _items_with_vertices(morph, items, times, cache, on_device: bool):
    """(item, V or the error of its solve) for each item, in order: cached frames first-hand,
    the others from one `frame_sequence` over their indices (items come in ascending frames)."""
    if times is None:  # no sequence given: frame by frame
        for item in items:
            k = item["frame"]
            try:
                yield item, cache.pop(k) if k in cache else _frame_vertices(morph, float(item["t"]), on_device)
            except UsageError:
                raise
            except Exception as error:
                yield item, error
        return
    needed = sorted(item["frame"] for item in items if item["frame"] not in cache)
    sequence = frame_sequence(morph, times, needed, on_device)
    for item in items:
        k = item["frame"]
        if k in cache:
            yield item, cache.pop(k)
            continue
        try:
            got, V = next(sequence)
        except UsageError:
            raise
        except Exception as error:  # a failed solve fails this frame; later ones start anew
            sequence = frame_sequence(morph, times, [j for j in needed if j > k], on_device)
            yield item, error
            continue
        if got != k:
            raise RuntimeError(f"frame order: expected {k}, solved {got}")
        yield item, V


def _vertex_bounds(V, on_device: bool) -> tuple[float, float, float, float]:
    if on_device:
        import warp as wp

        from gpumorph.kernels import interop

        bounds = wp.array([np.inf, -np.inf, np.inf, -np.inf], dtype=wp.float64, device=V.device)
        if V.shape[0]:
            wp.launch(interop.vec2d_bounds, dim=V.shape[0], inputs=[V], outputs=[bounds], device=V.device)
        return tuple(float(v) for v in bounds.numpy())
    V = np.asarray(V)
    if len(V) == 0:
        return (np.inf, -np.inf, np.inf, -np.inf)
    lo, hi = V.min(axis=0), V.max(axis=0)
    return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


def renders_on_device(morph) -> bool:
    """True where frames go from the morph's CUDA arrays to OpenGL without a host copy."""
    return str(getattr(morph, "device", "cpu")).startswith("cuda") and hasattr(morph, "vertices_device")


def union_bounds(boxes) -> tuple[float, float, float, float]:
    """The smallest (x0, x1, y0, y1) holding every box; (inf, -inf, inf, -inf) for none."""
    box = [np.inf, -np.inf, np.inf, -np.inf]
    for x0, x1, y0, y1 in boxes:
        box = [min(box[0], x0), max(box[1], x1), min(box[2], y0), max(box[3], y1)]
    return tuple(box)


def frame_cache_bytes(morph) -> int:
    """How many bytes of solved frames an export may keep from its view-fitting pass: 256 MiB
    of host memory, or on a GPU a quarter of its free memory (at most 16 GiB), where a frame
    of a million triangles takes 8 MB and solving it again costs more than keeping it."""
    if renders_on_device(morph):
        import warp as wp

        free = int(getattr(wp.get_device(morph.device), "free_memory", 0) or 0)
        return max(FRAME_CACHE_BYTES, min(free // 4, 16 * 2**30))
    return FRAME_CACHE_BYTES


def frame_bounds(morph, times, keep=(), keep_bytes: int | None = None, indices=None):
    """The union of the boxes of the frames ``indices`` (default: all) of the sequence
    ``times``, and the vertex sets of the frame indices in ``keep`` for rendering without a new
    solve: the earliest of them, as many as fit in ``keep_bytes`` (default
    :func:`frame_cache_bytes`; exports render in frame order, so those are needed first)."""
    on_device = renders_on_device(morph)
    keep = set(keep)
    budget = frame_cache_bytes(morph) if keep_bytes is None else keep_bytes
    indices = range(len(times)) if indices is None else sorted(indices)
    cache, boxes, used = {}, [], 0
    for k, V in frame_sequence(morph, times, indices, on_device):
        boxes.append(_vertex_bounds(V, on_device))
        size = len(V) * 16
        if k in keep and used + size <= budget:
            cache[k] = _keep(V, on_device)
            used += size
    return union_bounds(boxes), cache


def fit_frames(box, size) -> tuple[float, float, float, float]:
    """The view of the whole animation from the union of its frames' boxes."""
    if not np.all(np.isfinite(box)):
        raise RenderError("the morph's vertices are not finite in some frame; nothing to frame")
    return fit_view(box, size)


def render_settings(output, *, size=(1280, 720), samples: int = 4, view=None, fps: float = 30,
                    quality: int | None = None, colormap: str = "cyclic", wireframe: bool = False,
                    highlight_degenerate: bool = True, background=DEFAULT_BACKGROUND,
                    gl_backend: str = "auto", preset: str = DEFAULT_PRESET) -> dict:
    """The checked drawing options of an animation (UsageError for a bad one), as a dict.

    Both the one-process export and the farm's workers draw with exactly these.
    """
    kind = output_kind(output)
    size = as_size(size)
    if colormap not in COLORMAPS:
        raise UsageError(f"colormap {colormap!r} is not one of {', '.join(COLORMAPS)}")
    background = as_color(background)
    fps = float(fps)
    if not fps > 0:
        raise UsageError(f"fps {fps:g} must be > 0")
    if quality is not None and not (0 <= quality <= 10):
        raise UsageError(f"quality {quality} must be between 0 and 10")
    if preset not in PRESETS:
        raise UsageError(f"preset {preset!r} is not one of {', '.join(PRESETS)}")
    if int(samples) < 0:
        raise UsageError(f"samples {samples} must be >= 0")
    if gl_backend not in BACKENDS:
        raise UsageError(f"GL backend {gl_backend!r} is not one of {', '.join(BACKENDS)}")
    if view is not None:
        view = check_view(view, size)
    if kind == "mp4" and background is None:
        raise UsageError("MP4 (H.264, yuv420p) has no transparency: give a background colour, or write PNG frames")
    return {
        "size": size,
        "samples": int(samples),
        "view": view,
        "fps": fps,
        "quality": quality,
        "colormap": colormap,
        "wireframe": bool(wireframe),
        "highlight_degenerate": bool(highlight_degenerate),
        "background": background,
        "gl_backend": gl_backend,
        "preset": preset,
    }


def make_renderer(ctx, morph, settings: dict, view) -> Renderer:
    """The Renderer of ``morph`` for these ``render_settings`` and the animation's fixed view."""
    return Renderer(
        ctx,
        morph.triangles,
        morph.angles,
        size=settings["size"],
        samples=settings["samples"],
        view=view,
        colormap=settings["colormap"],
        wireframe=settings["wireframe"],
        highlight_degenerate=settings["highlight_degenerate"],
        background=settings["background"],
    )


def _png_workers() -> int:
    """One PNG encoder thread per core this process may use, less one for drawing (zlib
    releases the GIL: two threads encode a 4K frame 2.3x as fast as one on the 2-core CI
    machine), at most 16 so that the frames waiting in memory stay bounded at 8K."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 2
    return max(1, min(16, cores - 1))


def render_items(morph, renderer, items, *, on_record, cache=None, workers: int | None = None,
                 times=None) -> None:
    """Render the PNG frames of ``items`` (entries of :func:`plan_frames`, ascending frames)
    and write them.

    Each finished frame goes to ``on_record`` as a :func:`frame_record` (status "rendered", or
    "failed" with the error: a frame that cannot be drawn or written does not stop the others).
    ``cache``: vertex sets by frame index, used instead of solving again. ``times``: the whole
    sequence's t values, so that frames are solved in the Morph's aligned blocks.
    """
    on_device = renders_on_device(morph)
    cache = {} if cache is None else cache
    writer = _PngSequence(workers or _png_workers(), on_record)
    inflight = deque()  # (item, started) of the frames submitted to the renderer, oldest first
    finished = False

    def collect_one():
        item, started = inflight.popleft()
        try:
            image = renderer.collect()
        except Exception as error:  # reported with the frame; the other frames go on
            on_record(frame_record(item, "failed", time.perf_counter() - started, error))
            return
        writer.write(item, image, started)

    try:
        started = time.perf_counter()
        for item, V in _items_with_vertices(morph, items, times, cache, on_device):
            try:
                if isinstance(V, Exception):
                    raise V
                # drawn and read back while the next frame is solved (the renderer's pipeline)
                renderer.submit(V, float(item["t"]))
                inflight.append((item, started))
            except UsageError:
                raise
            except Exception as error:  # reported with the frame; the other frames go on
                on_record(frame_record(item, "failed", time.perf_counter() - started, error))
            started = time.perf_counter()
            while len(inflight) >= renderer.PIPELINE_DEPTH:
                collect_one()
        while inflight:
            collect_one()
        finished = True
    finally:
        # Interrupted: frames not yet being encoded are dropped; those being written finish
        # (or remove their temporary file), so no temporary file of this process stays behind.
        _drop_in_flight(renderer, inflight)
        writer.close(cancel=not finished)


def _drop_in_flight(renderer, inflight) -> None:
    """Collect and discard the frames still in the renderer's pipeline (a run that stops)."""
    while inflight:
        inflight.popleft()
        try:
            renderer.collect()
        except Exception:  # the run is ending already; its own error is the one to report
            pass


def start_run(output, count: int, frames=None, *, ease: str = "linear", overwrite: bool = False, on_frame=None):
    """The start of a run, one process or a farm: (times, plan, todo, records, report), where
    ``report(record)`` collects a finished frame's record (and passes it to ``on_frame``), the
    frames to skip are reported already, and ``todo`` holds the plan entries to render."""
    times = frame_times(count, ease)
    plan = plan_frames(output, len(times), frames, ease=ease, overwrite=overwrite)
    records = []

    def report(record):
        records.append(record)
        if on_frame is not None:
            on_frame(record)

    for item in plan:
        if item["action"] == "skip":
            report(frame_record(item, "skipped"))
    return times, plan, [item for item in plan if item["action"] == "render"], records, report


def render_animation(
    morph,
    output,
    *,
    count: int = 60,
    size=(1280, 720),
    samples: int = 4,
    view=None,
    fps: float = 30,
    quality: int | None = None,
    ease: str = "linear",
    colormap: str = "cyclic",
    wireframe: bool = False,
    highlight_degenerate: bool = True,
    background=DEFAULT_BACKGROUND,
    gl_backend: str = "auto",
    gl_device: int | None = None,
    progress: bool | None = None,
    frames=None,
    overwrite: bool = False,
    on_frame=None,
    ctx=None,
    preset: str = None,
) -> dict:
    """Render ``count`` frames of ``morph`` to ``output`` and return a summary dict.

    morph: has ``vertices(t) -> (n, 2)``, ``angles (m,)``, ``triangles (m, 3)``, ``device``, and on
    CUDA ``vertices_device(t) -> wp.array(vec2d)`` (then frames go to OpenGL without a host copy);
    or a function of no arguments that returns one, called only if some frame needs rendering.
    output: ``frames/frame_####.png`` (a PNG per frame; without ``#``, ``_####`` is appended),
    ``out.mp4`` (H.264; ``quality`` 0-10, default 8; x264 ``preset``, default medium) or
    ``out.gif`` (looping).
    view: (x0, x1, y0, y1) with the image's aspect, or None to fit the union of all frames' boxes.
    background: (r, g, b) in [0, 1], or None for transparent RGBA (PNG and GIF only).
    frames: a spec (``"0-59"``, ``"0..99:10,120"``, see :func:`parse_frames`) or indices of the
    frames to write, PNG sequences only; the times and the fitted view still come from all
    ``count`` frames, so chunks rendered apart fit together.
    overwrite: render PNG frames that already exist too; by default they are skipped (a frame
    file that exists is complete: frames are written to a temporary file and renamed).
    on_frame: called with a :func:`frame_record` dict for each finished frame (skipped ones too).
    ctx: a moderngl context to draw with; None makes one (``gl_backend``, ``gl_device``).
    progress: a tqdm bar on stderr; None shows it when stderr is a terminal.

    Returns {"frames" (rendered), "requested", "skipped", "failed" (records of the frames that
    failed or are missing after the run), "seconds", "frames_per_second", "output", "size",
    "view", "samples", "renderer"}.
    """
    start = time.perf_counter()
    settings = render_settings(output, size=size, samples=samples, view=view, fps=fps, quality=quality,
                               colormap=colormap, wireframe=wireframe, highlight_degenerate=highlight_degenerate,
                               background=background, gl_backend=gl_backend, preset=preset or DEFAULT_PRESET)
    kind = output_kind(output)
    output = os.fspath(output)
    size, view = settings["size"], settings["view"]
    times, plan, todo, records, report = start_run(output, count, frames, ease=ease, overwrite=overwrite,
                                                   on_frame=on_frame)
    count = len(times)
    template = _frame_template(output, count) if kind == "png" else output
    gl_renderer, used_samples = None, 0
    if todo:
        if callable(morph) and not hasattr(morph, "vertices"):
            morph = morph()
        cache = {}
        if view is None:
            # The union of every frame's box: the framing stays still for the whole animation.
            box, cache = frame_bounds(morph, times, keep=[item["frame"] for item in todo])
            view = fit_frames(box, size)
        gl_renderer, used_samples = _render_todo(morph, kind, output, template, todo, settings, view, cache,
                                                 ctx, gl_backend, gl_device, progress, report, times)
    return _summary(plan, records, kind, template, settings, view, used_samples, gl_renderer,
                    time.perf_counter() - start)


def _render_todo(morph, kind, output, template, todo, settings, view, cache, ctx, gl_backend, gl_device,
                 progress, report, times=None):
    from tqdm import tqdm

    own_context = ctx is None
    if own_context:
        device = str(getattr(morph, "device", "cpu"))
        if gl_device is None and device.startswith("cuda:") and gl_backend != "osmesa":
            # draw on the GPU that solves (EGL device N for cuda:N, the farm's convention), so
            # the vertex buffer is filled from Warp without leaving the card
            gl_device = int(device.split(":")[1])
        ctx = create_context(gl_backend, gl_device)
    with ctx:
        gl_renderer = ctx.info.get("GL_RENDERER", "?")
    show = sys.stderr.isatty() if progress is None else bool(progress)
    folder = os.path.dirname(template if kind == "png" else output)
    renderer = None
    try:
        if folder:
            os.makedirs(folder, exist_ok=True)
        renderer = make_renderer(ctx, morph, settings, view)
        with tqdm(total=len(todo), unit="frame", file=sys.stderr, disable=not show, leave=False) as bar:

            def finished(record):
                bar.update(1)
                report(record)

            if kind == "png":
                remove_stale_temporaries([item["path"] for item in todo])
                render_items(morph, renderer, todo, on_record=finished, cache=cache, times=times)
            else:
                _render_video(morph, renderer, kind, output, todo, settings, cache, finished, times)
    finally:
        samples = renderer.samples if renderer is not None else 0
        try:
            if renderer is not None:
                renderer.release()
        finally:
            if own_context:
                ctx.release()
    return gl_renderer, samples


def _render_video(morph, renderer, kind, output, todo, settings, cache, finished, times=None):
    # A video cannot leave out a frame: any failure ends the run (exit 1).
    on_device = renders_on_device(morph)
    yuv420 = kind == "mp4" and getattr(renderer, "supports_yuv420", False)
    writer = _Video(output, kind, settings["fps"], settings["quality"], transparent=settings["background"] is None,
                    preset=settings.get("preset", DEFAULT_PRESET), yuv420_size=renderer.size if yuv420 else None)
    inflight = deque()
    complete = False

    def collect_one():
        item, started = inflight.popleft()
        writer.write(item["frame"], renderer.collect())
        finished(frame_record(item, "rendered", time.perf_counter() - started))

    try:
        started = time.perf_counter()
        for item, V in _items_with_vertices(morph, todo, times, cache, on_device):
            if isinstance(V, Exception):
                raise V
            renderer.submit(V, float(item["t"]), yuv420)
            inflight.append((item, started))
            started = time.perf_counter()
            while len(inflight) >= renderer.PIPELINE_DEPTH:
                collect_one()
        while inflight:
            collect_one()
        complete = True
    finally:
        _drop_in_flight(renderer, inflight)  # a failure mid-video
        # a video that misses frames is no video: an interrupted or failed run leaves none
        writer.close(discard=not complete)


def _summary(plan, records, kind, template, settings, view, samples, gl_renderer, seconds) -> dict:
    by_frame = {record["frame"]: record for record in records}
    failed = [record for record in records if record["status"] == "failed"]
    if kind == "png":
        # Exit 0 means every requested frame exists: check that, not only what was reported.
        for item in plan:
            if item["frame"] not in by_frame or by_frame[item["frame"]]["status"] != "failed":
                if not is_complete(item["path"]):
                    failed.append(frame_record(item, "failed", error="the frame file is missing after the run"))
    failed.sort(key=lambda record: record["frame"])
    rendered = sum(record["status"] == "rendered" for record in records)
    return {
        "frames": rendered,
        "requested": len(plan),
        "skipped": sum(record["status"] == "skipped" for record in records),
        "failed": failed,
        "seconds": seconds,
        "frames_per_second": rendered / seconds if seconds > 0 else float("inf"),
        "output": template,
        "size": settings["size"],
        "view": tuple(view) if view is not None else None,
        "samples": samples,
        "renderer": gl_renderer,
    }


def summary_line(summary: dict) -> str:
    """One line for people: frames, seconds, frames per second, output."""
    width, height = summary["size"]
    skipped = f", {summary['skipped']} already there" if summary.get("skipped") else ""
    failed = f", {len(summary['failed'])} FAILED" if summary.get("failed") else ""
    return (
        f"rendered {summary['frames']} frames{skipped}{failed} ({width}x{height}) in {summary['seconds']:.2f} s "
        f"({summary['frames_per_second']:.1f} frames/s) -> {summary['output']}"
    )


def summary_record(summary: dict, exit_code: int, **extra) -> dict:
    """The final JSON log line of a run: counts, the failed frames, exit code."""
    rate = summary["frames_per_second"]
    record = {
        "event": "summary",
        "requested": summary["requested"],
        "rendered": summary["frames"],
        "skipped": summary["skipped"],
        "failed": [record["frame"] for record in summary["failed"]],
        "output": summary["output"],
        "seconds": round(summary["seconds"], 6),
        "frames_per_second": round(rate, 3) if np.isfinite(rate) else None,
        "size": list(summary["size"]),
        "view": list(summary["view"]) if summary["view"] is not None else None,
        "exit_code": exit_code,
    }
    record.update(extra)
    return record


# ---------------------------------------------------------------------------------------------
# Interruption


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived: the run stops, cleans up its temporary files, exits 128 + signal."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


@contextlib.contextmanager
def stop_on_signals(signals=(signal.SIGINT, signal.SIGTERM)):
    """While inside, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread (once), so
    that ``finally`` blocks run: frames being written finish, temporary files go away.

    A farm manager stops a task with SIGTERM; Python's default for it ends the process at once.
    Later signals are ignored while the run cleans up.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired = []

    def handler(signum, frame):
        if fired:
            return
        fired.append(signum)
        raise Interrupted(signum)

    previous = {number: signal.signal(number, handler) for number in signals}
    try:
        yield
    finally:
        for number, old in previous.items():
            signal.signal(number, old)


# ---------------------------------------------------------------------------------------------
# Command-line glue (cli.py builds the parser and maps errors to exit codes)


def add_render_arguments(parser: argparse.ArgumentParser) -> None:
    from gpumorph.cli.values import positive_int

    """Add the options of ``gpumorph render`` (output, frames, image, GL, logs) to ``parser``."""
    group = parser.add_argument_group("rendering")
    group.add_argument("-o", "--output", required=True,
                       help="frames/frame_####.png (# runs become the frame number), out.mp4 or out.gif")
    group.add_argument("--count", type=positive_int, default=60,
                       help="number of frames; frame k of N has t = k/(N-1) (default 60)")
    group.add_argument("--frames", default=None, metavar="SPEC",
                       help="write only these frames of a PNG sequence: comma-separated frames and inclusive "
                            "ranges, e.g. 0-59, 0..59, 0-59:10 (every 10th), 0-9,20-29")
    group.add_argument("--overwrite", action="store_true",
                       help="render PNG frames that already exist too (default: skip them; a frame file that "
                            "exists is complete)")
    group.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT, or 720p, 1080p, 4k, 8k (default 1280x720)")
    group.add_argument("--samples", type=int, default=4, help="MSAA samples, 0 for none (default 4)")
    group.add_argument("--view", default=None,
                       help="world rectangle x0,x1,y0,y1 with the image's aspect (write --view=-2,2,-1,1 "
                            "when x0 is negative); default: fit all frames")
    group.add_argument("--fps", type=float, default=30.0, help="frames per second of MP4/GIF (default 30)")
    group.add_argument("--quality", type=int, default=None, help=f"MP4 quality 0-10 (default {DEFAULT_QUALITY})")
    group.add_argument("--preset", choices=PRESETS, default=DEFAULT_PRESET,
                       help=f"MP4 x264 preset: faster presets encode 4K several times faster, in bigger files "
                            f"(default {DEFAULT_PRESET})")
    group.add_argument("--ease", choices=EASES, default="linear", help="time easing (default linear)")
    group.add_argument("--colormap", choices=tuple(COLORMAPS), default="cyclic",
                       help="cyclic: angle t*a, one turn per cycle (default); sequential: over the morph's "
                            "angle range; sequential-frame: over each frame's range")
    group.add_argument("--wireframe", action="store_true", help="draw the mesh edges")
    group.add_argument("--highlight-degenerate", action=argparse.BooleanOptionalAction, default=True,
                       help="draw triangles with signed area <= 0 in the highlight colour (default on)")
    group.add_argument("--background", default="white",
                       help="colour name, #rrggbb, r,g,b in [0, 1], or none for transparent (default white)")
    group.add_argument("--gl-backend", choices=BACKENDS, default="auto",
                       help="headless OpenGL: egl, osmesa, or auto (EGL, then OSMesa)")
    group.add_argument("--gl-device", type=int, default=None, help="EGL device index (GPU) to render on")
    group.add_argument("--log-format", choices=LOG_FORMATS, default="human",
                       help="human (default): a progress bar and a summary line; json: one JSON object per "
                            "finished frame and a final summary, on stderr")
    group.add_argument("--dry-run", action="store_true",
                       help="print the plan (frames, paths, skip or render) as JSON on stdout; render nothing")


def _render_settings_from(args) -> dict:
    from gpumorph.cli.values import parse_color, parse_size, parse_view

    return render_settings(
        args.output,
        size=parse_size(args.size),
        samples=args.samples,
        view=parse_view(args.view) if args.view is not None else None,
        fps=args.fps,
        quality=args.quality,
        colormap=args.colormap,
        wireframe=args.wireframe,
        highlight_degenerate=args.highlight_degenerate,
        background=parse_color(args.background),
        gl_backend=args.gl_backend,
        preset=args.preset,
    )


def run_dry_run(args: argparse.Namespace, extra: dict | None = None) -> int:
    """Print the plan of ``gpumorph render ... --dry-run`` as JSON on stdout; return 0."""
    _render_settings_from(args)  # bad options are usage errors in a dry run too
    plan = plan_frames(args.output, args.count, args.frames, ease=args.ease, overwrite=args.overwrite)
    kind = output_kind(args.output)
    document = {
        "output": _frame_template(args.output, args.count) if kind == "png" else args.output,
        "kind": kind,
        "count": args.count,
        "requested": len(plan),
        "render": sum(item["action"] == "render" for item in plan),
        "skip": sum(item["action"] == "skip" for item in plan),
        "frames": plan,
    }
    document.update(extra or {})
    print(json.dumps(document))
    return 0


def emit_json(record: dict) -> None:
    """One JSON log line on stderr, flushed at once (farm managers read logs as they grow)."""
    sys.stderr.write(json.dumps(record) + "\n")
    sys.stderr.flush()


def report_outcome(args, summary: dict, **extra) -> int:
    """Print the end of a run (summary line and failed frames, or the JSON summary); the exit code."""
    exit_code = 1 if summary["failed"] else 0
    if args.log_format == "json":
        emit_json(summary_record(summary, exit_code, **extra))
        return exit_code
    print(summary_line(summary))
    for record in summary["failed"]:
        print(f"gpumorph: failed: frame {record['frame']} ({record['path']}): {record['error']}", file=sys.stderr)
    if summary["failed"]:
        frames = format_frames(record["frame"] for record in summary["failed"])
        print(f"gpumorph: failed: {len(summary['failed'])} of {summary['requested']} frames ({frames}); "
              "re-run the same command to retry them", file=sys.stderr)
    return exit_code


def report_interrupted(args, error: Interrupted, done: int) -> int:
    """Print how a run was stopped; the exit code, 128 + the signal's number."""
    name = signal.Signals(error.signum).name
    if args.log_format == "json":
        emit_json({"event": "summary", "interrupted": name, "finished": done, "exit_code": error.exit_code})
    else:
        print(f"gpumorph: interrupted by {name} ({done} frames finished); re-run the same command to finish",
              file=sys.stderr)
    return error.exit_code


def run_render(args: argparse.Namespace, morph) -> int:
    """Render as the parsed ``args`` ask and report; return the exit code.

    morph: a Morph, or a function of no arguments that builds it (only if some frame needs it).
    0: every requested frame exists; 1: some failed (listed); 128 + signal when interrupted.
    """
    if getattr(args, "dry_run", False):
        return run_dry_run(args)
    log_format = getattr(args, "log_format", "human")
    settings = _render_settings_from(args)
    finished = []

    def on_frame(record):
        finished.append(record)
        if log_format == "json":
            emit_json({"event": "frame", **record})

    try:
        with stop_on_signals():
            summary = render_animation(
                morph,
                args.output,
                count=args.count,
                ease=args.ease,
                gl_device=args.gl_device,
                frames=getattr(args, "frames", None),
                overwrite=getattr(args, "overwrite", False),
                progress=False if log_format == "json" else None,
                on_frame=on_frame,
                **{key: settings[key] for key in ("size", "samples", "view", "fps", "quality", "colormap",
                                                  "wireframe", "highlight_degenerate", "background", "gl_backend",
                                                  "preset")},
            )
    except Interrupted as error:
        return report_interrupted(args, error, sum(record["status"] != "failed" for record in finished))
    return report_outcome(args, summary)
