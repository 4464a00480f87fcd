"""Frames read back without waiting: each frame's pixels are copied on the GPU into a pixel
buffer, and the host reads the buffers later, oldest first."""
from __future__ import annotations

import contextlib
import ctypes
from collections import deque

import moderngl
import numpy as np

__all__ = ["HOST_COPIES", "FrameReadback", "GilFreeCopy", "PersistentBuffers", "unpremultiply"]

# How a frame's pixel buffer is copied to the host: "moderngl" (Buffer.read_into; moderngl
# never releases Python's GIL, so through the wait for the GPU and the copy no thread encoding
# PNG frames can take it), "ctypes" (glMapBufferRange and the copy through ctypes, which
# releases the GIL for each call) or "persistent" (buffers in host memory mapped once
# (glBufferStorage), a fence per frame: the host reads the pixels where the GPU wrote them,
# and can lend them to an encoder thread without a copy; see FrameReadback.collect).
# Read at each renderer's creation, so a benchmark can set it (bench_encode.py --host-copy).
# Where the context lacks what a route needs, the renderer falls back to "moderngl". On an
# H200 at 4K the PNG export ran at the same rate on every route (BENCHMARKS.md, fifteenth
# session): the GPU's draw bounds it there, so the simplest route stays the default.
HOST_COPIES = ("moderngl", "ctypes", "persistent")
HOST_COPY = "moderngl"

_GL_COPY_READ_BUFFER, _GL_MAP_READ_BIT = 0x8F36, 0x0001
_GL_MAP_PERSISTENT_BIT, _GL_MAP_COHERENT_BIT, _GL_CLIENT_STORAGE_BIT = 0x0040, 0x0080, 0x0200
_GL_SYNC_GPU_COMMANDS_COMPLETE, _GL_SYNC_FLUSH_COMMANDS_BIT = 0x9117, 0x0001
_GL_ALREADY_SIGNALED, _GL_CONDITION_SATISFIED, _GL_WAIT_FAILED = 0x911A, 0x911C, 0x911D
_WAIT_NS = 100_000_000  # one wait for a fence; the wait repeats until the GPU is done


def _gl_functions(ctx: moderngl.Context, signatures: dict) -> dict:
    """{name: ctypes function} of ``signatures`` ({name: (restype, *argtypes)}) from ctx's GL
    loader; ctypes releases the GIL for each call. ValueError where one is missing."""
    loader = getattr(getattr(ctx, "mglo", None), "_context", None)
    load = getattr(loader, "load_opengl_function", None)
    if load is None:
        raise ValueError("this moderngl context gives no GL function loader")
    functions = {}
    for name, (restype, *argtypes) in signatures.items():
        address = load(name)
        if not address:
            raise ValueError(f"the GL loader lacks {name}")
        functions[name] = ctypes.CFUNCTYPE(restype, *argtypes)(address)
    return functions


_BIND = {"glBindBuffer": (None, ctypes.c_uint, ctypes.c_uint)}
_MAP = {"glMapBufferRange": (ctypes.c_void_p, ctypes.c_uint, ctypes.c_ssize_t, ctypes.c_ssize_t, ctypes.c_uint)}


class GilFreeCopy:
    """Copies a GL buffer's first bytes into a numpy array through GL functions called by
    ctypes, which releases the GIL for each call (the wait for the GPU inside the map, and the
    copy). The buffer is bound to GL_COPY_READ_BUFFER, which moderngl's calls do not use, and
    unbound after. ``ctx``'s loader must give the GL functions; otherwise ValueError."""

    def __init__(self, ctx: moderngl.Context):
        gl = _gl_functions(ctx, {**_BIND, **_MAP, "glUnmapBuffer": (ctypes.c_ubyte, ctypes.c_uint)})
        self._bind, self._map, self._unmap = gl["glBindBuffer"], gl["glMapBufferRange"], gl["glUnmapBuffer"]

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


class PersistentBuffers:
    """Pixel buffers in host memory, each mapped once for good (glBufferStorage with
    GL_CLIENT_STORAGE_BIT, a persistent and coherent map), and a fence per frame read into
    one: the host waits for the fence, then reads the pixels in place. GL 4.4 or
    ARB_buffer_storage; otherwise ValueError. Every call with the context current."""

    def __init__(self, ctx: moderngl.Context):
        gl = _gl_functions(ctx, {
            **_BIND, **_MAP,
            "glBufferStorage": (None, ctypes.c_uint, ctypes.c_ssize_t, ctypes.c_void_p, ctypes.c_uint),
            "glFenceSync": (ctypes.c_void_p, ctypes.c_uint, ctypes.c_uint),
            "glClientWaitSync": (ctypes.c_uint, ctypes.c_void_p, ctypes.c_uint, ctypes.c_uint64),
            "glDeleteSync": (None, ctypes.c_void_p)})
        self._gl = gl
        self._pointers = {}  # GL name of each buffer made -> its mapped address
        self.fences = set()  # those made and not yet waited for
        self.growing = True  # False once a buffer could not be made: no more are tried

    def make(self, ctx: moderngl.Context, nbytes: int) -> moderngl.Buffer:
        """A moderngl buffer of ``nbytes`` whose storage is host memory, mapped for good."""
        gl = self._gl
        buffer = ctx.buffer(reserve=nbytes)
        gl["glBindBuffer"](_GL_COPY_READ_BUFFER, buffer.glo)
        try:  # moderngl's mutable storage replaced by immutable storage in host memory
            flags = _GL_MAP_READ_BIT | _GL_MAP_PERSISTENT_BIT | _GL_MAP_COHERENT_BIT
            gl["glBufferStorage"](_GL_COPY_READ_BUFFER, nbytes, None, flags | _GL_CLIENT_STORAGE_BIT)
            pointer = gl["glMapBufferRange"](_GL_COPY_READ_BUFFER, 0, nbytes, flags)
        finally:
            gl["glBindBuffer"](_GL_COPY_READ_BUFFER, 0)
        if not pointer or ctx.error != "GL_NO_ERROR":
            buffer.release()
            raise moderngl.Error("this context cannot map a pixel buffer persistently")
        self._pointers[buffer.glo] = pointer
        return buffer

    def fence(self) -> int:
        """A fence after the commands given so far."""
        sync = self._gl["glFenceSync"](_GL_SYNC_GPU_COMMANDS_COMPLETE, 0)
        if not sync:
            raise moderngl.Error("glFenceSync failed")
        self.fences.add(sync)
        return sync

    def delete(self, sync: int) -> None:
        self.fences.discard(sync)
        self._gl["glDeleteSync"](sync)

    def view(self, buffer: moderngl.Buffer, sync: int, shape) -> np.ndarray:
        """Waits for ``sync`` (then deletes it), then ``buffer``'s first bytes as a uint8 array
        of ``shape``, in place: valid while the buffer lives and is not read into again."""
        try:
            while True:
                state = self._gl["glClientWaitSync"](sync, _GL_SYNC_FLUSH_COMMANDS_BIT, _WAIT_NS)
                if state in (_GL_ALREADY_SIGNALED, _GL_CONDITION_SATISFIED):
                    break
                if state == _GL_WAIT_FAILED:
                    raise moderngl.Error("glClientWaitSync failed while waiting for a frame")
        finally:
            self.delete(sync)
        nbytes = int(np.prod(shape))
        memory = (ctypes.c_ubyte * nbytes).from_address(self._pointers[buffer.glo])
        return np.frombuffer(memory, dtype=np.uint8).reshape(shape)

    def holds(self, buffer: moderngl.Buffer) -> bool:
        return buffer.glo in self._pointers

    @property
    def holds_any(self) -> bool:
        return bool(self._pointers)

    def forget(self) -> None:
        """Delete the fences not waited for, and forget the buffers (the owner releases them)."""
        for sync in list(self.fences):
            self.delete(sync)
        self._pointers.clear()


class FrameReadback:
    """Pixel buffers of frames of ``size = (width, height)`` in flight on ``ctx``.

    ``keep(obj)`` takes each GL buffer made (the owner releases them) and returns it. Every
    method runs with the context current, except the release functions that collect(lend=True)
    returns.
    """

    def __init__(self, ctx: moderngl.Context, size, keep, host_copy: str | None = None):
        self.ctx = ctx
        self.size = size
        self._keep = keep
        self._inflight = deque()  # (pixel buffer, components, yuv420, fence) of the frames started
        self._free = deque()  # buffers to reuse; appended to by lenders' release, from any thread
        self._generation = 0  # counts clear(): a release after one gives back nothing
        host_copy = HOST_COPY if host_copy is None else host_copy
        if host_copy not in HOST_COPIES:
            raise ValueError(f"host_copy must be one of {', '.join(HOST_COPIES)}, got {host_copy!r}")
        # the route asked for where the context gives its GL functions, else moderngl's
        self._copy = self._persistent = None
        with contextlib.suppress(ValueError):
            if host_copy == "ctypes":
                self._copy = GilFreeCopy(ctx)
            elif host_copy == "persistent":
                self._persistent = PersistentBuffers(ctx)
        self.host_copy = host_copy if self._copy is not None or self._persistent is not None else "moderngl"

    def __len__(self) -> int:
        return len(self._inflight)

    def _buffer(self) -> moderngl.Buffer:
        with contextlib.suppress(IndexError):
            return self._free.pop()
        width, height = self.size
        if self._persistent is not None and self._persistent.growing:
            try:
                return self._keep(self._persistent.make(self.ctx, width * height * 4))
            except moderngl.Error:  # no more of them: moderngl's buffers from now on
                self._persistent.growing = False
                if not self._persistent.holds_any:
                    self.host_copy = "moderngl"
        return self._keep(self.ctx.buffer(reserve=width * height * 4, dynamic=True))

    def start(self, source: moderngl.Framebuffer, components: int, yuv420: bool) -> None:
        """Start copying ``source``'s pixels (``components`` bytes each, at most 4) into a pixel
        buffer: the copy runs on the GPU's side while the caller goes on."""
        buffer = self._buffer()
        source.read_into(buffer, components=components, alignment=1)
        fence = self._persistent.fence() if self._persistent is not None and self._persistent.holds(buffer) else None
        self._inflight.append((buffer, components, yuv420, fence))

    def collect(self, lend: bool = False):
        """The oldest frame's bytes: (height, width, components) uint8, row 0 the top, straight
        alpha where 4 components, or with yuv420 the (1.5 width height,) planar YUV 4:2:0 bytes;
        waits for its copy.

        lend: return (pixels, release) instead, where the pixels may be the pixel buffer itself
        (premultiplied alpha where 4 components: :func:`unpremultiply`), valid until
        ``release()`` (callable from any thread, once) gives the buffer back for a later frame;
        a copy where the route cannot lend (release then does nothing). The buffer must outlive
        the pixels' use: release the renderer only after that."""
        buffer, components, yuv420, fence = self._inflight.popleft()
        width, height = self.size
        shape = ((3 * width * height) // 2,) if yuv420 else (height, width, components)
        if fence is not None:
            image = self._persistent.view(buffer, fence, shape)
            if lend:
                generation = self._generation

                def release():
                    if generation == self._generation:
                        self._free.append(buffer)

                return image, release
            image = image.copy()
        else:
            image = np.empty(shape, dtype=np.uint8)
            if self._copy is not None:
                self._copy.read_into(buffer, image)
            else:
                buffer.read_into(image, size=image.nbytes)
        self._free.append(buffer)
        if lend:
            return image, _nothing
        return unpremultiply(image) if components == 4 and not yuv420 else image

    def clear(self) -> None:
        """Forget every buffer, and delete the fences of frames not collected (context current;
        the owner releases the buffers)."""
        self._generation += 1
        self._inflight.clear()
        self._free.clear()
        if self._persistent is not None:
            self._persistent.forget()


def _nothing() -> None:
    pass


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
