"""PNG frames: a small encoder whose bytes depend on the pixels alone, atomic writes, and a
sequence writer that encodes frames in a few threads while the next frame renders."""
from __future__ import annotations

import concurrent.futures
import os
import struct
import time
import zlib
from collections import deque

import numpy as np

from gpumorph.errors import UsageError
from gpumorph.export.files import write_atomically
from gpumorph.export.frames import frame_record
from gpumorph.render.readback import unpremultiply
from gpumorph.signals import held_signals, result_of

__all__ = ["PENDING_EXTRA", "PNG_WORKERS_VARIABLE", "PngSequence", "encode_png", "png_workers", "write_png"]

PNG_WORKERS_VARIABLE = "GPUMORPH_PNG_WORKERS"
# How many frames a PngSequence holds beyond one per thread before write() waits for the oldest.
PENDING_EXTRA = 2
_PNG_COLOR_TYPES = {1: 0, 2: 4, 3: 2, 4: 6}  # channels -> PNG colour type (grey, grey+alpha, RGB, RGBA)


def encode_png(image: np.ndarray, compress_level: int | None = None, *, on_read=None) -> bytes:
    """An 8-bit PNG of ``image`` ((h, w), (h, w, 1..4) uint8) with only the IHDR, IDAT and IEND
    chunks: the bytes depend on the pixels alone.

    Every row gets PNG's "Up" filter (the byte difference to the row above) and the filtered
    rows are deflated with zlib's run-length strategy by default: much faster than an
    adaptive-filter encoder on rendered frames, for slightly larger files, so that a few cores
    keep up with 4K frames. ``compress_level`` 0-9 uses zlib's ordinary strategy at that level
    instead (smaller and slower files). ``on_read()``, where given, is called once the image's
    bytes are read (filtered), before they are deflated: the image may be reused from then on.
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
    if on_read is not None:
        on_read()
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


def write_png(path, image: np.ndarray, compress_level: int | None = None, *, on_read=None) -> None:
    """Write one PNG (see :func:`encode_png`, also for ``on_read``) atomically: a temporary file
    in the same folder, then ``os.replace``.

    A crash or a kill mid-write never leaves a truncated frame under the final name. The bytes
    depend only on the image (no time stamps or other metadata: IHDR, IDAT, IEND).
    """
    write_atomically(path, encode_png(image, compress_level, on_read=on_read))


def _write_frame(path, image: np.ndarray, release, premultiplied: bool) -> None:
    """A PngSequence frame: straight alpha first where ``premultiplied``; ``release()`` (the
    lender's, called once) as soon as the image's bytes are read, or on a failure before."""
    try:
        if premultiplied:
            image = unpremultiply(image)
        write_png(path, image, on_read=release)
    finally:
        release()


def png_workers() -> int:
    """How many threads encode PNG frames: ``GPUMORPH_PNG_WORKERS`` where set, else one per
    core this process may use less one for drawing (zlib releases the GIL), at most 16 so that
    the frames waiting in memory stay bounded at 8K."""
    setting = os.environ.get(PNG_WORKERS_VARIABLE, "").strip()
    if setting:
        try:
            workers = int(setting)
        except ValueError:
            workers = 0
        if workers < 1:
            raise UsageError(f"{PNG_WORKERS_VARIABLE}={setting!r} must be a whole number of at least 1")
        return workers
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 2
    return max(1, min(16, cores - 1))


def _once(release):
    """``release`` callable any number of times, called the first time only (None: nothing)."""
    if release is None:
        return _nothing
    called = []

    def once():
        if not called:
            called.append(True)
            release()
    return once


def _nothing() -> None:
    pass


class PngSequence:
    """PNG frames encoded and written in ``workers`` threads; each finished frame goes to
    ``on_done`` as a :func:`frame_record`, in the order the frames were given."""

    def __init__(self, workers: int, on_done):
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=workers)
        self._pending = deque()
        self._limit = workers + PENDING_EXTRA
        self._on_done = on_done

    def write(self, item: dict, image: np.ndarray, started: float, info: dict | None = None, release=None,
              premultiplied: bool = False):
        """Write the frame of plan entry ``item``; ``started``: when its work began
        (time.perf_counter), ``info``: its solve's morph.info, for the record. ``release``: where
        the image is lent (``Renderer.collect(lend=True)``), what gives it back once read (from
        an encoder thread; once); ``premultiplied``: the image's alpha is premultiplied."""
        # At most a few frames wait for encoding, so memory stays bounded at 8K too.
        while len(self._pending) >= self._limit:
            self._finish_oldest()
        with held_signals():  # the pool's locks, and the frame on the list once submitted
            future = self._pool.submit(_write_frame, item["path"], image, _once(release), premultiplied)
            self._pending.append((item, started, info, future))

    def _finish_oldest(self):
        """Wait for the oldest frame and report it. An interruption during the wait leaves it
        the oldest, for close() to report: its file may be written already."""
        item, started, info, future = self._pending[0]
        try:
            result_of(future)
            record = frame_record(item, "rendered", time.perf_counter() - started, info=info)
        except Exception as error:  # reported with the frame; the other frames go on
            record = frame_record(item, "failed", time.perf_counter() - started, error, info)
        with held_signals():  # reported once: off the list and to on_done together
            self._pending.popleft()
            self._on_done(record)

    def close(self, cancel: bool = False):
        """Wait for the frames being written; with ``cancel``, drop those not started yet."""
        try:
            while self._pending:
                with held_signals():
                    if cancel and self._pending[0][3].cancel():
                        self._pending.popleft()
                        continue
                self._finish_oldest()
        finally:
            with held_signals():  # joins the threads (each ends after its frame)
                self._pool.shutdown(wait=True, cancel_futures=cancel)
