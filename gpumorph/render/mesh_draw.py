"""The mesh on the GPU and the draw of one frame: each triangle filled with colormap(t * a_T),
the flipped ones redrawn on top in the highlight colour, the edges over the fill."""
from __future__ import annotations

import moderngl
import numpy as np

from gpumorph.errors import UsageError
from gpumorph.render import programs
from gpumorph.render.colormaps import Colormap, colormap_range

__all__ = ["MeshDraw"]


class MeshDraw:
    """The GL programs and buffers of one triangulation, on ``ctx`` (made with it current).

    triangles: (m, 3) int64, counter-clockwise in the source; angles: (m,) float64, a_T;
    colormap: a :class:`Colormap`; wireframe: whether :meth:`draw` can draw the edges.
    The vertex buffer is (re)made for each vertex count by :meth:`vertex_buffer`.
    """

    def __init__(self, ctx: moderngl.Context, triangles, angles, colormap: Colormap, wireframe: bool):
        self.ctx = ctx
        self.triangles = triangles
        self.angles = angles
        self.colormap = colormap
        self.wireframe = wireframe
        self._objects = []
        self._own_angles = False  # the angle buffer holds a frame's own angles, not a_T
        self._vbo = self._fill_vao = self._wire_vao = None
        self._n_vertices = 0
        try:
            self._build(triangles, angles, colormap, wireframe)
        except Exception:
            self.release()
            raise

    def _build(self, triangles, angles, colormap, wireframe) -> None:
        ctx = self.ctx
        # Through the module, so that a test can stand in for the compiler.
        self._fill = self._keep(programs.compile_program(ctx, "fill"))
        self._wire = self._keep(programs.compile_program(ctx, "wire"))
        indices = np.ascontiguousarray(triangles, dtype=np.uint32)
        self._ibo = self._keep(ctx.buffer(indices.tobytes() if indices.size else b"\0" * 12))
        angles32 = np.ascontiguousarray(angles, dtype=np.float32)
        self._angle_buffer = self._keep(ctx.buffer(angles32.tobytes() if angles32.size else b"\0" * 4))
        table = np.ones((len(colormap.table), 4), dtype=np.float32)
        table[:, :3] = colormap.table
        self._table_buffer = self._keep(ctx.buffer(table.tobytes()))
        self._edge_ibo = None
        self._n_edges = 0
        if wireframe:
            edges = np.ascontiguousarray(_unique_edges(triangles), dtype=np.uint32)
            self._n_edges = len(edges)
            self._edge_ibo = self._keep(ctx.buffer(edges.tobytes() if edges.size else b"\0" * 8))

    def _keep(self, obj):
        self._objects.append(obj)
        return obj

    def has_vertex_buffer(self, n: int) -> bool:
        """Whether the vertex buffer holds n vertices already."""
        return self._vbo is not None and n == self._n_vertices

    def vertex_buffer(self, n: int) -> moderngl.Buffer:
        """The vertex buffer for n vertices (vec2 float32 each), made anew where n changed (the
        old one released: unregister it from CUDA first)."""
        if self.has_vertex_buffer(n):
            return self._vbo
        ctx = self.ctx
        for obj in (self._fill_vao, self._wire_vao, self._vbo):
            if obj is not None:
                obj.release()
                self._objects.remove(obj)
        self._n_vertices = n
        self._vbo = self._keep(ctx.buffer(reserve=max(n, 1) * 8, dynamic=True))
        self._fill_vao = self._keep(
            ctx.vertex_array(self._fill, [(self._vbo, "2f", "position")], self._ibo, index_element_size=4)
        )
        if self.wireframe:
            self._wire_vao = self._keep(
                ctx.vertex_array(self._wire, [(self._vbo, "2f", "position")], self._edge_ibo, index_element_size=4)
            )
        return self._vbo

    def draw(self, t: float, view, size, *, background, highlight_color, back_face_pass: bool,
             wireframe_color, angles=None) -> None:
        """Frame t into the bound framebuffer of ``size``, the vertices relative to the centre
        of ``view``; background (r, g, b) or None (transparent); highlight_color (r, g, b) or
        None (no highlight); back_face_pass: redraw the back faces on top; wireframe_color
        (r, g, b, alpha) straight alpha, for the edges where the mesh has them; angles: None
        (triangle T gets colormap(t * a_T)) or this frame's own angle of each triangle (m,), as
        a keyframe chain's cumulative angles (a sequential map then spans a_T's range, or with
        span "frame" these angles' range)."""
        ctx = self.ctx
        width, height = size
        x0, x1, y0, y1 = view
        ctx.viewport = (0, 0, width, height)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
        # The frame is drawn upside down (world y down the framebuffer's rows), so that it
        # reads back top row first with no flip on the host; that mirror turns the source's
        # counter-clockwise triangles clockwise on screen, so clockwise is the front face.
        ctx.front_face = "cw"
        if background is None:
            ctx.clear(0.0, 0.0, 0.0, 0.0)
        else:
            ctx.clear(*background, 1.0)
        fill = self._fill
        fill["scale"].value = (2.0 / (x1 - x0), -2.0 / (y1 - y0))
        span_angles, t = self._frame_angles(angles, t)
        fill["t"].value = float(t)
        fill["cyclic"].value = 1 if self.colormap.cyclic else 0
        fill["value_range"].value = colormap_range(self.colormap, span_angles, t)
        fill["highlight"].value = 1 if highlight_color is not None else 0
        fill["highlight_color"].value = (*(highlight_color or (0.0, 0.0, 0.0)), 1.0)
        self._angle_buffer.bind_to_storage_buffer(0)
        self._table_buffer.bind_to_storage_buffer(1)
        if not len(self.triangles):
            return
        self._draw_fill(t)
        if highlight_color is not None and back_face_pass:
            # Redraw only the back faces (flipped triangles) so that they show on top of whatever
            # overlaps them; the rasterizer culls the rest. Two passes drew faster than one with
            # the flipped triangles nearer in a depth test (BENCHMARKS.md).
            ctx.enable(moderngl.CULL_FACE)
            ctx.cull_face = "front"
            self._fill_vao.render(moderngl.TRIANGLES)
            ctx.disable(moderngl.CULL_FACE)
        if self.wireframe and self._n_edges:
            r, g, b, alpha = wireframe_color
            self._wire["scale"].value = fill["scale"].value
            self._wire["line_color"].value = (r * alpha, g * alpha, b * alpha, alpha)
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
            self._wire_vao.render(moderngl.LINES)
            ctx.disable(moderngl.BLEND)

    def _draw_fill(self, t: float) -> None:
        """The fill of every triangle (the fill program's uniforms and buffers are set)."""
        self._fill_vao.render(moderngl.TRIANGLES)

    def _frame_angles(self, angles, t: float):
        """(the angles a sequential map's range comes from, the shader's t) of one frame, the
        angle buffer filled with this frame's own angles (t 1) or a_T again (t itself)."""
        if angles is None:
            if self._own_angles:
                self._angle_buffer.write(np.ascontiguousarray(self.angles, dtype=np.float32).tobytes())
                self._own_angles = False
            return self.angles, t
        values = np.ascontiguousarray(angles, dtype=np.float32)
        if values.shape != (len(self.triangles),):
            raise UsageError(f"frame angles must have shape ({len(self.triangles)},), got {values.shape}")
        if values.size:
            self._angle_buffer.write(values.tobytes())
        self._own_angles = True
        return (values if self.colormap.span == "frame" else self.angles), 1.0

    def release(self) -> None:
        """Free the GL objects (context current; unregister the vertex buffer from CUDA first)."""
        for obj in reversed(self._objects):
            obj.release()
        self._objects.clear()
        self._vbo = self._fill_vao = self._wire_vao = None


def _unique_edges(triangles: np.ndarray) -> np.ndarray:
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.unique(np.sort(edges, axis=1), axis=0)
