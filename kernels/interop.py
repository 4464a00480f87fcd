"""Kernels for handing frames to OpenGL: float64 vertices into a mapped float32 vertex buffer."""
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def shift_to_float32(
    src: wp.array(dtype=wp.vec2d),
    center: wp.vec2d,
    dst: wp.array(dtype=wp.vec2f),
):
    # Subtracting the view centre in float64 first keeps float32's precision for far-off meshes.
    i = wp.tid()
    d = src[i] - center
    dst[i] = wp.vec2f(wp.float32(d[0]), wp.float32(d[1]))


@wp.kernel
def vec2d_bounds(
    src: wp.array(dtype=wp.vec2d),
    bounds: wp.array(dtype=wp.float64),
):
    # bounds = (x_min, x_max, y_min, y_max), initialised to (+inf, -inf, +inf, -inf).
    i = wp.tid()
    p = src[i]
    wp.atomic_min(bounds, 0, p[0])
    wp.atomic_max(bounds, 1, p[0])
    wp.atomic_min(bounds, 2, p[1])
    wp.atomic_max(bounds, 3, p[1])
