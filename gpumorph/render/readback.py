"""Frames read back without waiting: each frame's pixels are copied on the GPU into a pixel
buffer, and the host reads the buffers later, oldest first."""
from __future__ import annotations

import contextlib
import ctypes
from collections import deque

import moderngl
import numpy as np

__all__ = ["HOST_COPIES", "FrameReadback", "GilFreeCopy", "unpremultiply"]

# How a frame's pixel buffer is copied to the host: "moderngl" (Buffer.read_into; moderngl
# never releases Python's GIL, so through the wait for the GPU and the copy no thread encoding
# PNG frames can take it) or "ctypes" (glMapBufferRange and the copy through ctypes, which
# releases the GIL for each call). Read at each renderer's creation, so a benchmark can set it
# (bench_encode.py --host-copy); its effect is not yet measured on a GPU, so not the default.
HOST_COPIES = ("moderngl", "ctypes")
HOST_COPY = "moderngl"

_GL_COPY_READ_BUFFER, _GL_MAP_READ_BIT = 0x8F36, 0x0001


class GilFreeCopy:
    """Copies a GL buffer's first bytes into a numpy array through GL functions called by
    ctypes, which releases the GIL for each call (the wait for the GPU inside the map, and the
    copy). The buffer is bound to GL_COPY_READ_BUFFER, which moderngl's calls do not use, and
    unbound after. ``ctx``'s loader must give the GL functions; otherwise ValueError."""

    def __init__(self, ctx: moderngl.Context):
        loader = getattr(getattr(ctx, "mglo", None), "_context", None)
        load = getattr(loader, "load_opengl_function", None)
        if load is None:
            raise ValueError("this moderngl context gives no GL function loader")
        addresses = {name: load(name) for name in ("glBindBuffer", "glMapBufferRange", "glUnmapBuffer")}
        if not all(addresses.values()):
            raise ValueError("the GL loader lacks glBindBuffer, glMapBufferRange or glUnmapBuffer")
        self._bind = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_uint)(addresses["glBindBuffer"])
        self._map = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_uint, ctypes.c_ssize_t, ctypes.c_ssize_t,
                                     ctypes.c_uint)(addresses["glMapBufferRange"])
        self._unmap = ctypes.CFUNCTYPE(ctypes.c_ubyte, ctypes.c_uint)(addresses["glUnmapBuffer"])

    def read_into(self, buffer: moderngl.Buffer, out: np.ndarray) -> None:
        """out's bytes from the start of ``buffer`` (context current; out C-contiguous)."""
        self._bind(_GL_COPY_READ_BUFFER, buffer.glo)
        try:
            pointer = self._map(_GL_COPY_READ_BUFFER, 0, out.nbytes, _GL_MAP_READ_BIT)
            if not pointer:
                raise moderngl.Error("glMapBufferRange could not map the pixel buffer")
            try:
                ctypes.memmove(out.ctypes.data, pointer, out.nbytes)
            finally:
                self._unmap(_GL_COPY_READ_BUFFER)
        finally:
            self._bind(_GL_COPY_READ_BUFFER, 0)


class FrameReadback:
    """Pixel buffers of frames of ``size = (width, height)`` in flight on ``ctx``.

    ``keep(obj)`` takes each GL buffer made (the owner releases them) and returns it. Every
    method runs with the context current.
    """

    def __init__(self, ctx: moderngl.Context, size, keep, host_copy: str | None = None):
        self.ctx = ctx
        self.size = size
        self._keep = keep
        self._inflight = deque()  # (pixel buffer, components, yuv420) of the frames started, oldest first
        self._free = []
        host_copy = HOST_COPY if host_copy is None else host_copy
        if host_copy not in HOST_COPIES:
            raise ValueError(f"host_copy must be one of {', '.join(HOST_COPIES)}, got {host_copy!r}")
        # the ctypes route where the context gives its GL functions, else moderngl's
        self._copy = None
        if host_copy == "ctypes":
            with contextlib.suppress(ValueError):
                self._copy = GilFreeCopy(ctx)
        self.host_copy = "ctypes" if self._copy is not None else "moderngl"

    def __len__(self) -> int:
        return len(self._inflight)

    def start(self, source: moderngl.Framebuffer, components: int, yuv420: bool) -> None:
        """Start copying ``source``'s pixels (``components`` bytes each, at most 4) into a pixel
        buffer: the copy runs on the GPU's side while the caller goes on."""
        if self._free:
            buffer = self._free.pop()
        else:
            width, height = self.size
            buffer = self._keep(self.ctx.buffer(reserve=width * height * 4, dynamic=True))
        source.read_into(buffer, components=components, alignment=1)
        self._inflight.append((buffer, components, yuv420))

    def collect(self) -> np.ndarray:
        """The oldest frame's bytes: (height, width, components) uint8, row 0 the top, or with
        yuv420 the (1.5 width height,) planar YUV 4:2:0 bytes; waits for its copy."""
        buffer, components, yuv420 = self._inflight.popleft()
        width, height = self.size
        if yuv420:
            image = np.empty((3 * width * height) // 2, dtype=np.uint8)
        else:
            image = np.empty((height, width, components), dtype=np.uint8)
        if self._copy is not None:
            self._copy.read_into(buffer, image)
        else:
            buffer.read_into(image, size=image.nbytes)
        self._free.append(buffer)
        return image

    def clear(self) -> None:
        """Forget every buffer (the owner has released them)."""
        self._inflight.clear()
        self._free.clear()


def unpremultiply(image: np.ndarray) -> np.ndarray:
    """(h, w, 4) uint8 with colour premultiplied by alpha -> straight alpha (a copy where needed).

    Resolved MSAA edges and blended lines are premultiplied by coverage; PNG wants straight alpha.
    """
    alpha = image[..., 3:4].astype(np.float32)
    partial = (alpha > 0) & (alpha < 255)
    if not partial.any():
        return image
    rgb = image[..., :3].astype(np.float32)
    straight = np.where(partial, np.minimum(rgb * 255.0 / np.maximum(alpha, 1.0) + 0.5, 255.0), rgb)
    out = image.copy()
    out[..., :3] = straight.astype(np.uint8)
    return out
