"""Frames' vertices from CUDA Warp arrays into OpenGL without a host copy (CUDA-OpenGL
interop through ``wp.RegisteredGLBuffer``), and the back-face test on the same device."""
from __future__ import annotations

import warnings

import numpy as np

from gpumorph.render.framing import may_have_back_faces

__all__ = ["WarpGLUpload"]


class WarpGLUpload:
    """Writes vertices from ``wp.array(dtype=wp.vec2d)`` (n,) on CUDA into a renderer's vertex
    buffer: a kernel converts them to float32 relative to the view centre, straight into the
    mapped buffer. The GL context must be on the same GPU.

    triangles: (m, 3) int, the renderer's, for the back-face test. ``failed`` turns True (with a
    RuntimeWarning, once) where the buffer cannot be mapped; frames then go through the host.
    """

    def __init__(self, triangles):
        self._triangles = np.asarray(triangles)
        self._registered = None  # wp.RegisteredGLBuffer over the vertex buffer, made on first use
        self._triangles_wp = None
        self._flag = None
        self.failed = False

    def forget_buffer(self) -> None:
        """Unregister the vertex buffer from CUDA; call it while that buffer still exists and
        its context is current (before releasing or replacing the buffer)."""
        self._registered = None

    def write(self, vbo, V_wp, center) -> bool:
        """Fill ``vbo`` (moderngl buffer of >= n vec2 float32, context current) with V_wp - center
        (center a ``wp.vec2d``); False where the interop failed and nothing was written."""
        import warp as wp

        from gpumorph.kernels import interop

        n = V_wp.shape[0]
        try:
            if self._registered is None:
                self._registered = wp.RegisteredGLBuffer(
                    vbo.glo, V_wp.device, flags=wp.RegisteredGLBuffer.WRITE_DISCARD, fallback_to_copy=False
                )
            mapped = self._registered.map(dtype=wp.vec2f, shape=(n,))
        except RuntimeError as error:
            self.failed = True
            self._registered = None
            warnings.warn(
                f"CUDA-OpenGL interop is unavailable ({error}); frames are copied through the host",
                RuntimeWarning,
                stacklevel=4,
            )
            return False
        wp.launch(interop.shift_to_float32, dim=n, inputs=[V_wp, center], outputs=[mapped], device=V_wp.device)
        # Unmapping orders the kernel's writes before the GL draw that reads them.
        self._registered.unmap()
        return True

    def may_have_back_faces(self, V_wp, view, size) -> bool:
        """:func:`gpumorph.render.may_have_back_faces` for the renderer's triangles on V_wp's device."""
        import warp as wp

        if self._triangles_wp is None or self._triangles_wp.device != V_wp.device:
            self._triangles_wp = wp.array(self._triangles.astype(np.int32), dtype=wp.vec3i, device=V_wp.device)
            self._flag = wp.zeros(1, dtype=wp.int32, device=V_wp.device)
        return may_have_back_faces(V_wp, self._triangles_wp, view, size, self._flag)
