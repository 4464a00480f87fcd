"""Headless rendering of morph frames with moderngl: contexts, colormaps, framing, the Renderer.

Every triangle is filled with one colour, its current rotation angle ``t * a_T`` through a
colormap, or given a :class:`Texturing` with pictures carried on the mesh (and dissolved);
triangles whose signed area is <= 0 in the frame are drawn in a highlight colour, and the mesh
edges can be drawn over the fill. The image maps a world rectangle ``view = (x0, x1, y0,
y1)`` exactly: image y points up in the world, row 0 of the returned array is the top.

The OpenGL context is a parameter: :func:`create_context` is the one place that makes one (EGL:
NVIDIA on a GPU machine, Mesa llvmpipe on a CPU; OSMesa as the second headless route).

Modules: ``context`` (contexts and their limits), ``colormaps``, ``framing`` (sizes, views,
colours, the back-face test), ``programs`` (GL programs from gpumorph.shaders), ``renderer``
(the Renderer), ``yuv420`` (the GPU YUV 4:2:0 pass), ``gl_interop`` (CUDA vertices into GL),
``texture`` (images and UVs of textured morphs: :class:`Texturing`) and ``texture_draw`` (their draw).
"""
from gpumorph.render.colormaps import COLORMAPS, Colormap, colormap_colors, colormap_range, get_colormap, solid_colormap
from gpumorph.render.context import (
    BACKENDS,
    REQUIRED_GL_VERSION,
    OSMesaLoader,
    check_image_size,
    create_context,
    create_egl_context,
    create_osmesa_context,
    image_size_limits,
    max_image_size,
    msaa_samples,
)
from gpumorph.render.framing import (
    DRAWABLE_EXTENT,
    SNAP_PIXELS,
    VIEW_ASPECT_TOLERANCE,
    as_color,
    as_size,
    as_view,
    back_face_margin,
    check_drawable,
    check_view,
    fit_view,
    may_have_back_faces,
    vertex_bounds,
)
from gpumorph.render.programs import PROGRAMS, compile_program
from gpumorph.render.renderer import (
    DEFAULT_BACKGROUND,
    DEFAULT_HIGHLIGHT_COLOR,
    DEFAULT_WIREFRAME_COLOR,
    Renderer,
)
from gpumorph.render.texture import (
    DEFAULT_ANISOTROPY,
    UV_FITS,
    Texturing,
    as_rgba8,
    fit_uv,
    load_image,
    pixel_uv,
    premultiply,
    uv_for,
)
from gpumorph.shaders import load_shader

__all__ = [
    "BACKENDS",
    "COLORMAPS",
    "Colormap",
    "DEFAULT_ANISOTROPY",
    "DEFAULT_BACKGROUND",
    "DEFAULT_HIGHLIGHT_COLOR",
    "DEFAULT_WIREFRAME_COLOR",
    "OSMesaLoader",
    "PROGRAMS",
    "REQUIRED_GL_VERSION",
    "Renderer",
    "Texturing",
    "UV_FITS",
    "DRAWABLE_EXTENT",
    "SNAP_PIXELS",
    "VIEW_ASPECT_TOLERANCE",
    "as_color",
    "as_rgba8",
    "as_size",
    "as_view",
    "back_face_margin",
    "check_image_size",
    "check_drawable",
    "check_view",
    "colormap_colors",
    "colormap_range",
    "compile_program",
    "create_context",
    "create_egl_context",
    "create_osmesa_context",
    "fit_uv",
    "fit_view",
    "get_colormap",
    "image_size_limits",
    "load_image",
    "load_shader",
    "max_image_size",
    "may_have_back_faces",
    "msaa_samples",
    "pixel_uv",
    "premultiply",
    "solid_colormap",
    "uv_for",
    "vertex_bounds",
]
