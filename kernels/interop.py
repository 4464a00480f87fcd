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


@wp.kernel
def flag_maybe_back_facing(
    src: wp.array(dtype=wp.vec2d),
    triangles: wp.array(dtype=wp.vec3i),
    linear: wp.float64,
    constant: wp.float64,
    flag: wp.array(dtype=wp.int32),
):
    # flag[0] = 1 if some triangle's signed area (twice, world units) is within the margin
    # of the rasterizer's rounding of zero or below: it may be drawn as a back face. Every
    # writer writes 1, so the result does not depend on their order.
    i = wp.tid()
    f = triangles[i]
    a = src[f[0]]
    e1 = src[f[1]] - a
    e2 = src[f[2]] - a
    cross = e1[0] * e2[1] - e1[1] * e2[0]
    if cross <= linear * (wp.length(e1) + wp.length(e2)) + constant:
        flag[0] = 1
