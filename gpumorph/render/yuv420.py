"""The GPU pass that turns a drawn frame into planar YUV 4:2:0 bytes (what ffmpeg's yuv420p
input takes): half the bytes of RGB to read back and to pipe to the encoder."""
from __future__ import annotations

import moderngl

from gpumorph.errors import RenderError
from gpumorph.render import programs
from gpumorph.render.context import max_image_size

__all__ = ["Yuv420Pass"]


class Yuv420Pass:
    """shaders/yuv420_fragment.glsl over a frame of ``size = (width, height)``, both even.

    The frame is copied (and resolved, if multisampled) into a texture; one full-screen triangle
    then writes each byte of a width x (1.5 height) R8 target, :attr:`target`: read back bottom
    row first, its bytes are Y, then U, then V. Build it with ``ctx`` current; ``keep(obj)``
    takes each GL object made (the owner releases them) and returns it. Raises RenderError
    (or moderngl.Error) where the context cannot build it.
    """

    def __init__(self, ctx: moderngl.Context, size, keep):
        width, height = size
        rows = (3 * height) // 2
        limit = max_image_size(ctx)
        if rows > limit:
            raise RenderError(f"its {width}x{rows} target exceeds the {limit} px per side this context renders")
        self.ctx = ctx
        self.size = (width, height)
        # Through the module, so that a test can stand in for the compiler.
        self._program = keep(programs.compile_program(ctx, "yuv420"))
        self._frame_texture = keep(ctx.texture((width, height), 4))
        self._frame_fbo = keep(ctx.framebuffer(color_attachments=[self._frame_texture]))
        self.target = keep(ctx.framebuffer(color_attachments=[keep(ctx.renderbuffer((width, rows), 1))]))
        self._vao = keep(ctx.vertex_array(self._program, []))

    def convert(self, frame_fbo: moderngl.Framebuffer) -> None:
        """Convert the frame drawn in ``frame_fbo`` into :attr:`target` (context current)."""
        ctx = self.ctx
        width, height = self.size
        ctx.copy_framebuffer(self._frame_fbo, frame_fbo)
        self.target.use()
        ctx.viewport = (0, 0, width, (3 * height) // 2)
        self._frame_texture.use(location=0)
        self._program["frame"].value = 0
        self._program["size"].value = (width, height)
        self._vao.render(moderngl.TRIANGLES, vertices=3)
