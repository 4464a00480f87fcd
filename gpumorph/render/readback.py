"""Frames read back without waiting: each frame's pixels are copied on the GPU into a pixel
buffer, and the host reads the buffers later, oldest first."""
from __future__ import annotations

from collections import deque

import moderngl
import numpy as np

__all__ = ["FrameReadback", "unpremultiply"]


class FrameReadback:
    """Pixel buffers of frames of ``size = (width, height)`` in flight on ``ctx``.

    ``keep(obj)`` takes each GL buffer made (the owner releases them) and returns it. Every
    method runs with the context current.
    """

    def __init__(self, ctx: moderngl.Context, size, keep):
        self.ctx = ctx
        self.size = size
        self._keep = keep
        self._inflight = deque()  # (pixel buffer, components, yuv420) of the frames started, oldest first
        self._free = []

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
