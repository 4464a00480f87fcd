"""Warp kernels of the morph: per-triangle polar decomposition, per-frame right-hand side and
per-frame signed areas. Leaves only: no I/O, no policy; gpumorph.morph launches them.

Conventions (README.md, "Conventions"): E_P = [p_j - p_i, p_k - p_i] (columns), A = E_Q E_P^-1 = R(a0) S,
a0 = atan2(A10 - A01, A00 + A11), S = R(a0)^T A. g_{T,l} are the rows of
D = [[-1, -1], [1, 0], [0, 1]] E_P^-1, so that B_T(V) = sum_l v_l g_l^T.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def rotation(a: wp.float64) -> wp.mat22d:
    c = wp.cos(a)
    s = wp.sin(a)
    return wp.mat22d(c, -s, s, c)


@wp.func
def edge_matrix(x: wp.array(dtype=wp.vec2d), i: int, j: int, k: int) -> wp.mat22d:
    e1 = x[j] - x[i]
    e2 = x[k] - x[i]
    return wp.mat22d(e1[0], e2[0], e1[1], e2[1])


@wp.kernel
def polar_decomposition(
    source: wp.array(dtype=wp.vec2d),
    target: wp.array(dtype=wp.vec2d),
    triangles: wp.array(dtype=wp.vec3i),
    angle0: wp.array(dtype=wp.float64),
    stretch: wp.array(dtype=wp.mat22d),
    gradients: wp.array(dtype=wp.vec2d, ndim=2),
    det_affine: wp.array(dtype=wp.float64),
    area_source: wp.array(dtype=wp.float64),
):
    """Per triangle: a0 (angle of R), S, the gradient rows g (m, 3), det A and the source area."""
    tid = wp.tid()
    f = triangles[tid]
    ep = edge_matrix(source, f[0], f[1], f[2])
    eq = edge_matrix(target, f[0], f[1], f[2])
    ep_inv = wp.inverse(ep)
    a = eq * ep_inv
    a0 = wp.atan2(a[1, 0] - a[0, 1], a[0, 0] + a[1, 1])
    angle0[tid] = a0
    stretch[tid] = wp.transpose(rotation(a0)) * a
    det_affine[tid] = wp.determinant(a)
    area_source[tid] = wp.float64(0.5) * wp.determinant(ep)
    # rows of D E_P^-1 with D = [[-1, -1], [1, 0], [0, 1]]
    r0 = wp.vec2d(ep_inv[0, 0], ep_inv[0, 1])
    r1 = wp.vec2d(ep_inv[1, 0], ep_inv[1, 1])
    gradients[tid, 0] = -(r0 + r1)
    gradients[tid, 1] = r0
    gradients[tid, 2] = r1


@wp.func
def frame_affine(t: wp.float64, angle: wp.float64, s: wp.mat22d) -> wp.mat22d:
    # A_T(t) = R(t a_T) ((1 - t) I + t S_T)
    one = wp.float64(1.0)
    blend = wp.mat22d(one - t, wp.float64(0.0), wp.float64(0.0), one - t) + t * s
    return rotation(t * angle) * blend


@wp.kernel
def frame_affines(
    t: wp.float64,
    angles: wp.array(dtype=wp.float64),
    stretch: wp.array(dtype=wp.mat22d),
    weights: wp.array(dtype=wp.float64),
    affines: wp.array(dtype=wp.mat22d),
):
    """w_T A_T(t) for each triangle."""
    tid = wp.tid()
    affines[tid] = weights[tid] * frame_affine(t, angles[tid], stretch[tid])


@wp.kernel
def gather_rhs(
    offsets: wp.array(dtype=wp.int32),
    corners: wp.array(dtype=wp.int32),
    affines: wp.array(dtype=wp.mat22d),
    gradients: wp.array(dtype=wp.vec2d, ndim=2),
    frame: int,
    batch: int,
    rhs: wp.array(dtype=wp.vec2d),
):
    """b_v = sum over the triangle corners at v of w_T A_T(t) g_{T,corner}, into entry
    v * batch + frame (interleaved batches). A gather over a fixed incidence list (corner
    index = 3 T + l) instead of scattered atomics: no contention, and the same bits on every
    run."""
    v = wp.tid()
    acc = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    for k in range(offsets[v], offsets[v + 1]):
        c = corners[k]
        tri = c / 3
        acc += affines[tri] * gradients[tri, c - 3 * tri]
    rhs[v * batch + frame] = acc


@wp.kernel
def signed_areas(
    vertices: wp.array(dtype=wp.vec2d),
    triangles: wp.array(dtype=wp.vec3i),
    areas: wp.array(dtype=wp.float64),
):
    tid = wp.tid()
    f = triangles[tid]
    areas[tid] = wp.float64(0.5) * wp.determinant(edge_matrix(vertices, f[0], f[1], f[2]))
