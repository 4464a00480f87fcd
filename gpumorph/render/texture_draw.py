"""The textured draw of one triangulation: :class:`MeshDraw` with the fill replaced by the
source image carried on the mesh (and cross-dissolved into the target image), on the GPU.

Images go up once, premultiplied by alpha, with mipmaps (trilinear filtering) and anisotropic
filtering; the per-vertex UVs are static buffers beside the vertex buffer, so a CUDA frame
still fills only the vertex buffer (render/gl_interop.py). The fill blends premultiplied colour
over the background (ONE, ONE_MINUS_SRC_ALPHA); the back-face highlight and the edges are
drawn on top of it as in MeshDraw.
"""
from __future__ import annotations

import moderngl
import numpy as np

from gpumorph.errors import UsageError
from gpumorph.render import programs
from gpumorph.render.mesh_draw import MeshDraw
from gpumorph.render.texture import Texturing, premultiply

__all__ = ["TexturedMeshDraw", "mesh_draw_for"]


class TexturedMeshDraw(MeshDraw):
    """MeshDraw whose fill samples ``texturing``'s images (a :class:`Texturing` whose UVs are
    one per vertex of the frames drawn). Made with the context current."""

    def __init__(self, ctx: moderngl.Context, triangles, angles, colormap, wireframe: bool, texturing: Texturing):
        if not isinstance(texturing, Texturing):
            raise UsageError(f"texture must be a gpumorph.render.Texturing, got {type(texturing).__name__}")
        if len(triangles) and int(np.max(triangles)) >= texturing.n_vertices:
            raise UsageError(f"the texture has UVs for {texturing.n_vertices} vertices but the triangles use "
                             f"vertex {int(np.max(triangles))}")
        self.texturing = texturing
        self._texture_vao = None
        self.anisotropy = 1.0
        super().__init__(ctx, triangles, angles, colormap, wireframe)

    def _build(self, triangles, angles, colormap, wireframe) -> None:
        super()._build(triangles, angles, colormap, wireframe)
        ctx, texturing = self.ctx, self.texturing
        self._texture_program = self._keep(programs.compile_program(ctx, "texture"))
        self._texture_program["source_image"].value = 0
        self._texture_program["target_image"].value = 1
        self._source_texture = self._image_texture(texturing.image, "the texture")
        self._source_uv = self._keep(ctx.buffer(np.ascontiguousarray(texturing.uv, dtype=np.float32).tobytes()))
        if texturing.two_images:
            self._target_texture = self._image_texture(texturing.target_image, "the target texture")
            self._target_uv = self._keep(
                ctx.buffer(np.ascontiguousarray(texturing.target_uv, dtype=np.float32).tobytes()))
        else:  # never sampled (weight 0): the source stands in
            self._target_texture, self._target_uv = self._source_texture, self._source_uv

    def _image_texture(self, image, what: str) -> moderngl.Texture:
        ctx = self.ctx
        height, width = image.shape[:2]
        limit = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 0) or 0)
        if limit and max(width, height) > limit:
            device = ctx.info.get("GL_RENDERER", "this OpenGL device")
            raise UsageError(f"{what} is {width}x{height} pixels; {device} takes textures up to {limit} pixels a side")
        texture = self._keep(ctx.texture((width, height), 4, premultiply(image).tobytes(), alignment=1))
        texture.repeat_x = False  # clamp to the edge texels: no wrap-around at the image's borders
        texture.repeat_y = False
        texture.build_mipmaps()
        texture.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        self.anisotropy = float(min(self.texturing.anisotropy, max(1.0, ctx.max_anisotropy)))
        texture.anisotropy = self.anisotropy
        return texture

    def vertex_buffer(self, n: int) -> moderngl.Buffer:
        """MeshDraw's vertex buffer, and the textured vertex array over it and the UV buffers."""
        if n != self.texturing.n_vertices:
            raise UsageError(f"V has {n} vertices but the texture has UVs for {self.texturing.n_vertices}")
        if self.has_vertex_buffer(n):
            return self._vbo
        if self._texture_vao is not None:
            self._texture_vao.release()
            self._objects.remove(self._texture_vao)
            self._texture_vao = None
        vbo = super().vertex_buffer(n)
        self._texture_vao = self._keep(self.ctx.vertex_array(
            self._texture_program,
            [(vbo, "2f", "position"), (self._source_uv, "2f", "source_uv"), (self._target_uv, "2f", "target_uv")],
            self._ibo, index_element_size=4))
        return vbo

    def _draw_fill(self, t: float) -> None:
        ctx, program, fill = self.ctx, self._texture_program, self._fill
        for name in ("scale", "t", "cyclic", "value_range"):
            program[name].value = fill[name].value
        program["weight"].value = self.texturing.weight(t)
        program["tint"].value = self.texturing.tint
        self._source_texture.use(location=0)
        self._target_texture.use(location=1)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        self._texture_vao.render(moderngl.TRIANGLES)
        ctx.disable(moderngl.BLEND)

    def release(self) -> None:
        super().release()
        self._texture_vao = None


def mesh_draw_for(texturing: Texturing | None):
    """The draw class of a renderer: MeshDraw (angle colours) without a texture, else a
    TexturedMeshDraw of ``texturing``; called as ``cls(ctx, triangles, angles, colormap, wireframe)``."""
    if texturing is None:
        return MeshDraw
    return lambda ctx, triangles, angles, colormap, wireframe: TexturedMeshDraw(
        ctx, triangles, angles, colormap, wireframe, texturing)
