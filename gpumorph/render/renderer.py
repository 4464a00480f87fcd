"""The Renderer: draws frames of one triangulation into images, on one OpenGL context."""
from __future__ import annotations

import contextlib
import time
import warnings

import moderngl
import numpy as np

from gpumorph.errors import RenderError, UsageError
from gpumorph.render.colormaps import get_colormap
from gpumorph.render.context import check_image_size, color_target, msaa_samples
from gpumorph.render.framing import (as_color, as_size, as_triangles_and_angles, as_wireframe_color, check_view,
                                     fit_view, vertex_bounds)
from gpumorph.render.gl_interop import WarpGLUpload
from gpumorph.render.readback import FrameReadback
from gpumorph.render.texture_draw import mesh_draw_for
from gpumorph.render.yuv420 import Yuv420Pass

__all__ = ["DEFAULT_BACKGROUND", "DEFAULT_HIGHLIGHT_COLOR", "DEFAULT_WIREFRAME_COLOR", "Renderer"]

DEFAULT_BACKGROUND = (1.0, 1.0, 1.0)
DEFAULT_HIGHLIGHT_COLOR = (0.0, 0.0, 0.0)
# (r, g, b, alpha), straight alpha.
DEFAULT_WIREFRAME_COLOR = (0.1, 0.1, 0.1, 0.6)
# The view of a frame without vertices.
_EMPTY_BOUNDS = (-1.0, 1.0, -1.0, 1.0)


class Renderer:
    """Draws frames of one triangulation into images, on one OpenGL context.

    triangles: (m, 3) int, counter-clockwise in the source. angles: (m,) float, the rotation
    angle a_T of each triangle (frame t fills triangle T with colormap(t * a_T)).
    size: (width, height) in pixels, at most the context's :func:`~gpumorph.render.max_image_size`
    (else UsageError naming the GL limit; also where the driver cannot allocate the framebuffers).
    samples: MSAA samples (0 or 1: none); rounded down to a power of two and clamped to the
    context's maximum (:func:`~gpumorph.render.msaa_samples`): ``self.samples`` is the count used.
    view: (x0, x1, y0, y1) world rectangle mapped exactly onto the image (its aspect must be the
    image's), or None to fit each frame's own bounds.
    background: (r, g, b) in [0, 1], or None for a transparent background (RGBA images).
    texture: a :class:`~gpumorph.render.Texturing` (images and per-vertex UVs) to fill with instead.

    Precompute once (programs, index and angle buffers, framebuffers), then ``render(V, t)`` per
    frame. Every GL call runs with the context made current, so several contexts can coexist;
    moderngl contexts do not nest, so call its methods outside ``with ctx:``.
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        triangles,
        angles,
        *,
        size=(1280, 720),
        samples: int = 4,
        view=None,
        colormap="cyclic",
        wireframe: bool = False,
        highlight_degenerate: bool = True,
        background=DEFAULT_BACKGROUND,
        highlight_color=DEFAULT_HIGHLIGHT_COLOR,
        wireframe_color=DEFAULT_WIREFRAME_COLOR,
        texture=None,
    ):
        self.ctx = ctx
        self.texture = texture
        self.triangles, self.angles = as_triangles_and_angles(triangles, angles)
        triangles = self.triangles
        self.min_vertices = int(triangles.max()) + 1 if len(triangles) else 0
        self.size = as_size(size)
        check_image_size(ctx, self.size)
        self.samples = msaa_samples(ctx, samples)
        self.view = view
        self.colormap = get_colormap(colormap)
        self.wireframe = bool(wireframe)
        self.highlight_degenerate = bool(highlight_degenerate)
        self.background = as_color(background)
        self.highlight_color = as_color(highlight_color)
        if self.highlight_color is None:
            raise UsageError("the highlight colour must be a colour, not none")
        self.wireframe_color = as_wireframe_color(wireframe_color)

        self._mesh = None
        self._held = False  # inside current()
        self._yuv = None  # the Yuv420Pass, made on first use
        self._yuv_ok = None
        self._interop = WarpGLUpload(self.triangles)
        self._back_faces = True  # whether this frame may have back faces (then the highlight pass runs)
        self._objects = []
        # profile=True: each frame waits for the GPU after every stage and records the stage
        # times in milliseconds in last_stages (upload, draw, resolve/yuv, read, host): slower,
        # for benchmarks
        self.profile = False
        self.last_stages: dict[str, float] = {}
        self._stage_clock = None
        self._readback = FrameReadback(ctx, self.size, self._keep)
        try:
            with ctx:
                self._setup()
                self._check_gl("setting up the renderer")
        except moderngl.Error as error:
            self.release()
            raise RenderError(f"OpenGL could not set up a {self.size[0]}x{self.size[1]} renderer: {error}") from None
        except (UsageError, RenderError):
            self.release()
            raise

    @property
    def view(self):
        """(x0, x1, y0, y1) mapped exactly onto the image, or None: fit each frame."""
        return self._view

    @view.setter
    def view(self, view):
        self._view = None if view is None else check_view(view, self.size)

    @property
    def channels(self) -> int:
        """3 (RGB) with a background colour, 4 (RGBA) with a transparent one."""
        return 3 if self.background is not None else 4

    @property
    def back_face_pass(self) -> bool:
        """Whether the last submitted frame was drawn with the back-face highlight pass (True
        before the first): see the ``back_faces`` argument of :meth:`submit`."""
        return self.highlight_degenerate and len(self.triangles) > 0 and self._back_faces

    @property
    def interop_failed(self) -> bool:
        """True once CUDA-OpenGL interop failed on this renderer (with a RuntimeWarning): its
        CUDA frames are then copied through the host."""
        return self._interop.failed

    # -- setup ----------------------------------------------------------------------------------

    def _keep(self, obj):
        self._objects.append(obj)
        return obj

    def _setup(self):
        ctx = self.ctx
        self._mesh = mesh_draw_for(self.texture)(ctx, self.triangles, self.angles, self.colormap, self.wireframe)
        # The framebuffer bound before each frame is bound again after it: a released framebuffer
        # left bound makes moderngl's next framebuffer creation fail (GL_INVALID_OPERATION).
        self._zero_fbo = ctx.detect_framebuffer(0)
        # The multisampled target first: the largest, and the one a driver is likeliest to refuse.
        draw_fbo = color_target(ctx, self.size, self.samples, self._keep) if self.samples > 1 else None
        self._resolve_fbo = color_target(ctx, self.size, 0, self._keep)
        self._draw_fbo = draw_fbo if draw_fbo is not None else self._resolve_fbo

    def _vertex_buffer(self, n: int) -> moderngl.Buffer:
        if n < self.min_vertices:
            raise UsageError(f"V has {n} vertices but the triangles use vertex {self.min_vertices - 1}")
        if not self._mesh.has_vertex_buffer(n):
            # Unregister from CUDA while the buffer still exists and the context is current.
            self._interop.forget_buffer()
        return self._mesh.vertex_buffer(n)

    @property
    def supports_yuv420(self) -> bool:
        """Frames can be read back as YUV 4:2:0: an opaque background, an even width and height,
        and a context that builds the conversion pass (tried once; RGB is the fallback)."""
        width, height = self.size
        if self.background is None or width % 2 or height % 2:
            return False
        if self._yuv_ok is None:
            try:
                with self._current():
                    self._yuv = Yuv420Pass(self.ctx, self.size, self._keep)
                    self._check_gl("setting up the YUV pass")
                self._yuv_ok = True
            except (RenderError, moderngl.Error) as error:
                warnings.warn(f"no GPU YUV conversion ({error}); MP4 frames go through ffmpeg as RGB",
                              RuntimeWarning, stacklevel=2)
                self._yuv_ok = False
        return self._yuv_ok

    # -- per frame ------------------------------------------------------------------------------

    def render(self, V, t: float, yuv420: bool = False, *, back_faces: bool | None = None) -> np.ndarray:
        """Frame t of vertices V: (n, 2) float -> (height, width, 3 or 4) uint8, row 0 the top;
        with yuv420, the frame as planar YUV 4:2:0 bytes instead (see :meth:`supports_yuv420`).
        A ``wp.array(dtype=wp.vec2d)`` goes through :meth:`render_device`. back_faces: as in
        :meth:`submit`."""
        self._check_idle("render")
        self.submit(V, t, yuv420, back_faces=back_faces)
        return self.collect()

    def render_device(self, V_wp, t: float, yuv420: bool = False, *, back_faces: bool | None = None) -> np.ndarray:
        """Frame t from a Warp array ``wp.array(dtype=wp.vec2d)`` (n,), without a host round trip.

        On CUDA the vertex buffer is mapped into Warp (``wp.RegisteredGLBuffer``) and filled by a
        kernel (float64 -> float32, relative to the view centre); the GL context must be on the
        same GPU. On the CPU, or where CUDA-GL interop is unavailable, the array is copied through
        the host instead (with a warning, once; :attr:`interop_failed`).
        """
        self._check_idle("render_device")
        self._submit(V_wp, t, yuv420, True, back_faces)
        return self.collect()

    # Frames in flight: the GPU draws frame k and copies it into a pixel buffer while the caller
    # solves frame k + 1; collect() waits only for the copy that was started a frame earlier.
    PIPELINE_DEPTH = 2

    @property
    def lends_frames(self) -> bool:
        """Whether collect(lend=True) lends the pixel buffers (readback route "persistent")."""
        return self._readback.host_copy == "persistent"

    @property
    def pending(self) -> int:
        """Frames submitted and not yet collected."""
        return len(self._readback)

    def submit(self, V, t: float, yuv420: bool = False, *, back_faces: bool | None = None, angles=None) -> None:
        """Draw frame t and start reading it back without waiting for it: :meth:`collect`
        returns the frames in the order they were submitted (at most ``PIPELINE_DEPTH`` pending).
        V: (n, 2) numpy, or ``wp.array(dtype=wp.vec2d)`` (on CUDA filled into OpenGL directly).

        back_faces: whether some triangle may be a back face (flipped) in this frame, i.e.
        whether the highlight pass that draws them on top runs (with ``highlight_degenerate``).
        None (default): host frames always get the pass; CUDA frames get it where a test on
        the device finds some triangle that may be one. True or False: the caller says so.
        angles: this frame's angle of each triangle (m,), drawn in place of t * a_T (a chain's).
        """
        self._submit(V, t, yuv420, not isinstance(V, np.ndarray) and _is_warp_array(V), back_faces, angles)

    def collect(self, lend: bool = False):
        """The oldest submitted frame's pixels (what :meth:`render` returns); waits for its copy.
        lend: (pixels, release) in place of a copy where the readback route can lend its pixel
        buffer (see :meth:`FrameReadback.collect <gpumorph.render.readback.FrameReadback.collect>`)."""
        if not len(self._readback):
            raise UsageError("no frame was submitted: call submit() first")
        try:
            with self._current():
                image = self._readback.collect(lend)
                self._check_gl("reading a frame back")
        except moderngl.Error as error:
            raise RenderError(f"OpenGL failed to read a frame back: {error}") from None
        self._mark("read")
        return image

    @contextlib.contextmanager
    def current(self):
        """Keep the context current through the block, for a loop of frames: inside it the
        renderer's calls do not make it current and release it each time (eglMakeCurrent twice
        a call); nothing else may use ``with ctx:`` inside it."""
        with self.ctx:
            self._held = True
            try:
                yield self
            finally:
                self._held = False

    def _current(self):
        return contextlib.nullcontext() if self._held else self.ctx

    def _check_idle(self, what: str) -> None:
        if len(self._readback):
            raise UsageError(f"{what}() while {len(self._readback)} submitted frame(s) wait: collect() them first")

    def _submit(self, V, t: float, yuv420: bool, device: bool, back_faces: bool | None, angles=None) -> None:
        if self._mesh is None:
            raise UsageError("the renderer was released")
        if len(self._readback) >= self.PIPELINE_DEPTH:
            raise UsageError(f"{self.PIPELINE_DEPTH} frames are in flight already: collect() one first")
        if yuv420 and not self.supports_yuv420:
            raise UsageError("YUV 4:2:0 frames need an opaque background and an even width and height")
        with self._current():
            self._mark("start")
            view = self._upload_device(V, test_back_faces=back_faces is None) if device else None
            if view is None:
                view = self._upload_host(V.numpy() if device else V)
            if back_faces is not None:
                self._back_faces = bool(back_faces)
            self._mark("upload")
            self._draw_and_start_read(t, view, yuv420, angles)

    def _frame_view(self, bounds) -> tuple[float, float, float, float]:
        return self.view if self.view is not None else fit_view(bounds, self.size)

    def _upload_host(self, V):
        V = np.asarray(V, dtype=np.float64)
        if V.ndim != 2 or V.shape[1] != 2:
            raise UsageError(f"V must be an (n, 2) array, got shape {V.shape}")
        view = self._frame_view(vertex_bounds(V) if len(V) else _EMPTY_BOUNDS)
        center = np.array([(view[0] + view[1]) / 2.0, (view[2] + view[3]) / 2.0])
        data = np.ascontiguousarray(V - center, dtype=np.float32)
        vbo = self._vertex_buffer(len(V))
        # On the host a back-face test costs about what the pass it would save does.
        self._back_faces = True
        if len(V):
            vbo.write(data.tobytes())
        return view

    def _upload_device(self, V_wp, test_back_faces: bool):
        """Fill the vertex buffer from a CUDA Warp array; the view, or None where the host route
        must be taken instead (a CPU array, or no CUDA-OpenGL interop)."""
        import warp as wp

        if V_wp.dtype != wp.vec2d or V_wp.ndim != 1:
            raise UsageError(f"V must be a 1-d Warp array of vec2d, got {V_wp.dtype.__name__} with {V_wp.ndim} dims")
        if not V_wp.device.is_cuda or self._interop.failed:
            return None
        n = V_wp.shape[0]
        view = self.view if self.view is not None else self._frame_view(vertex_bounds(V_wp) if n else _EMPTY_BOUNDS)
        center = wp.vec2d((view[0] + view[1]) / 2.0, (view[2] + view[3]) / 2.0)
        vbo = self._vertex_buffer(n)
        if n:
            if not self._interop.write(vbo, V_wp, center):
                return None
            if test_back_faces and self.highlight_degenerate and len(self.triangles):
                # One 4-byte read back a frame: the highlight pass is a sizeable share of the
                # drawing, so it runs only where some triangle may be flipped.
                self._back_faces = self._interop.may_have_back_faces(V_wp, view, self.size)
            if self.profile:
                wp.synchronize_device(V_wp.device)
        return view

    def _draw_and_start_read(self, t: float, view, yuv420: bool = False, angles=None) -> None:
        ctx = self.ctx
        previous_fbo = ctx.fbo if ctx.fbo is not None else self._zero_fbo
        try:
            self._draw_fbo.use()
            self._mesh.draw(t, view, self.size, background=self.background,
                            highlight_color=self.highlight_color if self.highlight_degenerate else None,
                            back_face_pass=self._back_faces, wireframe_color=self.wireframe_color, angles=angles)
            self._mark("draw")
            if yuv420:
                self._yuv.convert(self._draw_fbo)
                source, components = self._yuv.target, 1
                self._mark("resolve+yuv")
            else:
                if self._draw_fbo is not self._resolve_fbo:
                    ctx.copy_framebuffer(self._resolve_fbo, self._draw_fbo)
                source, components = self._resolve_fbo, self.channels
                self._mark("resolve")
            self._readback.start(source, components, yuv420)
            previous_fbo.use()
            self._check_gl("converting a frame to YUV" if yuv420 else "rendering a frame")
        except moderngl.Error as error:
            raise RenderError(f"OpenGL failed to render a frame: {error}") from None

    def _mark(self, stage: str) -> None:
        if not self.profile:
            return
        self.ctx.finish()
        now = time.perf_counter()
        if stage != "start":
            self.last_stages[stage] = 1e3 * (now - self._stage_clock)
        else:
            self.last_stages = {}
        self._stage_clock = now

    def _check_gl(self, what: str):
        error = self.ctx.error
        if error != "GL_NO_ERROR":
            raise RenderError(f"OpenGL reported {error} while {what}")

    def release(self):
        """Free the GL objects (the context stays the caller's)."""
        if not self._objects and self._mesh is None:
            self._interop.forget_buffer()
            return
        with self.ctx:
            # Unregister from CUDA first: with the context current and the buffer still alive.
            self._interop.forget_buffer()
            self._readback.clear()  # the fences of frames not collected
            for obj in reversed(self._objects):
                obj.release()
            if self._mesh is not None:
                self._mesh.release()
        self._objects.clear()
        self._mesh = None

    def __enter__(self):
        return self

    def __exit__(self, *args):
        self.release()


def _is_warp_array(V) -> bool:
    import warp as wp

    return isinstance(V, wp.array)
