"""Headless rendering of morph frames with moderngl: contexts, framing, colormaps, the Renderer.

Every triangle is filled with one colour, its current rotation angle ``t * a_T`` through a
colormap; triangles whose signed area is <= 0 in the frame are drawn in a highlight colour, and
the mesh edges can be drawn over the fill. The image maps a world rectangle ``view = (x0, x1, y0,
y1)`` exactly: image y points up in the world, row 0 of the returned array is the top.

The OpenGL context is a parameter: :func:`create_context` is the one place that makes one (EGL:
NVIDIA on a GPU machine, Mesa llvmpipe on a CPU; OSMesa as the second headless route).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import importlib.resources
import math
import time
import warnings
from collections import deque
from dataclasses import dataclass

import moderngl
import numpy as np

from gpumorph.errors import RenderError, UsageError

__all__ = [
    "BACKENDS",
    "COLORMAPS",
    "Colormap",
    "DEFAULT_BACKGROUND",
    "DEFAULT_HIGHLIGHT_COLOR",
    "DEFAULT_WIREFRAME_COLOR",
    "PROGRAMS",
    "Renderer",
    "check_view",
    "colormap_colors",
    "colormap_range",
    "create_context",
    "fit_view",
    "get_colormap",
    "load_shader",
    "as_color",
    "as_size",
    "as_view",
]

BACKENDS = ("auto", "egl", "osmesa")
DEFAULT_BACKGROUND = (1.0, 1.0, 1.0)
DEFAULT_HIGHLIGHT_COLOR = (0.0, 0.0, 0.0)
# (r, g, b, alpha), straight alpha.
DEFAULT_WIREFRAME_COLOR = (0.1, 0.1, 0.1, 0.6)
# Shader stages of each program, as file names in gpumorph.shaders.
PROGRAMS = {
    "fill": {"vertex_shader": "mesh_vertex.glsl", "fragment_shader": "fill_fragment.glsl"},
    "wire": {"vertex_shader": "mesh_vertex.glsl", "fragment_shader": "wire_fragment.glsl"},
    "yuv420": {"vertex_shader": "fullscreen_vertex.glsl", "fragment_shader": "yuv420_fragment.glsl"},
}
# SSBOs and gl_PrimitiveID in the fragment stage.
REQUIRED_GL_VERSION = 430
VIEW_ASPECT_TOLERANCE = 1e-3

_MISSING_PACKAGES_HINT = (
    "install the Debian packages libegl1 libgl1 (EGL) or libosmesa6 (OSMesa), "
    "e.g. apt-get install -y --no-install-recommends libegl1 libgl1 libosmesa6"
)


# ---------------------------------------------------------------------------------------------
# Checked values (the command line's text forms are parsed in gpumorph.cli.values)


def as_size(size) -> tuple[int, int]:
    """A (width, height) pair of whole numbers, each at least 1 -> (width, height)."""
    if isinstance(size, str) or not hasattr(size, "__len__") or len(size) != 2:
        raise UsageError(f"size {size!r} must be (width, height)")
    width, height = size
    try:
        width, height = int(width), int(height)
    except (TypeError, ValueError):
        raise UsageError(f"size {size!r} must be two whole numbers") from None
    if width < 1 or height < 1:
        raise UsageError(f"size {width}x{height} must be at least 1x1 pixels")
    return width, height


def as_view(view) -> tuple[float, float, float, float]:
    """A world rectangle (x0, x1, y0, y1) of finite numbers with x0 < x1 and y0 < y1."""
    try:
        values = tuple(float(part) for part in view)
    except (TypeError, ValueError):
        raise UsageError(f"view {view!r} must be four numbers x0,x1,y0,y1") from None
    if len(values) != 4:
        raise UsageError(f"view {view!r} must be four numbers x0,x1,y0,y1 (got {len(values)})")
    x0, x1, y0, y1 = values
    if not all(math.isfinite(value) for value in values):
        raise UsageError(f"view {view!r} must be finite numbers")
    if not (x0 < x1 and y0 < y1):
        raise UsageError(f"view {view!r} needs x0 < x1 and y0 < y1 (a mirrored view is not supported)")
    return values


def as_color(color):
    """An (r, g, b) sequence of numbers in [0, 1] -> a tuple of floats; None stays None (transparent)."""
    if color is None:
        return None
    try:
        values = tuple(float(v) for v in color)
    except (TypeError, ValueError):
        raise UsageError(f"colour {color!r} must be three numbers in [0, 1]") from None
    if len(values) != 3 or not all(0.0 <= v <= 1.0 for v in values):
        raise UsageError(f"colour {color!r} must be three numbers in [0, 1]")
    return values


# ---------------------------------------------------------------------------------------------
# Framing


def fit_view(bounds, size, margin: float = 0.05) -> tuple[float, float, float, float]:
    """World rectangle holding ``bounds = (x0, x1, y0, y1)`` with the image's aspect ratio.

    The bounds grow by ``margin`` times their larger extent on every side, then the shorter
    side grows symmetrically until width / height equals the image's.
    """
    width, height = as_size(size)
    x0, x1, y0, y1 = (float(v) for v in bounds)
    if not all(math.isfinite(v) for v in (x0, x1, y0, y1)) or x1 < x0 or y1 < y0:
        raise UsageError(f"bounds {bounds!r} must be finite with x0 <= x1 and y0 <= y1")
    extent = max(x1 - x0, y1 - y0)
    if extent <= 0.0:  # a single point: a unit window around it
        extent = 1.0
    pad = margin * extent
    x0, x1, y0, y1 = x0 - pad, x1 + pad, y0 - pad, y1 + pad
    aspect = width / height
    view_width, view_height = max(x1 - x0, 1e-300), max(y1 - y0, 1e-300)
    if view_width / view_height < aspect:
        grow = (view_height * aspect - view_width) / 2.0
        x0, x1 = x0 - grow, x1 + grow
    else:
        grow = (view_width / aspect - view_height) / 2.0
        y0, y1 = y0 - grow, y1 + grow
    return (x0, x1, y0, y1)


def check_view(view, size) -> tuple[float, float, float, float]:
    """An explicit view must have the image's aspect ratio (within 1e-3 relative): it maps exactly."""
    x0, x1, y0, y1 = as_view(view)
    width, height = as_size(size)
    view_aspect = (x1 - x0) / (y1 - y0)
    image_aspect = width / height
    if abs(view_aspect - image_aspect) > VIEW_ASPECT_TOLERANCE * image_aspect:
        raise UsageError(
            f"view {x0:g},{x1:g},{y0:g},{y1:g} has aspect {view_aspect:.4g} (width/height) but the "
            f"image {width}x{height} has {image_aspect:.4g}; give a view of the image's aspect, "
            "or none to fit the mesh"
        )
    return (x0, x1, y0, y1)


# How far the rasterizer may move a vertex, in pixels: snapping to its subpixel grid (1/256
# pixel or finer) and float32 rounding together stay within this.
SNAP_PIXELS = 1.0 / 256.0


def back_face_margin(view, size) -> tuple[float, float]:
    """(linear, constant): a triangle with edges e1, e2 from its first corner (world units)
    and e1 x e2 > linear (|e1| + |e2|) + constant cannot be drawn as a back face, whatever
    the rasterizer's rounding (each corner moved by at most SNAP_PIXELS changes the cross
    product by less than 2 d (|e1| + |e2|) + 4 d^2, d the move in world units)."""
    d = SNAP_PIXELS * (view[1] - view[0]) / size[0]
    return 2.0 * d, 4.0 * d * d


def may_have_back_faces(V_wp, triangles_wp, view, size, flag) -> bool:
    """Whether some triangle may be drawn as a back face (flipped, or too thin to tell), by
    kernels/interop.py's flag_maybe_back_facing on V_wp's Warp device: V_wp vec2d (n,),
    triangles_wp vec3i (m,), flag an int32 (1,) scratch array there; one 4-byte read back."""
    import warp as wp

    from gpumorph.kernels import interop

    linear, constant = back_face_margin(view, size)
    flag.zero_()
    wp.launch(interop.flag_maybe_back_facing, dim=len(triangles_wp),
              inputs=[V_wp, triangles_wp, wp.float64(linear), wp.float64(constant)], outputs=[flag],
              device=V_wp.device)
    return bool(flag.numpy()[0])


def _bounds(V: np.ndarray) -> tuple[float, float, float, float]:
    if len(V) == 0:
        return (-1.0, 1.0, -1.0, 1.0)
    lo, hi = V.min(axis=0), V.max(axis=0)
    return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


# ---------------------------------------------------------------------------------------------
# Colormaps: tables built from formulas in Oklab (Ottosson 2020), where equal distances are
# roughly equally visible differences.


def _oklab_to_linear_srgb(lab: np.ndarray) -> np.ndarray:
    L, a, b = lab[..., 0], lab[..., 1], lab[..., 2]
    l_ = L + 0.3963377774 * a + 0.2158037573 * b
    m_ = L - 0.1055613458 * a - 0.0638541728 * b
    s_ = L - 0.0894841775 * a - 1.2914855480 * b
    l, m, s = l_**3, m_**3, s_**3
    return np.stack(
        [
            4.0767416621 * l - 3.3077115913 * m + 0.2309699292 * s,
            -1.2684380046 * l + 2.6097574011 * m - 0.3413193965 * s,
            -0.0041960863 * l - 0.7034186147 * m + 1.7076147010 * s,
        ],
        axis=-1,
    )


def _linear_to_srgb(rgb: np.ndarray) -> np.ndarray:
    rgb = np.clip(rgb, 0.0, 1.0)
    return np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * np.power(rgb, 1.0 / 2.4) - 0.055)


def _max_chroma(L: np.ndarray, hue: np.ndarray) -> np.ndarray:
    """Largest Oklab chroma at lightness L and hue (radians) that stays inside sRGB."""
    lo, hi = np.zeros_like(hue), np.full_like(hue, 0.5)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        rgb = _oklab_to_linear_srgb(np.stack([L, mid * np.cos(hue), mid * np.sin(hue)], axis=-1))
        inside = np.all((rgb >= 0.0) & (rgb <= 1.0), axis=-1)
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return lo


def _resample_by_arc_length(lab: np.ndarray, count: int, closed: bool) -> np.ndarray:
    """Equal Oklab distance between consecutive entries: the map is perceptually even."""
    points = np.concatenate([lab, lab[:1]]) if closed else lab
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    targets = np.linspace(0.0, arc[-1], count, endpoint=not closed)
    return np.stack([np.interp(targets, arc, points[:, k]) for k in range(3)], axis=-1)


def _cyclic_table(count: int = 256) -> np.ndarray:
    # A circle of constant lightness and chroma: every step of angle is the same visible step.
    # L = 0.75 is where the smallest in-gamut chroma over all hues peaks (about 0.127).
    lightness, chroma, hue0 = 0.75, 0.12, math.radians(250.0)
    hue = hue0 + np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
    lab = np.stack([np.full(count, lightness), chroma * np.cos(hue), chroma * np.sin(hue)], axis=-1)
    return _linear_to_srgb(_oklab_to_linear_srgb(lab))


def _sequential_table(count: int = 256) -> np.ndarray:
    # Dark blue-violet to light yellow: lightness rises linearly, hue turns through blue and
    # green (as viridis does), chroma kept inside the sRGB gamut.
    s = np.linspace(0.0, 1.0, 1024)
    lightness = 0.30 + 0.63 * s
    hue = np.radians(295.0 - 190.0 * s)
    chroma = np.minimum(0.10 + 0.08 * s, 0.92 * _max_chroma(lightness, hue))
    lab = np.stack([lightness, chroma * np.cos(hue), chroma * np.sin(hue)], axis=-1)
    return _linear_to_srgb(_oklab_to_linear_srgb(_resample_by_arc_length(lab, count, closed=False)))


@dataclass(frozen=True)
class Colormap:
    """A colormap table and how angles map onto it.

    table: (k, 3) float32 sRGB in [0, 1]. ``span``: ``"period"`` (cyclic: the table is one turn,
    2*pi), ``"morph"`` (sequential over the morph's whole range of t*a for t in [0, 1], i.e.
    [min(0, min a), max(0, max a)]: the same scale in every frame) or ``"frame"`` (sequential over
    this frame's [min t*a, max t*a]).
    """

    name: str
    table: np.ndarray
    span: str

    @property
    def cyclic(self) -> bool:
        return self.span == "period"


COLORMAPS = {
    "cyclic": ("period", _cyclic_table),
    "sequential": ("morph", _sequential_table),
    "sequential-frame": ("frame", _sequential_table),
}


def get_colormap(colormap) -> Colormap:
    """A name from :data:`COLORMAPS` (or a :class:`Colormap`) -> :class:`Colormap`."""
    if isinstance(colormap, Colormap):
        return colormap
    if colormap not in COLORMAPS:
        raise UsageError(f"colormap {colormap!r} is not one of {', '.join(COLORMAPS)}")
    span, build = COLORMAPS[colormap]
    return Colormap(name=colormap, table=build().astype(np.float32), span=span)


def colormap_range(colormap, angles, t: float) -> tuple[float, float]:
    """(lo, hi) of the values that a sequential map spans in frame t ((0, 2*pi) when cyclic)."""
    colormap = get_colormap(colormap)
    angles = np.asarray(angles, dtype=np.float32)
    if colormap.span == "period" or len(angles) == 0:
        return (0.0, 2.0 * math.pi)
    if colormap.span == "morph":
        return (min(0.0, float(angles.min())), max(0.0, float(angles.max())))
    values = np.float32(t) * angles
    return (float(values.min()), float(values.max()))


def colormap_colors(colormap, angles, t: float) -> np.ndarray:
    """The colour of each triangle in frame t: (m,) angles -> (m, 3) float sRGB in [0, 1].

    The Python twin of ``lookup()`` in fill_fragment.glsl, in the same float32 arithmetic.
    """
    colormap = get_colormap(colormap)
    table = colormap.table.astype(np.float64)
    n = len(table)
    values = np.float32(t) * np.asarray(angles, dtype=np.float32)
    if colormap.cyclic:
        x = values / np.float32(2.0 * math.pi) * np.float32(n)
        x = x - np.float32(n) * np.floor(x / np.float32(n))
        i = np.minimum(np.floor(x).astype(np.int64), n - 1)
        f = (x - i)[:, None]
        return table[i] * (1.0 - f) + table[(i + 1) % n] * f
    lo, hi = (np.float32(v) for v in colormap_range(colormap, angles, t))
    span = hi - lo
    u = np.clip((values - lo) / span, 0.0, 1.0) if span > 0 else np.full_like(values, 0.5)
    x = u * np.float32(n - 1)
    i = np.minimum(np.floor(x).astype(np.int64), n - 2)
    f = (x - i)[:, None]
    return table[i] * (1.0 - f) + table[i + 1] * f


# ---------------------------------------------------------------------------------------------
# Shaders


def load_shader(name: str) -> str:
    """The text of ``gpumorph.shaders/<name>``."""
    resource = importlib.resources.files("gpumorph.shaders").joinpath(name)
    if not resource.is_file():
        raise RenderError(f"shader file {name} is missing from the gpumorph.shaders package")
    return resource.read_text(encoding="utf-8")


def _compile_program(ctx: moderngl.Context, name: str) -> moderngl.Program:
    stages = PROGRAMS[name]
    sources = {stage: load_shader(file_name) for stage, file_name in stages.items()}
    try:
        return ctx.program(**sources)
    except moderngl.Error as error:
        message = str(error)
        # moderngl names the stage that failed (e.g. "fragment_shader") in its message.
        culprits = [file_name for stage, file_name in stages.items() if stage in message]
        where = " and ".join(f"shaders/{file_name}" for file_name in (culprits or stages.values()))
        detail = " ".join(line.strip() for line in message.splitlines() if line.strip() and "=" * 5 not in line)
        raise RenderError(f"{where} failed to compile or link ({name} program): {detail}") from None


# ---------------------------------------------------------------------------------------------
# Contexts


class _OSMesaLoader:
    """moderngl's loader protocol over Debian's libOSMesa.so.8 (glcontext has no OSMesa backend).

    The context draws into its own framebuffers; OSMesa's buffer is a 1x1 placeholder.
    """

    _FORMAT, _RGBA = 0x22, 0x1908
    _DEPTH_BITS, _STENCIL_BITS = 0x30, 0x31
    _PROFILE, _CORE_PROFILE = 0x33, 0x34
    _MAJOR, _MINOR = 0x36, 0x37
    _UNSIGNED_BYTE = 0x1401

    def __init__(self, library: str | None = None):
        names = [library] if library else ["libOSMesa.so.8", ctypes.util.find_library("OSMesa"), "libOSMesa.so"]
        self._lib = None
        errors = []
        for candidate in filter(None, names):
            try:
                self._lib = ctypes.CDLL(candidate)
                break
            except OSError as error:
                errors.append(str(error))
        if self._lib is None:
            raise RenderError(f"OSMesa library not found ({'; '.join(errors) or 'no candidates'})")
        lib = self._lib
        lib.OSMesaCreateContextAttribs.restype = ctypes.c_void_p
        lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
        lib.OSMesaMakeCurrent.restype = ctypes.c_ubyte
        lib.OSMesaMakeCurrent.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_int]
        lib.OSMesaGetProcAddress.restype = ctypes.c_void_p
        lib.OSMesaGetProcAddress.argtypes = [ctypes.c_char_p]
        lib.OSMesaDestroyContext.restype = None
        lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
        attributes = [
            self._FORMAT, self._RGBA, self._DEPTH_BITS, 24, self._STENCIL_BITS, 8,
            self._PROFILE, self._CORE_PROFILE, self._MAJOR, 4, self._MINOR, 5, 0,
        ]  # fmt: skip
        self._context = None
        for major, minor in ((4, 5), (4, 3)):
            attributes[9], attributes[11] = major, minor
            self._context = lib.OSMesaCreateContextAttribs((ctypes.c_int * len(attributes))(*attributes), None)
            if self._context:
                break
        if not self._context:
            raise RenderError("OSMesaCreateContextAttribs could not make an OpenGL 4.3+ core context")
        self._buffer = ctypes.create_string_buffer(4)
        self._make_current()

    def _make_current(self):
        if not self._lib.OSMesaMakeCurrent(self._context, self._buffer, self._UNSIGNED_BYTE, 1, 1):
            raise RenderError("OSMesaMakeCurrent failed")

    def load_opengl_function(self, name: str) -> int:
        return self._lib.OSMesaGetProcAddress(name.encode("ascii")) or 0

    def __enter__(self):
        self._make_current()

    def __exit__(self, *args):
        pass

    def release(self):
        if self._context:
            self._lib.OSMesaDestroyContext(self._context)
            self._context = None


def _create_egl(device_index):
    try:
        return moderngl.create_standalone_context(
            backend="egl", require=REQUIRED_GL_VERSION, device_index=device_index
        )
    except Exception as error:  # glcontext raises bare Exception subclasses for every failure
        raise RenderError(f"EGL: {error}".strip()) from None


def _create_osmesa():
    loader = _OSMesaLoader()
    try:
        moderngl.init_context(loader=loader)
        ctx = moderngl.get_context()
    except Exception as error:
        loader.release()
        raise RenderError(f"OSMesa: {error}") from None
    return ctx


def create_context(backend: str = "auto", device_index: int | None = None) -> moderngl.Context:
    """A headless OpenGL 4.3+ context: the one place where gpumorph makes one.

    backend: ``"egl"`` (NVIDIA's driver on a GPU machine, Mesa llvmpipe without one; device_index
    picks the EGL device), ``"osmesa"`` (Mesa's off-screen library, CPU only) or ``"auto"`` (EGL,
    then OSMesa). Raises RenderError naming the Debian packages to install when none works.
    """
    if backend not in BACKENDS:
        raise UsageError(f"GL backend {backend!r} is not one of {', '.join(BACKENDS)}")
    if device_index is not None:
        if backend == "osmesa":
            raise UsageError("a GL device index applies to the EGL backend only, not osmesa")
        if int(device_index) < 0:
            raise UsageError(f"GL device index {device_index} must be >= 0")
        device_index = int(device_index)
    routes = {"egl": lambda: _create_egl(device_index), "osmesa": _create_osmesa}
    order = ["egl", "osmesa"] if backend == "auto" else [backend]
    if backend == "auto" and device_index is not None:
        order = ["egl"]
    failures = []
    for route in order:
        try:
            ctx = routes[route]()
        except RenderError as error:
            failures.append(str(error))
            continue
        if ctx.version_code < REQUIRED_GL_VERSION:
            version = ctx.version_code
            ctx.release()
            failures.append(f"{route}: OpenGL {version // 100}.{version % 100 // 10} is below the 4.3 needed")
            continue
        return ctx
    raise RenderError(f"no headless OpenGL context could be made ({'; '.join(failures)}); {_MISSING_PACKAGES_HINT}")


def _context_limit(ctx: moderngl.Context) -> int:
    info = ctx.info
    limits = [int(info.get("GL_MAX_TEXTURE_SIZE", 0)), int(info.get("GL_MAX_RENDERBUFFER_SIZE", 0))]
    viewport = info.get("GL_MAX_VIEWPORT_DIMS")
    if viewport:
        limits.extend(int(v) for v in viewport)
    limits = [limit for limit in limits if limit > 0]
    return min(limits) if limits else 4096


# ---------------------------------------------------------------------------------------------
# The renderer


def _unique_edges(triangles: np.ndarray) -> np.ndarray:
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.unique(np.sort(edges, axis=1), axis=0)


class Renderer:
    """Draws frames of one triangulation into images, on one OpenGL context.

    triangles: (m, 3) int, counter-clockwise in the source. angles: (m,) float, the rotation
    angle a_T of each triangle (frame t fills triangle T with colormap(t * a_T)).
    size: (width, height) in pixels, at most the context's texture / renderbuffer limit.
    samples: MSAA samples (0 or 1: none), clamped to the context's maximum.
    view: (x0, x1, y0, y1) world rectangle mapped exactly onto the image (its aspect must be the
    image's), or None to fit each frame's own bounds.
    background: (r, g, b) in [0, 1], or None for a transparent background (RGBA images).

    Precompute once (programs, index and angle buffers, framebuffers), then ``render(V, t)`` per
    frame. Every GL call runs with the context made current, so several contexts can coexist.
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
    ):
        self.ctx = ctx
        triangles = np.asarray(triangles)
        if triangles.ndim != 2 or triangles.shape[1] != 3 or not np.issubdtype(triangles.dtype, np.integer):
            raise UsageError(f"triangles must be an (m, 3) integer array, got {triangles.dtype} {triangles.shape}")
        if len(triangles) and (triangles.min() < 0 or triangles.max() >= 2**32 - 1):
            raise UsageError("triangle vertex indices must be in [0, 2**32 - 1)")
        angles = np.asarray(angles, dtype=np.float64)
        if angles.shape != (len(triangles),):
            raise UsageError(f"angles must have shape ({len(triangles)},) (one per triangle), got {angles.shape}")
        if not np.all(np.isfinite(angles)):
            raise UsageError(f"angle of triangle {int(np.flatnonzero(~np.isfinite(angles))[0])} is not finite")
        self.triangles = triangles.astype(np.int64)
        self.angles = angles
        self.min_vertices = int(triangles.max()) + 1 if len(triangles) else 0
        self.size = as_size(size)
        limit = _context_limit(ctx)
        if max(self.size) > limit:
            renderer = ctx.info.get("GL_RENDERER", "this OpenGL device")
            raise UsageError(
                f"size {self.size[0]}x{self.size[1]} exceeds the largest image {renderer} can render "
                f"({limit} px per side)"
            )
        samples = int(samples)
        if samples < 0:
            raise UsageError(f"samples {samples} must be >= 0")
        self.samples = min(samples, int(ctx.max_samples)) if samples > 1 else 0
        self.view = view
        self.colormap = get_colormap(colormap)
        self.wireframe = bool(wireframe)
        self.highlight_degenerate = bool(highlight_degenerate)
        self.background = as_color(background)
        self.highlight_color = as_color(highlight_color)
        if self.highlight_color is None:
            raise UsageError("the highlight colour must be a colour, not none")
        color = tuple(float(v) for v in wireframe_color)
        if len(color) == 3:
            color = (*color, 1.0)
        if len(color) != 4 or not all(0.0 <= v <= 1.0 for v in color):
            raise UsageError(f"wireframe colour {wireframe_color!r} must be (r, g, b[, alpha]) in [0, 1]")
        self.wireframe_color = color

        self._vbo = None
        self._yuv_fbo = None  # the YUV 4:2:0 pass, made on first use
        self._yuv_ok = None
        self._fill_vao = None
        self._wire_vao = None
        self._n_vertices = 0
        self._registered = None  # wp.RegisteredGLBuffer over the vertex buffer, made on first use
        self._triangles_wp = None  # the triangles on the CUDA device, for the back-face test
        self._back_faces = True  # whether this frame may have back faces (then the highlight pass runs)
        self._interop_failed = False
        self._objects = []
        # profile=True: each frame waits for the GPU after every stage and records the stage
        # times in milliseconds in last_stages (upload, draw, resolve/yuv, read, host): slower,
        # for benchmarks
        self.profile = False
        self.last_stages: dict[str, float] = {}
        self._stage_clock = None
        self._inflight = deque()  # (pixel buffer, yuv420) of the frames submitted, oldest first
        self._free_buffers = []
        try:
            with ctx:
                self._setup()
                self._check_gl("setting up the renderer")
        except moderngl.Error as error:
            self.release()
            raise RenderError(f"OpenGL could not set up a {self.size[0]}x{self.size[1]} renderer: {error}") from None

    @property
    def view(self):
        """(x0, x1, y0, y1) mapped exactly onto the image, or None: fit each frame."""
        return self._view

    @view.setter
    def view(self, view):
        self._view = None if view is None else check_view(view, self.size)

    # -- setup ----------------------------------------------------------------------------------

    def _keep(self, obj):
        self._objects.append(obj)
        return obj

    def _setup(self):
        ctx = self.ctx
        self._fill = self._keep(_compile_program(ctx, "fill"))
        self._wire = self._keep(_compile_program(ctx, "wire"))
        indices = np.ascontiguousarray(self.triangles, dtype=np.uint32)
        self._ibo = self._keep(ctx.buffer(indices.tobytes() if indices.size else b"\0" * 12))
        angles = np.ascontiguousarray(self.angles, dtype=np.float32)
        self._angle_buffer = self._keep(ctx.buffer(angles.tobytes() if angles.size else b"\0" * 4))
        table = np.ones((len(self.colormap.table), 4), dtype=np.float32)
        table[:, :3] = self.colormap.table
        self._table_buffer = self._keep(ctx.buffer(table.tobytes()))
        self._edge_ibo = None
        if self.wireframe:
            edges = np.ascontiguousarray(_unique_edges(self.triangles), dtype=np.uint32)
            self._n_edges = len(edges)
            self._edge_ibo = self._keep(ctx.buffer(edges.tobytes() if edges.size else b"\0" * 8))
        # The framebuffer bound before each frame is bound again after it: a released framebuffer
        # left bound makes moderngl's next framebuffer creation fail (GL_INVALID_OPERATION).
        self._zero_fbo = ctx.detect_framebuffer(0)
        width, height = self.size
        self._resolve_fbo = self._keep(
            ctx.framebuffer(color_attachments=[self._keep(ctx.renderbuffer((width, height), 4))])
        )
        self._draw_fbo = self._resolve_fbo
        if self.samples > 1:
            color = self._keep(ctx.renderbuffer((width, height), 4, samples=self.samples))
            self._draw_fbo = self._keep(ctx.framebuffer(color_attachments=[color]))

    def _ensure_vertex_buffer(self, n: int):
        if n < self.min_vertices:
            raise UsageError(f"V has {n} vertices but the triangles use vertex {self.min_vertices - 1}")
        if self._vbo is not None and n == self._n_vertices:
            return
        ctx = self.ctx
        # Unregister from CUDA while the buffer still exists and the context is current.
        self._registered = None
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

    # -- per frame ------------------------------------------------------------------------------

    def _frame_view(self, bounds) -> tuple[float, float, float, float]:
        return self.view if self.view is not None else fit_view(bounds, self.size)

    @property
    def channels(self) -> int:
        """3 (RGB) with a background colour, 4 (RGBA) with a transparent one."""
        return 3 if self.background is not None else 4

    def render(self, V, t: float, yuv420: bool = False) -> np.ndarray:
        """Frame t of vertices V: (n, 2) float -> (height, width, 3 or 4) uint8, row 0 the top;
        with yuv420, the frame as planar YUV 4:2:0 bytes instead (see :meth:`supports_yuv420`).
        A ``wp.array(dtype=wp.vec2d)`` goes through :meth:`render_device`."""
        self._check_idle("render")
        self.submit(V, t, yuv420)
        return self.collect()

    def render_device(self, V_wp, t: float, yuv420: bool = False) -> np.ndarray:
        """Frame t from a Warp array ``wp.array(dtype=wp.vec2d)`` (n,), without a host round trip.

        On CUDA the vertex buffer is mapped into Warp (``wp.RegisteredGLBuffer``) and filled by a
        kernel (float64 -> float32, relative to the view centre); the GL context must be on the
        same GPU. On the CPU, or where CUDA-GL interop is unavailable, the array is copied through
        the host instead (with a warning, once).
        """
        self._check_idle("render_device")
        self._submit(V_wp, t, yuv420, device=True)
        return self.collect()

    # Frames in flight: the GPU draws frame k and copies it into a pixel buffer while the caller
    # solves frame k + 1; collect() waits only for the copy that was started a frame earlier.
    PIPELINE_DEPTH = 2

    @property
    def pending(self) -> int:
        """Frames submitted and not yet collected."""
        return len(self._inflight)

    def submit(self, V, t: float, yuv420: bool = False) -> None:
        """Draw frame t and start reading it back without waiting for it: :meth:`collect`
        returns the frames in the order they were submitted (at most ``PIPELINE_DEPTH`` pending).
        V: (n, 2) numpy, or ``wp.array(dtype=wp.vec2d)`` (on CUDA filled into OpenGL directly)."""
        self._submit(V, t, yuv420, device=not isinstance(V, np.ndarray) and _is_warp_array(V))

    def collect(self) -> np.ndarray:
        """The oldest submitted frame's pixels (what :meth:`render` returns); waits for its copy."""
        if not self._inflight:
            raise UsageError("no frame was submitted: call submit() first")
        buffer, yuv420 = self._inflight.popleft()
        width, height = self.size
        try:
            with self.ctx:
                if yuv420:
                    image = np.empty((3 * width * height) // 2, dtype=np.uint8)
                else:
                    image = np.empty((height, width, self.channels), dtype=np.uint8)
                buffer.read_into(image, size=image.nbytes)
                self._free_buffers.append(buffer)
                self._check_gl("reading a frame back")
        except moderngl.Error as error:
            raise RenderError(f"OpenGL failed to read a frame back: {error}") from None
        self._mark("read")
        if not yuv420 and self.background is None:
            image = _unpremultiply(image)
        return image

    def _check_idle(self, what: str) -> None:
        if self._inflight:
            raise UsageError(f"{what}() while {len(self._inflight)} submitted frame(s) wait: collect() them first")

    def _submit(self, V, t: float, yuv420: bool, device: bool) -> None:
        if len(self._inflight) >= self.PIPELINE_DEPTH:
            raise UsageError(f"{self.PIPELINE_DEPTH} frames are in flight already: collect() one first")
        if yuv420 and not self.supports_yuv420:
            raise UsageError("YUV 4:2:0 frames need an opaque background and an even width and height")
        with self.ctx:
            self._mark("start")
            view = self._upload_device(V) if device else None
            if view is None:
                view = self._upload_host(V.numpy() if device else V)
            self._mark("upload")
            self._draw_and_start_read(t, view, yuv420)

    def _upload_host(self, V):
        V = np.asarray(V, dtype=np.float64)
        if V.ndim != 2 or V.shape[1] != 2:
            raise UsageError(f"V must be an (n, 2) array, got shape {V.shape}")
        view = self._frame_view(_bounds(V))
        center = np.array([(view[0] + view[1]) / 2.0, (view[2] + view[3]) / 2.0])
        data = np.ascontiguousarray(V - center, dtype=np.float32)
        self._ensure_vertex_buffer(len(V))
        # on the host a back-face test costs about what it saves (in numpy, 5 ms at 100k
        # triangles on two cores, as much as llvmpipe's highlight pass): host frames always
        # get the pass
        self._back_faces = True
        if len(V):
            self._vbo.write(data.tobytes())
        return view

    def _upload_device(self, V_wp):
        """Fill the vertex buffer from a CUDA Warp array; the view, or None where the host route
        must be taken instead (a CPU array, or no CUDA-OpenGL interop)."""
        import warp as wp

        if V_wp.dtype != wp.vec2d or V_wp.ndim != 1:
            raise UsageError(f"V must be a 1-d Warp array of vec2d, got {V_wp.dtype.__name__} with {V_wp.ndim} dims")
        if not V_wp.device.is_cuda or self._interop_failed:
            return None
        from gpumorph.kernels import interop

        n = V_wp.shape[0]
        if self.view is not None:
            view = self.view
        else:
            bounds = wp.array([np.inf, -np.inf, np.inf, -np.inf], dtype=wp.float64, device=V_wp.device)
            wp.launch(interop.vec2d_bounds, dim=n, inputs=[V_wp], outputs=[bounds], device=V_wp.device)
            lo_hi = bounds.numpy()
            view = self._frame_view(tuple(lo_hi) if n else (-1.0, 1.0, -1.0, 1.0))
        center = wp.vec2d((view[0] + view[1]) / 2.0, (view[2] + view[3]) / 2.0)
        self._ensure_vertex_buffer(n)
        if n:
            try:
                if self._registered is None:
                    self._registered = wp.RegisteredGLBuffer(
                        self._vbo.glo, V_wp.device, flags=wp.RegisteredGLBuffer.WRITE_DISCARD, fallback_to_copy=False
                    )
                mapped = self._registered.map(dtype=wp.vec2f, shape=(n,))
            except RuntimeError as error:
                self._interop_failed = True
                self._registered = None
                warnings.warn(
                    f"CUDA-OpenGL interop is unavailable ({error}); frames are copied through the host",
                    RuntimeWarning,
                    stacklevel=3,
                )
                return None
            wp.launch(interop.shift_to_float32, dim=n, inputs=[V_wp, center], outputs=[mapped], device=V_wp.device)
            # Unmapping orders the kernel's writes before the GL draw that reads them.
            self._registered.unmap()
            if self.highlight_degenerate and len(self.triangles):
                # one small read back a frame: the highlight pass (3 of 9 ms of drawing 1M
                # triangles at 4K on an H100) runs only where some triangle may be flipped
                if self._triangles_wp is None or self._triangles_wp.device != V_wp.device:
                    self._triangles_wp = wp.array(self.triangles.astype(np.int32), dtype=wp.vec3i, device=V_wp.device)
                    self._flag = wp.zeros(1, dtype=wp.int32, device=V_wp.device)
                self._back_faces = may_have_back_faces(V_wp, self._triangles_wp, view, self.size, self._flag)
            if self.profile:
                wp.synchronize_device(V_wp.device)
        return view

    @property
    def supports_yuv420(self) -> bool:
        """Frames can be read back as YUV 4:2:0: an opaque background, an even width and height,
        and a context that builds the conversion pass (tried once; RGB is the fallback)."""
        width, height = self.size
        if self.background is None or width % 2 or height % 2:
            return False
        if self._yuv_ok is None:
            try:
                with self.ctx:
                    self._setup_yuv420()
                    self._check_gl("setting up the YUV pass")
                self._yuv_ok = True
            except (RenderError, moderngl.Error) as error:
                warnings.warn(f"no GPU YUV conversion ({error}); MP4 frames go through ffmpeg as RGB",
                              RuntimeWarning, stacklevel=2)
                self._yuv_ok = False
        return self._yuv_ok

    def _setup_yuv420(self) -> None:
        if self._yuv_fbo is not None:
            return
        ctx = self.ctx
        width, height = self.size
        self._yuv_program = self._keep(_compile_program(ctx, "yuv420"))
        self._frame_texture = self._keep(ctx.texture((width, height), 4))
        self._frame_fbo = self._keep(ctx.framebuffer(color_attachments=[self._frame_texture]))
        rows = (3 * height) // 2
        self._yuv_fbo = self._keep(ctx.framebuffer(color_attachments=[self._keep(ctx.renderbuffer((width, rows), 1))]))
        self._yuv_vao = self._keep(ctx.vertex_array(self._yuv_program, []))

    def _convert_yuv420(self) -> None:
        """Convert the frame just drawn to planar YUV 4:2:0 on the GPU, into the YUV target."""
        ctx = self.ctx
        width, height = self.size
        self._setup_yuv420()
        ctx.copy_framebuffer(self._frame_fbo, self._draw_fbo)
        self._yuv_fbo.use()
        ctx.viewport = (0, 0, width, (3 * height) // 2)
        self._frame_texture.use(location=0)
        self._yuv_program["frame"].value = 0
        self._yuv_program["size"].value = (width, height)
        self._yuv_vao.render(moderngl.TRIANGLES, vertices=3)

    def _pixel_buffer(self):
        """A pixel buffer for one frame's readback (RGBA at most), reused once collected."""
        if self._free_buffers:
            return self._free_buffers.pop()
        width, height = self.size
        return self._keep(self.ctx.buffer(reserve=width * height * 4, dynamic=True))

    def _draw_and_start_read(self, t: float, view, yuv420: bool = False) -> None:
        ctx = self.ctx
        width, height = self.size
        x0, x1, y0, y1 = view
        previous_fbo = ctx.fbo if ctx.fbo is not None else self._zero_fbo
        try:
            self._draw_fbo.use()
            ctx.viewport = (0, 0, width, height)
            ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
            # The frame is drawn upside down (world y down the framebuffer's rows), so that it
            # reads back top row first with no flip on the host; that mirror turns the source's
            # counter-clockwise triangles clockwise on screen, so clockwise is the front face.
            ctx.front_face = "cw"
            if self.background is None:
                ctx.clear(0.0, 0.0, 0.0, 0.0)
            else:
                ctx.clear(*self.background, 1.0)
            fill = self._fill
            fill["scale"].value = (2.0 / (x1 - x0), -2.0 / (y1 - y0))
            fill["t"].value = float(t)
            fill["cyclic"].value = 1 if self.colormap.cyclic else 0
            fill["value_range"].value = colormap_range(self.colormap, self.angles, t)
            fill["highlight"].value = 1 if self.highlight_degenerate else 0
            fill["highlight_color"].value = (*self.highlight_color, 1.0)
            self._angle_buffer.bind_to_storage_buffer(0)
            self._table_buffer.bind_to_storage_buffer(1)
            if len(self.triangles):
                self._fill_vao.render(moderngl.TRIANGLES)
                if self.highlight_degenerate and self._back_faces:
                    # Redraw only the back faces (flipped triangles) so that they show on top of
                    # whatever overlaps them; the rasterizer culls the rest. Skipped in frames
                    # where no triangle can be a back face (may_have_back_faces). (A single pass with
                    # the flipped ones nearer in a depth test drew slower on an H100: 10.7 vs 9.1
                    # ms at 4K, 4x MSAA, 1M triangles.)
                    ctx.enable(moderngl.CULL_FACE)
                    ctx.cull_face = "front"
                    self._fill_vao.render(moderngl.TRIANGLES)
                    ctx.disable(moderngl.CULL_FACE)
                if self.wireframe and self._n_edges:
                    r, g, b, alpha = self.wireframe_color
                    self._wire["scale"].value = fill["scale"].value
                    self._wire["line_color"].value = (r * alpha, g * alpha, b * alpha, alpha)
                    ctx.enable(moderngl.BLEND)
                    ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
                    self._wire_vao.render(moderngl.LINES)
                    ctx.disable(moderngl.BLEND)
            self._mark("draw")
            if yuv420:
                self._convert_yuv420()
                source, components = self._yuv_fbo, 1
                self._mark("resolve+yuv")
            else:
                if self._draw_fbo is not self._resolve_fbo:
                    ctx.copy_framebuffer(self._resolve_fbo, self._draw_fbo)
                source, components = self._resolve_fbo, self.channels
                self._mark("resolve")
            buffer = self._pixel_buffer()
            # into a pixel buffer: the copy runs on the GPU's side while the caller goes on
            source.read_into(buffer, components=components, alignment=1)
            self._inflight.append((buffer, yuv420))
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
        if not self._objects:
            self._registered = None
            return
        with self.ctx:
            # Unregister from CUDA first: with the context current and the buffer still alive.
            self._registered = None
            for obj in reversed(self._objects):
                obj.release()
        self._objects.clear()
        self._vbo = self._fill_vao = self._wire_vao = None
        self._inflight.clear()
        self._free_buffers.clear()

    def __enter__(self):
        return self

    def __exit__(self, *args):
        self.release()


def _is_warp_array(V) -> bool:
    import warp as wp

    return isinstance(V, wp.array)


def _unpremultiply(image: np.ndarray) -> np.ndarray:
    # Resolved MSAA edges and blended lines are premultiplied by coverage; PNG wants straight alpha.
    alpha = image[..., 3:4].astype(np.float32)
    partial = (alpha > 0) & (alpha < 255)
    if not partial.any():
        return image
    rgb = image[..., :3].astype(np.float32)
    straight = np.where(partial, np.minimum(rgb * 255.0 / np.maximum(alpha, 1.0) + 0.5, 255.0), rgb)
    out = image.copy()
    out[..., :3] = straight.astype(np.uint8)
    return out
